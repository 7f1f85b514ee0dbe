// The paper's evaluation protocol on a dataset: 10-fold cross-validation on the training
// split, then a model fit on the whole training split and tested on the held-out test split.
// Writes RUN/metrics.json, RUN/predictions.csv, RUN/cv_folds.csv, RUN/model.pt, RUN/run.json.
#pragma once

#include <functional>
#include <string>

#include "reachcast/model/config.h"
#include "reachcast/train/early.h"
#include "reachcast/train/metrics.h"
#include "reachcast/train/trainer.h"

namespace reachcast::train {

// The evaluation protocol. kPaper: the random test split + k-fold CV on the rest; kLopo:
// leave one participant out (a robot meets users it was not trained on), every motion used.
enum class Protocol { kPaper, kLopo };
std::string_view ProtocolName(Protocol p);  // "paper", "lopo"
// "paper" or "lopo", else an InputError naming the source, field and value.
Protocol ParseProtocol(const std::string& name, const std::string& source, const std::string& field);
// The protocol as metrics.json describes it, for the networks and the trees alike.
std::string ProtocolDescription(Protocol p, int folds);

// The inner validation part of each fit (early stopping, the recipe search): a stratified
// 15 % of the fitting motions, or 15 % of the fitting participants, whole (needs three or
// more, else motions). kParticipantFolds: each fit stops early on motions, and the recipe
// search scores a recipe by the mean validation macro-F1 over kInnerParticipantFolds inner
// folds of whole participants (needs three or more, else the fit's own score): the choice is
// made on people the recipe was not fitted on, as leave one participant out judges it.
// docs/model.md has what each did on real recordings.
enum class Validation { kMotions, kParticipants, kParticipantFolds };
constexpr int kInnerParticipantFolds = 3;
std::string_view ValidationName(Validation v);  // "motions", "participants", "participant-folds"
// "motions" ("" says the same), "participants" or "participant-folds", else an InputError.
Validation ParseValidation(const std::string& name, const std::string& source, const std::string& field);

// What `train` deploys (docs/model.md, "The deployed model"): kAuto chooses among the
// network, the gradient-boosted trees and their blend by validation on folds of whole
// participants inside each fit's motions; the others force one (a blend's weight still comes
// from validation).
enum class ModelChoice { kAuto, kNetwork, kTrees, kBlend };
std::string_view ModelChoiceName(ModelChoice m);  // "auto", "network", "trees", "blend"
ModelChoice ParseModelChoice(const std::string& name, const std::string& source, const std::string& field);

struct RunOptions {
  std::string dataset;
  // The commands (train, compare, calibrate, demo) default to kAuto (--model auto); a caller of
  // the library gets the network alone unless it asks (auto fits three more networks per
  // choice, on the validation folds).
  ModelChoice model = ModelChoice::kNetwork;
  model::Preset preset = model::Preset::kCompact;
  model::ModalitySet modalities;  // all three: the fusion
  int folds = 10;  // 0 or 1: no cross-validation
  Protocol protocol = Protocol::kPaper;
  // Seconds after onset the models see (0: the dataset's whole window). A dataset
  // extracted with a long window serves every shorter one: its first rows are the shorter
  // window exactly.
  double observe_s = 0;
  // Cross-validation folds as independent jobs: only_fold = k (1-based) fits fold k alone
  // (its checkpoint RUN/fold<k>.*) and stops; a later run without it finds the finished
  // folds' checkpoints, reuses them and completes the protocol.
  int only_fold = 0;
  // In a comparison: each modality set's classical peer (baseline.h) beside its network.
  bool with_baseline = true;
  // Landmarks as displacements from the window's first row (ModelConfig::face_relative).
  bool face_relative = false;
  // Each landmark row in its own reference, centred and scaled (ModelConfig::face_per_frame).
  bool face_per_frame = false;
  // The depth branch's input average pooling (ModelConfig::depth_input_pool; 0: the preset's,
  // the compact preset's 4 or the paper's 1).
  int depth_input_pool = 0;
  // The training recipe chosen per fit on its inner validation part only (never the held-out
  // motions): from the options above, each of face_relative, augmentation and (fusion)
  // modality dropout 0.3 is tried in turn and kept when the validation macro-F1 rises.
  // Each fold's choice is in metrics.json, the final fit's in run.json.
  bool recipe_search = false;
  Validation validation = Validation::kMotions;
  bool ValidationByParticipant() const { return validation == Validation::kParticipants; }
  TrainOptions train;
};

// One candidate's scores in a run: per fold and on the test split.
struct CandidateSummary {
  std::string name;  // "network", "trees", "blend"
  std::vector<Metrics> folds;
  Metrics test;
  MeanSd cv_top1, cv_ovr, cv_macro_f1;
};

struct RunSummary {
  Protocol protocol = Protocol::kPaper;
  // The deployed model's (what --model chose, per fold where the protocol chooses per fold):
  std::vector<Metrics> folds;  // paper: CV folds; lopo: one per participant
  std::vector<int> fold_participants;  // lopo
  Metrics test;
  MeanSd cv_top1, cv_ovr, cv_macro_f1, cv_macro_precision, cv_macro_recall;
  // Every candidate fitted, and what was deployed: the final fit's choice (paper), or how
  // often each kind was chosen over the folds (lopo, "network 3, trees 5").
  std::vector<CandidateSummary> candidates;
  std::string deployed;
  std::string deployed_reason;
  double seconds = 0;
  std::string Report() const;
  // The candidates' scores and what was deployed, why (two lines; "" without candidates).
  std::string CandidatesReport() const;
  const CandidateSummary* Candidate(const std::string& name) const;
};

using LogFn = std::function<void(const std::string&)>;
RunSummary RunProtocol(const RunOptions& o, const std::string& out, const LogFn& log = {});

// The folds a protocol evaluates on, the one place they are drawn (the networks and the
// classical baseline use the same): paper: `folds` stratified folds of the training split
// (seeded) and the final fit on the whole training split, tested on the test split; lopo:
// one fold per participant, every motion used.
struct EvalFold {
  std::string name;     // "1".. for CV folds, the participant's name for lopo
  int participant = 0;  // lopo
  std::vector<size_t> fit, held;
};
struct ProtocolPlan {
  std::vector<EvalFold> folds;
  std::vector<size_t> train, test;  // paper
};
ProtocolPlan PlanProtocol(const dataset::DatasetInfo& info, Protocol protocol, int folds, uint64_t seed);

// The paper's comparison: the same protocol for several modality sets (face, imu,
// face+imu+depth, ...), each into OUT/<name> (name: the set with '+'), and
// OUT/comparison.csv, each beside its classical peer (OUT/xgboost_<name>, baseline.h) unless
// base.with_baseline is false. Table() renders the rows for a terminal.
// With early options, each model's early-prediction curves on the test split too
// (OUT/<name>/early/, OUT/early_comparison.csv, OUT/early_top1.png, OUT/early_column.png).
struct ComparisonRow {
  std::string name;
  bool baseline = false;  // gradient-boosted trees (OUT/xgboost_<name>), not a network
  RunSummary summary;
  EarlyResult early;  // empty without early options
};
// The paper's four models (Table 3): face, imu, depth alone, and their fusion.
std::vector<model::ModalitySet> PaperModels();
// The name of a modality set's classical peer in a comparison ("xgboost face").
inline std::string BaselineRowName(const std::string& name) { return "xgboost " + name; }
std::vector<ComparisonRow> RunComparison(const RunOptions& base, const std::vector<model::ModalitySet>& modality_sets,
                                         const std::string& out, const LogFn& log = {},
                                         const EarlyOptions* early = nullptr);
std::string ComparisonTable(const std::vector<ComparisonRow>& rows);
std::string EarlyComparisonTable(const std::vector<ComparisonRow>& rows);
void WriteEarlyComparison(const std::vector<ComparisonRow>& rows, const std::string& out);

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
Metrics EvaluateRun(const std::string& run, const std::string& dataset, const std::string& split, const std::string& out);

}  // namespace reachcast::train
