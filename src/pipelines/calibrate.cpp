// The calibration's steps (calibrate.h): a cohort's study, dataset, comparison and Markdown,
// and the loop over cohorts, callable and tested without the command line.
#include "reachcast/pipelines/calibrate.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/io/annotations.h"
#include "reachcast/study/facts.h"
#include "reachcast/train/comparison.h"

namespace fs = std::filesystem;

namespace reachcast::pipelines {

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void Note(const CalibrationHooks& h, const std::string& line) {
  if (h.note) h.note(line);
}

// The study's recordings: simulated, or (reuse) the ones already there.
std::vector<Annotation> Study(const CalibrationOptions& o, const std::string& rec, const CalibrationHooks& h) {
  if (o.reuse && fs::exists(fs::path(rec) / "study.json")) {
    Note(h, "reusing the study in " + rec);
    return ReadAnnotations((fs::path(rec) / "annotations.csv").string());
  }
  const sim::SimSummary s = h.simulate ? h.simulate(o.study, rec) : sim::RunStudy(o.study, rec);
  Note(h, s.BriefReport());
  return s.annotations;
}

void Dataset(const CalibrationOptions& o, const std::string& rec, const std::string& ds, const CalibrationHooks& h) {
  if (o.reuse && fs::exists(fs::path(ds) / "dataset.json")) {
    Note(h, "reusing the dataset in " + ds);
    return;
  }
  dataset::ExtractOptions eo;
  eo.recordings = rec;
  eo.threads = o.study.threads;
  eo.features.window_s = 0.5;  // the paper's window, from the annotated onsets
  if (h.extract) {
    h.extract(eo, ds);
  } else {
    dataset::ExtractDataset(eo, ds);
  }
}

std::string ModelsText(const std::vector<std::string>& models) {
  std::string s;
  for (const std::string& m : models) s += (s.empty() ? "" : ",") + m;
  return s;
}

// calibration.md's head: the command line that reproduces the cohort, what it holds, its time.
std::string CohortHead(const CalibrationOptions& o, const std::string& out, size_t motions, double seconds) {
  const train::RunOptions& r = o.run;
  const std::string cv = r.folds >= 2 ? std::to_string(r.folds) + "-fold cross-validation on its training part"
                                      : "no cross-validation (judged on the test split alone)";
  std::string flags;
  if (r.recipe_search) flags += " --recipe-search";
  if (r.recipe_for != train::RecipeFor::kAuto)
    flags += " --recipe-for " + std::string(train::RecipeForName(r.recipe_for));
  if (r.face_relative) flags += " --face-relative";
  if (r.face_per_frame) flags += " --face-per-frame";
  if (r.depth_input_pool > 0) flags += " --depth-pool " + std::to_string(r.depth_input_pool);
  if (o.models.size() < study::PaperTable3().size()) flags += " --models " + ModelsText(o.models);
  char head[1024];
  std::snprintf(head, sizeof(head),
                "# Calibration of the simulated study against the paper\n\n"
                "`reachcast calibrate --out %s --participants %d --sets %d --seed %llu --difficulty %s --preset %s "
                "--folds %d --epochs %d%s`\n\n"
                "%zu motions; 0.5 s windows from the annotated onsets; the paper's split, %s. Took %.0f s.\n\n"
                "## Table 3 (per model)\n\n",
                out.c_str(), o.study.participants, o.study.sets, static_cast<unsigned long long>(o.study.seed),
                sim::DifficultyToString(o.study.difficulty()).c_str(), std::string(model::PresetName(r.preset)).c_str(),
                r.folds, r.train.epochs, flags.c_str(), motions, cv.c_str(), seconds);
  return head;
}

std::string OnsetsMarkdown(const features::OnsetEvaluation& e) {
  char b[256];
  std::snprintf(b, sizeof(b),
                "\n## Onset detector (IMU) against the annotations\n\n%zu of %zu found, %zu false starts, "
                "|error| median %.0f ms, 95th percentile %.0f ms.\n",
                e.matched, e.annotated, e.false_starts, e.median_abs_ms, e.p95_abs_ms);
  return b;
}

}  // namespace

sim::SimConfig CalibrationOptions::DefaultStudy() {
  sim::SimConfig c;                            // the paper's 6 participants x 7 sets
  c.depth_mode = sim::DepthMode::kNfovBinned;  // the features crop and downsample either way; 4x smaller
  return c;
}

train::RunOptions CalibrationOptions::DefaultRun() {
  // The networks as `train` makes them by default (landmark positions, standardised per
  // landmark coordinate): the study's difficulty is judged with the models users get. The
  // paper's networks are what the calibration matches: the network alone unless asked.
  train::RunOptions r;
  r.model = train::ModelChoice::kNetwork;
  return r;
}

void CalibrationOptions::Check(const std::string& source) const {
  if (!(tolerance > 0 && tolerance < 1)) {
    throw InputError(source, "--tolerance", std::to_string(tolerance), "must be between 0 and 1");
  }
  train::ParseCalibrationModels(ModelsText(models), source, "--models");
}

std::string Table1Markdown(const analysis::AnalysisResult& a) {
  std::string s =
      "| region | mean ours [paper] | SD ours [paper] | min ours [paper] | max ours [paper] |\n"
      "|---|---|---|---|---|\n";
  char b[256];
  for (size_t i = 0; i < a.classes.size() && i < study::PaperTable1().size(); ++i) {
    const auto& d = a.table[i];
    const auto& p = study::PaperTable1()[i];
    std::snprintf(b, sizeof(b), "| %s | %.3f [%.2f] | %.3f [%.3f] | %.3f [%.3f] | %.3f [%.2f] |\n",
                  a.classes[i].c_str(), d.mean, p.mean, d.sd, p.sd, d.min, p.min, d.max, p.max);
    s += b;
  }
  std::snprintf(b, sizeof(b), "\nAll motions %.3f s [%.2f]. %s [paper: F(%d, %d) = %.2f].\n", a.all.mean,
                study::PaperAnova::kAllMean, a.AnovaLine().c_str(), study::PaperAnova::kDfBetween,
                study::PaperAnova::kDfWithin, study::PaperAnova::kF);
  return s + b;
}

CohortResult CalibrateCohort(const CalibrationOptions& o, const std::string& out, const CalibrationHooks& h) {
  o.Check();
  const auto t0 = Clock::now();
  const std::string rec = (fs::path(out) / "study").string();
  const std::string ds = (fs::path(out) / "dataset").string();
  const std::string runs = (fs::path(out) / "runs").string();
  fs::create_directories(out);
  char line[512];
  std::snprintf(line, sizeof(line), "reachcast calibrate: %d participants x %d sets, difficulty %s, seed %llu, into %s",
                o.study.participants, o.study.sets, sim::DifficultyToString(o.study.difficulty()).c_str(),
                static_cast<unsigned long long>(o.study.seed), out.c_str());
  Note(h, line);
  const std::vector<Annotation> annotations = Study(o, rec, h);
  const analysis::AnalysisResult timing = analysis::AnalyzeDurations(annotations);
  const auto onsets = dataset::EvaluateOnsetDetector(rec, "", features::OnsetOptions{}, TopicMap{});
  Dataset(o, rec, ds, h);

  std::vector<model::ModalitySet> sets;
  for (const std::string& m : o.models) sets.push_back(train::CalibrationModalities(m));
  train::RunOptions ro = o.run;
  ro.dataset = ds;
  // With fit jobs (--jobs), the threads shared among the processes.
  ro.train.threads = std::max(1, o.study.threads / std::max(1, ro.jobs));
  const auto rows = train::RunComparison(ro, sets, runs, h.training_log);
  CohortResult r;
  r.calibration = train::Calibrate(rows, o.tolerance, o.models);
  r.markdown = CohortHead(o, out, annotations.size(), SecondsSince(t0)) + r.calibration.Markdown() +
               "\n## Table 1 (reaching times, seconds)\n\n" + Table1Markdown(timing) + OnsetsMarkdown(onsets);
  WriteFileAtomic((fs::path(out) / "calibration.md").string(), r.markdown);
  WriteFileAtomic((fs::path(out) / "calibration.json").string(), r.calibration.Json());
  return r;
}

CohortsResult CalibrateCohorts(const CalibrationOptions& o, const std::vector<uint64_t>& seeds,
                               const std::string& seeds_text, const std::string& out, const CalibrationHooks& h) {
  if (seeds.size() < 2) throw InputError("calibrate", "--seeds", seeds_text, "give two seeds or more (one: --seed)");
  o.Check();
  const auto t0 = Clock::now();
  CohortsResult r;
  r.cohorts.seeds = seeds;
  for (uint64_t seed : seeds) {
    CalibrationOptions one = o;
    one.study.seed = seed;
    r.cohorts.cohorts.push_back(
        CalibrateCohort(one, (fs::path(out) / ("seed" + std::to_string(seed))).string(), h).calibration);
  }
  char head[512];
  std::snprintf(head, sizeof(head),
                "# Calibration of the simulated study against the paper, over cohorts\n\n"
                "`reachcast calibrate --out %s --seeds %s` (each cohort's own calibration.md in OUT/seed<N>/). "
                "Took %.0f s.\n\n## Table 3 over cohorts\n\n",
                out.c_str(), seeds_text.c_str(), SecondsSince(t0));
  r.markdown = std::string(head) + r.cohorts.Markdown();
  WriteFileAtomic((fs::path(out) / "calibration.md").string(), r.markdown);
  WriteFileAtomic((fs::path(out) / "calibration.json").string(), r.cohorts.Json());
  return r;
}

}  // namespace reachcast::pipelines
