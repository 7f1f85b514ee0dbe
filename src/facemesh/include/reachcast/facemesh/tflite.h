// A TensorFlow Lite model (.tflite flatbuffer) run on LibTorch: the reader (Debian's
// flatbuffers library, with code flatc generates from tflite_subset.fbs) and an interpreter
// of the operators that MediaPipe's face detector and face landmark model use (docs/facemesh.md):
// CONV_2D, DEPTHWISE_CONV_2D (a grouped convolution), PRELU, ADD, MAX_POOL_2D, PAD, RELU,
// RELU6, RESHAPE, CONCATENATION and DEQUANTIZE (float16 weights expanded once, at load).
//
// Activations are indexed NCHW inside (weights OHWI -> OIHW, 1HWC -> C1HW once, at load) and
// the convolutions run channels-last in memory (oneDNN's layout, no reorder per call); inputs
// and outputs are in the model's own layout (NHWC for images). TensorFlow's SAME padding is
// asymmetric for even kernels and strides (the extra row and column after), as here.
// A file that is not a TFLite model, an operator or a tensor type outside the set, or an
// input of the wrong shape is an InputError naming the file, the operator or tensor and the
// value.
#pragma once

#include <torch/types.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

namespace reachcast::facemesh {

struct TfliteTensorInfo {
  std::string name;
  std::vector<int> shape;
  int type = 0;  // TFLite's TensorType (0 FLOAT32, 1 FLOAT16, 2 INT32, ...)
};

// What running a graph once needs, from the shapes its operators compute.
struct TfliteWork {
  double tensor_bytes = 0;   // every value the graph computes, its inputs and its constants
  double scratch_bytes = 0;  // the largest temporary one operator makes (a padded copy, im2col)
  double operations = 0;     // arithmetic (a multiply-add counted as two) and values moved
};

// Bounds on what one model file may make the interpreter do, checked when it loads, before
// anything runs: ten times what MediaPipe's face models need (the larger of the detector's
// and the landmark model's figure, as CheckGraph counts them: docs/facemesh.md;
// Tflite.MediaPipesModelsNeedATenthOfTheLimits). A model beyond them is refused, naming the
// tensor or operator that passes the limit.
struct TfliteLimits {
  // MediaPipe 0.10's face models: tensors 10.5 MB (detector) and 17.0 MB (landmarks), the
  // largest temporary 1.23 MB (detector) and 1.0 MB, operations 64.4 M and 74.3 M.
  static constexpr double kFaceModelTensorBytes = 17.1e6;
  static constexpr double kFaceModelScratchBytes = 1.25e6;
  static constexpr double kFaceModelOperations = 75e6;
  double max_tensor_bytes = 10 * kFaceModelTensorBytes;
  double max_scratch_bytes = 10 * kFaceModelScratchBytes;
  double max_operations = 10 * kFaceModelOperations;
};

class TfliteModel {
 public:
  // Reads, verifies and checks the model (every operator's shapes, the work against limits).
  explicit TfliteModel(const std::string& path, const TfliteLimits& limits = TfliteLimits());
  ~TfliteModel();
  TfliteModel(const TfliteModel&) = delete;
  TfliteModel& operator=(const TfliteModel&) = delete;

  const std::string& path() const { return path_; }
  const std::vector<TfliteTensorInfo>& inputs() const { return inputs_; }
  const std::vector<TfliteTensorInfo>& outputs() const { return outputs_; }
  // Operator names in execution order (e.g. "CONV_2D"), and how many of each.
  std::map<std::string, int> OperatorCounts() const;
  // The graph's arithmetic, floating-point operations per run (a multiply-add counted as
  // two), from the shapes the file declares: in all and by operator. Data movement (PAD,
  // RESHAPE, CONCATENATION) counts none.
  double Flops() const;
  std::map<std::string, double> FlopsByOperator() const;
  // What one run needs (memory and operations), as checked against the limits at load.
  const TfliteWork& work() const { return work_; }

  // Runs the graph on float32 inputs of the declared shapes (in the model's layout); returns
  // the outputs by tensor name.
  std::map<std::string, torch::Tensor> Run(const std::vector<torch::Tensor>& inputs) const;

 private:
  struct Impl;
  std::string path_;
  std::vector<TfliteTensorInfo> inputs_, outputs_;
  TfliteWork work_;
  std::unique_ptr<Impl> impl_;
};

// The TFLite name of a builtin operator code ("CONV_2D"), or "BUILTIN_<n>".
std::string TfliteOperatorName(int code);

}  // namespace reachcast::facemesh
