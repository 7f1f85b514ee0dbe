// ScriptedReachNet's direct decision (export.h): forward_streamed's arithmetic without the
// TorchScript interpreter, on weights laid out once, with the per-row work on arrival.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <immintrin.h>
#include <torch/script.h>

#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "direct.h"
#include "reachcast/core/error.h"
#include "reachcast/model/parameters.h"

// ThreadSanitizer (scripts/test-sanitized.sh --thread) does not see libgomp's own fork and
// join (Debian's libgomp is not instrumented), so under it each parallel region's parts run
// on threads of their own, started and joined (ParallelFor): what runs inside the regions,
// the recurrence's claims and hand-offs among it, is then checked as it runs in production,
// on two threads at once.
#if defined(__SANITIZE_THREAD__)
#define RC_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define RC_TSAN 1
#endif
#endif
#ifdef RC_TSAN
#include <thread>
#endif

namespace reachcast::model {

namespace {

// at::parallel_for; under ThreadSanitizer the same parts (the intra-op thread count, at
// least `grain` each) on std::threads.
template <typename F>
void ParallelFor(int64_t begin, int64_t end, int64_t grain, const F& f) {
#ifdef RC_TSAN
  const int64_t parts = std::min<int64_t>(at::get_num_threads(), (end - begin + grain - 1) / grain);
  if (parts <= 1) {
    f(begin, end);
    return;
  }
  const int64_t chunk = (end - begin + parts - 1) / parts;
  std::vector<std::thread> others;
  for (int64_t t = 1; t < parts; ++t) {
    const int64_t b = begin + t * chunk;
    if (b < end) others.emplace_back([&f, b, end, chunk] { f(b, std::min(end, b + chunk)); });
  }
  f(begin, std::min(end, begin + chunk));
  for (std::thread& t : others) t.join();
#else
  at::parallel_for(begin, end, grain, f);
#endif
}

// A tensor of the table (parameters.h) from the artefact, under its name or the name an
// artefact of before the table gave it.
torch::Tensor Param(torch::jit::Module& m, const ModelConfig& c, const TensorKey& k) {
  std::string name = TensorName(k);
  const std::string legacy = LegacyTensorName(k, c);
  if (!m.hasattr(name) && !legacy.empty() && m.hasattr(legacy)) name = legacy;
  RC_CHECK(m.hasattr(name), "the artefact has no " + name);
  return m.attr(name).toTensor().detach().to(torch::kFloat).contiguous();
}

ScriptedReachNet::Direct::Lstm LoadLstm(torch::jit::Module& m, const ModelConfig& c, Block b, int hidden,
                                        bool reverse) {
  auto param = [&](Role role) { return Param(m, c, {b, Layer::kLstm, role, 0, reverse}); };
  ScriptedReachNet::Direct::Lstm l;
  l.hidden = hidden;
  l.w_ih = param(Role::kWeightIh);
  l.w_hh = param(Role::kWeightHh);
  l.b = param(Role::kBiasIh) + param(Role::kBiasHh);
  return l;
}

// W1's columns [at, at + width) times W: the product in double, so that folding the layers
// costs no more than float32 rounding of the result.
torch::Tensor Fold(const torch::Tensor& w1, int64_t at, int64_t width, const torch::Tensor& w) {
  return at::matmul(w1.narrow(1, at, width).to(torch::kDouble), w.to(torch::kDouble)).to(torch::kFloat).contiguous();
}

ScriptedReachNet::Direct::Sequence LoadSequence(torch::jit::Module& m, const ModelConfig& c, Block b, int hidden,
                                                int heads, const torch::Tensor& w1, int64_t at) {
  auto param = [&](Role role) { return Param(m, c, {b, Layer::kAttention, role}); };
  ScriptedReachNet::Direct::Sequence s;
  s.hidden = hidden;
  s.heads = heads;
  s.fwd = LoadLstm(m, c, b, hidden, false);
  s.rev = LoadLstm(m, c, b, hidden, true);
  const torch::Tensor w_in = param(Role::kInProjWeight);  // [3E, E]: forward half, reverse half
  s.w_qkv_fwd = w_in.narrow(1, 0, hidden).contiguous();
  s.w_qkv_rev = w_in.narrow(1, hidden, hidden).contiguous();
  s.b_qkv = param(Role::kInProjBias);
  s.w_fused = Fold(w1, at, 2 * hidden, param(Role::kOutProjWeight));
  s.b_fused = Fold(w1, at, 2 * hidden, param(Role::kOutProjBias).unsqueeze(1)).reshape({-1});
  return s;
}

inline float Sigmoid(float x) { return 1.0f / (1.0f + std::exp(-x)); }

// Whether the processor runs the AVX2 and FMA paths below (checked once).
bool HasAvx2Fma() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

// e^x for 8 floats: Cephes' single-precision scheme (x = n ln 2 + r, a degree-5 polynomial
// in r, times 2^n), within 2 ulp of expf over [-87, 88]; clamped outside.
__attribute__((target("avx2,fma"))) inline __m256 Exp8(__m256 x) {
  x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-87.0f)), _mm256_set1_ps(88.0f));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896341f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693359375f), x);
  r = _mm256_fnmadd_ps(n, _mm256_set1_ps(-2.12194440e-4f), r);
  __m256 p = _mm256_set1_ps(1.9875691500e-4f);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.3981999507e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(8.3334519073e-3f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(4.1665795894e-2f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.6666665459e-1f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(5.0000001201e-1f));
  p = _mm256_fmadd_ps(p, _mm256_mul_ps(r, r), _mm256_add_ps(r, _mm256_set1_ps(1.0f)));
  const __m256i e = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvtps_epi32(n), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(e));
}
__attribute__((target("avx2,fma"))) inline __m256 Sigmoid8(__m256 x) {
  const __m256 one = _mm256_set1_ps(1.0f);
  return _mm256_div_ps(one, _mm256_add_ps(one, Exp8(_mm256_sub_ps(_mm256_setzero_ps(), x))));
}
// tanh x = 2 sigmoid(2x) - 1
__attribute__((target("avx2,fma"))) inline __m256 Tanh8(__m256 x) {
  const __m256 two = _mm256_set1_ps(2.0f);
  return _mm256_fmsub_ps(two, Sigmoid8(_mm256_mul_ps(two, x)), _mm256_set1_ps(1.0f));
}

// The LSTM cell from its gates g [4H] (input, forget, cell, output, PyTorch's order):
// c = f c + i tanh(g_c), h = o tanh(c), in place; eight lanes at a time with AVX2 (the
// transcendentals were most of a small layer's step), the rest one by one.
__attribute__((target("avx2,fma"))) void CellAvx2(const float* g, int64_t h_len, float* h, float* c, int64_t* done) {
  int64_t j = 0;
  for (; j + 8 <= h_len; j += 8) {
    const __m256 i = Sigmoid8(_mm256_loadu_ps(g + j)), f = Sigmoid8(_mm256_loadu_ps(g + h_len + j)),
                 gg = Tanh8(_mm256_loadu_ps(g + 2 * h_len + j)), o = Sigmoid8(_mm256_loadu_ps(g + 3 * h_len + j));
    const __m256 cj = _mm256_fmadd_ps(f, _mm256_loadu_ps(c + j), _mm256_mul_ps(i, gg));
    _mm256_storeu_ps(c + j, cj);
    _mm256_storeu_ps(h + j, _mm256_mul_ps(o, Tanh8(cj)));
  }
  *done = j;
}

void Cell(const float* g, int64_t h_len, float* h, float* c) {
  int64_t j = 0;
  if (HasAvx2Fma()) CellAvx2(g, h_len, h, c, &j);
  for (; j < h_len; ++j) {
    const float i = Sigmoid(g[j]), f = Sigmoid(g[h_len + j]), gg = std::tanh(g[2 * h_len + j]),
                o = Sigmoid(g[3 * h_len + j]);
    c[j] = f * c[j] + i * gg;
    h[j] = o * std::tanh(c[j]);
  }
}

// out[t, i] = bias + sum_j x[t, j] w[i, j] for t < n <= 8 rows of x, i in [begin, end): the
// weight matrix is read once, R rows at a time, against all rows of x held in L1, with AVX2
// and FMA. (BLAS's sgemm packs the whole weight matrix for so few rows: 5 ms for 7 rows by a
// 6144 x 1024 matrix here, where reading it once takes 0.8 ms.) R weight rows at once give
// R x N independent accumulators: with one row of x, a single chain of FMAs would wait on
// each one's latency and read a third of what the memory delivers.
template <int N>
constexpr int WeightRowsAtOnce() {
  return N == 1 ? 8 : N == 2 ? 4 : N <= 4 ? 2 : 1;
}

__attribute__((target("avx2,fma"))) inline float Sum8(__m256 a) {
  const __m128 lo = _mm256_castps256_ps128(a), hi = _mm256_extractf128_ps(a, 1);
  __m128 v = _mm_add_ps(lo, hi);
  v = _mm_add_ps(v, _mm_movehl_ps(v, v));
  v = _mm_add_ss(v, _mm_movehdup_ps(v));
  return _mm_cvtss_f32(v);
}

// out[t, i] from the vector part of the sum: plus the columns from `from` on one by one, plus
// the bias.
inline void Store(float sum, const float* x, int64_t k, const float* w, int64_t m, const float* bias, bool bias_rows,
                  float* out, int64_t i, int t, int64_t from) {
  const float* wi = w + i * k;
  for (int64_t j = from; j < k; ++j) sum += wi[j] * x[t * k + j];
  out[t * m + i] = sum + (bias_rows ? bias[t * m + i] : bias[i]);
}

template <int N, int R>
__attribute__((target("avx2,fma"))) inline void WeightRows(const float* x, int64_t k, const float* w, int64_t m,
                                                           const float* bias, bool bias_rows, float* out, int64_t i) {
  const int64_t k8 = k / 8 * 8;
  __m256 acc[R][N];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
#pragma GCC unroll 8
    for (int t = 0; t < N; ++t) acc[r][t] = _mm256_setzero_ps();
  }
  for (int64_t j = 0; j < k8; j += 8) {
#pragma GCC unroll 8  // the accumulators stay in registers
    for (int t = 0; t < N; ++t) {
      const __m256 xv = _mm256_loadu_ps(x + t * k + j);
#pragma GCC unroll 8
      for (int r = 0; r < R; ++r) acc[r][t] = _mm256_fmadd_ps(_mm256_loadu_ps(w + (i + r) * k + j), xv, acc[r][t]);
    }
  }
  for (int r = 0; r < R; ++r) {
    for (int t = 0; t < N; ++t) Store(Sum8(acc[r][t]), x, k, w, m, bias, bias_rows, out, i + r, t, k8);
  }
}

template <int N>
__attribute__((target("avx2,fma"))) void FewRowsAvx2(const float* x, int64_t k, const float* w, int64_t m,
                                                     const float* bias, bool bias_rows, float* out, int64_t begin,
                                                     int64_t end) {
  constexpr int R = WeightRowsAtOnce<N>();
  int64_t i = begin;
  for (; i + R <= end; i += R) WeightRows<N, R>(x, k, w, m, bias, bias_rows, out, i);
  for (; i < end; ++i) WeightRows<N, 1>(x, k, w, m, bias, bias_rows, out, i);
}

// The same with AVX-512 (32 registers: more accumulators, half the instructions), where the
// processor has it.
template <int N>
constexpr int WeightRowsAtOnce512() {
  return N == 1 ? 8 : N == 2 ? 4 : N <= 4 ? 3 : 2;
}

template <int N, int R>
__attribute__((target("avx512f"))) inline void WeightRows512(const float* x, int64_t k, const float* w, int64_t m,
                                                             const float* bias, bool bias_rows, float* out, int64_t i) {
  const int64_t k16 = k / 16 * 16;
  __m512 acc[R][N];
#pragma GCC unroll 8
  for (int r = 0; r < R; ++r) {
#pragma GCC unroll 8
    for (int t = 0; t < N; ++t) acc[r][t] = _mm512_setzero_ps();
  }
  for (int64_t j = 0; j < k16; j += 16) {
    __m512 wv[R];
#pragma GCC unroll 8
    for (int r = 0; r < R; ++r) wv[r] = _mm512_loadu_ps(w + (i + r) * k + j);
#pragma GCC unroll 8
    for (int t = 0; t < N; ++t) {
      const __m512 xv = _mm512_loadu_ps(x + t * k + j);
#pragma GCC unroll 8
      for (int r = 0; r < R; ++r) acc[r][t] = _mm512_fmadd_ps(wv[r], xv, acc[r][t]);
    }
  }
  for (int r = 0; r < R; ++r) {
    for (int t = 0; t < N; ++t) {
      alignas(64) float lanes[16];
      _mm512_store_ps(lanes, acc[r][t]);
      float sum = 0.0f;
      for (float v : lanes) sum += v;
      Store(sum, x, k, w, m, bias, bias_rows, out, i + r, t, k16);
    }
  }
}

template <int N>
__attribute__((target("avx512f"))) void FewRowsAvx512(const float* x, int64_t k, const float* w, int64_t m,
                                                      const float* bias, bool bias_rows, float* out, int64_t begin,
                                                      int64_t end) {
  constexpr int R = WeightRowsAtOnce512<N>();
  int64_t i = begin;
  for (; i + R <= end; i += R) WeightRows512<N, R>(x, k, w, m, bias, bias_rows, out, i);
  for (; i < end; ++i) WeightRows512<N, 1>(x, k, w, m, bias, bias_rows, out, i);
}

using FewRowsKernel = void (*)(const float*, int64_t, const float*, int64_t, const float*, bool, float*, int64_t,
                               int64_t);
constexpr FewRowsKernel kFewRows[] = {nullptr,        FewRowsAvx2<1>, FewRowsAvx2<2>, FewRowsAvx2<3>, FewRowsAvx2<4>,
                                      FewRowsAvx2<5>, FewRowsAvx2<6>, FewRowsAvx2<7>, FewRowsAvx2<8>};
constexpr FewRowsKernel kFewRows512[] = {nullptr,          FewRowsAvx512<1>, FewRowsAvx512<2>,
                                         FewRowsAvx512<3>, FewRowsAvx512<4>, FewRowsAvx512<5>,
                                         FewRowsAvx512<6>, FewRowsAvx512<7>, FewRowsAvx512<8>};

// The few-rows kernel for n rows of x (1..8): AVX-512 where the CPU has it (RC_NO_AVX512 set
// in the environment keeps AVX2), else AVX2 and FMA (the caller checks HasAvx2Fma).
FewRowsKernel FewRows(int64_t n) {
  static const bool avx512 = std::getenv("RC_NO_AVX512") == nullptr && __builtin_cpu_supports("avx512f");
  return avx512 ? kFewRows512[n] : kFewRows[n];
}

// out [n, m] = bias + x w^T for x [n, k], w [m, k], bias [m] (or [n, m] with bias_rows), all
// contiguous float32: the few-rows kernel where it applies (n <= 8, AVX-512 or AVX2 and FMA
// present; RC_NO_AVX512 set in the environment keeps it on AVX2),
// split over the intra-op threads only where a part has enough work to pay for the hand-off,
// else BLAS through ATen.
void LinearInto(const float* x, int64_t n, int64_t k, const float* w, int64_t m, const float* bias, bool bias_rows,
                float* out) {
  if (!HasAvx2Fma() || n > 8 || n == 0) {
    auto wrap = [](const float* p, at::IntArrayRef sizes) {
      return torch::from_blob(const_cast<float*>(p), sizes, torch::kFloat);
    };
    torch::Tensor o = wrap(out, {n, m});
    const torch::Tensor b = bias_rows ? wrap(bias, {n, m}) : wrap(bias, {m});
    at::addmm_out(o, b, wrap(x, {n, k}), wrap(w, {m, k}).t());
    return;
  }
  const FewRowsKernel kernel = FewRows(n);
  // At least about 256 K multiply-adds per part (a part's hand-off costs a few microseconds).
  const int64_t grain = std::max<int64_t>(8, (int64_t{1} << 18) / (n * k));
  ParallelFor(0, m, grain, [&](int64_t begin, int64_t end) { kernel(x, k, w, m, bias, bias_rows, out, begin, end); });
}

torch::Tensor Linear(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& bias) {
  const torch::Tensor xc = x.contiguous().to(torch::kFloat), bc = bias.contiguous();
  const int64_t n = xc.size(0), k = xc.size(1), m = w.size(0);
  torch::Tensor out = torch::empty({n, m});
  LinearInto(xc.data_ptr<float>(), n, k, w.data_ptr<float>(), m, bc.data_ptr<float>(), bc.dim() == 2,
             out.data_ptr<float>());
  return out;
}

// Whether a recurrence of t_len steps and hidden size h_len runs in two halves of its units
// on two threads (RecurHalves): where one step's product is too small for LinearInto to split
// (H <= 256, e.g. the paper preset's IMU branch: 4H x H = 1 MB of W_hh, read 50 times by the
// reverse pass at the decision), large enough to pay for a hand-off per step (H >= 128), over
// enough steps to pay for starting the two (8; a row on arrival stays on one thread), with
// two intra-op threads and the few-rows kernel. RC_NO_RECUR_HALVES set in the environment
// keeps one thread (read at each call: the test compares the two).
bool RecurInHalves(int64_t t_len, int64_t h_len) {
  return t_len >= 8 && h_len >= 128 && h_len <= 256 && h_len % 16 == 0 && HasAvx2Fma() && at::get_num_threads() >= 2 &&
         !at::in_parallel_region() && std::getenv("RC_NO_RECUR_HALVES") == nullptr;
}

// A step's two halves done: the waiting thread spins a little (a half takes microseconds, and
// a partner that is running hands over within that), then sleeps on the futex, so that a
// partner the scheduler took off its core is not kept from it by a spinning thread (on a busy
// machine the two may share one core) and the wait costs no CPU. Publish wakes the sleepers.
// Sequentially consistent on both counters, so a sleeper is never missed (Dekker's pairing).
void AwaitBoth(std::atomic<int>& done, std::atomic<int>& sleepers) {
  constexpr auto kSpin = std::chrono::microseconds(50);
  const auto until = std::chrono::steady_clock::now() + kSpin;
  for (int i = 0;; ++i) {
    if (done.load(std::memory_order_acquire) >= 2) return;
    _mm_pause();
    if (i % 64 == 63 && std::chrono::steady_clock::now() > until) break;
  }
  sleepers.fetch_add(1, std::memory_order_seq_cst);
  for (;;) {
    const int seen = done.load(std::memory_order_seq_cst);
    if (seen >= 2) break;
    // Returns at once if `done` is no longer `seen`; a spurious wake loops.
    syscall(SYS_futex, reinterpret_cast<int*>(&done), FUTEX_WAIT_PRIVATE, seen, nullptr, nullptr, 0);
  }
  sleepers.fetch_sub(1, std::memory_order_seq_cst);
}

static_assert(sizeof(std::atomic<int>) == sizeof(int), "the futex waits on the atomic's own int");

void Publish(std::atomic<int>& done, std::atomic<int>& sleepers) {
  done.fetch_add(1, std::memory_order_seq_cst);
  if (sleepers.load(std::memory_order_seq_cst) > 0) {
    syscall(SYS_futex, reinterpret_cast<int*>(&done), FUTEX_WAKE_PRIVATE, INT32_MAX, nullptr, nullptr, 0);
  }
}

// The recurrence in two halves of the hidden units, [0, H/2) and [H/2, H): each step, a half
// is its four gates' rows of W_hh h (the rows that half's cell update reads) and that update,
// so each thread reads half of W_hh (a core's L2 holds it) and no thread waits inside a step.
// A step's halves are claimed, not assigned: a thread does its own half, then the other if
// no thread has taken it, and waits only for a half another running thread holds. So one
// thread alone (a team of one, a late second thread) does every half itself and nothing
// deadlocks. h is double-buffered across steps. The values are those of one thread: the same
// kernel, the same sums per row.
void RecurHalves(const ScriptedReachNet::Direct::Lstm& w, const torch::Tensor& gates_in, bool backwards, float* h,
                 float* c, float* out) {
  const int64_t t_len = gates_in.size(0), h_len = w.hidden, half = h_len / 2;
  const float* gi = gates_in.data_ptr<float>();
  const float* whh = w.w_hh.data_ptr<float>();
  std::vector<float> gates(static_cast<size_t>(4 * h_len)), buffers(static_cast<size_t>(2 * h_len));
  std::copy(h, h + h_len, buffers.begin());
  std::vector<std::atomic<int>> claimed(static_cast<size_t>(2 * t_len)), done(static_cast<size_t>(t_len));
  for (auto& a : claimed) a.store(0, std::memory_order_relaxed);
  for (auto& a : done) a.store(0, std::memory_order_relaxed);
  const FewRowsKernel kernel = FewRows(1);
  auto run_half = [&](int64_t step, int part) {
    const int64_t t = backwards ? t_len - 1 - step : step;
    const float* h_in = buffers.data() + (step % 2) * h_len;
    float* h_out = buffers.data() + ((step + 1) % 2) * h_len;
    const int64_t u0 = part * half;
    float local[4 * 128];
    for (int q = 0; q < 4; ++q) {
      const int64_t begin = q * h_len + u0;
      kernel(h_in, h_len, whh, 4 * h_len, gi + t * 4 * h_len, false, gates.data(), begin, begin + half);
      std::copy(gates.data() + begin, gates.data() + begin + half, local + q * half);
    }
    Cell(local, half, h_out + u0, c + u0);
    std::copy(h_out + u0, h_out + u0 + half, out + t * h_len + u0);
  };
  std::atomic<int> sleepers{0};
  auto worker = [&](int preferred) {
    for (int64_t step = 0; step < t_len; ++step) {
      if (step > 0) AwaitBoth(done[static_cast<size_t>(step - 1)], sleepers);
      for (int part : {preferred, 1 - preferred}) {
        if (claimed[static_cast<size_t>(2 * step + part)].exchange(1, std::memory_order_acq_rel) == 0) {
          run_half(step, part);
          Publish(done[static_cast<size_t>(step)], sleepers);
        }
      }
    }
  };
  ParallelFor(0, 2, 1, [&](int64_t begin, int64_t) { worker(static_cast<int>(begin)); });
  std::copy(buffers.begin() + (t_len % 2) * h_len, buffers.begin() + (t_len % 2) * h_len + h_len, h);
}

// One LSTM direction over the rows of gates_in [T, 4H] (W_ih x + b, computed for all rows
// at once), from (h, c) [H] each, updated in place, forwards or backwards in time; each
// step's h into out [T, H]. PyTorch's gate order: input, forget, cell, output.
void Recur(const ScriptedReachNet::Direct::Lstm& w, const torch::Tensor& gates_in, bool backwards, float* h, float* c,
           float* out) {
  const int64_t t_len = gates_in.size(0), h_len = w.hidden;
  if (RecurInHalves(t_len, h_len)) {
    RecurHalves(w, gates_in, backwards, h, c, out);
    return;
  }
  std::vector<float> gates(static_cast<size_t>(4 * h_len));
  const float* gi = gates_in.data_ptr<float>();
  const float* whh = w.w_hh.data_ptr<float>();
  for (int64_t step = 0; step < t_len; ++step) {
    const int64_t t = backwards ? t_len - 1 - step : step;
    LinearInto(h, 1, h_len, whh, 4 * h_len, gi + t * 4 * h_len, false, gates.data());
    Cell(gates.data(), h_len, h, c);
    std::copy(h, h + h_len, out + t * h_len);
  }
}

// The reverse direction from the rows' input projections, the attention, and its time mean
// through the output projection folded into the classifier's first layer: [L1].
torch::Tensor FinishSequence(const ScriptedReachNet::Direct::Sequence& w, const torch::Tensor& rev_in,
                             const torch::Tensor& qkv_fwd) {
  const int64_t t_len = rev_in.size(0), h_len = w.hidden, e = 2 * h_len, hd = e / w.heads;
  const torch::Tensor gates_in = rev_in.contiguous();
  torch::Tensor rev = torch::empty({t_len, h_len});
  std::vector<float> h(static_cast<size_t>(h_len), 0.0f), c(static_cast<size_t>(h_len), 0.0f);
  Recur(w.rev, gates_in, /*backwards=*/true, h.data(), c.data(), rev.data_ptr<float>());
  const torch::Tensor qkv = Linear(rev, w.w_qkv_rev, qkv_fwd);  // [T, 3E]
  auto heads = [&](int64_t part) { return qkv.narrow(1, part * e, e).reshape({t_len, w.heads, hd}).transpose(0, 1); };
  const torch::Tensor q = heads(0) * (1.0 / std::sqrt(static_cast<double>(hd))), k = heads(1), v = heads(2);
  const torch::Tensor weights = at::softmax(at::bmm(q, k.transpose(1, 2)), -1);  // [heads, T, T]
  // mean_t sum_s w[t, s] v[s] = sum_s (mean_t w[t, s]) v[s]
  const torch::Tensor mean = at::bmm(weights.mean(1, true), v).reshape({1, e});  // [1, E]
  return Linear(mean, w.w_fused, w.b_fused).reshape({-1});
}

}  // namespace

ScriptedReachNet::~ScriptedReachNet() = default;

void ScriptedReachNet::LoadDirect() {
  direct_ = std::make_unique<Direct>();
  torch::jit::Module& m = *module_;
  const ModelConfig& c = config_;
  for (size_t i = 0; i <= c.classifier_hidden.size(); ++i) {
    TensorKey k{Block::kClassifier, i < c.classifier_hidden.size() ? Layer::kHidden : Layer::kOutput, Role::kWeight,
                static_cast<int>(i)};
    const torch::Tensor w = Param(m, c, k);
    k.role = Role::kBias;
    direct_->classifier.emplace_back(w, Param(m, c, k));
  }
  // The branches' columns of the classifier's first layer, in the fusion's order.
  const torch::Tensor& w1 = direct_->classifier.front().first;
  int64_t at = 0;
  if (config_.face) {
    direct_->face = LoadSequence(m, c, Block::kFace, config_.face_hidden, config_.face_heads, w1, at);
    at += 2 * config_.face_hidden;
  }
  if (config_.imu) {
    direct_->imu = LoadSequence(m, c, Block::kImu, config_.imu_hidden, config_.imu_heads, w1, at);
    at += 2 * config_.imu_hidden;
  }
  if (config_.depth) {
    Direct& d = *direct_;
    auto param = [&](Layer layer, Role role) { return Param(m, c, {Block::kDepth, layer, role}); };
    d.conv1_w = param(Layer::kConv1, Role::kWeight).contiguous(at::MemoryFormat::ChannelsLast);
    d.conv1_b = param(Layer::kConv1, Role::kBias);
    d.conv2_w = param(Layer::kConv2, Role::kWeight).contiguous(at::MemoryFormat::ChannelsLast);
    d.conv2_b = param(Layer::kConv2, Role::kBias);
    d.fc_w = param(Layer::kFc, Role::kWeight);
    d.fc_b = param(Layer::kFc, Role::kBias);
    const torch::Tensor stats = param(Layer::kNone, Role::kStats);
    d.depth_mean = stats[0].item<float>();
    d.depth_sd = stats[1].item<float>();
    d.depth = LoadLstm(m, c, Block::kDepth, config_.depth_lstm_hidden, false);
    d.w_depth = w1.narrow(1, at, config_.depth_lstm_hidden).contiguous();
    at += config_.depth_lstm_hidden;
  }
  RC_CHECK(at == w1.size(1), "the classifier's first layer takes " + std::to_string(w1.size(1)) +
                                 " inputs, the branches give " + std::to_string(at));
}

ScriptedReachNet::Recurrent ScriptedReachNet::Forward(Branch branch, const torch::Tensor& x, const torch::Tensor& h,
                                                      const torch::Tensor& c) {
  torch::NoGradGuard guard;
  const Direct::Lstm& w = direct_->Forward(branch);
  const int64_t n = x.size(1), h_len = w.hidden;
  const torch::Tensor gates_in = Linear(x.reshape({n, x.size(2)}), w.w_ih, w.b);  // [n, 4H]
  Recurrent r;
  r.out = torch::empty({1, n, h_len});
  r.h = h.defined() ? h.to(torch::kFloat).contiguous().clone().reshape({1, 1, h_len}) : torch::zeros({1, 1, h_len});
  r.c = c.defined() ? c.to(torch::kFloat).contiguous().clone().reshape({1, 1, h_len}) : torch::zeros({1, 1, h_len});
  Recur(w, gates_in, /*backwards=*/false, r.h.data_ptr<float>(), r.c.data_ptr<float>(), r.out.data_ptr<float>());
  return r;
}

torch::Tensor ScriptedReachNet::DepthFrames(const torch::Tensor& pixels, const torch::Tensor& first) {
  // The artefact's depth_frames / depth_frames_relative and depth_cnn, direct: the max
  // pooling in channels-last order (5x faster than ATen's planar kernel for the 2 x 3
  // window here), the ReLU after it (they commute), the fully connected layer through the
  // few-rows kernel.
  torch::NoGradGuard guard;
  const Direct& d = *direct_;
  const torch::Tensor p = pixels.to(torch::kFloat);
  torch::Tensor x;
  if (config_.depth_relative) {
    const torch::Tensor f = first.defined() ? first.to(torch::kFloat) : torch::zeros_like(p);
    x = (p - f) / d.depth_sd * ((p > 0).logical_and(f > 0)).to(torch::kFloat);
  } else {
    x = (p - d.depth_mean) / d.depth_sd * (p > 0).to(torch::kFloat);
  }
  x = x.reshape({p.size(0), 1, config_.depth_height, config_.depth_width});
  if (config_.depth_input_pool > 1) x = at::avg_pool2d(x, {config_.depth_input_pool, config_.depth_input_pool});
  // (One input channel: the convolution's output comes back planar, so it is laid out
  // channels-last before the pooling.)
  x = at::conv2d(x, d.conv1_w, d.conv1_b).contiguous(at::MemoryFormat::ChannelsLast);
  x = at::max_pool2d(x, {config_.pool1_h, config_.pool1_w}).relu_();
  x = at::conv2d(x, d.conv2_w, d.conv2_b).contiguous(at::MemoryFormat::ChannelsLast);
  x = at::max_pool2d(x, {config_.pool2_h, config_.pool2_w}).relu_();
  return Linear(x.contiguous().flatten(1), d.fc_w, d.fc_b).relu_();
}

ScriptedReachNet::Projected ScriptedReachNet::Project(Branch branch, const torch::Tensor& x, const torch::Tensor& fwd) {
  torch::NoGradGuard guard;
  const Direct::Sequence& w = direct_->Get(branch);
  const torch::Tensor x2 = x.reshape({-1, x.size(-1)}), f2 = fwd.reshape({-1, fwd.size(-1)});
  return {Linear(x2, w.rev.w_ih, w.rev.b), Linear(f2, w.w_qkv_fwd, w.b_qkv)};
}

torch::Tensor ScriptedReachNet::SequenceContribution(Branch branch, const torch::Tensor& rev_in,
                                                     const torch::Tensor& qkv) {
  torch::NoGradGuard guard;
  return FinishSequence(direct_->Get(branch), rev_in, qkv);
}

torch::Tensor ScriptedReachNet::DepthContribution(const torch::Tensor& h) {
  torch::NoGradGuard guard;
  const torch::Tensor zero = torch::zeros({direct_->w_depth.size(0)});
  return Linear(h.reshape({1, -1}), direct_->w_depth, zero).reshape({-1});
}

torch::Tensor ScriptedReachNet::LogitsDirect(const Streamed& s) {
  torch::NoGradGuard guard;
  torch::Tensor x = direct_->classifier.front().second.clone();
  if (config_.face)
    x += s.face_part.defined() ? s.face_part : SequenceContribution(Branch::kFace, s.face_rev_in, s.face_qkv);
  if (config_.imu) x += s.imu_part.defined() ? s.imu_part : SequenceContribution(Branch::kImu, s.imu_rev_in, s.imu_qkv);
  if (config_.depth) x += s.depth_part.defined() ? s.depth_part : DepthContribution(s.depth_h);
  for (size_t i = 1; i < direct_->classifier.size(); ++i) {
    x.relu_();
    x = at::addmv(direct_->classifier[i].second, direct_->classifier[i].first, x);
  }
  return x.unsqueeze(0);
}

}  // namespace reachcast::model
