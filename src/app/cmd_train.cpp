// `reachcast train`, `compare`, `baseline`, `evaluate` and `early`, and the flags every training
// command shares (train_flags.h): the preset, modalities, protocol, window and recipe as their types.
#include <cstdlib>
#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>
#include <sstream>

#include "enum_flag.h"
#include "commands.h"
#include "train_flags.h"
#include "reachcast/train/run_artefacts.h"
#include "reachcast/train/comparison.h"
#include "reachcast/core/install_paths.h"
#include "reachcast/core/progress.h"
#include "reachcast/train/baseline.h"
#include "reachcast/train/early.h"
#include "reachcast/train/run.h"
#include "reachcast/train/seeds.h"

namespace reachcast::app {

namespace {
// A flag whose text one of the Parse* functions turns into its type: a bad value is their
// InputError, naming the flag.
template <typename T>
CLI::Option* AddParsedFlag(CLI::App* cmd, const std::string& flag, T* value,
                           T (*parse)(const std::string&, const std::string&, const std::string&),
                           const std::string& help) {
  return cmd->add_option_function<std::string>(
      flag, [value, parse, flag](const std::string& v) { *value = parse(v, "command line", flag); }, help);
}
}  // namespace

CLI::Option* AddPresetFlag(CLI::App* cmd, model::Preset* p) {
  return AddEnumFlag(cmd, "--preset", p, ChoicesOf(model::kPresetNames), "paper or compact");
}

CLI::Option* AddModalitiesFlag(CLI::App* cmd, model::ModalitySet* m, const std::string& help) {
  return AddParsedFlag(cmd, "--modalities", m, model::ParseModalities, help)->default_str(m->Text());
}

CLI::Option* AddProtocolFlag(CLI::App* cmd, train::Protocol* p) {
  return AddEnumFlag(cmd, "--protocol", p, ChoicesOf(train::kProtocolNames),
                     "paper (test split + k-fold CV) or lopo (leave one participant out)");
}

std::string FitWorkerProgram() { return RunningExecutable(); }

void AddThreadFlags(CLI::App* cmd, train::RunOptions* o) {
  o->job_executable = FitWorkerProgram();
  o->train.threads = DefaultThreads();
  cmd->add_option("--threads", o->train.threads, "LibTorch threads per fit (default: this machine's cores)")
      ->capture_default_str();
  cmd->add_option("--jobs", o->jobs,
                  "fits made in this many processes side by side, each on --threads threads: on two cores --jobs 2 "
                  "--threads 1 finishes sooner than one process on both (the results are the same for any --jobs)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
}

void AddWindowFlags(CLI::App* cmd, train::RunOptions* o) {
  cmd->add_option("--observe", o->observe_s,
                  "seconds after onset the decision sees (0: the dataset's whole window; the paper: 0.5)")
      ->capture_default_str();
  cmd->add_flag("--anytime", o->train.anytime,
                "train on random prefixes of the stored window (one model for every observed time; early prediction)");
}

train::LogFn TrainingLog(ProgressLine* progress, bool debug_epochs) {
  return [progress, debug_epochs](const std::string& line) {
    if (line.rfind("model ", 0) == 0) {
      progress->Finish();
      spdlog::info("{}", line);
      return;
    }
    if (debug_epochs) spdlog::debug("{}", line);
    progress->Update(0, line);
  };
}

// The training recipe's options, the same for train and compare (docs/model.md).
void AddRecipeFlags(CLI::App* cmd, train::RunOptions* o) {
  o->model = train::ModelChoice::kAuto;  // the commands' default
  AddEnumFlag(cmd, "--model", &o->model, ChoicesOf(train::kModelChoiceNames),
              "what to deploy: auto (the network, the gradient-boosted trees or their blend, chosen by validation: "
              "on folds of whole participants for new people, on the cross-validation folds for the people trained "
              "on), network, trees or blend");
  cmd->add_option("--epochs", o->train.epochs, "maximum epochs")->capture_default_str();
  cmd->add_option("--batch-size", o->train.batch_size, "motions per step")->capture_default_str();
  cmd->add_option("--lr", o->train.learning_rate, "Adam learning rate (0: the preset's)")->capture_default_str();
  cmd->add_flag("--cosine", o->train.cosine_schedule, "cosine annealing of the learning rate to 0 at --epochs");
  cmd->add_option("--min-epochs", o->train.min_epochs, "epochs before early stopping may stop")->capture_default_str();
  cmd->add_option("--validation-epochs", o->validation_epochs,
                  "epochs of each validation network the deployed model's choice fits (0: those of --epochs)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--patience", o->train.patience, "early stopping: epochs without a better validation macro-F1")
      ->capture_default_str();
  cmd->add_option("--modality-dropout", o->train.modality_dropout,
                  "fusion: probability of dropping each branch per training sample")
      ->capture_default_str();
  AddEnumFlag(cmd, "--recipe-for", &o->recipe_for, ChoicesOf(train::kRecipeForNames),
              "whom the model is for: new-people (a face's landmarks as displacements from the window's first row, a "
              "third of the learning rate, cosine-annealed; the deployed model chosen on folds of whole "
              "participants), seen-people (positions, the preset's rate; with --protocol paper chosen on its "
              "cross-validation folds), or auto: new-people when --protocol lopo, else seen-people");
  cmd->add_flag("--face-relative", o->face_relative, "landmarks as displacements from the window's first row");
  cmd->add_flag("--face-per-frame", o->face_per_frame,
                "each frame's landmarks centred on their mean and divided by their RMS distance from it");
  cmd->add_option("--depth-pool", o->depth_input_pool,
                  "the depth branch's input average pooling, 1..16 (0: the preset's: compact 4, paper 1)")
      ->capture_default_str();
  cmd->add_flag("--augment", o->train.augment,
                "augment training windows (speed +-10 %, onset +-30 ms, excursions +-10 %, noise 0.05 SD)");
  AddEnumFlag(cmd, "--validation", &o->validation, ChoicesOf(train::kValidationNames),
              "inner validation part: motions (default), participants (whole people), or participant-folds "
              "(the recipe search scores each recipe on 3 inner folds of whole people)");
  cmd->add_flag(
      "--recipe-search", o->recipe_search,
      "choose the schedule, face-relative or face-per-frame, augmentation and fusion modality dropout per fit "
      "on its inner validation part");
  AddParsedFlag(cmd, "--device", &o->train.device, train::ParseDevice,
                "where the networks train: cpu, or cuda / cuda:N with a CUDA build of LibTorch (Debian's is CPU only)")
      ->default_str(o->train.device);
}

void AddTrainCommand(CLI::App& app) {
  auto o = std::make_shared<train::RunOptions>();
  auto out = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("train", CommandDescription("train"));
  cmd->add_option("--dataset", o->dataset, "dataset folder (reachcast extract or import)")->required();
  cmd->add_option("--out", *out, "run folder")->required();
  AddPresetFlag(cmd, &o->preset);
  AddModalitiesFlag(cmd, &o->modalities, "face,imu,depth or a subset (a unimodal baseline)");
  AddProtocolFlag(cmd, &o->protocol);
  cmd->add_option("--folds", o->folds, "cross-validation folds on the training split (0: none)")->capture_default_str();
  cmd->add_option("--seed", o->train.seed, "seed (deterministic on CPU)")->capture_default_str();
  auto seeds = std::make_shared<std::string>();
  cmd->add_option("--seeds", *seeds,
                  "several seeds, e.g. 1,2,3: the run once per seed (OUT/seed<N>/) and each model's mean and SD over "
                  "them (OUT/seeds.csv, seeds.json)");
  AddRecipeFlags(cmd, o.get());
  AddThreadFlags(cmd, o.get());
  AddWindowFlags(cmd, o.get());
  cmd->add_option("--only-fold", o->only_fold, "fit this cross-validation fold alone (an independent job; 1-based)");
  auto& d = o->train.distributed;
  CLI::Option* world = cmd->add_option("--world-size", d.world_size,
                                       "data-parallel processes (Gloo all-reduce of gradients); without --world-size, "
                                       "--rank and --master: torchrun's or SLURM's environment (env://), if set")
                           ->capture_default_str();
  CLI::Option* rank = cmd->add_option("--rank", d.rank, "this process's rank, 0..world-size-1")->capture_default_str();
  CLI::Option* master =
      cmd->add_option("--master", d.master, "host:port of rank 0's rendezvous store")->capture_default_str();
  cmd->add_option("--dist-timeout", d.timeout_s, "seconds to wait for the other ranks")->capture_default_str();
  cmd->callback([o, out, seeds, world, rank, master] {
    // Started by torchrun or srun: the ranks from the launcher's environment (flags win).
    std::string launcher;
    if (world->count() + rank->count() + master->count() == 0 &&
        train::FromLauncherEnvironment([](const char* n) { return std::getenv(n); }, &o->train.distributed,
                                       &launcher)) {
      spdlog::info("distributed: rank {} of {}, rendezvous at {} (from {})", o->train.distributed.rank,
                   o->train.distributed.world_size, o->train.distributed.master, launcher);
    }
    // Ranks other than 0 hold the same model; they write beside rank 0's folder, never into it.
    const std::string dir =
        o->train.distributed.rank > 0 ? *out + "_rank" + std::to_string(o->train.distributed.rank) : *out;
    if (!seeds->empty()) {
      const auto r = train::RunSeeds(*o, train::ParseSeedList(*seeds, "--seeds"), dir,
                                     [](const std::string& line) { spdlog::info("{}", line); });
      std::printf("%swrote %s/seeds.csv and seeds.json, and a run folder per seed (seed<N>/)\n", r.Table().c_str(),
                  dir.c_str());
      return;
    }
    // A progress line (a bar on a terminal, a line every 30 s in a log): the fit, k of n, its
    // latest epoch, the time used and left. Epoch lines go to it (and the debug log); the rest
    // to the log as before.
    auto progress = std::make_shared<std::unique_ptr<ProgressLine>>();
    const auto s = train::RunProtocol(
        *o, dir,
        [progress](const std::string& line) {
          if (line.find(" epoch ") != std::string::npos && *progress) {
            spdlog::debug("{}", line);
            return;
          }
          if (*progress) (*progress)->Finish();  // the log line below the progress line, not through it
          spdlog::info("{}", line);
        },
        [progress](const train::RunProgress& r) {
          if (!*progress) *progress = std::make_unique<ProgressLine>("train", r.fits, "fits");
          std::string detail = r.what;
          // "fold 3/5 epoch 12: loss ..." -> "epoch 12: loss ..." beside the fit's name.
          const size_t at = r.detail.find("epoch ");
          detail += ": " + (at == std::string::npos ? r.detail : r.detail.substr(at));
          (*progress)->Update(r.fit > 0 ? r.fit - 1 : 0, detail);
        });
    if (*progress) (*progress)->Finish();
    if (o->only_fold > 0) {
      std::printf("fold %d: %s\nwrote its checkpoint into %s; run without --only-fold to complete the protocol\n",
                  o->only_fold, s.Report().c_str(), dir.c_str());
      return;
    }
    std::printf("%s\nwrote %s/metrics.json and %s (%.0f s)\n", s.Report().c_str(), dir.c_str(),
                s.protocol == train::Protocol::kLopo ? "lopo.csv"
                                                     : "predictions.csv, cv_folds.csv, confusion.png, reachnet.ts.pt",
                s.seconds);
  });
}

void AddBaselineCommand(CLI::App& app) {
  auto o = std::make_shared<train::BaselineOptions>();
  auto out = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("baseline", CommandDescription("baseline"));
  cmd->add_option("--dataset", o->dataset, "dataset folder (reachcast extract or import)")->required();
  cmd->add_option("--out", *out, "output folder")->required();
  AddModalitiesFlag(cmd, &o->modalities, "face,imu,depth or a subset");
  AddProtocolFlag(cmd, &o->protocol);
  cmd->add_option("--folds", o->folds, "cross-validation folds on the training split (0: none)")->capture_default_str();
  cmd->add_option("--observe", o->observe_s, "seconds after onset the trees see (0: the dataset's whole window)")
      ->capture_default_str();
  cmd->add_flag("--face-per-frame", o->face_per_frame,
                "each frame's landmarks centred on their mean and divided by their RMS distance from it");
  cmd->add_option("--rounds", o->rounds, "boosting rounds")->capture_default_str();
  cmd->add_option("--max-depth", o->max_depth, "tree depth")->capture_default_str();
  cmd->add_option("--forest", o->forest,
                  "a random forest of this many trees per class instead of boosting (XGBoost's random-forest mode; "
                  "0: boosting)")
      ->capture_default_str();
  cmd->add_option("--eta", o->eta, "learning rate")->capture_default_str();
  cmd->add_option("--seed", o->seed, "seed (the same folds as train with this seed)")->capture_default_str();
  o->threads = DefaultThreads();
  cmd->add_option("--threads", o->threads, "XGBoost threads (default: this machine's cores)")->capture_default_str();
  cmd->callback([o, out] {
    const auto s = train::RunBaseline(*o, *out, [](const std::string& line) { spdlog::info("{}", line); });
    std::printf("%s\nwrote %s/metrics.json and %s (%.0f s)\n", s.Report().c_str(), out->c_str(),
                s.protocol == train::Protocol::kLopo ? "lopo.csv" : "predictions.csv, cv_folds.csv, confusion.png",
                s.seconds);
  });
}

void AddEvaluateCommand(CLI::App& app) {
  auto run = std::make_shared<std::string>();
  auto ds = std::make_shared<std::string>();
  auto split = std::make_shared<std::string>("test");
  auto out = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("evaluate", CommandDescription("evaluate"));
  cmd->add_option("--run", *run, "run folder (reachcast train)")->required();
  cmd->add_option("--dataset", *ds, "dataset (default: the one the run was trained on)");
  cmd->add_option("--split", *split, "test, train or all")->capture_default_str();
  cmd->add_option("--out", *out, "output folder (default: RUN/eval_SPLIT)");
  cmd->callback([run, ds, split, out] {
    const std::string dir = out->empty() ? *run + "/eval_" + *split : *out;
    const auto m = train::EvaluateRun(*run, *ds, *split, dir);
    std::printf("%d motions: top-1 %.3f, one-vs-rest (paper's) %.3f, macro-F1 %.3f, precision %.3f, recall %.3f\n", m.n,
                m.top1, m.ovr_accuracy, m.macro_f1, m.macro_precision, m.macro_recall);
    if (m.column_accuracy >= 0) std::printf("column %.3f, row %.3f\n", m.column_accuracy, m.row_accuracy);
    std::printf("wrote %s/predictions.csv, metrics.json, confusion.png\n", dir.c_str());
  });
}

}  // namespace reachcast::app

namespace reachcast::app {

void AddCompareCommand(CLI::App& app) {
  auto o = std::make_shared<train::RunOptions>();
  auto out = std::make_shared<std::string>();
  auto models = std::make_shared<std::string>("face;imu;depth;face,imu,depth");
  o->folds = 10;
  CLI::App* cmd = app.add_subcommand("compare", CommandDescription("compare"));
  cmd->add_option("--dataset", o->dataset, "dataset folder")->required();
  cmd->add_option("--out", *out, "output folder (one run folder per model + comparison.csv)")->required();
  cmd->add_option("--models", *models, "modality sets separated by ';'")->capture_default_str();
  AddPresetFlag(cmd, &o->preset);
  cmd->add_option("--folds", o->folds, "cross-validation folds on the training split")->capture_default_str();
  cmd->add_option("--seed", o->train.seed, "seed")->capture_default_str();
  AddRecipeFlags(cmd, o.get());
  AddThreadFlags(cmd, o.get());
  AddWindowFlags(cmd, o.get());
  auto early = std::make_shared<bool>(false);
  cmd->add_flag("--early", *early, "also each model's early-prediction curves on the test split");
  auto no_baseline = std::make_shared<bool>(false);
  cmd->add_flag("--no-baseline", *no_baseline, "leave out the gradient-boosted trees beside each network");
  AddProtocolFlag(cmd, &o->protocol);
  cmd->callback([o, out, models, early, no_baseline] {
    o->with_baseline = !*no_baseline;
    std::vector<model::ModalitySet> sets;
    std::stringstream list(*models);
    for (std::string m; std::getline(list, m, ';');)
      sets.push_back(model::ParseModalities(m, "command line", "--models"));
    const train::EarlyOptions eo;
    // One line per model; the epochs at debug level, and on a terminal as a progress line.
    ProgressLine progress("compare", 0, "");
    const auto rows = train::RunComparison(*o, sets, *out, TrainingLog(&progress, true), *early ? &eo : nullptr);
    progress.Finish();
    std::printf("%s%swrote %s/comparison.csv\n", train::ComparisonTable(rows).c_str(),
                train::EarlyComparisonTable(rows).c_str(), out->c_str());
  });
}

}  // namespace reachcast::app

namespace reachcast::app {

void AddEarlyCommand(CLI::App& app) {
  auto run = std::make_shared<std::string>();
  auto ds = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto o = std::make_shared<train::EarlyOptions>();
  CLI::App* cmd = app.add_subcommand("early", CommandDescription("early"));
  cmd->add_option("--run", *run, "run folder (reachcast train)")->required();
  cmd->add_option("--dataset", *ds, "dataset with windows as long as the motions (default: the run's)");
  cmd->add_option("--out", *out, "output folder (default: RUN/early)");
  cmd->add_option("--step", o->step_s, "time axis step, seconds")->capture_default_str();
  cmd->callback([run, ds, out, o] {
    const std::string dir = out->empty() ? *run + "/early" : *out;
    const auto r = train::EarlyRun(*run, *ds, dir, *o);
    std::printf("%swrote %s/early_time.csv, early_fraction.csv, early_stopping.csv, early.json, early.png\n",
                r.Table().c_str(), dir.c_str());
  });
}

}  // namespace reachcast::app
