// The demo's steps (demo.h), in order, each from the step before: the pipeline `reachcast
// demo` prints, callable and tested without the command line.
#include "reachcast/pipelines/demo.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

namespace fs = std::filesystem;

namespace reachcast::pipelines {

sim::SimConfig DemoOptions::DefaultStudy() {
  sim::SimConfig c;
  c.participants = 4;
  c.sets = 1;
  c.depth_mode = sim::DepthMode::kNfovBinned;
  return c;
}

DemoPaths DemoPaths::In(const std::string& out) {
  const fs::path o(out);
  return {(o / "recordings").string(), (o / "dataset").string(), (o / "analysis").string(), (o / "runs").string(),
          (o / "report.html").string()};
}

dataset::ExtractOptions DemoExtractOptions(const std::string& recordings, double longest_motion_s, int threads) {
  dataset::ExtractOptions eo;
  eo.recordings = recordings;
  eo.threads = threads;
  eo.features.window_s = std::ceil((longest_motion_s + 0.1) * 10.0) / 10.0;
  return eo;
}

train::RunOptions DemoTrainingOptions(const std::string& dataset, int folds, int epochs, int threads,
                                      const std::string& job_executable) {
  train::RunOptions ro;
  ro.dataset = dataset;
  ro.folds = folds;
  ro.observe_s = 0.5;
  ro.train.anytime = true;
  ro.model = train::ModelChoice::kAuto;
  // Landmarks relative to the window's first row: the demo's anytime training on its small
  // study was measured with them (docs/simulator.md), not with positions standardised per
  // landmark coordinate (train's and calibrate's default since).
  ro.face_relative = true;
  ro.train.epochs = epochs;
  ro.train.min_epochs = std::min(20, epochs);
  // Each fit on one thread, as many side by side as the machine has cores (jobs.h): sooner
  // than one fit on every core, and the figures do not depend on the machine's core count.
  ro.train.threads = 1;
  ro.jobs = std::max(1, threads);
  ro.job_executable = job_executable;
  return ro;
}

DemoResult RunDemo(const DemoOptions& o, const DemoHooks& hooks) {
  DemoResult r;
  r.paths = DemoPaths::In(o.out);
  auto after = [&](DemoStep s) {
    if (hooks.after) hooks.after(s, r);
  };
  r.study = hooks.simulate ? hooks.simulate(o.study, r.paths.recordings) : sim::RunStudy(o.study, r.paths.recordings);
  for (const Annotation& a : r.study.annotations)
    r.longest_motion_s = std::max(r.longest_motion_s, a.DurationSeconds());
  r.extract = DemoExtractOptions(r.paths.recordings, r.longest_motion_s, o.study.threads);
  after(DemoStep::kSimulated);

  r.dataset =
      hooks.extract ? hooks.extract(r.extract, r.paths.dataset) : dataset::ExtractDataset(r.extract, r.paths.dataset);
  r.onsets = dataset::EvaluateOnsetDetector(r.paths.recordings, "", features::OnsetOptions{}, r.extract.topics);
  after(DemoStep::kExtracted);

  analysis::AnalyzeOptions ao;
  ao.recordings = r.paths.recordings;
  ao.sad_per_motion = false;
  r.analysis = analysis::RunAnalysis(ao, r.paths.analysis);
  after(DemoStep::kAnalysed);

  r.training = DemoTrainingOptions(r.paths.dataset, o.folds, o.epochs, o.study.threads, o.job_executable);
  const train::EarlyOptions early;
  r.comparison = train::RunComparison(r.training, train::PaperModels(), r.paths.runs, hooks.training_log, &early);
  after(DemoStep::kTrained);

  analysis::ReportOptions rep;
  rep.run = r.paths.runs;
  rep.analysis = r.paths.analysis;
  rep.title = "reachcast demo: a simulated study";
  r.report = analysis::WriteReport(rep, r.paths.report);
  after(DemoStep::kReported);
  return r;
}

}  // namespace reachcast::pipelines
