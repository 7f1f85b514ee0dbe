// The streaming predictor's decision alone (ScriptedReachNet::LogitsDirect, export.h), on a
// TorchScript artefact, over a window's worth of arrival work done beforehand: mean, p99 and
// max of N decisions, next to the decision's floor (FLOPs and weight bytes at this
// machine's measured matrix-multiply rate and memory bandwidth).
//   decision_bench ARTEFACT.ts.pt [--threads 2] [--n 300] [--frames 7] [--samples 50]
// prints one JSON object (ms).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "bench_util.h"
#include "reachcast/core/allocator.h"
#include "reachcast/model/export.h"
#include "reachcast/model/networks.h"

int main(int argc, char** argv) {
  using reachcast::model::ScriptedReachNet;
  reachcast::KeepLargeAllocationsOnTheHeap();
  if (argc < 2) {
    std::fprintf(stderr, "usage: decision_bench ARTEFACT.ts.pt [--threads 2] [--n 300] [--frames 7] [--samples 50]\n");
    return 2;
  }
  int threads = 2, n = 300, frames = 7, samples = 50;
  for (int i = 2; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--threads")) threads = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--n")) n = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--frames")) frames = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--samples")) samples = std::stoi(argv[i + 1]);
  }
  torch::set_num_threads(threads);
  torch::manual_seed(3);
  ScriptedReachNet m(argv[1]);
  const auto& c = m.config();
  ScriptedReachNet::Streamed s;
  auto sequence = [&](reachcast::model::Branch branch, int rows, int width, torch::Tensor* rev_in, torch::Tensor* qkv) {
    const torch::Tensor x = m.Prepare(branch, torch::rand({1, rows, width}));
    const auto f = m.Forward(branch, x, torch::Tensor(), torch::Tensor());
    const auto p = m.Project(branch, x, f.out);
    *rev_in = p.rev_in;
    *qkv = p.qkv;
  };
  if (c.face) sequence(reachcast::model::Branch::kFace, frames, c.face_in, &s.face_rev_in, &s.face_qkv);
  if (c.imu) sequence(reachcast::model::Branch::kImu, samples, c.imu_in, &s.imu_rev_in, &s.imu_qkv);
  if (c.depth) s.depth_h = torch::rand({1, 1, c.depth_lstm_hidden});
  for (int i = 0; i < 5; ++i) m.LogitsDirect(s);
  std::vector<double> ms;
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    m.LogitsDirect(s);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  double mean = 0;
  for (double v : ms) mean += v / ms.size();
  // The floor, on this machine, one thread.
  const auto rates = reachcast::bench::MeasureMachineRates();
  const double gflops = rates.gflops, gbs = rates.gb_per_s;
  const auto info = reachcast::model::DescribeModel(c, frames, samples);
  nlohmann::ordered_json r;
  r["preset"] = std::string(reachcast::model::PresetName(c.preset));
  r["threads"] = threads;
  r["decisions"] = n;
  r["mean_ms"] = mean;
  r["min_ms"] = sorted.front();
  r["p50_ms"] = sorted[sorted.size() / 2];
  r["p99_ms"] = sorted[std::min(sorted.size() - 1, static_cast<size_t>(0.99 * sorted.size()))];
  r["max_ms"] = sorted.back();
  r["decision_flops"] = info.decision_flops;
  r["decision_weight_bytes"] = info.decision_weight_bytes;
  r["machine_gflops_1thread"] = gflops;
  r["machine_memory_gb_per_s"] = gbs;
  r["floor_compute_ms"] = info.decision_flops / (gflops * 1e9) * 1000.0;
  r["floor_memory_ms"] = info.decision_weight_bytes / (gbs * 1e9) * 1000.0;
  std::printf("%s\n", r.dump(2).c_str());
  return 0;
}
