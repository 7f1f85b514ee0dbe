// The TFLite graph checked before it runs: the shape every operator computes from its inputs,
// against the shape the file declares, and the memory and operations one run needs, against
// limits. A file of its own because it is the interpreter's defence against hostile or corrupt
// model files (a mutated dilation or padding can ask for gigabytes and minutes while every
// field still parses), and it must follow each kernel's own arithmetic of shapes, not the
// file's word for them.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "tflite_graph.h"

namespace reachcast::facemesh::tflite_internal {

namespace {

using Shape = std::vector<int64_t>;

std::string ShapeText(const Shape& s) {
  std::string t = "[";
  for (size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

double Count(const Shape& s) {
  double n = 1;
  for (int64_t d : s) n *= static_cast<double>(d);
  return n;
}

std::string Bytes(double b) {
  char t[64];
  std::snprintf(t, sizeof(t), "%.1f MB", b / 1e6);
  return t;
}

// What the checker knows of one step while it walks: the file, the step, where to name it,
// its inputs' shapes.
struct StepShapes {
  const std::string& path;
  const Graph& m;
  const Step& s;
  std::vector<Shape> in;  // by the step's input position; empty for an absent input (-1)
  std::string where;      // operators[k] (NAME)

  [[noreturn]] void Refuse(const std::string& field, const std::string& value, const std::string& problem) const {
    throw InputError(path, where + (field.empty() ? "" : "." + field), value, problem);
  }
  const Shape& In(size_t k) const {
    if (k >= in.size() || in[k].empty()) Refuse("inputs[" + std::to_string(k) + "]", "absent", "the operator needs it");
    return in[k];
  }
  const Shape& Rank4(size_t k) const {
    const Shape& x = In(k);
    if (x.size() != 4) Refuse("inputs[" + std::to_string(k) + "]", ShapeText(x), "expected a 4-D (NHWC) tensor");
    return x;
  }
};

// A sliding window's output [N, OH, OW, channels] (CONV_2D, DEPTHWISE_CONV_2D, MAX_POOL_2D),
// and the padded copy the kernel makes when TensorFlow's SAME padding is asymmetric (bytes).
Shape WindowOutput(const StepShapes& c, const Shape& x, int64_t channels, int64_t dilation_h, int64_t dilation_w,
                   double* scratch) {
  const Placement p = Place(c.s, x[1], x[2], dilation_h, dilation_w);
  if (p.oh < 1 || p.ow < 1) {
    c.Refuse("inputs[0]", ShapeText(x),
             "smaller than the operator's window (" + std::to_string((c.s.filter_h - 1) * dilation_h + 1) + " x " +
                 std::to_string((c.s.filter_w - 1) * dilation_w + 1) + ")");
  }
  // The padding never passes the window's extent (SamePad); a padded copy is made whole.
  if (p.pt || p.pb || p.pl || p.pr) {
    *scratch = std::max(*scratch, 4.0 * x[0] * x[3] * (x[1] + p.pt + p.pb) * (x[2] + p.pl + p.pr));
  }
  return {x[0], p.oh, p.ow, channels};
}

Shape Convolution(const StepShapes& c, double* scratch) {
  const Shape& x = c.Rank4(0);
  const Step& s = c.s;
  // Weights OIHW: I is the input's channels (CONV_2D) or 1 per group (DEPTHWISE_CONV_2D).
  const int64_t out_channels = s.weight.size(0), per_group = s.weight.size(1);
  if (StepCode(s) == kConv2d && per_group != x[3]) {
    c.Refuse("inputs[1]", std::to_string(per_group) + " input channels",
             "the weights do not fit the input's " + std::to_string(x[3]) + " channels");
  }
  if (StepCode(s) == kDepthwiseConv2d && (x[3] != s.groups || out_channels % s.groups != 0)) {
    c.Refuse("inputs[1]", std::to_string(out_channels) + " output channels",
             "a depthwise convolution's channels must be a multiple of the input's " + std::to_string(x[3]));
  }
  if (s.bias.defined() && s.bias.numel() != out_channels) {
    c.Refuse("inputs[2]", std::to_string(s.bias.numel()) + " values", "the bias needs one per output channel");
  }
  const Shape y = WindowOutput(c, x, out_channels, s.dilation_h, s.dilation_w, scratch);
  // ATen's convolutions other than 1x1 may lay the input's windows out as columns (im2col).
  if (s.filter_h * s.filter_w > 1)
    *scratch = std::max(*scratch, 4.0 * Count(y) / out_channels * per_group * s.filter_h * s.filter_w);
  return y;
}

Shape MaxPool(const StepShapes& c, double* scratch) {
  const Shape& x = c.Rank4(0);
  return WindowOutput(c, x, x[3], 1, 1, scratch);
}

// NumPy's broadcasting of two shapes (ADD's inputs); the kernel runs on 4-D tensors in NCHW,
// so two 4-D operands, or equal shapes, are what it adds as TFLite does.
Shape Broadcast(const StepShapes& c) {
  const Shape &a = c.In(0), &b = c.In(1);
  if (a.size() != b.size()) {
    c.Refuse("inputs[1]", ShapeText(b), "added to " + ShapeText(a) + ": operands of different ranks are not supported");
  }
  Shape y(a.size());
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i] != b[i] && a[i] != 1 && b[i] != 1) {
      c.Refuse("inputs[1]", ShapeText(b), "does not broadcast against " + ShapeText(a));
    }
    y[i] = std::max(a[i], b[i]);
  }
  return y;
}

Shape Concatenation(const StepShapes& c) {
  const Shape& first = c.In(0);
  const int64_t rank = static_cast<int64_t>(first.size());
  const int64_t axis = c.s.axis < 0 ? c.s.axis + rank : c.s.axis;
  if (axis < 0 || axis >= rank) c.Refuse("builtin_options.axis", std::to_string(c.s.axis), "outside the inputs' rank");
  Shape y = first;
  y[static_cast<size_t>(axis)] = 0;
  for (size_t k = 0; k < c.s.in.size(); ++k) {
    const Shape& x = c.In(k);
    for (int64_t i = 0; i < rank; ++i) {
      if (x.size() != first.size() || (i != axis && x[static_cast<size_t>(i)] != first[static_cast<size_t>(i)])) {
        c.Refuse("inputs[" + std::to_string(k) + "]", ShapeText(x),
                 "differs from " + ShapeText(first) + " outside the axis " + std::to_string(axis));
      }
    }
    y[static_cast<size_t>(axis)] += x[static_cast<size_t>(axis)];
  }
  return y;
}

// PAD: the step's pads are in constant_pad_nd's order, last NCHW axis first (LoadPad).
Shape Pad(const StepShapes& c) {
  const Shape& x = c.In(0);
  const std::vector<int64_t>& p = c.s.pads;
  if (p.size() != 2 * x.size()) {
    c.Refuse("inputs[1]", std::to_string(p.size() / 2) + " axes of padding",
             "the input " + ShapeText(x) + " has " + std::to_string(x.size()));
  }
  // The NHWC axis each pair pads: W, H, C, N for 4-D; otherwise the last axis first.
  static const size_t kNhwc[] = {2, 1, 3, 0};
  Shape y = x;
  for (size_t k = 0; k < x.size(); ++k) {
    const size_t axis = x.size() == 4 ? kNhwc[k] : x.size() - 1 - k;
    if (p[2 * k] < 0 || p[2 * k + 1] < 0) {
      c.Refuse("inputs[1]", std::to_string(std::min(p[2 * k], p[2 * k + 1])), "paddings cannot be negative");
    }
    y[axis] += p[2 * k] + p[2 * k + 1];
  }
  return y;
}

Shape Prelu(const StepShapes& c) {
  const Shape& x = c.In(0);
  // The slopes (NCHW, [1, C, 1, 1] or a full shape) must broadcast to the input unchanged.
  const torch::Tensor& w = c.s.weight;
  const Shape nchw = x.size() == 4 ? Shape{x[0], x[3], x[1], x[2]} : x;
  bool fits = w.dim() <= static_cast<int64_t>(nchw.size());
  for (int64_t i = 1; fits && i <= w.dim(); ++i) {
    const int64_t d = w.size(w.dim() - i), want = nchw[nchw.size() - static_cast<size_t>(i)];
    fits = d == 1 || d == want;
  }
  if (!fits)
    c.Refuse("inputs[1]", ShapeText(w.sizes().vec()), "the slopes do not broadcast to the input " + ShapeText(x));
  return x;
}

// RESHAPE takes the declared output shape (one unknown dimension resolved from the count).
Shape Reshape(const StepShapes& c, const Shape& declared) {
  const Shape& x = c.In(0);
  Shape y = declared;
  double known = 1;
  int unknown = 0;
  for (int64_t d : y) {
    if (d < 0)
      ++unknown;
    else
      known *= static_cast<double>(d);
  }
  if (unknown == 1 && known > 0) {
    for (int64_t& d : y) {
      if (d < 0) d = static_cast<int64_t>(Count(x) / known);
    }
  }
  if (unknown > 1 || Count(y) != Count(x)) {
    c.Refuse("outputs[0]", ShapeText(declared),
             "a reshape of " + ShapeText(x) + " must keep its " + std::to_string(static_cast<int64_t>(Count(x))) +
                 " values");
  }
  return y;
}

// Arithmetic and values moved by one step, from its computed output.
double Operations(const Step& s, const Shape& y, const std::vector<Shape>& in) {
  const double out = Count(y);
  switch (StepCode(s)) {
    case kConv2d:
    case kDepthwiseConv2d: return out * (2.0 * static_cast<double>(s.weight.size(1)) * s.filter_h * s.filter_w + 1);
    case kMaxPool2d: return out * s.filter_h * s.filter_w;
    case kPrelu: return 2 * out;
    case kAdd: return out;
    case kConcatenation:
    case kPad:
    case kReshape: {
      double moved = out;
      for (const Shape& x : in) moved += x.empty() ? 0 : Count(x);
      return moved;
    }
    default: return out;
  }
}

}  // namespace

TfliteWork CheckGraph(const std::string& path, const Graph& m, const TfliteLimits& limits) {
  TfliteWork w;
  std::vector<Shape> shape(m.tensors.size());
  auto declared = [&](int t) {
    const auto& d = m.tensors[static_cast<size_t>(t)].shape;
    return Shape(d.begin(), d.end());
  };
  auto tensor_name = [&](int t) {
    return "tensors[" + std::to_string(t) + "] (" + m.tensors[static_cast<size_t>(t)].name + ")";
  };
  auto add_bytes = [&](double bytes, const std::string& field, const Shape& s) {
    w.tensor_bytes += bytes;
    if (w.tensor_bytes > limits.max_tensor_bytes) {
      throw InputError(path, field, ShapeText(s),
                       "the graph's tensors reach " + Bytes(w.tensor_bytes) + ", beyond the limit of " +
                           Bytes(limits.max_tensor_bytes) + " (ten times a face model's)");
    }
  };
  for (size_t t = 0; t < m.constants.size(); ++t) {
    if (!m.constants[t].defined()) continue;
    shape[t] = m.constants[t].sizes().vec();
    add_bytes(static_cast<double>(m.constants[t].nbytes()), tensor_name(static_cast<int>(t)), shape[t]);
  }
  for (int t : m.inputs) {
    const Shape s = declared(t);
    for (int64_t d : s) {
      if (d < 1)
        throw InputError(path, "inputs " + tensor_name(t) + ".shape", ShapeText(s),
                         "the interpreter needs every dimension fixed and at least 1");
    }
    shape[static_cast<size_t>(t)] = s;
    add_bytes(4.0 * Count(s), "inputs " + tensor_name(t), s);
  }
  for (const Step& s : m.steps) {
    StepShapes c{path, m, s, {}, "operators[" + std::to_string(s.index) + "] (" + StepName(s) + ")"};
    for (size_t k = 0; k < s.in.size(); ++k) {
      const int t = s.in[k];
      if (t >= 0 && shape[static_cast<size_t>(t)].empty()) {
        c.Refuse("inputs[" + std::to_string(k) + "]", tensor_name(t),
                 "used before any operator computes it and it holds no data: a corrupt graph");
      }
      c.in.push_back(t >= 0 ? shape[static_cast<size_t>(t)] : Shape());
    }
    const Shape want = declared(s.out[0]);
    double scratch = 0;
    Shape y;
    switch (StepCode(s)) {
      case kConv2d:
      case kDepthwiseConv2d: y = Convolution(c, &scratch); break;
      case kMaxPool2d: y = MaxPool(c, &scratch); break;
      case kAdd: y = Broadcast(c); break;
      case kConcatenation: y = Concatenation(c); break;
      case kPad: y = Pad(c); break;
      case kPrelu: y = Prelu(c); break;
      case kReshape: y = Reshape(c, want); break;
      default: y = c.In(0);  // RELU, RELU6: element-wise
    }
    // The declared shape must be what the operator computes (a dimension the file leaves
    // unknown, -1, takes the computed one).
    bool same = want.size() == y.size();
    for (size_t i = 0; same && i < y.size(); ++i) same = want[i] < 0 || want[i] == y[i];
    if (!same) {
      c.Refuse("outputs[0] " + tensor_name(s.out[0]), ShapeText(want),
               "the operator computes " + ShapeText(y) + " from its inputs");
    }
    shape[static_cast<size_t>(s.out[0])] = y;
    add_bytes(4.0 * Count(y), c.where + ".outputs[0] " + tensor_name(s.out[0]), y);
    w.scratch_bytes = std::max(w.scratch_bytes, scratch);
    if (scratch > limits.max_scratch_bytes) {
      c.Refuse("inputs[0]", ShapeText(c.in[0]),
               "its temporary (a padded copy or the windows as columns) needs " + Bytes(scratch) +
                   ", beyond the limit of " + Bytes(limits.max_scratch_bytes));
    }
    w.operations += Operations(s, y, c.in);
    if (w.operations > limits.max_operations) {
      c.Refuse("", ShapeText(y),
               "the graph's operations reach " + std::to_string(static_cast<int64_t>(w.operations)) +
                   " here, beyond the limit of " + std::to_string(static_cast<int64_t>(limits.max_operations)) +
                   " (ten times a face model's)");
    }
  }
  for (int t : m.outputs) {
    if (shape[static_cast<size_t>(t)].empty()) {
      throw InputError(path, "outputs " + tensor_name(t), "never computed", "no operator computes this output");
    }
  }
  return w;
}

}  // namespace reachcast::facemesh::tflite_internal
