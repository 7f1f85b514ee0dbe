// Pieces of the evaluation protocol shared by the networks' runs (run.cpp) and the
// classical baseline (baseline.cpp), so both write the same files the same way.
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

std::vector<int> Labels(const dataset::DatasetInfo& info, const std::vector<size_t>& idx);

// The inner validation part of `fit` (early stopping, the recipe search): a stratified
// val_fraction of its motions, or (by_participant, when `fit` has three or more
// participants) that share of its participants, whole and seeded, so that the fit is judged
// on people it has not seen.
void InnerSplit(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, const TrainOptions& o,
                bool by_participant, std::vector<size_t>* tr, std::vector<size_t>* va);

// Inner folds: (training part, validation part) each.
using InnerFolds = std::vector<std::pair<std::vector<size_t>, std::vector<size_t>>>;

// `fit` in k inner folds of whole participants (seeded, as even as the people allow): each
// fold's validation part is its people's motions, its training part everyone else's. Empty
// when `fit` has fewer than three participants. The recipe search's participant folds.
InnerFolds ParticipantFolds(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, int k, uint64_t seed);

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

// The metrics of class probabilities [N, K] of the motions idx.
Metrics EvaluateProbabilities(const dataset::DatasetInfo& info, const std::vector<size_t>& idx, const torch::Tensor& probs);

}  // namespace reachcast::train
