// `reachcast demo`, the main job on the simulated default: the demo pipeline (pipelines/demo.h)
// with progress lines, and a printout of what each step made.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "commands.h"
#include "reachcast/pipelines/demo.h"
#include "reachcast/train/comparison.h"
#include "reachcast/core/progress.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/analysis/report.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/io/recording.h"
#include "reachcast/study/facts.h"
#include "reachcast/train/run.h"
#include "sim_options.h"
#include "train_flags.h"

namespace reachcast::app {
namespace {

void PrintStreams(const std::string& bag) {
  const RecordingSummary s = SummarizeRecording(bag);
  std::printf("\nStreams in %s (%.1f MB, %.1f s)\n", std::filesystem::path(bag).filename().c_str(), s.file_bytes / 1e6,
              ToSeconds(s.end - s.begin));
  std::printf("%s", s.TopicTable().c_str());
}

// The motion analysis' lines: Table 1 and the ANOVA beside the paper's, Tukey's HSD.
void PrintAnalysis(const pipelines::DemoResult& r) {
  const analysis::AnalysisResult& ar = r.analysis;
  const std::string& an = r.paths.analysis;
  std::printf("\nMotion analysis (%s): Table 1 of this study, seconds\n%s%s\n", an.c_str(), ar.Table1Text().c_str(),
              ar.AnovaLine().c_str());
  std::printf("  [paper, over %d motions: F(%d, %d) = %.2f, p < .001; region means",
              study::PaperAnova::kDfWithin + study::PaperAnova::kDfBetween + 1, study::PaperAnova::kDfBetween,
              study::PaperAnova::kDfWithin, study::PaperAnova::kF);
  for (Region g : AllRegions()) {
    std::printf(" %s %.2f", std::string(RegionToString(g)).c_str(), study::PaperTable1()[RegionIndex(g)].mean);
  }
  std::printf(", all %.2f]\n", study::PaperAnova::kAllMean);
  int rejected = 0;
  for (const auto& p : ar.tukey.pairs) rejected += p.reject;
  std::printf("Tukey HSD: %d of %zu region pairs differ at p < 0.05\n", rejected, ar.tukey.pairs.size());
  std::printf("figures: %s/reaching_times.png, tukey_shelf.png, sad_all.png, sad_by_region.png\n", an.c_str());
}

// Each step's printout, as the step ends.
void PrintStep(pipelines::DemoStep step, const pipelines::DemoResult& r, int folds) {
  namespace fs = std::filesystem;
  const std::string& rec = r.paths.recordings;
  switch (step) {
    case pipelines::DemoStep::kSimulated: {
      std::map<int, int> per_region;
      for (const Annotation& a : r.study.annotations) ++per_region[RegionIndex(a.target)];
      std::printf("\nTrials per region:");
      for (Region g : AllRegions())
        std::printf(" %s %d", std::string(RegionToString(g)).c_str(), per_region[RegionIndex(g)]);
      std::printf("\n");
      if (!r.study.bags.empty()) PrintStreams((fs::path(rec) / r.study.bags.front().file).string());
      std::printf("\nWrote:\n");
      for (const auto& b : r.study.bags) {
        std::printf("  %s/%s  %.1f MB  %d trials  %.0f s\n", rec.c_str(), b.file.c_str(), b.bytes / 1e6, b.trials,
                    b.stream_seconds);
      }
      std::printf("  %s/annotations.csv  %zu motions\n  %s/study.json\n", rec.c_str(), r.study.annotations.size(),
                  rec.c_str());
      std::printf("\n%s\n", r.study.BriefReport().c_str());
      // Segmentation and features: the dataset cache, onsets from the annotations.
      std::printf(
          "\nExtracting the dataset (%.1f s windows after the annotated onset: the longest motion is %.2f s) into %s\n",
          r.extract.features.window_s, r.longest_motion_s, r.paths.dataset.c_str());
      return;
    }
    case pipelines::DemoStep::kExtracted:
      std::printf(
          "online onset detector (IMU) vs annotations: %zu/%zu found, %zu false starts, |error| median %.0f ms, "
          "p95 %.0f ms\n",
          r.onsets.matched, r.onsets.annotated, r.onsets.false_starts, r.onsets.median_abs_ms, r.onsets.p95_abs_ms);
      return;
    case pipelines::DemoStep::kAnalysed:
      PrintAnalysis(r);
      // Networks: the compact preset, each modality alone and fused, under the paper's
      // protocol (demo settings: fewer folds and epochs than the paper's 10-fold run, to stay
      // within minutes on 2 cores). Anytime models: trained on random prefixes, judged at 0.5 s.
      std::printf(
          "\nTraining the compact models (%d-fold CV on the training split, then the test split; anytime "
          "training, decisions at the paper's 0.5 s)\n",
          folds);
      return;
    case pipelines::DemoStep::kTrained:
      std::printf("\n%s\n%s", train::ComparisonTable(r.comparison).c_str(),
                  train::EarlyComparisonTable(r.comparison).c_str());
      for (const auto& row : r.comparison) {
        if (!row.baseline && row.modalities.Count() == 3) {
          std::printf("\nthe fusion model in full:\n%s", row.early.Table().c_str());
        }
      }
      return;
    case pipelines::DemoStep::kReported:
      std::printf(
          "\nruns in %s (each with its deployed model, reachnet.ts.pt: network, trees or blend; model.pt where a "
          "network)\n"
          "report: %s (%d figures, %d tables, self-contained)\n",
          r.paths.runs.c_str(), r.report.path.c_str(), r.report.figures, r.report.tables);
      return;
  }
}

}  // namespace

void AddDemoCommand(CLI::App& app) {
  auto flags = std::make_shared<SimFlags>();
  auto o = std::make_shared<pipelines::DemoOptions>();
  flags->config = o->study;
  CLI::App* cmd = app.add_subcommand("demo", CommandDescription("demo"));
  cmd->add_option("--out", o->out, "output folder")->capture_default_str();
  cmd->add_option("--folds", o->folds, "cross-validation folds on the training split")->capture_default_str();
  cmd->add_option("--epochs", o->epochs, "maximum training epochs per fit")->capture_default_str();
  AddSimFlags(cmd, flags.get());
  cmd->callback([flags, o] {
    const auto t_start = std::chrono::steady_clock::now();
    ResolveSimFlags(flags.get());
    o->study = flags->config;
    o->job_executable = FitWorkerProgram();
    std::printf("reachcast demo: a virtual study of %d participants x %d set(s), simulated into %s\n",
                o->study.participants, o->study.sets, pipelines::DemoPaths::In(o->out).recordings.c_str());
    ProgressLine progress("training", 0, "");  // on a terminal: the latest epoch, in place
    pipelines::DemoHooks hooks;
    hooks.simulate = RunStudyWithProgress;
    hooks.extract = ExtractWithProgress;
    hooks.training_log = TrainingLog(&progress);
    hooks.after = [&](pipelines::DemoStep step, const pipelines::DemoResult& r) {
      if (step == pipelines::DemoStep::kTrained) progress.Finish();
      PrintStep(step, r, o->folds);
    };
    pipelines::RunDemo(*o, hooks);
    std::printf("demo finished in %.0f s\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
  });
}

}  // namespace reachcast::app
