// The simulator's flags, shared by `simulate`, `demo` and `calibrate` (sim_options.h), and the
// progress lines of a simulation and an extraction.
#include "enum_flag.h"
#include "sim_options.h"

#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>

#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/core/progress.h"
#include "reachcast/io/topic_map.h"

namespace reachcast::app {

void AddSimFlags(CLI::App* cmd, SimFlags* f) {
  sim::SimConfig& c = f->config;
  cmd->add_option("--participants", c.participants, "virtual participants")->capture_default_str();
  cmd->add_option("--sets", c.sets, "sets of 36 trials per participant")->capture_default_str();
  cmd->add_option("--seed", c.seed, "seed: the same seed gives the same bytes")->capture_default_str();
  AddEnumFlag(cmd, "--depth-mode", &c.depth_mode, ChoicesOf(sim::kDepthModeNames),
              "nfov_unbinned (640x576, the paper's) or nfov_binned (320x288, 4x smaller)");
  AddEnumFlag(cmd, "--depth-recording", &c.depth_recording, ChoicesOf(sim::kDepthRecordingNames),
              "trials (depth only from before the cue to after the motion) or continuous");
  AddEnumFlag(cmd, "--compression", &c.compression, CompressionChoices(),
              "chunk compression: lz4 or none (zstd too with --format mcap)");
  AddEnumFlag(cmd, "--format", &c.format, FormatChoices(),
              "ros1 (one .bag per set) or mcap (one rosbag2 folder per set, as ROS 2 records)");
  AddEnumFlag(cmd, "--difficulty", &f->difficulty, ChoicesOf(sim::kDifficultyNames),
              "paper (people and sensors vary as in a real study, docs/simulator.md) or easy (the tidy study)");
  c.threads = DefaultThreads(8);
  cmd->add_option("--threads", c.threads,
                  "bags simulated in parallel; the networks' and trees' threads in demo and "
                  "calibrate (default: this machine's cores, at most 8)")
      ->capture_default_str();
  cmd->add_option("--mediapipe-dir", c.mediapipe_dir,
                  "folder of the @mediapipe/face_mesh npm package (default: the one the setup step installed)");
  cmd->add_option("--topic-map", f->topic_map, "JSON file with other topic names");
  cmd->add_flag("--schedule-only", c.schedule_only,
                "write only annotations.csv and study.json (the protocol's timing), no bags");
}

void ResolveSimFlags(SimFlags* f) {
  f->config.SetDifficulty(f->difficulty);
  if (!f->topic_map.empty()) f->config.topics = TopicMap::FromJsonFile(f->topic_map);
  SettingProblem err;
  if (!f->config.IsValid(&err)) throw InvalidSetting("command line", err);
}

sim::SimSummary RunStudyWithProgress(const sim::SimConfig& config, const std::string& out) {
  spdlog::info("simulating {} participants x {} sets (seed {}) into {}", config.participants, config.sets, config.seed,
               out);
  ProgressLine progress("simulate", static_cast<size_t>(config.participants) * static_cast<size_t>(config.sets),
                        "bags");
  progress.Update(0);
  auto summary = sim::RunStudy(config, out, [&progress](int done, int total, const sim::BagResult& b) {
    if (progress.enabled()) {  // a terminal: one line rewritten in place
      progress.Update(static_cast<size_t>(done), b.file);
      return;
    }
    spdlog::info("[{}/{}] {}: {} trials, {:.0f} s, {:.1f} MB, {:.1f}x real time", done, total, b.file, b.trials,
                 b.stream_seconds, b.bytes / 1e6, b.stream_seconds / std::max(1e-9, b.wall_seconds));
  });
  progress.Finish();
  return summary;
}

dataset::ExtractSummary ExtractWithProgress(const dataset::ExtractOptions& options, const std::string& out) {
  std::unique_ptr<ProgressLine> xp;
  const auto es = dataset::ExtractDataset(options, out, [&xp](size_t done, size_t total, const std::string& bag) {
    if (!xp) xp = std::make_unique<ProgressLine>("extract", total, "bags");
    xp->Update(done, bag);
  });
  if (xp) xp->Finish();
  std::printf("%s\n", es.BriefReport().c_str());
  return es;
}

}  // namespace reachcast::app
