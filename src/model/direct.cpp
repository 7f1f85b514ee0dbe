// ScriptedReachNet's direct decision (export.h): forward_streamed's arithmetic without the
// TorchScript interpreter, on weights laid out once, with the per-row work on arrival.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <immintrin.h>
#include <torch/script.h>

#include <cmath>

#include "direct.h"
#include "reachcast/core/error.h"

namespace reachcast::model {

namespace {

torch::Tensor Param(torch::jit::Module& m, const std::string& name) {
  RC_CHECK(m.hasattr(name), "the artefact has no " + name);
  return m.attr(name).toTensor().detach().to(torch::kFloat).contiguous();
}

ScriptedReachNet::Direct::Sequence LoadSequence(torch::jit::Module& m, const std::string& name, int hidden, int heads) {
  ScriptedReachNet::Direct::Sequence s;
  s.hidden = hidden;
  s.heads = heads;
  const std::string l = name + "_lstm_";
  s.w_ih_rev = Param(m, l + "weight_ih_l0_reverse");
  s.b_rev = Param(m, l + "bias_ih_l0_reverse") + Param(m, l + "bias_hh_l0_reverse");
  s.w_hh_rev = Param(m, l + "weight_hh_l0_reverse");
  const torch::Tensor w_in = Param(m, name + "_attention_in_proj_weight");  // [3E, E]: forward half, reverse half
  s.w_qkv_fwd = w_in.narrow(1, 0, hidden).contiguous();
  s.w_qkv_rev = w_in.narrow(1, hidden, hidden).contiguous();
  s.b_qkv = Param(m, name + "_attention_in_proj_bias");
  s.w_out = Param(m, name + "_attention_out_proj_weight");
  s.b_out = Param(m, name + "_attention_out_proj_bias");
  return s;
}

inline float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// out[t, i] = bias + sum_j x[t, j] w[i, j] for t < n <= 8 rows of x, i in [begin, end): the
// weight matrix is read once, row by row, against all rows of x held in L1, with AVX2 and
// FMA. (BLAS's sgemm packs the whole weight matrix for so few rows: 5 ms for 7 rows by a
// 6144 x 1024 matrix here, where reading it once takes 0.8 ms.)
template <int N>
__attribute__((target("avx2,fma"))) void FewRowsAvx2(const float* x, int64_t k, const float* w, int64_t m,
                                                     const float* bias, bool bias_rows, float* out, int64_t begin,
                                                     int64_t end) {
  const int64_t k8 = k / 8 * 8;
  for (int64_t i = begin; i < end; ++i) {
    const float* wi = w + i * k;
    __m256 acc[N];
#pragma GCC unroll 8
    for (int t = 0; t < N; ++t) acc[t] = _mm256_setzero_ps();
    for (int64_t j = 0; j < k8; j += 8) {
      const __m256 wv = _mm256_loadu_ps(wi + j);
#pragma GCC unroll 8  // the accumulators stay in registers
      for (int t = 0; t < N; ++t) acc[t] = _mm256_fmadd_ps(wv, _mm256_loadu_ps(x + t * k + j), acc[t]);
    }
    for (int t = 0; t < N; ++t) {
      const __m128 lo = _mm256_castps256_ps128(acc[t]), hi = _mm256_extractf128_ps(acc[t], 1);
      __m128 v = _mm_add_ps(lo, hi);
      v = _mm_add_ps(v, _mm_movehl_ps(v, v));
      v = _mm_add_ss(v, _mm_movehdup_ps(v));
      float sum = _mm_cvtss_f32(v);
      for (int64_t j = k8; j < k; ++j) sum += wi[j] * x[t * k + j];
      out[t * m + i] = sum + (bias_rows ? bias[t * m + i] : bias[i]);
    }
  }
}

using FewRowsKernel = void (*)(const float*, int64_t, const float*, int64_t, const float*, bool, float*, int64_t,
                               int64_t);
constexpr FewRowsKernel kFewRows[] = {nullptr,         FewRowsAvx2<1>, FewRowsAvx2<2>, FewRowsAvx2<3>, FewRowsAvx2<4>,
                                      FewRowsAvx2<5>, FewRowsAvx2<6>, FewRowsAvx2<7>, FewRowsAvx2<8>};

// bias + x w^T for x [n, k], w [m, k], bias [m] or [n, m]: the few-rows kernel where it
// applies (n <= 8, AVX2 and FMA present), else BLAS through ATen.
torch::Tensor Linear(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& bias) {
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  const int64_t n = x.size(0), k = x.size(1), m = w.size(0);
  if (!avx2 || n > 8 || n == 0) return at::addmm(bias, x, w.t());
  const torch::Tensor xc = x.contiguous(), bc = bias.contiguous();
  torch::Tensor out = torch::empty({n, m});
  const float* xp = xc.data_ptr<float>();
  const float* wp = w.data_ptr<float>();
  const float* bp = bc.data_ptr<float>();
  float* op = out.data_ptr<float>();
  const bool rows = bc.dim() == 2;
  const FewRowsKernel kernel = kFewRows[n];
  at::parallel_for(0, m, 256, [&](int64_t begin, int64_t end) { kernel(xp, k, wp, m, bp, rows, op, begin, end); });
  return out;
}

// The reverse direction from the rows' input projections, the attention and its time mean
// through the output projection: [2 hidden].
torch::Tensor FinishSequence(const ScriptedReachNet::Direct::Sequence& w, const torch::Tensor& rev_in,
                             const torch::Tensor& qkv_fwd) {
  const int64_t t_len = rev_in.size(0), h_len = w.hidden, e = 2 * h_len, hd = e / w.heads;
  torch::Tensor rev = torch::empty({t_len, h_len});
  torch::Tensor h = torch::zeros({h_len}), c = torch::zeros({h_len}), gates = torch::empty({4 * h_len});
  float* hp = h.data_ptr<float>();
  float* cp = c.data_ptr<float>();
  const float* g = gates.data_ptr<float>();
  for (int64_t t = t_len - 1; t >= 0; --t) {
    // gates = (W_ih x_t + b_ih + b_hh) + W_hh h; PyTorch's gate order: input, forget, cell, output.
    at::addmv_out(gates, rev_in[t], w.w_hh_rev, h);
    for (int64_t j = 0; j < h_len; ++j) {
      const float i = Sigmoid(g[j]), f = Sigmoid(g[h_len + j]), gg = std::tanh(g[2 * h_len + j]),
                  o = Sigmoid(g[3 * h_len + j]);
      cp[j] = f * cp[j] + i * gg;
      hp[j] = o * std::tanh(cp[j]);
    }
    std::copy(hp, hp + h_len, rev.data_ptr<float>() + t * h_len);
  }
  const torch::Tensor qkv = Linear(rev, w.w_qkv_rev, qkv_fwd);  // [T, 3E]
  auto heads = [&](int64_t part) { return qkv.narrow(1, part * e, e).reshape({t_len, w.heads, hd}).transpose(0, 1); };
  const torch::Tensor q = heads(0) * (1.0 / std::sqrt(static_cast<double>(hd))), k = heads(1), v = heads(2);
  const torch::Tensor weights = at::softmax(at::bmm(q, k.transpose(1, 2)), -1);  // [heads, T, T]
  // mean_t sum_s w[t, s] v[s] = sum_s (mean_t w[t, s]) v[s]
  const torch::Tensor mean = at::bmm(weights.mean(1, true), v).reshape({e});  // [E]
  return at::addmv(w.b_out, w.w_out, mean);
}

}  // namespace

ScriptedReachNet::~ScriptedReachNet() = default;

void ScriptedReachNet::LoadDirect() {
  direct_ = std::make_unique<Direct>();
  torch::jit::Module& m = *module_;
  if (config_.face) direct_->face = LoadSequence(m, "face", config_.face_hidden, config_.face_heads);
  if (config_.imu) direct_->imu = LoadSequence(m, "imu", config_.imu_hidden, config_.imu_heads);
  for (size_t i = 0, layer = 0; i <= config_.classifier_hidden.size(); ++i, layer += 3) {
    const std::string n = "classifier_" + std::to_string(layer) + "_";
    direct_->classifier.emplace_back(Param(m, n + "weight"), Param(m, n + "bias"));
  }
}

ScriptedReachNet::Projected ScriptedReachNet::Project(Branch branch, const torch::Tensor& x,
                                                      const torch::Tensor& fwd) {
  torch::NoGradGuard guard;
  const Direct::Sequence& w = direct_->Get(branch);
  const torch::Tensor x2 = x.reshape({-1, x.size(-1)}), f2 = fwd.reshape({-1, fwd.size(-1)});
  return {Linear(x2, w.w_ih_rev, w.b_rev), Linear(f2, w.w_qkv_fwd, w.b_qkv)};
}

torch::Tensor ScriptedReachNet::LogitsDirect(const Streamed& s) {
  torch::NoGradGuard guard;
  std::vector<torch::Tensor> parts;
  if (config_.face) parts.push_back(FinishSequence(direct_->face, s.face_rev_in, s.face_qkv));
  if (config_.imu) parts.push_back(FinishSequence(direct_->imu, s.imu_rev_in, s.imu_qkv));
  if (config_.depth) parts.push_back(s.depth_h.reshape({-1}));
  torch::Tensor x = parts.size() == 1 ? parts[0] : at::cat(parts, 0);
  for (size_t i = 0; i < direct_->classifier.size(); ++i) {
    x = at::addmv(direct_->classifier[i].second, direct_->classifier[i].first, x);
    if (i + 1 < direct_->classifier.size()) x.relu_();
  }
  return x.unsqueeze(0);
}

}  // namespace reachcast::model
