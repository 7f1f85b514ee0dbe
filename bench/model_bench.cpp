// Inference and training-step cost of the networks (batch 1 and 32), CPU, LibTorch.
// The Python peer on the same weights and inputs: bench/python_peer.py (scripts/bench-models.sh
// runs both side by side, since this machine's speed drifts).
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "reachcast/model/networks.h"

namespace reachcast::model {
namespace {

Batch Inputs(const ModelConfig& c, int b) {
  Batch x;
  x.face = torch::rand({b, 7, c.face_in});
  x.imu = torch::randn({b, 50, c.imu_in});
  x.depth = torch::rand({b, 7, c.depth_width * c.depth_height + 1});
  x.labels = torch::zeros({b}, torch::kLong);
  return x;
}

void BM_Inference(benchmark::State& state, const std::string& preset) {
  torch::set_num_threads(static_cast<int>(state.range(1)));
  torch::manual_seed(1);
  const ModelConfig c = ModelConfig::Preset(preset);
  ReachNet net(c);
  net->eval();
  const Batch x = Inputs(c, static_cast<int>(state.range(0)));
  c10::InferenceMode guard;
  for (int i = 0; i < 3; ++i) net->forward(x);  // warm-up, as the Python peer does
  for (auto _ : state) benchmark::DoNotOptimize(net->forward(x));
  state.SetItemsProcessed(state.iterations() * state.range(0));
  state.SetLabel(preset + ", motions/s = items_per_second");
}
BENCHMARK_CAPTURE(BM_Inference, compact, std::string("compact"))->Args({1, 1})->Args({32, 2})->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Inference, paper, std::string("paper"))->Args({1, 2})->Unit(benchmark::kMillisecond)->Iterations(10);

void BM_TrainStep(benchmark::State& state) {
  torch::set_num_threads(2);
  torch::manual_seed(1);
  const ModelConfig c = ModelConfig::Preset("compact");
  ReachNet net(c);
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-3));
  const Batch x = Inputs(c, 16);
  for (auto _ : state) {
    opt.zero_grad();
    auto loss = torch::nn::functional::cross_entropy(net->forward(x), x.labels);
    loss.backward();
    opt.step();
  }
  state.SetItemsProcessed(state.iterations() * 16);
  state.SetLabel("compact, batch 16, motions/s = items_per_second");
}
BENCHMARK(BM_TrainStep)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace reachcast::model

BENCHMARK_MAIN();
