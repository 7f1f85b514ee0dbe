// The deployment artefact: a trained ReachNet as a TorchScript module that LibTorch
// (torch::jit::load) and Python's torch (torch.jit.load) both run without our code.
//
// LibTorch's C++ frontend cannot trace or script a C++ module, so the exporter writes the
// network's forward pass as TorchScript source (docs/model.md), compiles it with
// torch::jit::Module::define and attaches the trained weights and the normalisation as
// parameters and buffers. The module's forward(face, imu, depth) takes the window rows as
// the dataset stores them ([B, T, features], elapsed time last; an absent modality's
// argument is ignored and may be an empty tensor) and returns the logits [B, K]. Its
// attributes `reachcast_config` (the model configuration, JSON) and `reachcast_classes`
// (JSON list) describe it.
#pragma once

#include <string>
#include <vector>

#include "reachcast/model/networks.h"

namespace torch::jit {
struct Module;
}

namespace reachcast::model {

// The TorchScript source of the configuration's forward pass (what the module compiles).
std::string TorchScriptSource(const ModelConfig& c);

// Writes the module (atomically: PATH.partial, then renamed). InputError when unwritable.
void ExportTorchScript(ReachNet& net, const std::vector<std::string>& classes, const std::string& path);

// A batch as files another program (Python's torch, numpy) reads without our code:
// DIR/<modality>.f32 (float32 little-endian, C order) for each defined tensor and
// DIR/shapes.json ({"face": [B, T, F], ...}).
void WriteBatchFiles(const Batch& b, const std::string& dir);

// A loaded artefact with its configuration; InputError naming the file when it is not one.
class ScriptedReachNet {
 public:
  explicit ScriptedReachNet(const std::string& path);
  ~ScriptedReachNet();
  ScriptedReachNet(const ScriptedReachNet&) = delete;
  ScriptedReachNet& operator=(const ScriptedReachNet&) = delete;
  torch::Tensor Logits(const Batch& b);

  // The pieces the streaming predictor runs as inputs arrive, and its decision (the module's
  // methods, docs/realtime.md). Artefacts exported before them lack them: the constructor
  // then throws an InputError that says to export again.
  // Sequence branches ("face", "imu"): rows [1, n, F] as the dataset stores them -> the
  // model's input (Prepare). Forward: the forward direction of the branch's LSTM ("face",
  // "imu"; "depth": its one LSTM, over rows [latent, elapsed]) over input rows [1, n, F]
  // from state (h, c), each [1, 1, hidden] (undefined: zeros).
  torch::Tensor Prepare(const std::string& branch, const torch::Tensor& rows);
  struct Recurrent {
    torch::Tensor out, h, c;  // [1, n, hidden], the state after the last row
  };
  Recurrent Forward(const std::string& branch, const torch::Tensor& x, const torch::Tensor& h, const torch::Tensor& c);
  // Depth: pixels [N, H*W] in metres (0 = no reading) -> latent vectors [N, latent].
  torch::Tensor DepthFrames(const torch::Tensor& pixels);
  // The decision from those pieces: prepared rows and forward outputs per sequence branch,
  // the depth LSTM's state h after the window's last frame; an absent modality's are ignored.
  struct Streamed {
    torch::Tensor face_x, face_fwd, imu_x, imu_fwd, depth_h;
  };
  torch::Tensor LogitsStreamed(const Streamed& s);
  const ModelConfig& config() const { return config_; }
  const std::vector<std::string>& classes() const { return classes_; }

 private:
  std::unique_ptr<torch::jit::Module> module_;
  ModelConfig config_;
  std::vector<std::string> classes_;
};

}  // namespace reachcast::model
