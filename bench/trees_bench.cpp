// A trees or blend artefact's decision work, piece by piece, on one window of random rows
// laid as the streaming predictor lays them (every slot of the trained window): the
// columns laid from rows already given (TreeWindowFeatures::Features), the trees walked in
// reachcast (TreeModel::PredictOne), and, for comparison, the columns made from the whole
// window at once (TreeFeatures, what a decision cost before the rows were kept as they came)
// and XGBoost's own prediction of them. Prints one JSON object (ms: median, p99).
//   trees_bench ARTEFACT.ts.pt [--n 500]
#include <algorithm>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "bench_util.h"
#include "reachcast/core/allocator.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/trees.h"

namespace {
// Median and p99 of N calls of F (ms), after 5 warm-up calls.
template <typename F>
nlohmann::ordered_json Time(int n, F&& f) {
  const std::vector<double> t = reachcast::bench::SortedTimesMs(n, f, 5);
  return {{"median_ms", t[t.size() / 2]}, {"p99_ms", t[std::min(t.size() - 1, static_cast<size_t>(0.99 * t.size()))]}};
}
}  // namespace

int main(int argc, char** argv) {
  using namespace reachcast::model;
  reachcast::KeepLargeAllocationsOnTheHeap();
  if (argc < 2) {
    std::fprintf(stderr, "usage: trees_bench ARTEFACT.ts.pt [--n 500]\n");
    return 2;
  }
  int n = 500;
  for (int i = 2; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--n")) n = std::stoi(argv[i + 1]);
  }
  torch::set_num_threads(1);
  c10::InferenceMode guard;
  const DeployedModel m(argv[1]);
  const TreeModel* t = m.trees();
  if (t == nullptr) {
    std::fprintf(stderr, "trees_bench: %s holds no trees (a network artefact)\n", argv[1]);
    return 2;
  }
  const TreeFeatureSpec& s = t->spec();
  torch::manual_seed(1);
  Batch b;
  if (s.face) b.face = torch::rand({1, s.face_rows, s.face_in});
  if (s.imu) b.imu = torch::randn({1, s.imu_rows, s.imu_in});
  if (s.depth) b.depth = torch::rand({1, s.depth_rows, s.depth_width * s.depth_height + 1});
  auto rows = [](const torch::Tensor& x) {
    return x.defined() ? std::vector<float>(x.data_ptr<float>(), x.data_ptr<float>() + x.numel())
                       : std::vector<float>();
  };
  const std::vector<float> face = rows(b.face), imu = rows(b.imu);
  std::vector<std::vector<float>> blocks;
  std::vector<const float*> slots;
  for (int k = 0; k < (s.depth ? s.depth_rows : 0); ++k) {
    blocks.emplace_back(kTreeDepthBlocks);
    TreeDepthBlocks(b.depth[0][k].data_ptr<float>(), s.depth_width, s.depth_height, blocks.back().data());
  }
  for (const auto& x : blocks) slots.push_back(x.data());
  TreeWindowFeatures w(s);
  w.Face(face, s.face_rows);
  w.Imu(imu, s.imu_rows);
  w.Depth(slots);
  const FeatureMatrix whole = TreeFeatures(b, s);
  std::vector<float> probs(static_cast<size_t>(t->classes()));
  nlohmann::ordered_json j;
  j["artefact"] = argv[1];
  j["kind"] = std::string(DeployKindName(m.info().kind));
  j["features"] = whole.cols;
  j["trees"] = t->TreeCount();
  j["nodes"] = t->NodeCount();
  j["streams"] = {{"face", s.face}, {"imu", s.imu}, {"depth", s.depth}};
  j["columns_from_kept_rows"] = Time(n, [&] {
    w.Face(face, s.face_rows);
    w.Imu(imu, s.imu_rows);
    w.Depth(slots);
    w.Features();
  });
  const FeatureMatrix& kept = w.Features();
  j["same_columns"] = kept.values.size() == whole.values.size() &&
                      std::equal(kept.values.begin(), kept.values.end(), whole.values.begin(),
                                 [](float a, float c) { return a == c || (std::isnan(a) && std::isnan(c)); });
  j["trees_walk"] = Time(n, [&] { t->PredictOne(kept.values.data(), kept.cols, probs.data()); });
  j["columns_from_whole_window"] = Time(n, [&] { TreeFeatures(b, s); });
  j["xgboost_predict"] = Time(n, [&] { t->PredictWithXGBoost(whole); });
  std::printf("%s\n", j.dump(2).c_str());
  return 0;
}
