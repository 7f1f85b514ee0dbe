// A run of the evaluation protocol (protocol.h) on a dataset: the paper's 10-fold
// cross-validation on the training split, then a fit on the whole training split tested on
// the held-out test split (or leave one participant out), each fold's deployed model chosen
// among the candidates by validation. Writes RUN/metrics.json, RUN/predictions.csv,
// RUN/cv_folds.csv, RUN/model.pt, RUN/reachnet.ts.pt and RUN/run.json (docs/formats.md).
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "reachcast/model/config.h"
#include "reachcast/train/metrics.h"
#include "reachcast/train/protocol.h"
#include "reachcast/train/options.h"

namespace reachcast::train {

struct RunOptions {
  std::string dataset;
  // The commands (train, compare, calibrate, demo) default to kAuto (--model auto); a caller of
  // the library gets the network alone unless it asks (auto fits three more networks per
  // choice, on the validation folds; none in the paper protocol for seen people, whose choice
  // is made on its cross-validation folds' fits).
  ModelChoice model = ModelChoice::kNetwork;
  model::Preset preset = model::Preset::kCompact;
  model::ModalitySet modalities;  // all three: the fusion
  int folds = 10;                 // 0 or 1: no cross-validation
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
  // Where the run also writes its trees candidate as that peer's run folder (WriteBaselineRun;
  // a comparison's OUT/xgboost_<name>): the trees fitted once. Empty, or a run without trees
  // (--model network) or a single fold's job: nothing written.
  std::string trees_run;
  // Whom the model is for (RecipeFor, protocol.h): the network's starting recipe and the
  // folds its deployed model is chosen on. kAuto, the protocol's (new people when it leaves
  // one participant out).
  RecipeFor recipe_for = RecipeFor::kAuto;
  // Landmarks as displacements from the window's first row (ModelConfig::face_relative), in
  // any recipe (the new-people recipe has them already).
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
  // The epochs of each validation network the deployed model's choice fits (ModelChoice kAuto
  // and kBlend, on folds of whole participants): 0, the deployed fit's (train.epochs). Fewer
  // cost less and judge a less trained network: on reach-to-grasp half the epochs saved a
  // tenth of the run's time and lowered what it deployed (docs/model.md, "What the choice
  // costs"), so the default stays the full schedule.
  int validation_epochs = 0;
  Validation validation = Validation::kMotions;
  bool ValidationByParticipant() const { return validation == Validation::kParticipants; }
  TrainOptions train;
  // A run's (or comparison's) fits made in this many processes side by side, each fit on
  // train.threads threads (jobs.h): this process and jobs - 1 children of job_executable, a
  // reachcast-nn (which answers --fit-worker), before the runs, which then find every fit
  // done. 1, or no job_executable: every fit in this process.
  int jobs = 1;
  std::string job_executable;
  bool FitsInProcesses() const { return jobs > 1 && !job_executable.empty(); }
  // Where fit jobs left the trees they fitted (jobs.h): a fit reads its trees from there
  // instead of fitting them again. Empty: none.
  std::string fit_cache;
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
  std::vector<Metrics> folds;          // paper: CV folds; lopo: one per participant
  std::vector<int> fold_participants;  // lopo
  // paper: what each cross-validation fold deployed ("network", "trees", "trees of face",
  // "blend (network weight 0.2; trees of face)", ...): the choice of the other folds where the
  // final fit chose on the folds, else the final fit's.
  std::vector<std::string> fold_deployed;
  Metrics test;
  MeanSd cv_top1, cv_ovr, cv_macro_f1, cv_macro_precision, cv_macro_recall;
  // Every candidate fitted, and what was deployed: the final fit's choice (paper), or how
  // often each kind was chosen over the folds (lopo, "network 3, trees 5").
  std::vector<CandidateSummary> candidates;
  std::string deployed;
  std::string deployed_reason;
  double seconds = 0;
  // The trees candidate written as the tree baseline's run (RunOptions::trees_run): its summary.
  std::shared_ptr<const RunSummary> trees_run;
  std::string Report() const;
  // The candidates' scores and what was deployed, why (two lines; "" without candidates).
  std::string CandidatesReport() const;
  const CandidateSummary* Candidate(const std::string& name) const;
};

using LogFn = std::function<void(const std::string&)>;
// How far a run is, for a progress line: the fit being made, k of n as the run plans them (a
// network or a trees fit per fold, validation fold and final fit; a fusion's single-stream
// trees are part of its trees fit), what it is, and its latest epoch line.
struct RunProgress {
  size_t fit = 0, fits = 0;
  std::string what;    // "network fold 3/5", "trees final.val2"
  std::string detail;  // the fit's latest epoch line, or what the trees fit is doing
};
using ProgressFn = std::function<void(const RunProgress&)>;
// progress: called as each fit starts and at each epoch (from the run's thread).
RunSummary RunProtocol(const RunOptions& o, const std::string& out, const LogFn& log = {},
                       const ProgressFn& progress = {});
// One line for the start of a run: which candidates it compares, and how it chooses.
std::string CandidatesPlanLine(const RunOptions& o);
// The training options of the choice's validation fits (RunOptions::validation_epochs): the
// run's, with epochs validation_epochs (0: train.epochs) and min_epochs scaled by the same share.
TrainOptions ValidationTrainOptions(const RunOptions& o);

}  // namespace reachcast::train
