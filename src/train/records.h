// What a run writes (private to train/), shared by the networks' runs (run.cpp) and the
// classical baseline (baseline.cpp) so that both write the same files the same way:
// per-fold metrics and their means, predictions, run.json's provenance, learning curves.
#pragma once

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <string>
#include <vector>

#include "reachcast/dataset/dataset.h"
#include "reachcast/model/config.h"
#include "reachcast/train/metrics.h"
#include "reachcast/train/run.h"

namespace reachcast::train {

// The dataset's class count, row widths and depth image size into a model configuration.
void FitToDataset(model::ModelConfig* c, const dataset::DatasetInfo& info);

// Per-fold metrics into the summary's means and SDs.
struct FoldStats {
  std::vector<double> top1, ovr, f1, precision, recall;
  void Add(const Metrics& m);
  void Into(RunSummary* s) const;
};

// The folds' means and SDs (top1, ovr_accuracy_paper, macro_f1, macro_precision,
// macro_recall: [mean, SD] each), as metrics.json holds them.
nlohmann::ordered_json FoldMeansJson(const RunSummary& s);

// fold,n,top1,ovr_accuracy,macro_precision,macro_recall,macro_f1
std::string MetricsCsvRow(const std::string& key, const Metrics& m);

// motion_id,participant,true,predicted,p_<class>...
void WritePredictions(const dataset::DatasetInfo& info, const std::vector<size_t>& idx, const torch::Tensor& probs,
                      const std::string& path);
// The same rows for each candidate's probabilities of the motions idx, a leading column naming
// it: candidate,motion_id,participant,true,predicted,p_<class>...
void WriteCandidatePredictions(const dataset::DatasetInfo& info, const std::vector<size_t>& idx,
                               const std::vector<std::pair<std::string, torch::Tensor>>& candidates,
                               const std::string& path);

// The metrics of class probabilities [N, K] of the motions idx.
Metrics EvaluateProbabilities(const dataset::DatasetInfo& info, const std::vector<size_t>& idx,
                              const torch::Tensor& probs);

// Every option a run was started with (run.json's "hyperparameters"), the software that ran
// it and its command line, into a run.json or metrics.json object.
void AddProvenance(const RunOptions& o, nlohmann::ordered_json* j);

// Each candidate's fold means and test scores, as metrics.json and the artefact hold them.
nlohmann::ordered_json CandidatesJson(const RunSummary& s);

// A fit's learning curves (training and validation loss, validation macro-F1) as a figure.
void WriteLearningCurves(const std::vector<EpochLog>& log, const std::string& path);

}  // namespace reachcast::train
