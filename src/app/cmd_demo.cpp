// The main job on the simulated default: a small virtual study, and what it holds.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "commands.h"
#include "reachcast/train/comparison.h"
#include "reachcast/core/progress.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/analysis/report.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/io/bag.h"
#include "reachcast/study/facts.h"
#include "reachcast/train/run.h"
#include "sim_options.h"
#include "train_flags.h"

namespace reachcast::app {
namespace {

void PrintStreams(const std::string& bag) {
  const BagSummary s = SummarizeBag(bag);
  std::printf("\nStreams in %s (%.1f MB, %.1f s)\n", std::filesystem::path(bag).filename().c_str(), s.file_bytes / 1e6,
              ToSeconds(s.end - s.begin));
  std::printf("%s", s.TopicTable().c_str());
}

}  // namespace

void AddDemoCommand(CLI::App& app) {
  auto flags = std::make_shared<SimFlags>();
  auto out = std::make_shared<std::string>("reachcast_demo");
  auto folds = std::make_shared<int>(5);
  auto epochs = std::make_shared<int>(25);
  flags->config.participants = 4;
  flags->config.sets = 1;
  flags->depth_mode = "nfov_binned";
  CLI::App* cmd = app.add_subcommand("demo", CommandDescription("demo"));
  cmd->add_option("--out", *out, "output folder")->capture_default_str();
  cmd->add_option("--folds", *folds, "cross-validation folds on the training split")->capture_default_str();
  cmd->add_option("--epochs", *epochs, "maximum training epochs per fit")->capture_default_str();
  AddSimFlags(cmd, flags.get());
  cmd->callback([flags, out, folds, epochs] {
    const auto t_start = std::chrono::steady_clock::now();
    ResolveSimFlags(flags.get());
    namespace fs = std::filesystem;
    const std::string rec = (fs::path(*out) / "recordings").string();
    std::printf("reachcast demo: a virtual study of %d participants x %d set(s), simulated into %s\n",
                flags->config.participants, flags->config.sets, rec.c_str());
    const sim::SimSummary s = RunStudyWithProgress(flags->config, rec);
    std::map<int, int> per_region;
    for (const Annotation& a : s.annotations) ++per_region[RegionIndex(a.target)];
    std::printf("\nTrials per region:");
    for (Region r : AllRegions()) std::printf(" %s %d", std::string(RegionToString(r)).c_str(), per_region[RegionIndex(r)]);
    std::printf("\n");
    if (!s.bags.empty()) PrintStreams((fs::path(rec) / s.bags.front().file).string());
    std::printf("\nWrote:\n");
    for (const auto& b : s.bags) {
      std::printf("  %s/%s  %.1f MB  %d trials  %.0f s\n", rec.c_str(), b.file.c_str(), b.bytes / 1e6, b.trials,
                  b.stream_seconds);
    }
    std::printf("  %s/annotations.csv  %zu motions\n  %s/study.json\n", rec.c_str(), s.annotations.size(), rec.c_str());
    std::printf("\n%s\n", s.BriefReport().c_str());

    // Segmentation and features: the dataset cache, onsets from the annotations. The
    // windows run past the longest motion, so that one dataset serves the paper's 0.5 s
    // window (its first rows), anytime training and the early-prediction curves.
    const std::string ds = (fs::path(*out) / "dataset").string();
    dataset::ExtractOptions eo;
    eo.recordings = rec;
    eo.threads = flags->config.threads;
    double longest = 0;
    for (const Annotation& a : s.annotations) longest = std::max(longest, a.DurationSeconds());
    eo.features.window_s = std::ceil((longest + 0.1) * 10.0) / 10.0;
    std::printf("\nExtracting the dataset (%.1f s windows after the annotated onset: the longest motion is %.2f s) into %s\n",
                eo.features.window_s, longest, ds.c_str());
    ExtractWithProgress(eo, ds);
    const auto onsets = dataset::EvaluateOnsetDetector(rec, "", features::OnsetOptions{}, eo.topics);
    std::printf("online onset detector (IMU) vs annotations: %zu/%zu found, %zu false starts, |error| median %.0f ms, "
                "p95 %.0f ms\n",
                onsets.matched, onsets.annotated, onsets.false_starts, onsets.median_abs_ms, onsets.p95_abs_ms);

    // Motion analysis.
    const std::string an = (fs::path(*out) / "analysis").string();
    analysis::AnalyzeOptions ao;
    ao.recordings = rec;
    ao.sad_per_motion = false;
    const auto ar = analysis::RunAnalysis(ao, an);
    std::printf("\nMotion analysis (%s): Table 1 of this study, seconds\n%s%s\n", an.c_str(), ar.Table1Text().c_str(),
                ar.AnovaLine().c_str());
    std::printf("  [paper, over %d motions: F(%d, %d) = %.2f, p < .001; region means",
                study::PaperAnova::kDfWithin + study::PaperAnova::kDfBetween + 1, study::PaperAnova::kDfBetween,
                study::PaperAnova::kDfWithin, study::PaperAnova::kF);
    for (Region r : AllRegions()) {
      std::printf(" %s %.2f", std::string(RegionToString(r)).c_str(), study::PaperTable1()[RegionIndex(r)].mean);
    }
    std::printf(", all %.2f]\n", study::PaperAnova::kAllMean);
    int rejected = 0;
    for (const auto& p : ar.tukey.pairs) rejected += p.reject;
    std::printf("Tukey HSD: %d of %zu region pairs differ at p < 0.05\n", rejected, ar.tukey.pairs.size());
    std::printf("figures: %s/reaching_times.png, tukey_shelf.png, sad_all.png, sad_by_region.png\n", an.c_str());

    // Networks: the compact preset, each modality alone and fused, under the paper's protocol
    // (demo settings: fewer folds and epochs than the paper's 10-fold run, to stay within
    // minutes on 2 cores). Anytime models: trained on random prefixes, judged at 0.5 s.
    std::printf("\nTraining the compact models (%d-fold CV on the training split, then the test split; anytime "
                "training, decisions at the paper's 0.5 s)\n",
                *folds);
    train::RunOptions ro;
    ro.dataset = ds;
    ro.folds = *folds;
    ro.observe_s = 0.5;
    ro.train.anytime = true;
    // Each modality set deploys what validation on folds of whole participants supports: the
    // network, the gradient-boosted trees or their blend (train --model auto).
    ro.model = train::ModelChoice::kAuto;
    // Landmarks relative to the window's first row: the demo's anytime training on its small
    // study was measured with them (docs/simulator.md), not with positions standardised per
    // landmark coordinate (train's and calibrate's default since).
    ro.face_relative = true;
    ro.train.epochs = *epochs;
    ro.train.min_epochs = std::min(20, *epochs);
    ro.train.threads = flags->config.threads;
    const train::EarlyOptions early;
    const std::string runs = (fs::path(*out) / "runs").string();
    ProgressLine progress("training", 0, "");  // on a terminal: the latest epoch, in place
    const auto rows =
        train::RunComparison(ro, train::PaperModels(), runs, TrainingLog(&progress), &early);
    progress.Finish();
    std::printf("\n%s\n%s", train::ComparisonTable(rows).c_str(), train::EarlyComparisonTable(rows).c_str());
    for (const auto& r : rows) {
      if (r.name == "face+imu+depth") std::printf("\nthe fusion model in full:\n%s", r.early.Table().c_str());
    }
    analysis::ReportOptions rep;
    rep.run = runs;
    rep.analysis = an;
    rep.title = "reachcast demo: a simulated study";
    const auto rs = analysis::WriteReport(rep, (fs::path(*out) / "report.html").string());
    std::printf("\nruns in %s (each with its deployed model, reachnet.ts.pt: network, trees or blend; model.pt where a network)\n"
                "report: %s (%d figures, %d tables, self-contained)\n",
                runs.c_str(), rs.path.c_str(), rs.figures, rs.tables);
    std::printf("demo finished in %.0f s\n",
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count());
  });
}

}  // namespace reachcast::app
