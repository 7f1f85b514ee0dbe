// `reachcast replay`: recordings streamed through the streaming predictor with each decision's
// latency, and the flags of the deciding threads' scheduling.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include "enum_flag.h"
#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/core/scheduling.h"
#include "reachcast/realtime/replay.h"

namespace reachcast::app {

namespace {
// --scheduling and --priority: the deciding threads' scheduling (core/scheduling.h).
void AddSchedulingOptions(CLI::App* cmd, SchedulingOptions* o) {
  AddEnumFlag(cmd, "--scheduling", &o->policy, ChoicesOf(kSchedulingNames),
              "the deciding threads' scheduling (auto: SCHED_FIFO where permitted, else nice; with --fast nice only)");
  cmd->add_option("--priority", o->priority, "SCHED_FIFO priority of the deciding threads (1..99)")
      ->capture_default_str();
}
}  // namespace

void AddReplayCommand(CLI::App& app) {
  auto o = std::make_shared<realtime::ReplayOptions>();
  auto out = std::make_shared<std::string>();
  auto run = std::make_shared<std::string>();
  auto fast = std::make_shared<bool>(false);
  auto onset = std::make_shared<dataset::OnsetSource>(dataset::OnsetSource::kAnnotated);
  auto refine = std::make_shared<std::string>();
  auto topic_map = std::make_shared<std::string>();
  auto no_lock = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("replay", CommandDescription("replay"));
  cmd->add_option("--recordings", o->recordings, "folder of the bags and annotations.csv")->required();
  cmd->add_option("--model", *run, "run folder (its reachnet.ts.pt) or a TorchScript artefact")->required();
  cmd->add_option("--out", *out, "output folder (default: RECORDINGS/../replay)");
  cmd->add_flag("--realtime", o->realtime, "keep the recording's timing (default: as fast as possible)");
  cmd->add_flag("--fast", *fast, "as fast as possible (the default)");
  cmd->add_option("--rate", o->rate, "with --realtime: play the recording's timing this many times faster")
      ->capture_default_str();
  AddEnumFlag(cmd, "--onset", onset.get(), OnsetChoices(),
              "annotated (as the offline evaluation) or detected (the online detector)");
  CLI::Option* window = cmd->add_option(
      "--window", o->window_s,
      "seconds after onset of the first decision (default: the window the model was trained on; another is "
      "marked off-window)");
  cmd->add_option("--refine", *refine, "further decisions at these observed times, e.g. 0.8,1.1 (anytime models)");
  cmd->add_option("--threads", o->threads,
                  "LibTorch threads; 0: two with real-time scheduling, else one (robust on a busy machine)")
      ->capture_default_str();
  AddSchedulingOptions(cmd, &o->scheduling);
  cmd->add_option("--topic-map", *topic_map, "JSON file with other topic names");
  cmd->add_flag("--no-lock-memory", *no_lock,
                "do not lock the process's pages in RAM (by default mlockall, so that no decision waits on a page "
                "the kernel reclaimed)");
  cmd->callback([o, out, run, fast, onset, refine, topic_map, no_lock, window] {
    o->lock_memory = !*no_lock;
    o->window_on_purpose = window->count() > 0;
    if (*fast && o->realtime) throw InputError("command line", "--fast", "", "give --realtime or --fast, not both");
    o->annotated_onsets = *onset == dataset::OnsetSource::kAnnotated;
    std::stringstream list(*refine);
    for (std::string v; std::getline(list, v, ',');) {
      try {
        o->predictor.refine_s.push_back(std::stod(v));
      } catch (const std::exception&) {
        throw InputError("command line", "--refine", *refine, "expected seconds separated by commas");
      }
    }
    if (!topic_map->empty()) o->topics = TopicMap::FromJsonFile(*topic_map);
    const bool folder = std::filesystem::is_directory(*run);
    o->model = folder ? *run + "/reachnet.ts.pt" : *run;
    const std::string dir =
        out->empty() ? (std::filesystem::path(o->recordings).parent_path() / "replay").string() : *out;
    const auto s = realtime::Replay(*o, dir);
    std::printf("%s\nwrote %s/replay.csv and replay.json\n", s.Report().c_str(), dir.c_str());
  });
}

}  // namespace reachcast::app
