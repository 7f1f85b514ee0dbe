// The TFLite interpreter (tflite.h): a model file read through flatbuffers and the operators
// MediaPipe's face models use, run on LibTorch.
#include "reachcast/facemesh/tflite.h"

#include <torch/torch.h>

#include <algorithm>
#include <immintrin.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "reachcast/core/error.h"
#include "tflite_graph.h"
#include "tflite_subset_generated.h"

namespace fs = std::filesystem;
namespace schema = reachcast::tflite_schema;

namespace reachcast::facemesh {

using namespace tflite_internal;

namespace {

// LibTorch's messages carry a backtrace after the first line.
std::string FirstLine(const std::string& s) { return s.substr(0, s.find('\n')); }
const char* TypeName(int t) {
  static const char* names[] = {"FLOAT32", "FLOAT16",   "INT32", "UINT8",   "INT64",      "STRING", "BOOL",
                                "INT16",   "COMPLEX64", "INT8",  "FLOAT64", "COMPLEX128", "UINT64"};
  return t >= 0 && t < 13 ? names[t] : "UNKNOWN";
}
}  // namespace

struct TfliteModel::Impl : Graph {};

namespace {

std::string ReadBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, "file", std::strerror(errno), "cannot open the model file");
  std::string s((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  return s;
}

std::vector<int64_t> Shape(const TfliteTensorInfo& t) { return std::vector<int64_t>(t.shape.begin(), t.shape.end()); }

torch::Tensor Activate(const torch::Tensor& x, int f, const std::string& where) {
  switch (f) {
    case 0: return x;
    case 1: return torch::relu(x);
    case 2: return torch::clamp(x, -1.0, 1.0);
    case 3: return torch::clamp(x, 0.0, 6.0);
    case 4: return torch::tanh(x);
    default: throw InputError(where, "fused_activation_function", std::to_string(f), "not supported");
  }
}

// NHWC <-> NCHW for 4-D tensors. To NCHW: a view, whose memory is channels-last when the
// NHWC tensor is contiguous (what the convolutions take without a copy).
torch::Tensor ToNchw(const torch::Tensor& t) { return t.dim() == 4 ? t.permute({0, 3, 1, 2}) : t; }
torch::Tensor ToNhwc(const torch::Tensor& t) { return t.dim() == 4 ? t.permute({0, 2, 3, 1}).contiguous() : t; }
// An NHWC axis of a 4-D tensor as the NCHW axis.
int NchwAxis(int axis) {
  static const int map[] = {0, 2, 3, 1};
  return map[axis];
}

// Strides, dilations and pooling windows come from the file: each must be at least 1 (a zero
// stride would divide by zero in the padding).
void CheckWindow(const std::string& path, const std::string& where, const Step& s) {
  const std::pair<const char*, int> v[] = {{"stride_h", s.stride_h},     {"stride_w", s.stride_w},
                                           {"dilation_h", s.dilation_h}, {"dilation_w", s.dilation_w},
                                           {"filter_h", s.filter_h},     {"filter_w", s.filter_w}};
  for (const auto& [name, x] : v) {
    if (x < 1 || x > 4096)
      throw InputError(path, where + ".builtin_options." + name, std::to_string(x), "must be 1..4096");
  }
}

// The options both convolutions share.
template <typename Options>
void ConvOptions(const Options* opt, const std::string& path, const std::string& where, Step* s) {
  if (!opt) throw InputError(path, where + ".builtin_options", "", "a convolution without its options");
  s->padding = opt->padding();
  s->stride_h = opt->stride_h();
  s->stride_w = opt->stride_w();
  s->dilation_h = opt->dilation_h_factor();
  s->dilation_w = opt->dilation_w_factor();
  s->activation = opt->fused_activation_function();
  CheckWindow(path, where, *s);
}

}  // namespace

// The kernels' table and what its functions see: named (tflite_graph.h's Step points into
// the table), defined here only.
namespace tflite_internal {

// What an operator's preparation at load time sees: the file, the operator and its place,
// and the graph's tensors and constants (DEQUANTIZE writes its expanded constant there).
struct LoadContext {
  const std::string& path;
  const std::string& where;
  const schema::Operator* op;
  int code;  // the operator's builtin code (CONV_2D and DEPTHWISE_CONV_2D share a row's functions)
  Graph& m;
  // A constant (weights) input, float16 expanded; InputError when the tensor holds no data.
  torch::Tensor Constant(int t) const {
    if (t < 0)
      throw InputError(path, where, "tensor " + std::to_string(t), "expected a constant (weights) tensor, got none");
    const torch::Tensor& c = m.constants[static_cast<size_t>(t)];
    if (!c.defined()) {
      throw InputError(path, where, m.tensors[static_cast<size_t>(t)].name, "expected a constant (weights) tensor");
    }
    return c.scalar_type() == torch::kHalf ? c.to(torch::kFloat) : c;
  }
};

// What a kernel sees when the graph runs: the values computed so far (NCHW for 4-D).
struct RunContext {
  const std::string& path;
  const std::string& where;
  const Graph& m;
  const std::vector<torch::Tensor>& values;
  torch::Tensor Get(int t) const {
    if (t < 0) throw InputError(path, "tensors[" + std::to_string(t) + "]", "absent", "an operator needs this input");
    const torch::Tensor& x = values[static_cast<size_t>(t)];
    if (x.defined()) return x;
    const torch::Tensor& c = m.constants[static_cast<size_t>(t)];
    if (!c.defined()) {  // a graph whose operators are out of order, or an output nothing computes
      throw InputError(path, "tensors[" + std::to_string(t) + "] (" + m.tensors[static_cast<size_t>(t)].name + ")",
                       "never computed", "used before any operator computes it and it holds no data: a corrupt graph");
    }
    return ToNchw(c.scalar_type() == torch::kHalf ? c.to(torch::kFloat) : c);
  }
};

// The operators run here, one row each: the TFLite code and name, the inputs it needs, what
// it prepares at load (options and weights, checked against the file; false: folded into the
// constants, no step runs), its kernel, and its arithmetic (floating-point operations, a
// multiply-add counted as two, from the shapes the file declares). Adding an operator is
// adding a row.
struct OperatorKernel {
  int code;
  const char* name;
  size_t min_inputs;
  bool (*load)(const LoadContext&, Step*);
  torch::Tensor (*run)(const RunContext&, const Step&);
  double (*flops)(const Graph&, const Step&);
};

}  // namespace tflite_internal

namespace {

// The element count of a tensor the file declares (0 when a dimension is unknown).
double Elements(const Graph& g, int t) {
  if (t < 0) return 0;
  double n = 1;
  for (int d : g.tensors[static_cast<size_t>(t)].shape) {
    if (d < 0) return 0;
    n *= d;
  }
  return n;
}
double Output(const Graph& g, const Step& s) { return Elements(g, s.out[0]); }
double NoArithmetic(const Graph&, const Step&) { return 0; }  // data movement only
double OnePerOutput(const Graph& g, const Step& s) { return Output(g, s); }
// Each output: a multiply-add over its window of inputs (Cin / groups x kh x kw), then the bias.
double ConvolutionFlops(const Graph& g, const Step& s) {
  const double per_group_in = static_cast<double>(s.weight.size(1));  // OIHW: I is Cin / groups
  return Output(g, s) * (2.0 * per_group_in * s.filter_h * s.filter_w + (s.bias.defined() ? 1 : 0));
}
double MaxPoolFlops(const Graph& g, const Step& s) { return Output(g, s) * s.filter_h * s.filter_w; }
double PreluFlops(const Graph& g, const Step& s) { return 2 * Output(g, s); }  // compare, multiply

bool NothingToLoad(const LoadContext&, Step*) { return true; }

// RC_TFLITE_ATEN set: every operator through ATen's (the reference the direct paths are
// tested against). Otherwise 1x1 convolutions run as one matrix product, and on CPUs with
// AVX2 and FMA 3x3 depthwise convolutions and max pooling run our own loops
// (DepthwiseRows3x3, MaxPoolRows). Read when a model loads.
bool AtenOnly() { return std::getenv("RC_TFLITE_ATEN") != nullptr; }
bool DirectKernels() { return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && !AtenOnly(); }

// A 3x3 depthwise convolution on channels-last float32 values [n, h, w, ch], into out
// [n, oh, ow, ch]: bias + the nine taps, zeros outside the input (TensorFlow's padding: pt
// rows before, pl columns before), AVX2 over 8 channels at a time (the last block masked),
// the block's taps held in registers. oneDNN takes 20-70 us a call whatever the size, most
// of these small layers' time; this is what they compute. Each output is its bias, then one
// FMA per tap in row-major tap order, taps outside the input left out (the order oneDNN's
// kernel sums in: the values have come out bit for bit the same).
// The first `left` of 8 lanes (1..8), for AVX2's masked loads and stores of a partial block.
__attribute__((target("avx2"))) inline __m256i LaneMask(int left) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(left), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

template <bool kFull>
__attribute__((target("avx2,fma"))) inline __m256 LoadBlock(const float* p, __m256i m) {
  return kFull ? _mm256_loadu_ps(p) : _mm256_maskload_ps(p, m);
}
template <bool kFull>
__attribute__((target("avx2,fma"))) inline void StoreBlock(float* p, __m256i m, __m256 v) {
  if (kFull) {
    _mm256_storeu_ps(p, v);
  } else {
    _mm256_maskstore_ps(p, m, v);
  }
}

struct DepthwiseShape {
  int64_t h, w, ch, sh, sw, dh, dw, pt, pl, oh, ow;
};

// One output's block: the taps whose row is inside the input (ky_valid) and, when checked,
// whose column is.
template <bool kFull>
__attribute__((target("avx2,fma"))) inline void DepthwiseOne3x3(const float* const rows[3], const int ky_valid[3],
                                                                const DepthwiseShape& d, const __m256 tap[9],
                                                                __m256 start, __m256i m, int64_t ox, bool checked,
                                                                float* orow) {
  __m256 acc = start;
  for (int ky = 0; ky < 3; ++ky) {
    if (!ky_valid[ky]) continue;
    for (int kx = 0; kx < 3; ++kx) {
      const int64_t ix = ox * d.sw - d.pl + kx * d.dw;
      if (checked && (ix < 0 || ix >= d.w)) continue;
      acc = _mm256_fmadd_ps(tap[ky * 3 + kx], LoadBlock<kFull>(rows[ky] + ix * d.ch, m), acc);
    }
  }
  StoreBlock<kFull>(orow + ox * d.ch, m, acc);
}

// One image's one block of 8 channels (from c0; mask m when fewer are left).
template <bool kFull>
__attribute__((target("avx2,fma"))) void DepthwiseBlock3x3(const float* xb, const DepthwiseShape& d,
                                                           const __m256 tap[9], __m256 start, __m256i m, int64_t c0,
                                                           float* ob) {
  const int64_t ch = d.ch;
  // The columns whose three taps all fall inside the input.
  const int64_t ox_lo = std::min(d.ow, (d.pl + d.sw - 1) / d.sw);
  const int64_t ox_hi = d.w - 1 - 2 * d.dw + d.pl >= 0 ? std::min(d.ow, (d.w - 1 - 2 * d.dw + d.pl) / d.sw + 1) : 0;
  for (int64_t oy = 0; oy < d.oh; ++oy) {
    const float* rows[3];
    int ky_valid[3];
    for (int ky = 0; ky < 3; ++ky) {
      const int64_t iy = oy * d.sh - d.pt + ky * d.dh;
      ky_valid[ky] = iy >= 0 && iy < d.h;
      rows[ky] = xb + (ky_valid[ky] ? iy : 0) * d.w * ch + c0;
    }
    float* orow = ob + oy * d.ow * ch + c0;
    int64_t ox = 0;
    for (; ox < std::min(ox_lo, d.ow); ++ox) DepthwiseOne3x3<kFull>(rows, ky_valid, d, tap, start, m, ox, true, orow);
    if (d.sw == 1 && d.dw == 1) {
      // Four outputs at a time: each input column loaded once for the three outputs it feeds.
      for (; ox + 4 <= ox_hi; ox += 4) {
        __m256 acc[4] = {start, start, start, start};
        for (int ky = 0; ky < 3; ++ky) {
          if (!ky_valid[ky]) continue;
          const float* r = rows[ky] + (ox - d.pl) * ch;
          __m256 in[6];
          for (int j = 0; j < 6; ++j) in[j] = LoadBlock<kFull>(r + j * ch, m);
          for (int kx = 0; kx < 3; ++kx) {
            for (int j = 0; j < 4; ++j) acc[j] = _mm256_fmadd_ps(tap[ky * 3 + kx], in[j + kx], acc[j]);
          }
        }
        for (int j = 0; j < 4; ++j) StoreBlock<kFull>(orow + (ox + j) * ch, m, acc[j]);
      }
    }
    for (; ox < ox_hi; ++ox) DepthwiseOne3x3<kFull>(rows, ky_valid, d, tap, start, m, ox, false, orow);
    for (; ox < d.ow; ++ox) DepthwiseOne3x3<kFull>(rows, ky_valid, d, tap, start, m, ox, true, orow);
  }
}

__attribute__((target("avx2,fma"))) void DepthwiseRows3x3(const float* x, int64_t n, const DepthwiseShape& d,
                                                          const float* taps, const float* bias, float* out) {
  for (int64_t b = 0; b < n; ++b) {
    const float* xb = x + b * d.h * d.w * d.ch;
    float* ob = out + b * d.oh * d.ow * d.ch;
    for (int64_t c0 = 0; c0 < d.ch; c0 += 8) {
      const int left = static_cast<int>(std::min<int64_t>(8, d.ch - c0));
      const __m256i m = LaneMask(left);
      __m256 tap[9];
      for (int k = 0; k < 9; ++k) tap[k] = _mm256_maskload_ps(taps + k * d.ch + c0, m);
      const __m256 start = bias ? _mm256_maskload_ps(bias + c0, m) : _mm256_setzero_ps();
      if (left == 8) {
        DepthwiseBlock3x3<true>(xb, d, tap, start, m, c0, ob);
      } else {
        DepthwiseBlock3x3<false>(xb, d, tap, start, m, c0, ob);
      }
    }
  }
}

// The step's 3x3 depthwise convolution, direct, on x (NCHW sizes, channels-last memory).
torch::Tensor RunDepthwise3x3(const torch::Tensor& x, const Step& s) {
  const int64_t n = x.size(0), ch = x.size(1), h = x.size(2), w = x.size(3);
  const Placement p = Place(s, h, w, s.dilation_h, s.dilation_w);
  if (p.oh < 1 || p.ow < 1) {
    throw InputError("DEPTHWISE_CONV_2D", "input", c10::str(x.sizes()), "smaller than the 3x3 window");
  }
  torch::Tensor out = torch::empty({n, ch, p.oh, p.ow}, x.options().memory_format(torch::MemoryFormat::ChannelsLast));
  const DepthwiseShape d{h, w, ch, s.stride_h, s.stride_w, s.dilation_h, s.dilation_w, p.pt, p.pl, p.oh, p.ow};
  DepthwiseRows3x3(x.data_ptr<float>(), n, d, s.taps.data_ptr<float>(),
                   s.bias.defined() ? s.bias.data_ptr<float>() : nullptr, out.data_ptr<float>());
  return out;
}

bool LoadConvolution(const LoadContext& c, Step* s) {
  const torch::Tensor w = c.Constant(s->in[1]);
  if (w.dim() != 4) throw InputError(c.path, c.where + ".weights", std::to_string(w.dim()) + "-D", "expected 4-D");
  if (c.code == kConv2d) {
    ConvOptions(c.op->builtin_options_as_Conv2DOptions(), c.path, c.where, s);
    s->weight = w.permute({0, 3, 1, 2}).contiguous();  // OHWI -> OIHW
  } else {
    ConvOptions(c.op->builtin_options_as_DepthwiseConv2DOptions(), c.path, c.where, s);
    const auto& in_shape = c.m.tensors[static_cast<size_t>(s->in[0])].shape;
    if (in_shape.size() != 4) throw InputError(c.path, c.where + ".input", "", "expected a 4-D input");
    s->groups = in_shape[3];
    s->weight = w.permute({3, 0, 1, 2}).contiguous();  // 1HWC -> C1HW
  }
  s->filter_h = static_cast<int>(s->weight.size(2));
  s->filter_w = static_cast<int>(s->weight.size(3));
  if (c.code == kDepthwiseConv2d && s->filter_h == 3 && s->filter_w == 3 && DirectKernels()) {
    s->taps = s->weight.reshape({s->weight.size(0), 9}).t().contiguous();
  }
  if (c.code == kConv2d && s->filter_h == 1 && s->filter_w == 1 && s->stride_h == 1 && s->stride_w == 1 &&
      !AtenOnly()) {
    s->pointwise = s->weight.reshape({s->weight.size(0), s->weight.size(1)}).t().contiguous();
  }
  s->weight = s->weight.contiguous(torch::MemoryFormat::ChannelsLast);
  if (s->in.size() > 2 && s->in[2] >= 0) s->bias = c.Constant(s->in[2]).reshape({-1});
  return true;
}

torch::Tensor RunConvolution(const RunContext& c, const Step& s) {
  torch::Tensor x = c.Get(s.in[0]).contiguous(torch::MemoryFormat::ChannelsLast);
  if (s.taps.defined() && x.scalar_type() == torch::kFloat && x.dim() == 4 && x.size(1) == s.taps.size(1)) {
    return Activate(RunDepthwise3x3(x, s), s.activation, c.where);
  }
  if (s.pointwise.defined() && x.scalar_type() == torch::kFloat && x.dim() == 4 && x.size(1) == s.pointwise.size(0)) {
    // A 1x1 convolution over channels-last pixels is one product [N H W, Cin] x [Cin, Cout]
    // (ATen would take its im2col path here: one thread, batch 1, a 1x1 kernel).
    const int64_t n = x.size(0), h = x.size(2), w = x.size(3), cout = s.pointwise.size(1);
    torch::Tensor out = torch::empty({n, cout, h, w}, x.options().memory_format(torch::MemoryFormat::ChannelsLast));
    torch::Tensor rows = torch::from_blob(out.data_ptr<float>(), {n * h * w, cout}, x.options());
    const torch::Tensor in = torch::from_blob(x.data_ptr<float>(), {n * h * w, x.size(1)}, x.options());
    if (s.bias.defined()) {
      at::addmm_out(rows, s.bias, in, s.pointwise);
    } else {
      at::mm_out(rows, in, s.pointwise);
    }
    return Activate(out, s.activation, c.where);
  }
  int64_t ph = 0, pw = 0;
  if (s.padding == 0) {  // SAME
    const auto h = SamePad(x.size(2), s.filter_h, s.stride_h, s.dilation_h);
    const auto w = SamePad(x.size(3), s.filter_w, s.stride_w, s.dilation_w);
    if (h.first == h.second && w.first == w.second) {
      ph = h.first;
      pw = w.first;
    } else {
      x = torch::constant_pad_nd(x, {w.first, w.second, h.first, h.second});
    }
  }
  const torch::Tensor y =
      torch::conv2d(x, s.weight, s.bias, {s.stride_h, s.stride_w}, {ph, pw}, {s.dilation_h, s.dilation_w}, s.groups);
  return Activate(y, s.activation, c.where);
}

bool LoadMaxPool(const LoadContext& c, Step* s) {
  const auto* opt = c.op->builtin_options_as_Pool2DOptions();
  if (!opt) throw InputError(c.path, c.where + ".builtin_options", "", "MAX_POOL_2D without Pool2DOptions");
  s->padding = opt->padding();
  s->stride_h = opt->stride_h();
  s->stride_w = opt->stride_w();
  s->filter_h = opt->filter_height();
  s->filter_w = opt->filter_width();
  s->activation = opt->fused_activation_function();
  CheckWindow(c.path, c.where, *s);
  s->direct = DirectKernels();
  return true;
}

// Max pooling on channels-last float32 values [n, h, w, ch] into [n, oh, ow, ch], AVX2 over
// 8 channels at a time (the last block masked): the window's largest value, positions
// outside the input (TensorFlow's SAME padding: pt rows and pl columns before) left out, as
// the -infinity padding of ATen's path leaves them. Exact: a maximum rounds nothing.
__attribute__((target("avx2"))) void MaxPoolRows(const float* x, int64_t n, int64_t h, int64_t w, int64_t ch,
                                                 int64_t fh, int64_t fw, int64_t sh, int64_t sw, int64_t pt, int64_t pl,
                                                 float* out, int64_t oh, int64_t ow) {
  const __m256 lowest = _mm256_set1_ps(-std::numeric_limits<float>::infinity());
  for (int64_t b = 0; b < n; ++b) {
    const float* xb = x + b * h * w * ch;
    float* ob = out + b * oh * ow * ch;
    for (int64_t oy = 0; oy < oh; ++oy) {
      const int64_t y0 = std::max<int64_t>(0, oy * sh - pt), y1 = std::min<int64_t>(h, oy * sh - pt + fh);
      for (int64_t ox = 0; ox < ow; ++ox) {
        const int64_t x0 = std::max<int64_t>(0, ox * sw - pl), x1 = std::min<int64_t>(w, ox * sw - pl + fw);
        float* o = ob + (oy * ow + ox) * ch;
        for (int64_t c0 = 0; c0 < ch; c0 += 8) {
          const int left = static_cast<int>(std::min<int64_t>(8, ch - c0));
          const __m256i m = LaneMask(left);
          __m256 acc = lowest;
          for (int64_t iy = y0; iy < y1; ++iy) {
            for (int64_t ix = x0; ix < x1; ++ix) {
              acc = _mm256_max_ps(_mm256_maskload_ps(xb + (iy * w + ix) * ch + c0, m), acc);
            }
          }
          _mm256_maskstore_ps(o + c0, m, acc);
        }
      }
    }
  }
}

torch::Tensor RunMaxPool(const RunContext& c, const Step& s) {
  torch::Tensor x = c.Get(s.in[0]);
  if (s.direct && x.scalar_type() == torch::kFloat && x.dim() == 4) {
    x = x.contiguous(torch::MemoryFormat::ChannelsLast);
    const int64_t n = x.size(0), ch = x.size(1), h = x.size(2), w = x.size(3);
    const Placement p = Place(s, h, w, 1, 1);
    // A window wholly in the padding keeps ATen's path.
    if (p.oh >= 1 && p.ow >= 1 && !p.window_in_padding) {
      torch::Tensor out =
          torch::empty({n, ch, p.oh, p.ow}, x.options().memory_format(torch::MemoryFormat::ChannelsLast));
      MaxPoolRows(x.data_ptr<float>(), n, h, w, ch, s.filter_h, s.filter_w, s.stride_h, s.stride_w, p.pt, p.pl,
                  out.data_ptr<float>(), p.oh, p.ow);
      return Activate(out, s.activation, c.where);
    }
  }
  if (s.padding == 0) {
    const auto h = SamePad(x.size(2), s.filter_h, s.stride_h, 1);
    const auto w = SamePad(x.size(3), s.filter_w, s.stride_w, 1);
    if (h.first || h.second || w.first || w.second) {
      x = torch::constant_pad_nd(x, {w.first, w.second, h.first, h.second}, -std::numeric_limits<float>::infinity());
    }
  }
  return Activate(torch::max_pool2d(x, {s.filter_h, s.filter_w}, {s.stride_h, s.stride_w}), s.activation, c.where);
}

bool LoadAdd(const LoadContext& c, Step* s) {
  if (const auto* opt = c.op->builtin_options_as_AddOptions()) s->activation = opt->fused_activation_function();
  return true;
}

torch::Tensor RunAdd(const RunContext& c, const Step& s) {
  return Activate(c.Get(s.in[0]) + c.Get(s.in[1]), s.activation, c.where);
}

bool LoadConcatenation(const LoadContext& c, Step* s) {
  if (const auto* opt = c.op->builtin_options_as_ConcatenationOptions()) {
    s->axis = opt->axis();
    s->activation = opt->fused_activation_function();
  }
  return true;
}

torch::Tensor RunConcatenation(const RunContext& c, const Step& s) {
  std::vector<torch::Tensor> xs;
  for (int t : s.in) xs.push_back(c.Get(t));
  const int64_t rank = xs[0].dim();
  int axis = s.axis < 0 ? static_cast<int>(s.axis + rank) : s.axis;
  if (rank == 4) axis = NchwAxis(axis);
  return Activate(torch::cat(xs, axis), s.activation, c.where);
}

bool LoadPad(const LoadContext& c, Step* s) {
  const torch::Tensor p = c.Constant(s->in[1]).to(torch::kLong);
  if (p.dim() != 2 || p.size(1) != 2) throw InputError(c.path, c.where + ".paddings", "", "expected [rank, 2]");
  const auto a = p.accessor<int64_t, 2>();
  if (p.size(0) == 4) {
    // NHWC paddings -> constant_pad_nd on NCHW: W, H, C, N (last dimension first).
    for (int axis : {2, 1, 3, 0}) {
      s->pads.push_back(a[axis][0]);
      s->pads.push_back(a[axis][1]);
    }
  } else {
    for (int64_t axis = p.size(0) - 1; axis >= 0; --axis) {
      s->pads.push_back(a[axis][0]);
      s->pads.push_back(a[axis][1]);
    }
  }
  return true;
}

torch::Tensor RunPad(const RunContext& c, const Step& s) { return torch::constant_pad_nd(c.Get(s.in[0]), s.pads); }

bool LoadPrelu(const LoadContext& c, Step* s) {
  torch::Tensor alpha = c.Constant(s->in[1]);
  while (alpha.dim() < 4) alpha = alpha.unsqueeze(0);
  s->weight = alpha.permute({0, 3, 1, 2}).contiguous();  // NHWC-broadcastable -> NCHW
  // Slopes per channel only ([1, C, 1, 1]): kept as the vector ATen's prelu takes (in bias,
  // which PRELU has no other use for).
  if (s->weight.dim() == 4 && s->weight.size(2) == 1 && s->weight.size(3) == 1 && s->weight.size(1) > 1) {
    s->bias = s->weight.reshape({-1}).contiguous();
  }
  return true;
}

torch::Tensor RunPrelu(const RunContext& c, const Step& s) {
  const torch::Tensor x = c.Get(s.in[0]);
  // One slope per channel (MediaPipe's models): ATen's PReLU kernel, one pass; otherwise
  // (slopes per position too) the same arithmetic written out.
  if (s.bias.defined()) return torch::prelu(x, s.bias);
  return torch::where(x >= 0, x, x * s.weight);
}

// prelu(a + b) over rows of `channels` values (pixels of a channels-last tensor), b's rows
// `narrow` long (zeros after). Branch-free: max(v, 0) + w min(v, 0) is v for v > 0 and w v
// otherwise, exactly, one of the two terms being zero (the signs of activations are not
// predictable, and a branch per value costs more than the arithmetic).
// One row's values from channel `from` on.
inline void AddPreluTail(const float* a, const float* b, const float* w, float* out, int64_t from, int64_t channels,
                         int64_t narrow) {
  for (int64_t k = from; k < channels; ++k) {
    const float v = a[k] + (k < narrow ? b[k] : 0.0f);
    out[k] = std::max(v, 0.0f) + w[k] * std::min(v, 0.0f);
  }
}

void AddPreluRowsPlain(const float* a, const float* b, const float* w, float* out, int64_t rows, int64_t channels,
                       int64_t narrow) {
  for (int64_t p = 0; p < rows; ++p, a += channels, b += narrow, out += channels) {
    AddPreluTail(a, b, w, out, 0, channels, narrow);
  }
}

__attribute__((target("avx2"))) void AddPreluRowsAvx2(const float* a, const float* b, const float* w, float* out,
                                                      int64_t rows, int64_t channels, int64_t narrow) {
  const __m256 zero = _mm256_setzero_ps();
  for (int64_t p = 0; p < rows; ++p, a += channels, b += narrow, out += channels) {
    int64_t k = 0;
    for (; k + 8 <= channels; k += 8) {
      __m256 v = _mm256_loadu_ps(a + k);
      if (k + 8 <= narrow)
        v = _mm256_add_ps(v, _mm256_loadu_ps(b + k));
      else if (k < narrow)
        break;  // a row of b ending inside this block: the plain loop below
      else
        v = _mm256_add_ps(v, zero);
      const __m256 neg = _mm256_mul_ps(_mm256_loadu_ps(w + k), _mm256_min_ps(v, zero));
      _mm256_storeu_ps(out + k, _mm256_add_ps(_mm256_max_ps(v, zero), neg));
    }
    AddPreluTail(a, b, w, out, k, channels, narrow);
  }
}

void AddPreluRows(const float* a, const float* b, const float* w, float* out, int64_t rows, int64_t channels,
                  int64_t narrow) {
  // RC_NO_AVX2=1: the plain loop on any CPU (its test, Tflite.FusedStepsOnThePlainLoop).
  static const bool avx2 = __builtin_cpu_supports("avx2") && !std::getenv("RC_NO_AVX2");
  (avx2 ? AddPreluRowsAvx2 : AddPreluRowsPlain)(a, b, w, out, rows, channels, narrow);
}

// ADD then PRELU (one slope per channel), fused: prelu(a + b) in one pass over the
// channels-last values, the values of ATen's add and prelu (v = a + b; v > 0 ? v : w v).
// b may hold fewer channels than a: a channel PAD (zeros after) folded into the ADD.
// Any other shapes take ATen's operators.
torch::Tensor RunAddPrelu(const RunContext& c, const Step& s) {
  const torch::Tensor a = c.Get(s.in[0]).contiguous(torch::MemoryFormat::ChannelsLast);
  const torch::Tensor b = c.Get(s.in[1]).contiguous(torch::MemoryFormat::ChannelsLast);
  const int64_t channels = a.dim() == 4 ? a.size(1) : 0;
  const bool fits = a.dim() == 4 && b.dim() == 4 && a.scalar_type() == torch::kFloat &&
                    b.scalar_type() == torch::kFloat && a.size(0) == b.size(0) && a.size(2) == b.size(2) &&
                    a.size(3) == b.size(3) && b.size(1) <= channels && s.bias.numel() == channels;
  if (!fits) {
    const torch::Tensor padded =
        b.dim() == 4 && b.size(1) < channels ? torch::constant_pad_nd(b, {0, 0, 0, 0, 0, channels - b.size(1)}) : b;
    return torch::prelu(a + padded, s.bias);
  }
  torch::Tensor out = torch::empty_like(a, torch::MemoryFormat::ChannelsLast);
  AddPreluRows(a.data_ptr<float>(), b.data_ptr<float>(), s.bias.data_ptr<float>(), out.data_ptr<float>(),
               a.size(0) * a.size(2) * a.size(3), channels, b.size(1));
  return out;
}

torch::Tensor RunRelu(const RunContext& c, const Step& s) { return torch::relu(c.Get(s.in[0])); }
torch::Tensor RunRelu6(const RunContext& c, const Step& s) { return torch::clamp(c.Get(s.in[0]), 0.0, 6.0); }

torch::Tensor RunReshape(const RunContext& c, const Step& s) {
  // Reshape in the model's layout: back to NHWC, reshape, NCHW again if 4-D.
  const auto& shape = c.m.tensors[static_cast<size_t>(s.out[0])].shape;
  return ToNchw(ToNhwc(c.Get(s.in[0])).reshape(std::vector<int64_t>(shape.begin(), shape.end())));
}

// Float16 weights: expanded once, at load, into the constant the next operators read.
bool LoadDequantize(const LoadContext& c, Step* s) {
  c.m.constants[static_cast<size_t>(s->out[0])] = c.Constant(s->in[0]).to(torch::kFloat);
  return false;
}

const OperatorKernel kOperators[] = {
    {kAdd, "ADD", 2, LoadAdd, RunAdd, OnePerOutput},
    {kConcatenation, "CONCATENATION", 1, LoadConcatenation, RunConcatenation, NoArithmetic},
    {kConv2d, "CONV_2D", 2, LoadConvolution, RunConvolution, ConvolutionFlops},
    {kDepthwiseConv2d, "DEPTHWISE_CONV_2D", 2, LoadConvolution, RunConvolution, ConvolutionFlops},
    {kDequantize, "DEQUANTIZE", 1, LoadDequantize, nullptr, NoArithmetic},
    {kMaxPool2d, "MAX_POOL_2D", 1, LoadMaxPool, RunMaxPool, MaxPoolFlops},
    {kPad, "PAD", 2, LoadPad, RunPad, NoArithmetic},
    {kPrelu, "PRELU", 2, LoadPrelu, RunPrelu, PreluFlops},
    {kRelu, "RELU", 1, NothingToLoad, RunRelu, OnePerOutput},
    {kRelu6, "RELU6", 1, NothingToLoad, RunRelu6, OnePerOutput},
    {kReshape, "RESHAPE", 1, NothingToLoad, RunReshape, NoArithmetic},
};

const OperatorKernel* FindOperator(int code) {
  for (const OperatorKernel& k : kOperators) {
    if (k.code == code) return &k;
  }
  return nullptr;
}

std::string SupportedOperators() {
  std::string s;
  for (const OperatorKernel& k : kOperators) s += (s.empty() ? "" : ", ") + std::string(k.name);
  return s;
}

double AddPreluFlops(const Graph& g, const Step& s) { return 3 * Output(g, s); }  // add, compare, multiply
// Not an operator of the file: what FuseAddPrelu makes of an ADD and the PRELU after it.
const OperatorKernel kAddPrelu = {-1, "ADD+PRELU", 2, nullptr, RunAddPrelu, AddPreluFlops};

// How many steps read each tensor (the graph's outputs count as one more reader).
std::vector<int> Readers(const Graph& m) {
  std::vector<int> n(m.tensors.size(), 0);
  for (const Step& s : m.steps) {
    for (int t : s.in) {
      if (t >= 0) ++n[static_cast<size_t>(t)];
    }
  }
  for (int t : m.outputs) ++n[static_cast<size_t>(t)];
  return n;
}

// A PAD of channels only (zeros after the last one) of a 4-D tensor.
bool PadsChannelsOnly(const Step& s) {
  if (s.kernel->code != kPad || s.pads.size() != 8) return false;
  for (size_t i = 0; i < 8; ++i) {
    if (i != 5 && s.pads[i] != 0) return false;
  }
  return s.pads[5] > 0;
}

// ADD (no fused activation) followed by the PRELU that alone reads its sum, with one slope
// per channel, becomes one ADD+PRELU step (the residual blocks of MediaPipe's models end so);
// a channel PAD whose result only that ADD reads is folded in as well. Each merge leaves the
// values and the arithmetic as they were, and saves a pass over the activations.
void FuseAddPrelu(Graph* m) {
  std::vector<int> readers = Readers(*m);
  std::vector<Step> fused;
  std::vector<int> produced_by(m->tensors.size(), -1);  // index in `fused`
  for (size_t i = 0; i < m->steps.size(); ++i) {
    Step& s = m->steps[i];
    const bool merge = s.kernel->code == kAdd && s.activation == 0 && s.in.size() == 2 && i + 1 < m->steps.size() &&
                       m->steps[i + 1].kernel->code == kPrelu && m->steps[i + 1].bias.defined() &&
                       m->steps[i + 1].in[0] == s.out[0] && readers[static_cast<size_t>(s.out[0])] == 1 &&
                       m->tensors[static_cast<size_t>(s.out[0])].shape.size() == 4;
    if (!merge) {
      for (int t : s.out) produced_by[static_cast<size_t>(t)] = static_cast<int>(fused.size());
      fused.push_back(std::move(s));
      continue;
    }
    Step& prelu = m->steps[i + 1];
    // A channel PAD just before, whose result only this ADD reads: its input taken instead,
    // second (the kernel pads it).
    for (int k = 0; k < 2; ++k) {
      const int t = s.in[static_cast<size_t>(k)];
      const int from = t >= 0 ? produced_by[static_cast<size_t>(t)] : -1;
      if (from < 0 || static_cast<size_t>(from) + 1 != fused.size() || readers[static_cast<size_t>(t)] != 1 ||
          !PadsChannelsOnly(fused.back())) {
        continue;
      }
      s.in[static_cast<size_t>(k)] = fused.back().in[0];
      fused.pop_back();
      if (k == 0) std::swap(s.in[0], s.in[1]);
      break;
    }
    s.kernel = &kAddPrelu;
    s.bias = prelu.bias;
    s.out = prelu.out;
    ++i;
    for (int t : s.out) produced_by[static_cast<size_t>(t)] = static_cast<int>(fused.size());
    fused.push_back(std::move(s));
  }
  m->steps = std::move(fused);
}

// Each value dropped after the last step that reads it (the graph's outputs are kept), so
// that the allocator hands its memory, still in cache, to the next operators.
void PlanReleases(Graph* m) {
  std::vector<int> last(m->tensors.size(), -1);
  for (size_t i = 0; i < m->steps.size(); ++i) {
    for (int t : m->steps[i].in) {
      if (t >= 0 && !m->constants[static_cast<size_t>(t)].defined()) last[static_cast<size_t>(t)] = static_cast<int>(i);
    }
  }
  for (int t : m->outputs) last[static_cast<size_t>(t)] = -1;
  for (size_t t = 0; t < last.size(); ++t) {
    if (last[t] >= 0) m->steps[static_cast<size_t>(last[t])].release.push_back(static_cast<int>(t));
  }
}

// The file read and verified as a TFLite flatbuffer with a first subgraph.
const schema::SubGraph* VerifiedGraph(const std::string& path, const std::string& bytes, const schema::Model** model) {
  const auto* data = reinterpret_cast<const uint8_t*>(bytes.data());
  if (bytes.size() < 8 || !schema::ModelBufferHasIdentifier(data)) {
    throw InputError(path, "file_identifier", bytes.size() >= 8 ? bytes.substr(4, 4) : "",
                     "not a TensorFlow Lite model (expected the identifier TFL3)");
  }
  flatbuffers::Verifier verifier(data, bytes.size());
  if (!schema::VerifyModelBuffer(verifier)) {
    throw InputError(path, "flatbuffer", "fails verification", "a TensorFlow Lite file that is truncated or corrupt");
  }
  *model = schema::GetModel(data);
  if (!(*model)->subgraphs() || (*model)->subgraphs()->size() == 0)
    throw InputError(path, "subgraphs", "0", "no subgraph");
  const schema::SubGraph* g = (*model)->subgraphs()->Get(0);
  if (!g->tensors() || !g->operators() || !g->inputs() || !g->outputs()) {
    throw InputError(path, "subgraphs[0]", "", "missing tensors, operators, inputs or outputs");
  }
  return g;
}

// Every tensor's name, shape and type, and the data of those that hold a buffer.
void LoadTensors(const std::string& path, const schema::Model* model, const schema::SubGraph* g, Graph* m) {
  const auto* buffers = model->buffers();
  const int n_tensors = static_cast<int>(g->tensors()->size());
  m->tensors.resize(static_cast<size_t>(n_tensors));
  m->constants.resize(static_cast<size_t>(n_tensors));
  for (int i = 0; i < n_tensors; ++i) {
    const schema::Tensor* t = g->tensors()->Get(static_cast<flatbuffers::uoffset_t>(i));
    TfliteTensorInfo& info = m->tensors[static_cast<size_t>(i)];
    info.name = t->name() ? t->name()->str() : "tensor_" + std::to_string(i);
    if (t->shape()) info.shape.assign(t->shape()->begin(), t->shape()->end());
    info.type = t->type();
    const uint32_t b = t->buffer();
    if (b == 0 || !buffers || b >= buffers->size()) continue;
    const auto* d = buffers->Get(b)->data();
    if (!d || d->size() == 0) continue;
    // The count never passes the buffer's size before a factor (< 2^31) is applied, so it
    // cannot overflow; a larger count cannot match the buffer anyway.
    int64_t count = 1;
    for (int s : info.shape) {
      if (s < 0) {
        throw InputError(path, "tensors[" + info.name + "].shape", std::to_string(s),
                         "a constant tensor's dimensions are not negative");
      }
      count *= s;
      if (count > static_cast<int64_t>(d->size())) break;
    }
    const size_t width = info.type == kFloat32 || info.type == kInt32 ? 4 : info.type == kFloat16 ? 2 : 0;
    if (width == 0) {
      throw InputError(path, "tensors[" + info.name + "].type", TypeName(info.type),
                       "constant tensors of this type are not supported (FLOAT32, FLOAT16, INT32)");
    }
    if (d->size() != static_cast<size_t>(count) * width) {
      throw InputError(path, "tensors[" + info.name + "].buffer", std::to_string(d->size()) + " bytes",
                       "does not hold the shape's " + std::to_string(count) + " values");
    }
    const auto dtype = info.type == kFloat32 ? torch::kFloat : info.type == kInt32 ? torch::kInt : torch::kHalf;
    m->constants[static_cast<size_t>(i)] =
        torch::from_blob(const_cast<uint8_t*>(d->data()), Shape(info), dtype).clone();
  }
}

// The graph's inputs and outputs, checked to be its tensors.
void LoadGraphEnds(const std::string& path, const schema::SubGraph* g, Graph* m) {
  const int n_tensors = static_cast<int>(m->tensors.size());
  m->inputs.assign(g->inputs()->begin(), g->inputs()->end());
  m->outputs.assign(g->outputs()->begin(), g->outputs()->end());
  for (const auto* list : {&m->inputs, &m->outputs}) {
    for (int i : *list) {
      if (i < 0 || i >= n_tensors) {
        throw InputError(path, list == &m->inputs ? "subgraphs[0].inputs" : "subgraphs[0].outputs", std::to_string(i),
                         "not one of the graph's " + std::to_string(n_tensors) + " tensors");
      }
    }
  }
}

// Each operator found in the table, its tensors checked and its row's preparation run.
void LoadOperators(const std::string& path, const schema::Model* model, const schema::SubGraph* g, Graph* m) {
  const int n_tensors = static_cast<int>(m->tensors.size());
  const auto* codes = model->operator_codes();
  for (flatbuffers::uoffset_t k = 0; k < g->operators()->size(); ++k) {
    const schema::Operator* o = g->operators()->Get(k);
    if (!codes || o->opcode_index() >= codes->size()) {
      throw InputError(path, "operators[" + std::to_string(k) + "].opcode_index", std::to_string(o->opcode_index()),
                       "outside the operator codes");
    }
    const schema::OperatorCode* oc = codes->Get(o->opcode_index());
    const int code = std::max<int>(oc->deprecated_builtin_code(), oc->builtin_code());
    Step s;
    s.index = static_cast<int>(k);
    if (o->inputs()) s.in.assign(o->inputs()->begin(), o->inputs()->end());
    if (o->outputs()) s.out.assign(o->outputs()->begin(), o->outputs()->end());
    const std::string where = "operators[" + std::to_string(k) + "]";
    for (int t : s.in) {
      if (t >= n_tensors) throw InputError(path, where + ".inputs", std::to_string(t), "no such tensor");
    }
    for (int t : s.out) {
      if (t < 0 || t >= n_tensors) throw InputError(path, where + ".outputs", std::to_string(t), "no such tensor");
    }
    if (code == kCustom) {
      throw InputError(path, where, oc->custom_code() ? oc->custom_code()->str() : "CUSTOM",
                       "custom operators are not supported");
    }
    s.kernel = FindOperator(code);
    if (!s.kernel) {
      throw InputError(path, where, TfliteOperatorName(code),
                       "operator not supported (supported: " + SupportedOperators() + ")");
    }
    if (s.in.size() < s.kernel->min_inputs || s.out.empty()) {
      throw InputError(path, where, TfliteOperatorName(code), "too few inputs or outputs");
    }
    const bool runs = s.kernel->load(LoadContext{path, where, o, code, *m}, &s);
    ++m->counts[s.kernel->name];
    if (runs) m->steps.push_back(std::move(s));
  }
}

}  // namespace

std::string TfliteOperatorName(int code) {
  if (const OperatorKernel* k = FindOperator(code)) return k->name;
  // Builtin operators this interpreter does not run, named in its messages.
  static const std::pair<int, const char*> kOthers[] = {
      {1, "AVERAGE_POOL_2D"},  {9, "FULLY_CONNECTED"}, {14, "LOGISTIC"}, {18, "MUL"},
      {23, "RESIZE_BILINEAR"}, {25, "SOFTMAX"},        {28, "TANH"},     {kCustom, "CUSTOM"},
      {39, "TRANSPOSE"},       {40, "MEAN"},           {41, "SUB"}};
  for (const auto& [c, name] : kOthers) {
    if (c == code) return name;
  }
  return "BUILTIN_" + std::to_string(code);
}

int tflite_internal::StepCode(const Step& s) { return s.kernel->code; }
const char* tflite_internal::StepName(const Step& s) { return s.kernel->name; }

TfliteModel::TfliteModel(const std::string& path, const TfliteLimits& limits)
    : path_(path), impl_(std::make_unique<Impl>()) {
  if (!fs::exists(path)) throw InputError(path, "file", "missing", "no such model file");
  const std::string bytes = ReadBytes(path);
  const schema::Model* model = nullptr;
  const schema::SubGraph* g = VerifiedGraph(path, bytes, &model);
  Impl& m = *impl_;
  LoadTensors(path, model, g, &m);
  LoadGraphEnds(path, g, &m);
  for (int i : m.inputs) inputs_.push_back(m.tensors[static_cast<size_t>(i)]);
  for (int i : m.outputs) outputs_.push_back(m.tensors[static_cast<size_t>(i)]);
  for (const auto& in : inputs_) {
    if (in.type != kFloat32) {
      throw InputError(path, "inputs[" + in.name + "].type", TypeName(in.type), "only FLOAT32 inputs are supported");
    }
  }
  LoadOperators(path, model, g, &m);
  work_ = CheckGraph(path, m, limits);
  // RC_TFLITE_NO_FUSION=1: each operator as the file has it (the fusion's test compares).
  if (!std::getenv("RC_TFLITE_NO_FUSION")) FuseAddPrelu(&m);
  PlanReleases(&m);
}

TfliteModel::~TfliteModel() = default;

std::map<std::string, int> TfliteModel::OperatorCounts() const { return impl_->counts; }

std::map<std::string, double> TfliteModel::FlopsByOperator() const {
  std::map<std::string, double> f;
  for (const Step& s : impl_->steps) f[s.kernel->name] += s.kernel->flops(*impl_, s);
  return f;
}

double TfliteModel::Flops() const {
  double total = 0;
  for (const auto& [name, f] : FlopsByOperator()) total += f;
  return total;
}

std::map<std::string, torch::Tensor> TfliteModel::Run(const std::vector<torch::Tensor>& inputs) const {
  const Impl& m = *impl_;
  torch::NoGradGuard no_grad;
  if (inputs.size() != m.inputs.size()) {
    throw InputError(path_, "inputs", std::to_string(inputs.size()),
                     "the model takes " + std::to_string(m.inputs.size()) + " input(s)");
  }
  // Values by tensor index; 4-D activations are NCHW.
  std::vector<torch::Tensor> v(m.tensors.size());
  for (size_t k = 0; k < inputs.size(); ++k) {
    const TfliteTensorInfo& info = m.tensors[static_cast<size_t>(m.inputs[k])];
    const auto want = Shape(info);
    if (inputs[k].sizes().vec() != want) {
      throw InputError(path_, "inputs[" + info.name + "].shape", c10::str(inputs[k].sizes()),
                       "the model expects " + c10::str(c10::IntArrayRef(want)));
    }
    v[static_cast<size_t>(m.inputs[k])] = ToNchw(inputs[k].to(torch::kFloat));
  }
  for (const Step& s : m.steps) {
    const std::string where = path_ + ": operators[" + std::to_string(s.index) + "]";
    // Shapes that the file's header allowed but an operator cannot take (a concatenation of
    // tensors that differ outside the axis, a reshape to another count) surface as LibTorch
    // errors: they are the model file's fault, named as such.
    try {
      v[static_cast<size_t>(s.out[0])] = s.kernel->run(RunContext{path_, where, m, v}, s);
    } catch (const InputError&) {
      throw;
    } catch (const std::exception& e) {  // c10::Error, and the std::runtime_error of a bad reshape
      std::string shapes;
      for (int t : s.in) shapes += (shapes.empty() ? "" : " ") + m.tensors[static_cast<size_t>(t)].name;
      throw InputError(path_, "operators[" + std::to_string(s.index) + "] (" + s.kernel->name + ")", "inputs " + shapes,
                       std::string("its tensors' shapes do not fit it: ") + FirstLine(e.what()));
    }
    for (int t : s.release) v[static_cast<size_t>(t)].reset();
  }
  const RunContext outputs{path_, path_, m, v};
  std::map<std::string, torch::Tensor> out;
  for (int t : m.outputs) out[m.tensors[static_cast<size_t>(t)].name] = ToNhwc(outputs.Get(t));
  return out;
}

}  // namespace reachcast::facemesh
