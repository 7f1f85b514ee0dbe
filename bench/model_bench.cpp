// Cost of the networks on this machine's CPU, LibTorch: inference per motion (batch 1 and
// batched, eager and the TorchScript artefact), training throughput (motions per second of
// Adam steps), peak memory. Writes the weights it measured so that the Python peer
// (bench/python_peer.py) runs the very same network; scripts/bench-models.sh runs both side
// by side (this machine's speed drifts: compare ratios from one run).
//
//   model_bench --preset compact|paper --out DIR [--reps N] [--train-steps N]
//
// prints one JSON object (times in ms, medians over the repetitions).
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench_util.h"
#include "reachcast/core/allocator.h"
#include "reachcast/features/features.h"
#include "reachcast/model/config.h"
#include "reachcast/model/export.h"
#include "reachcast/model/networks.h"

namespace {

using reachcast::bench::MedianMs;
using reachcast::model::Batch;
using reachcast::model::ModelConfig;
using reachcast::model::ReachNet;

Batch Inputs(const ModelConfig& c, int b) {
  Batch x;
  x.face = torch::rand({b, 7, c.face_in});
  x.imu = torch::randn({b, 50, c.imu_in});
  x.depth = torch::rand({b, 7, c.depth_width * c.depth_height + 1}) * 3.0;
  x.labels = torch::randint(0, c.num_classes, {b}, torch::kLong);
  return x;
}

double PeakRssMb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss / 1024.0;
}

}  // namespace

int main(int argc, char** argv) {
  reachcast::KeepLargeAllocationsOnTheHeap();
  std::string preset = "compact", out;
  int reps = 50, train_steps = 20;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--preset"))
      preset = argv[i + 1];
    else if (!std::strcmp(argv[i], "--out"))
      out = argv[i + 1];
    else if (!std::strcmp(argv[i], "--reps"))
      reps = std::stoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--train-steps"))
      train_steps = std::stoi(argv[i + 1]);
  }
  if (out.empty() || !reachcast::model::PresetFromName(preset) || reps < 1 || train_steps < 1) {
    std::fprintf(stderr, "usage: model_bench --preset compact|paper --out DIR [--reps N] [--train-steps N]\n");
    return 2;
  }
  std::filesystem::create_directories(out);
  torch::manual_seed(1);
  ModelConfig c = ModelConfig::For(*reachcast::model::PresetFromName(preset));
  // The artefact replays on recordings as `reachcast replay` crops them (the default rule),
  // so scripts/bench-latency.sh can time it; its random weights cost what trained ones do.
  c.depth_crop = reachcast::features::DepthCropRule(reachcast::features::FeatureOptions{});
  ReachNet net(c);
  net->eval();
  nlohmann::ordered_json r;
  r["preset"] = preset;
  r["parameters"] = net->CountParameters();
  r["torch_threads_default"] = torch::get_num_threads();
  // The weights and a batch-1 input for the Python peer.
  std::ofstream(out + "/model.pt", std::ios::binary) << net->Serialized();
  std::ofstream(out + "/config.json") << c.ToJson();
  reachcast::model::ExportTorchScript(net, {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"},
                                      out + "/reachnet.ts.pt");
  const Batch one = Inputs(c, 1), many = Inputs(c, 32);
  reachcast::model::WriteBatchFiles(one, out);
  {
    c10::InferenceMode guard;
    torch::set_num_threads(1);
    r["infer_batch1_threads1_ms"] = MedianMs(reps, [&] { net->forward(one); });
    torch::set_num_threads(2);
    r["infer_batch1_threads2_ms"] = MedianMs(reps, [&] { net->forward(one); });
    r["infer_batch32_threads2_ms"] = MedianMs(std::max(3, reps / 10), [&] { net->forward(many); });
    r["infer_batch32_threads2_ms_per_motion"] = r["infer_batch32_threads2_ms"].get<double>() / 32.0;
  }
  {
    reachcast::model::ScriptedReachNet scripted(out + "/reachnet.ts.pt");
    torch::set_num_threads(1);
    r["torchscript_batch1_threads1_ms"] = MedianMs(reps, [&] { scripted.Logits(one); });
  }
  r["peak_rss_mb_after_inference"] = PeakRssMb();
  {
    torch::set_num_threads(2);
    net->train();
    torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-3));
    const Batch b = Inputs(c, 16);
    const double ms = MedianMs(train_steps, [&] {
      opt.zero_grad();
      auto loss = torch::nn::functional::cross_entropy(net->forward(b), b.labels);
      loss.backward();
      opt.step();
    });
    r["train_step_batch16_threads2_ms"] = ms;
    r["train_motions_per_s"] = 16.0 / (ms / 1000.0);
  }
  r["peak_rss_mb"] = PeakRssMb();
  {
    // The physical floor of one decision on this machine, one thread: the FLOPs it must do
    // at the measured matrix-multiply rate, and the weight bytes it must touch at the
    // measured memory bandwidth.
    const auto rates = reachcast::bench::MeasureMachineRates();
    const double gflops = rates.gflops, gbs = rates.gb_per_s;
    const reachcast::model::ModelInfo info = reachcast::model::DescribeModel(c);
    r["machine_gflops_1thread"] = gflops;
    r["machine_memory_gb_per_s"] = gbs;
    r["flops_per_decision"] = info.flops_per_prediction;
    r["weight_bytes"] = info.weight_bytes;
    r["floor_compute_ms"] = info.flops_per_prediction / (gflops * 1e9) * 1000.0;
    r["floor_memory_ms"] = info.weight_bytes / (gbs * 1e9) * 1000.0;
    r["streamed_decision_flops"] = info.decision_flops;
    r["streamed_decision_weight_bytes"] = info.decision_weight_bytes;
    r["streamed_floor_compute_ms"] = info.decision_flops / (gflops * 1e9) * 1000.0;
    r["streamed_floor_memory_ms"] = info.decision_weight_bytes / (gbs * 1e9) * 1000.0;
  }
  std::printf("%s\n", r.dump().c_str());
  return 0;
}
