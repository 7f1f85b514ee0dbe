// The deployment artefact: a trained ReachNet as a TorchScript module that LibTorch
// (torch::jit::load) and Python's torch (torch.jit.load) both run without our code.
//
// The network is a TorchScript module already (src/model/reachnet.ts.in, its one definition,
// compiled with the weights and the normalisation as parameters and buffers; networks.h), so
// the artefact is that module as it is, on the CPU, in inference mode, with the class names
// (docs/model.md). The module's forward(face, imu, depth) takes the window rows as
// the dataset stores them ([B, T, features], elapsed time last; an absent modality's
// argument is ignored and may be an empty tensor) and returns the logits [B, K]. Its
// attributes `reachcast_config` (the model configuration, JSON) and `reachcast_classes`
// (JSON list) describe it.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "reachcast/model/deploy.h"
#include "reachcast/model/networks.h"

namespace torch::jit {
struct Module;
}

namespace reachcast::model {

// Writes the module (atomically: PATH.partial, then renamed), with the deployment description
// of a network (deploy.h: the window it was trained on, ...). InputError when unwritable.
void ExportTorchScript(ReachNet& net, const std::vector<std::string>& classes, const std::string& path,
                       const DeployInfo& info = DeployInfo());

// A batch as files another program (Python's torch, numpy) reads without our code:
// DIR/<modality>.f32 (float32 little-endian, C order) for each defined tensor and
// DIR/shapes.json ({"face": [B, T, F], ...}).
void WriteBatchFiles(const Batch& b, const std::string& dir);

// A loaded artefact with its configuration; InputError naming the file when it is not one.
class ScriptedReachNet {
 public:
  explicit ScriptedReachNet(const std::string& path);
  // A module already loaded from `path` (DeployedModel reads the file once).
  ScriptedReachNet(std::unique_ptr<torch::jit::Module> module, const std::string& path);
  ~ScriptedReachNet();
  ScriptedReachNet(const ScriptedReachNet&) = delete;
  ScriptedReachNet& operator=(const ScriptedReachNet&) = delete;
  // forward, or forward_lengths when the batch holds windows of different lengths.
  torch::Tensor Logits(const Batch& b);

  // The pieces the streaming predictor runs as inputs arrive, and its decision (the module's
  // streaming methods, docs/realtime.md; Prepare calls them, the other pieces run their
  // arithmetic directly on the module's weights). The constructor checks that the artefact
  // has every streaming method of its configuration (StreamingMethods); artefacts exported
  // before them lack them, and the constructor then throws an InputError that names the
  // method and says to export again.
  // Sequence branches ("face", "imu"): rows [1, n, F] as the dataset stores them -> the
  // model's input (Prepare). Forward: the forward direction of the branch's LSTM ("face",
  // "imu"; "depth": its one LSTM, over rows [latent, elapsed]) over input rows [1, n, F]
  // from state (h, c), each [1, 1, hidden] (undefined: zeros); the artefact's <branch>_fwd
  // arithmetic, run directly (the few-rows kernel of direct.cpp: BLAS packs a whole weight
  // matrix even for one row).
  // A face_relative model's face rows also need `first` [1, 1, F]: the window's first row
  // with landmarks (zeros while none has come; such rows give zeros whatever it is).
  torch::Tensor Prepare(Branch branch, const torch::Tensor& rows, const torch::Tensor& first = {});
  struct Recurrent {
    torch::Tensor out, h, c;  // [1, n, hidden], the state after the last row
  };
  Recurrent Forward(Branch branch, const torch::Tensor& x, const torch::Tensor& h, const torch::Tensor& c);
  // Depth: pixels [N, H*W] in metres (0 = no reading) -> latent vectors [N, latent]. A
  // depth_relative model takes each frame's change from `first`, the window's first frame
  // ([1, H*W]; undefined: not there yet, which leaves no valid pixel).
  torch::Tensor DepthFrames(const torch::Tensor& pixels, const torch::Tensor& first = {});
  // The decision from those pieces: prepared rows and forward outputs per sequence branch,
  // the depth LSTM's state h after the window's last frame; an absent modality's are ignored.
  struct Streamed {
    torch::Tensor face_x, face_fwd, imu_x, imu_fwd, depth_h;
    // For LogitsDirect: Project's outputs of every row, in order, per sequence branch.
    torch::Tensor face_rev_in, face_qkv, imu_rev_in, imu_qkv;
    // For LogitsDirect: a branch's contribution when it is already known (the branch's
    // window was complete before the decision); undefined: computed from the pieces above.
    torch::Tensor face_part, imu_part, depth_part;
  };
  // The module's forward_streamed (TorchScript, as Python's torch runs it).
  torch::Tensor LogitsStreamed(const Streamed& s);

  // The decision the predictor takes (docs/realtime.md): the same arithmetic as
  // forward_streamed, direct on ATen and BLAS with the weights laid out once at load, and
  // with everything that depends on one row only moved to that row's arrival (Project): the
  // reverse direction's input projection (W_ih x + b_ih + b_hh) and the attention's
  // q/k/v projection of the forward direction's output (W_in[:, :H] fwd + b_in).
  // A branch's contribution to the classifier's first layer (W1[:, branch] times its
  // output, no bias) needs its own rows only, so the predictor computes it as soon as the
  // branch's window is complete (SequenceContribution, DepthContribution): the reverse
  // recurrence (W_hh h), the reverse half of the q/k/v projection, the attention itself and
  // its time mean (the mean of a linear map is the map of the mean) through the output
  // projection folded into W1 at load. What is left for the decision is the branches not
  // complete before it (the IMU's, usually: its last sample closes the window), the sum,
  // and the classifier's other layers.
  struct Projected {
    torch::Tensor rev_in, qkv;  // [n, 4 hidden], [n, 3 * 2 hidden]
  };
  Projected Project(Branch branch, const torch::Tensor& x, const torch::Tensor& fwd);
  torch::Tensor SequenceContribution(Branch branch, const torch::Tensor& rev_in, const torch::Tensor& qkv);  // [L1]
  torch::Tensor DepthContribution(const torch::Tensor& h);                                                   // [L1]
  torch::Tensor LogitsDirect(const Streamed& s);
  const ModelConfig& config() const { return config_; }
  // The artefact's streaming methods for this configuration, by branch: those the pieces
  // above call or run directly, and Python's torch.jit.load runs.
  static std::vector<std::string> StreamingMethods(const ModelConfig& c);
  const std::vector<std::string>& classes() const { return classes_; }
  const std::string& path() const { return path_; }

 private:
  void LoadDirect();

 public:
  struct Direct;  // the direct decision's weights (direct.cpp)

 private:
  std::string path_;
  std::unique_ptr<torch::jit::Module> module_;
  std::unique_ptr<Direct> direct_;
  ModelConfig config_;
  std::vector<std::string> classes_;
};

}  // namespace reachcast::model
