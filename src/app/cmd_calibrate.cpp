// The simulator's calibration against the paper, rerunnable by anyone: a simulated study at
// the paper's scale (the paper difficulty by default), its Table 1 and ANOVA, the onset
// detector's false starts, and every model on the paper's protocol (0.5 s windows from the
// annotated onsets, the test split and k-fold cross-validation on the rest) beside Table 3.
#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include "commands.h"
#include "reachcast/train/comparison.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/core/progress.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/io/annotations.h"
#include "reachcast/study/facts.h"
#include "reachcast/train/calibration.h"
#include "reachcast/train/run.h"
#include "sim_options.h"
#include "train_flags.h"

namespace reachcast::app {
namespace {

namespace fs = std::filesystem;

struct CalibrateFlags {
  SimFlags sim;
  train::RunOptions run;
  std::string out;
  double tolerance = 0.07;
  bool reuse = false;
  std::string models = "face,imu,depth,fusion";
};

// The study's recordings: simulated, or (with --reuse) the ones already there.
std::vector<Annotation> Study(const CalibrateFlags& f, const std::string& rec) {
  if (f.reuse && fs::exists(fs::path(rec) / "study.json")) {
    spdlog::info("reusing the study in {}", rec);
    return ReadAnnotations((fs::path(rec) / "annotations.csv").string());
  }
  const sim::SimSummary s = RunStudyWithProgress(f.sim.config, rec);
  std::printf("%s\n", s.BriefReport().c_str());
  return s.annotations;
}

void Dataset(const CalibrateFlags& f, const std::string& rec, const std::string& ds) {
  if (f.reuse && fs::exists(fs::path(ds) / "dataset.json")) {
    spdlog::info("reusing the dataset in {}", ds);
    return;
  }
  dataset::ExtractOptions eo;
  eo.recordings = rec;
  eo.threads = f.sim.config.threads;
  eo.features.window_s = 0.5;  // the paper's window, from the annotated onsets
  ExtractWithProgress(eo, ds);
}

// Table 1 of the study beside the paper's, as Markdown.
std::string Table1(const analysis::AnalysisResult& a) {
  std::string s = "| region | mean ours [paper] | SD ours [paper] | min ours [paper] | max ours [paper] |\n"
                  "|---|---|---|---|---|\n";
  char b[256];
  for (size_t i = 0; i < a.classes.size() && i < study::PaperTable1().size(); ++i) {
    const auto& d = a.table[i];
    const auto& p = study::PaperTable1()[i];
    std::snprintf(b, sizeof(b), "| %s | %.3f [%.2f] | %.3f [%.3f] | %.3f [%.3f] | %.3f [%.2f] |\n", a.classes[i].c_str(),
                  d.mean, p.mean, d.sd, p.sd, d.min, p.min, d.max, p.max);
    s += b;
  }
  std::snprintf(b, sizeof(b), "\nAll motions %.3f s [%.2f]. %s [paper: F(%d, %d) = %.2f].\n", a.all.mean,
                study::PaperAnova::kAllMean, a.AnovaLine().c_str(), study::PaperAnova::kDfBetween,
                study::PaperAnova::kDfWithin, study::PaperAnova::kF);
  return s + b;
}

// One cohort: its study, dataset and runs in OUT (study/, dataset/, runs/), its
// calibration.md and calibration.json; the calibration and its Markdown.
std::pair<train::Calibration, std::string> Cohort(const CalibrateFlags& f, const std::string& out,
                                                  const std::vector<std::string>& models,
                                                  std::chrono::steady_clock::time_point t0) {
  const std::string rec = (fs::path(out) / "study").string();
  const std::string ds = (fs::path(out) / "dataset").string();
  const std::string runs = (fs::path(out) / "runs").string();
  fs::create_directories(out);
  std::printf("reachcast calibrate: %d participants x %d sets, difficulty %s, seed %llu, into %s\n",
              f.sim.config.participants, f.sim.config.sets, sim::DifficultyToString(f.sim.config.difficulty()).c_str(),
              static_cast<unsigned long long>(f.sim.config.seed), out.c_str());
  const std::vector<Annotation> annotations = Study(f, rec);
  const analysis::AnalysisResult timing = analysis::AnalyzeDurations(annotations);
  const auto onsets = dataset::EvaluateOnsetDetector(rec, "", features::OnsetOptions{}, TopicMap{});
  Dataset(f, rec, ds);

  ProgressLine progress("training", 0, "");
  std::vector<model::ModalitySet> sets;
  for (const std::string& m : models) sets.push_back(train::CalibrationModalities(m));
  train::RunOptions ro = f.run;
  ro.dataset = ds;
  ro.train.threads = f.sim.config.threads;
  const auto rows = train::RunComparison(ro, sets, runs, TrainingLog(&progress));
  progress.Finish();
  const train::Calibration c = train::Calibrate(rows, f.tolerance, models);

  const std::string cv = f.run.folds >= 2 ? std::to_string(f.run.folds) + "-fold cross-validation on its training part"
                                           : "no cross-validation (judged on the test split alone)";
  char head[1024];
  std::snprintf(head, sizeof(head),
                "# Calibration of the simulated study against the paper\n\n"
                "`reachcast calibrate --out %s --participants %d --sets %d --seed %llu --difficulty %s --preset %s "
                "--folds %d --epochs %d%s%s%s%s%s`\n\n"
                "%zu motions; 0.5 s windows from the annotated onsets; the paper's split, %s. Took %.0f s.\n\n"
                "## Table 3 (per model)\n\n",
                out.c_str(), f.sim.config.participants, f.sim.config.sets,
                static_cast<unsigned long long>(f.sim.config.seed),
                sim::DifficultyToString(f.sim.config.difficulty()).c_str(), std::string(model::PresetName(f.run.preset)).c_str(), f.run.folds,
                f.run.train.epochs, f.run.recipe_search ? " --recipe-search" : "", f.run.face_relative ? " --face-relative" : "",
                f.run.face_per_frame ? " --face-per-frame" : "",
                f.run.depth_input_pool > 0 ? (" --depth-pool " + std::to_string(f.run.depth_input_pool)).c_str() : "",
                models.size() < study::PaperTable3().size() ? (" --models " + f.models).c_str() : "",
                annotations.size(), cv.c_str(),
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  char onset_line[256];
  std::snprintf(onset_line, sizeof(onset_line),
                "\n## Onset detector (IMU) against the annotations\n\n%zu of %zu found, %zu false starts, "
                "|error| median %.0f ms, 95th percentile %.0f ms.\n",
                onsets.matched, onsets.annotated, onsets.false_starts, onsets.median_abs_ms, onsets.p95_abs_ms);
  const std::string md =
      std::string(head) + c.Markdown() + "\n## Table 1 (reaching times, seconds)\n\n" + Table1(timing) + onset_line;
  WriteFileAtomic((fs::path(out) / "calibration.md").string(), md);
  WriteFileAtomic((fs::path(out) / "calibration.json").string(), c.Json());
  return {c, md};
}

}  // namespace

void AddCalibrateCommand(CLI::App& app) {
  auto f = std::make_shared<CalibrateFlags>();
  f->sim.depth_mode = "nfov_binned";  // the features crop and downsample either way; 4x smaller bags
  // The networks as `train` makes them by default (landmark positions, standardised per
  // landmark coordinate): the study's difficulty is judged with the models users get.
  // Relative landmarks were the calibration's recipe while positions were standardised per
  // axis and did not learn (docs/simulator.md); --face-relative still gives them.
  CLI::App* cmd = app.add_subcommand("calibrate", CommandDescription("calibrate"));
  cmd->add_option("--out", f->out, "output folder: study/, dataset/, runs/, calibration.md, calibration.json")
      ->required();
  AddSimFlags(cmd, &f->sim);
  AddPresetFlag(cmd, &f->run.preset);
  cmd->add_option("--folds", f->run.folds, "cross-validation folds on the training split (the paper: 10; 0: none)")
      ->capture_default_str();
  cmd->add_option("--seed-train", f->run.train.seed, "training seed")->capture_default_str();
  AddRecipeFlags(cmd, &f->run);
  cmd->add_option("--tolerance", f->tolerance, "how close each model's macro-F1 must come to the paper's")
      ->capture_default_str();
  cmd->add_flag("--reuse", f->reuse, "keep OUT/study and OUT/dataset when they are there (a rerun after training only)");
  cmd->add_option("--models", f->models,
                  "the models to train, a subset of face,imu,depth,fusion (the others are reported as not run; "
                  "the paper preset's depth and fusion take too long for 2 CPU cores)")
      ->capture_default_str();
  auto seeds = std::make_shared<std::string>();
  cmd->add_option("--seeds", *seeds,
                  "several cohorts, e.g. 1,2,3: one study per simulator seed (OUT/seed<N>/), and each model's mean and SD "
                  "over them beside Table 3 (a simulator change is judged on several cohorts, not one)");
  // The paper's networks are what the calibration matches: the network alone unless --model asks.
  f->run.model = train::ModelChoice::kNetwork;
  cmd->get_option("--model")->default_str(std::string(train::ModelChoiceName(f->run.model)));
  cmd->callback([f, seeds] {
    const auto t0 = std::chrono::steady_clock::now();
    ResolveSimFlags(&f->sim);
    const std::vector<std::string> models = train::ParseCalibrationModels(f->models, "command line", "--models");
    if (!(f->tolerance > 0 && f->tolerance < 1)) {
      throw InputError("command line", "--tolerance", std::to_string(f->tolerance), "must be between 0 and 1");
    }
    if (seeds->empty()) {
      const auto one = Cohort(*f, f->out, models, t0);
      std::printf("\n%s\nwrote %s/calibration.md and calibration.json\n", one.second.c_str(), f->out.c_str());
      return;
    }
    train::CohortCalibration all;
    std::stringstream list(*seeds);
    for (std::string v; std::getline(list, v, ',');) {
      try {
        size_t used = 0;
        const unsigned long long n = std::stoull(v, &used);
        if (used != v.size()) throw std::invalid_argument(v);
        all.seeds.push_back(n);
      } catch (const std::exception&) {
        throw InputError("command line", "--seeds", *seeds, "expected seeds separated by commas, e.g. 1,2,3");
      }
    }
    if (all.seeds.size() < 2) throw InputError("command line", "--seeds", *seeds, "give two seeds or more (one: --seed)");
    for (uint64_t seed : all.seeds) {
      CalibrateFlags one = *f;
      one.sim.config.seed = seed;
      const std::string dir = (fs::path(f->out) / ("seed" + std::to_string(seed))).string();
      all.cohorts.push_back(Cohort(one, dir, models, std::chrono::steady_clock::now()).first);
    }
    char head[512];
    std::snprintf(head, sizeof(head),
                  "# Calibration of the simulated study against the paper, over cohorts\n\n"
                  "`reachcast calibrate --out %s --seeds %s` (each cohort's own calibration.md in OUT/seed<N>/). "
                  "Took %.0f s.\n\n## Table 3 over cohorts\n\n",
                  f->out.c_str(), seeds->c_str(),
                  std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    const std::string md = std::string(head) + all.Markdown();
    WriteFileAtomic((fs::path(f->out) / "calibration.md").string(), md);
    WriteFileAtomic((fs::path(f->out) / "calibration.json").string(), all.Json());
    std::printf("\n%s\nwrote %s/calibration.md and calibration.json\n", md.c_str(), f->out.c_str());
  });
}

}  // namespace reachcast::app
