// The TFLite interpreter's loaded graph, shared by its two source files: tflite.cpp (reading
// the file, the kernels, running) and tflite_bounds.cpp (the shapes each operator computes
// and the work the graph needs, checked before anything runs). Internal to the facemesh
// layer: its public face is tflite.h.
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "reachcast/facemesh/tflite.h"

namespace reachcast::facemesh::tflite_internal {

// TFLite's BuiltinOperator codes of the operators run here.
enum Op : int {
  kAdd = 0,
  kConcatenation = 2,
  kConv2d = 3,
  kDepthwiseConv2d = 4,
  kDequantize = 6,
  kMaxPool2d = 17,
  kRelu = 19,
  kRelu6 = 21,
  kReshape = 22,
  kCustom = 32,
  kPad = 34,
  kPrelu = 54,
};
enum Type : int { kFloat32 = 0, kFloat16 = 1, kInt32 = 2 };

// One operator, ready to run.
struct OperatorKernel;
struct Step {
  const OperatorKernel* kernel = nullptr;  // its row in the table: the operator's code and name
  int index = 0;                           // position in the graph, for messages
  std::vector<int> in, out;
  int padding = 0, stride_h = 1, stride_w = 1, dilation_h = 1, dilation_w = 1, filter_h = 1, filter_w = 1;
  int activation = 0, axis = 0, groups = 1;  // groups: the input's channels for DEPTHWISE_CONV_2D
  torch::Tensor weight, bias;                // convolutions (OIHW), PRELU's alpha (NCHW-broadcastable)
  std::vector<int64_t> pads;                 // PAD, in constant_pad_nd's order for NCHW
  std::vector<int> release;                  // values no later step reads, dropped after this one runs
  torch::Tensor taps;                        // DEPTHWISE_CONV_2D 3x3 run direct: the weights as [3 x 3, C]
  torch::Tensor pointwise;                   // CONV_2D 1x1, stride 1, run as one GEMM: the weights as [Cin, Cout]
  bool direct = false;                       // MAX_POOL_2D: our AVX2 loop (DirectKernels)
};

// The loaded graph: its tensors, the constants' data, its ends and its steps.
struct Graph {
  std::vector<TfliteTensorInfo> tensors;
  std::vector<torch::Tensor> constants;  // by tensor index; undefined for activations
  std::vector<int> inputs, outputs;
  std::vector<Step> steps;
  std::map<std::string, int> counts;
};

// The operator's TFLite code of a step (CONV_2D, ...), and its name.
int StepCode(const Step& s);
const char* StepName(const Step& s);

// TensorFlow's SAME padding along one axis: (before, after), the extra one after.
inline std::pair<int64_t, int64_t> SamePad(int64_t in, int64_t kernel, int64_t stride, int64_t dilation) {
  const int64_t out = (in + stride - 1) / stride;
  const int64_t total = std::max<int64_t>((out - 1) * stride + (kernel - 1) * dilation + 1 - in, 0);
  return {total / 2, total - total / 2};
}

// A sliding window's placement on an h x w input: the padding before each axis (TensorFlow's
// SAME, the extra one after; none for VALID), the output's size (0 where the padded input is
// smaller than the window), and whether some window would lie wholly in the padding (a
// filter no larger than its padding).
struct Placement {
  int64_t pt = 0, pb = 0, pl = 0, pr = 0, oh = 0, ow = 0;
  bool window_in_padding = false;
};
inline Placement Place(const Step& s, int64_t h, int64_t w, int64_t dilation_h, int64_t dilation_w) {
  std::pair<int64_t, int64_t> ph{0, 0}, pw{0, 0};
  if (s.padding == 0) {  // SAME
    ph = SamePad(h, s.filter_h, s.stride_h, dilation_h);
    pw = SamePad(w, s.filter_w, s.stride_w, dilation_w);
  }
  auto out = [](int64_t padded, int64_t extent, int64_t stride) {
    return padded < extent ? int64_t{0} : (padded - extent) / stride + 1;
  };
  Placement p;
  p.pt = ph.first;
  p.pb = ph.second;
  p.pl = pw.first;
  p.pr = pw.second;
  p.oh = out(h + ph.first + ph.second, (s.filter_h - 1) * dilation_h + 1, s.stride_h);
  p.ow = out(w + pw.first + pw.second, (s.filter_w - 1) * dilation_w + 1, s.stride_w);
  p.window_in_padding = std::max(ph.first, ph.second) >= s.filter_h || std::max(pw.first, pw.second) >= s.filter_w;
  return p;
}

// Walks the steps in order from the graph's inputs: each operator's output shape computed
// from its inputs' shapes as its kernel will compute it, and compared with the shape the
// file declares; then the work summed and held to the limits. An InputError names the file,
// the operator and the tensor: a shape the operator cannot take or does not compute, or
// work beyond the limits (a file cannot make the interpreter run for minutes or take
// gigabytes). Run before FuseAddPrelu, on the file's own operators.
TfliteWork CheckGraph(const std::string& path, const Graph& m, const TfliteLimits& limits);

}  // namespace reachcast::facemesh::tflite_internal
