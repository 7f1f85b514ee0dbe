// The streaming predictor's decision alone (ScriptedReachNet::LogitsDirect, export.h), on a
// TorchScript artefact, over a window's worth of arrival work done beforehand (the IMU's
// last sample closes the window: the camera branches' contributions are in): mean, p99 and
// max of N decisions, next to the decision's floor (FLOPs and weight bytes at this
// machine's measured matrix-multiply rate and memory bandwidth); then the median with every
// branch finished at the decision, and the median arrival work of one row of each kind.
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
    if (!std::strcmp(argv[i], "--threads"))
      threads = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--n"))
      n = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--frames"))
      frames = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--samples"))
      samples = std::stoi(argv[i + 1]);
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
  // The arrival work of one row of each kind, as the predictor does it (median of 30).
  nlohmann::ordered_json arrival;
  auto one_row = [&](reachcast::model::Branch branch, int width) {
    const torch::Tensor raw = torch::rand({1, 1, width});
    const torch::Tensor h =
        torch::rand({1, 1, branch == reachcast::model::Branch::kFace ? c.face_hidden : c.imu_hidden});
    return reachcast::bench::MedianMs(30, [&] {
      const torch::Tensor x = m.Prepare(branch, raw);
      const auto f = m.Forward(branch, x, h, h);
      m.Project(branch, x, f.out);
    });
  };
  if (c.face) arrival["face_row_ms"] = one_row(reachcast::model::Branch::kFace, c.face_in);
  if (c.imu) arrival["imu_row_ms"] = one_row(reachcast::model::Branch::kImu, c.imu_in);
  if (c.depth) {
    const torch::Tensor pixels = torch::rand({1, c.depth_width * c.depth_height}) + 0.5;
    arrival["depth_cnn_ms"] = reachcast::bench::MedianMs(30, [&] { m.DepthFrames(pixels); });
    const torch::Tensor row = torch::rand({1, 1, c.depth_latent + 1}), h = torch::rand({1, 1, c.depth_lstm_hidden});
    arrival["depth_lstm_step_ms"] =
        reachcast::bench::MedianMs(30, [&] { m.Forward(reachcast::model::Branch::kDepth, row, h, h); });
  }
  // Timed: the decision as the predictor takes it when the IMU's last sample closes the
  // window (the camera branches' contributions were computed on arrival), and, for
  // comparison, with every branch finished at the decision.
  ScriptedReachNet::Streamed closing = s;
  if (c.face) closing.face_part = m.SequenceContribution(reachcast::model::Branch::kFace, s.face_rev_in, s.face_qkv);
  if (c.depth) closing.depth_part = m.DepthContribution(s.depth_h);
  auto time_decisions = [&](const ScriptedReachNet::Streamed& x, int count) {
    for (int i = 0; i < 5; ++i) m.LogitsDirect(x);
    std::vector<double> t;
    for (int i = 0; i < count; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      m.LogitsDirect(x);
      t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    return t;
  };
  // The pieces: each branch's contribution, and the classifier's other layers once all are in.
  nlohmann::ordered_json pieces;
  if (c.face) {
    pieces["face_contribution_ms"] = reachcast::bench::MedianMs(
        30, [&] { m.SequenceContribution(reachcast::model::Branch::kFace, s.face_rev_in, s.face_qkv); });
  }
  if (c.imu) {
    pieces["imu_contribution_ms"] = reachcast::bench::MedianMs(
        100, [&] { m.SequenceContribution(reachcast::model::Branch::kImu, s.imu_rev_in, s.imu_qkv); });
  }
  if (c.depth)
    pieces["depth_contribution_ms"] = reachcast::bench::MedianMs(30, [&] { m.DepthContribution(s.depth_h); });
  {
    ScriptedReachNet::Streamed all_in = closing;
    if (c.imu) all_in.imu_part = m.SequenceContribution(reachcast::model::Branch::kImu, s.imu_rev_in, s.imu_qkv);
    pieces["classifier_rest_ms"] = reachcast::bench::MedianMs(100, [&] { m.LogitsDirect(all_in); });
  }
  const std::vector<double> all_at_decision = time_decisions(s, std::max(20, n / 10));
  const std::vector<double> ms = time_decisions(closing, n);
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  double mean = 0;
  for (double v : ms) mean += v / ms.size();
  std::vector<double> all_sorted = all_at_decision;
  std::sort(all_sorted.begin(), all_sorted.end());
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
  r["every_branch_at_decision_p50_ms"] = all_sorted[all_sorted.size() / 2];
  r["pieces_median_ms"] = pieces;
  r["arrival_median_ms"] = arrival;
  std::printf("%s\n", r.dump(2).c_str());
  return 0;
}
