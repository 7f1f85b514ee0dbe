// `reachcast calibrate`: the calibration pipeline (pipelines/calibrate.h) with progress lines:
// a simulated study at the paper's scale, its Table 1 and ANOVA, the onset detector, and every
// model on the paper's protocol beside Table 3, for one cohort or one per simulator seed.
#include <cstdio>
#include <memory>
#include <sstream>

#include "commands.h"
#include "reachcast/train/seeds.h"
#include "reachcast/core/error.h"
#include "reachcast/core/progress.h"
#include "reachcast/pipelines/calibrate.h"
#include "reachcast/train/calibration.h"
#include "sim_options.h"
#include "train_flags.h"

namespace reachcast::app {
namespace {

struct CalibrateFlags {
  SimFlags sim;
  pipelines::CalibrationOptions options;
  std::string out;
  std::string models = "face,imu,depth,fusion";
  std::string seeds;
};

}  // namespace

void AddCalibrateCommand(CLI::App& app) {
  auto f = std::make_shared<CalibrateFlags>();
  pipelines::CalibrationOptions& o = f->options;
  f->sim.config = o.study;
  CLI::App* cmd = app.add_subcommand("calibrate", CommandDescription("calibrate"));
  cmd->add_option("--out", f->out, "output folder: study/, dataset/, runs/, calibration.md, calibration.json")
      ->required();
  AddSimFlags(cmd, &f->sim);
  AddPresetFlag(cmd, &o.run.preset);
  cmd->add_option("--folds", o.run.folds, "cross-validation folds on the training split (the paper: 10; 0: none)")
      ->capture_default_str();
  cmd->add_option("--seed-train", o.run.train.seed, "training seed")->capture_default_str();
  const train::ModelChoice paper_method = o.run.model;  // AddRecipeFlags sets the commands' default
  AddRecipeFlags(cmd, &o.run);
  o.run.model = paper_method;
  cmd->get_option("--model")->default_str(std::string(train::ModelChoiceName(o.run.model)));
  cmd->add_option("--tolerance", o.tolerance, "how close each model's macro-F1 must come to the paper's")
      ->capture_default_str();
  o.run.job_executable = FitWorkerProgram();
  cmd->add_option("--jobs", o.run.jobs,
                  "fits made in this many processes side by side (train/jobs.h), the threads shared among them")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_flag("--reuse", o.reuse, "keep OUT/study and OUT/dataset when they are there (a rerun after training only)");
  cmd->add_option("--models", f->models,
                  "the models to train, a subset of face,imu,depth,fusion (the others are reported as not run; "
                  "the paper preset's depth and fusion take too long for 2 CPU cores)")
      ->capture_default_str();
  cmd->add_option(
      "--seeds", f->seeds,
      "several cohorts, e.g. 1,2,3: one study per simulator seed (OUT/seed<N>/), and each model's mean and SD "
      "over them beside Table 3 (a simulator change is judged on several cohorts, not one)");
  cmd->callback([f] {
    ResolveSimFlags(&f->sim);
    pipelines::CalibrationOptions& o = f->options;
    o.study = f->sim.config;
    o.models = train::ParseCalibrationModels(f->models, "command line", "--models");
    o.Check("command line");
    ProgressLine progress("training", 0, "");
    pipelines::CalibrationHooks hooks;
    hooks.simulate = RunStudyWithProgress;
    hooks.extract = ExtractWithProgress;
    hooks.training_log = TrainingLog(&progress);
    hooks.note = [&progress](const std::string& line) {
      progress.Finish();
      std::printf("%s\n", line.c_str());
    };
    std::string md;
    if (f->seeds.empty()) {
      md = pipelines::CalibrateCohort(o, f->out, hooks).markdown;
    } else {
      const std::vector<uint64_t> seeds = train::ParseSeedList(f->seeds, "--seeds");
      md = pipelines::CalibrateCohorts(o, seeds, f->seeds, f->out, hooks).markdown;
    }
    progress.Finish();
    std::printf("\n%s\nwrote %s/calibration.md and calibration.json\n", md.c_str(), f->out.c_str());
  });
}

}  // namespace reachcast::app
