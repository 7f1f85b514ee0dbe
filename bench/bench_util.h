// Shared by the network benchmarks: timing and this machine's measured rates, against which
// a computation's floor (FLOPs, bytes) is stated.
#pragma once

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <vector>

namespace reachcast::bench {

// The wall times of REPS calls of F, in ms, sorted, after up to WARM warm-up calls.
template <typename F>
std::vector<double> SortedTimesMs(int reps, F&& f, int warm = 3) {
  for (int i = 0; i < std::min(warm, reps); ++i) f();
  std::vector<double> t;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(t.begin(), t.end());
  return t;
}

// Median wall time of REPS calls of F, in ms, after up to 3 warm-up calls.
template <typename F>
double MedianMs(int reps, F&& f) {
  const std::vector<double> t = SortedTimesMs(reps, f);
  return t[t.size() / 2];
}

// One thread's matrix-multiply rate (1024 x 1024 products) and memory bandwidth (a 256 MB
// copy, read + write). Leaves LibTorch on one thread.
struct MachineRates {
  double gflops = 0, gb_per_s = 0;
};
inline MachineRates MeasureMachineRates() {
  torch::set_num_threads(1);
  c10::InferenceMode guard;
  MachineRates r;
  const auto a = torch::rand({1024, 1024}), b = torch::rand({1024, 1024});
  const double mm_ms = MedianMs(10, [&] { torch::mm(a, b); });
  r.gflops = 2.0 * 1024 * 1024 * 1024 / (mm_ms / 1000.0) / 1e9;
  const auto big = torch::rand({64 * 1024 * 1024});
  auto dst = torch::empty_like(big);
  const double copy_ms = MedianMs(5, [&] { dst.copy_(big); });
  r.gb_per_s = 2.0 * big.numel() * 4 / (copy_ms / 1000.0) / 1e9;
  return r;
}

}  // namespace reachcast::bench
