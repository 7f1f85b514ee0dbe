// A finished run read back and checked against a dataset (run_artefacts.h): what `evaluate`,
// `early` and the realtime tests load, with every mismatch an InputError naming file and field.
#include "reachcast/train/run_artefacts.h"

#include <filesystem>
#include <nlohmann/json.hpp>

#include "records.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/core/error.h"
#include "reachcast/core/json_text.h"
#include "reachcast/core/samples.h"
#include "reachcast/io/files.h"
#include "reachcast/model/deploy.h"
#include "reachcast/train/trainer.h"

namespace fs = std::filesystem;

namespace reachcast::train {

void FitToDataset(model::ModelConfig* c, const dataset::DatasetInfo& info) {
  c->num_classes = static_cast<int>(info.classes.size());
  c->face_in = info.face_size;
  c->imu_in = info.imu_size;
  c->depth_width = info.depth_width;
  c->depth_height = info.depth_height;
  c->depth_crop = info.depth_crop;
  c->imu_groups = info.imu_groups == reachcast::ImuGroupsToString(reachcast::kImuAllGroups) ? "" : info.imu_groups;
}

void CheckDepthCrop(const model::ModelConfig& c, const dataset::DatasetInfo& info, const std::string& dataset_dir) {
  if (c.DepthCropMatches(info.depth_crop)) return;
  throw InputError((fs::path(dataset_dir) / "dataset.json").string(), "depth_image.crop",
                   model::ModelConfig::DepthCropText(info.depth_crop),
                   "the model learnt from depth frames cropped by another rule (" +
                       model::ModelConfig::DepthCropText(c.depth_crop) +
                       "): evaluate it on a dataset extracted with its rule, or train again on this one");
}

LoadedRun LoadRun(const std::string& run, const std::string& dataset_dir) {
  const std::string rj = (fs::path(run) / "run.json").string();
  const nlohmann::json j = ReadJsonFile(rj, "not a run folder (no run.json; `reachcast train` writes one)");
  LoadedRun r;
  r.dir = run;
  try {
    try {
      r.config = model::ModelConfig::FromJson(j.at("model"));
    } catch (const InputError& e) {
      if (e.file() != "model config") throw;
      throw InputError(rj, "model." + e.field(), e.value(), e.problem());  // the file it is in
    }
    r.dataset_dir = dataset_dir.empty() ? j.value("dataset", "") : dataset_dir;
    r.observe_s = j.value("observe_s", 0.0);
    r.anytime = j.value("anytime", false);
    r.info = dataset::LoadDatasetInfo(r.dataset_dir);
    if (r.info.classes != j.at("classes").get<std::vector<std::string>>()) {
      throw InputError(r.dataset_dir + "/dataset.json", "classes", "",
                       "differ from the classes the model was trained on");
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(rj, "json", e.what(), "malformed run manifest");
  }
  const model::ModelConfig& c = r.config;
  SettingProblem err;
  if (!c.IsValid(&err)) throw InvalidSetting(rj, err, "model");
  if (r.info.face_size != c.face_in || r.info.imu_size != c.imu_in || r.info.depth_width != c.depth_width ||
      r.info.depth_height != c.depth_height) {
    throw InputError(r.dataset_dir + "/dataset.json", "feature_sizes", "", "differ from the model's inputs");
  }
  CheckDepthCrop(c, r.info, r.dataset_dir);
  const std::string weights = (fs::path(run) / "model.pt").string();
  // A run that deployed the trees alone has no network weights.
  if (j.value("deployed", "network") == "trees" && !fs::exists(weights)) return r;
  r.net = model::ReachNet(model::ReachNetImpl::Load(weights));
  if (r.net->config.ToJson() != c.ToJson()) {
    throw InputError(weights, "reachcast_config", "", "differs from the model in " + rj);
  }
  r.net->eval();
  return r;
}

Metrics EvaluateRun(const std::string& run, const std::string& dataset_dir, const std::string& split,
                    const std::string& out) {
  // The deployed model as the artefact holds it (network, trees or blend), on the run's window.
  const std::string rj = (fs::path(run) / "run.json").string();
  const nlohmann::json j = ReadJsonFile(rj, "not a run folder (no run.json; `reachcast train` writes one)");
  const std::string ds = dataset_dir.empty() ? j.value("dataset", "") : dataset_dir;
  const dataset::DatasetInfo info = dataset::LoadDatasetInfo(ds);
  const model::DeployedModel deployed((fs::path(run) / "reachnet.ts.pt").string());
  const model::ModelConfig& c = deployed.config();
  if (info.classes != deployed.classes()) {
    throw InputError(ds + "/dataset.json", "classes", "", "differ from the classes the model was trained on");
  }
  if ((c.face && info.face_size != c.face_in) || (c.imu && info.imu_size != c.imu_in) ||
      (c.depth && (info.depth_width != c.depth_width || info.depth_height != c.depth_height))) {
    throw InputError(ds + "/dataset.json", "feature_sizes", "", "differ from the model's inputs");
  }
  CheckDepthCrop(c, info, ds);
  if (split != "test" && split != "train" && split != "all") {
    throw InputError("evaluate", "--split", split, "expected test, train or all");
  }
  const bool all = split == "all";
  const dataset::Split part = all ? dataset::Split::kTrain : dataset::ParseSplit(split, "evaluate", "--split");
  std::vector<size_t> idx;
  for (size_t i = 0; i < info.motions.size(); ++i) {
    if (all || info.motions[i].split == part) idx.push_back(i);
  }
  if (idx.empty()) throw InputError(ds, "split", split, "no motions in this split");
  const double observe = j.value("observe_s", 0.0);
  const TensorSet s = LoadTensors(info, idx, c, observe > 0 ? ObserveSeconds(info, observe) : Observation{});
  torch::NoGradGuard guard;
  const torch::Tensor probs = deployed.Probabilities(s.data);
  const Metrics m = EvaluateProbabilities(info, idx, probs);
  // One output: the folder appears whole (an earlier evaluation there is replaced then).
  AtomicDirectory dir(out, [](const std::string& p) { return fs::exists(fs::path(p) / "metrics.json"); });
  WritePredictions(info, idx, probs, dir / "predictions.csv");
  analysis::WriteConfusionFigure(info.classes, m.confusion, m.precision_pct, dir / "confusion.png");
  nlohmann::ordered_json mj;
  mj["run"] = run;
  mj["dataset"] = ds;
  mj["split"] = split;
  mj["deployed"] = std::string(model::DeployKindName(deployed.info().kind));
  mj["metrics"] = m.ToJson();
  WriteFileAtomic(dir / "metrics.json", JsonText(mj, dir / "metrics.json", 2) + "\n");
  dir.Commit();
  return m;
}

}  // namespace reachcast::train
