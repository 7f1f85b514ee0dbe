// A finished run read back: its weights and configuration checked against a dataset, and
// its deployed artefact evaluated on a split (`reachcast evaluate`).
#pragma once

#include <string>

#include "reachcast/dataset/dataset.h"
#include "reachcast/model/config.h"
#include "reachcast/model/networks.h"
#include "reachcast/train/metrics.h"

namespace reachcast::train {

// A trained run loaded back: RUN/run.json + RUN/model.pt, checked against the dataset
// (the run's own dataset when `dataset` is empty). InputError names the file and field.
struct LoadedRun {
  std::string dir, dataset_dir;
  model::ModelConfig config;
  model::ReachNet net{nullptr};  // the network's weights (model.pt); null for a run that deployed trees
  dataset::DatasetInfo info;
  double observe_s = 0;
  bool anytime = false;
};
LoadedRun LoadRun(const std::string& run, const std::string& dataset);
// A depth model learnt from frames cropped by one rule (ModelConfig::depth_crop) and gives
// nothing sound on frames cropped by another: InputError naming the dataset's dataset.json and
// depth_image.crop when they differ (an empty rule is one recorded before rules were; such a
// dataset or model was cropped by the old rule). Models without depth are not checked.
void CheckDepthCrop(const model::ModelConfig& c, const dataset::DatasetInfo& info, const std::string& dataset_dir);

// Loads RUN/run.json + RUN/model.pt and evaluates the motions of a dataset's split ("test",
// "train" or "all"); writes OUT/predictions.csv and OUT/metrics.json.
Metrics EvaluateRun(const std::string& run, const std::string& dataset, const std::string& split,
                    const std::string& out);

}  // namespace reachcast::train
