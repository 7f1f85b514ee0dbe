// `reachcast extract`, `onsets`, `import` and `annotate`: from recordings (or other labs' plain
// files) to a dataset, the onset detector against the annotations, and a session's annotation.
#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>

#include "enum_flag.h"
#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/core/progress.h"
#include "reachcast/dataset/annotate.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/dataset/import.h"

namespace reachcast::app {

namespace {
struct ExtractFlags {
  dataset::ExtractOptions options;
  std::string out;
  std::string window = "0.5s";
  std::string topic_map;
  bool no_depth = false;
};

}  // namespace

// "0.5s" / "0.5" (seconds), "40%" (fraction of the motion) or "end" (the whole motion, 100%).
void ParseWindow(const std::string& text, features::FeatureOptions* f) {
  try {
    size_t used = 0;
    if (text == "end") {
      f->window_fraction = 1.0;
      return;
    }
    if (!text.empty() && text.back() == '%') {
      const double pct = std::stod(text.substr(0, text.size() - 1), &used);
      if (used != text.size() - 1) throw std::invalid_argument(text);
      f->window_fraction = pct / 100.0;
      return;
    }
    const std::string num = !text.empty() && text.back() == 's' ? text.substr(0, text.size() - 1) : text;
    f->window_s = std::stod(num, &used);
    if (used != num.size()) throw std::invalid_argument(text);
    f->window_fraction = 0;
  } catch (const std::exception&) {
    throw InputError("command line", "--window", text,
                     "expected seconds (0.5s), a share of the motion (40%) or end (onset to end)");
  }
}

void ResolveExtract(ExtractFlags* f) {
  ParseWindow(f->window, &f->options.features);
  if (!f->topic_map.empty()) f->options.topics = TopicMap::FromJsonFile(f->topic_map);
  f->options.depth = !f->no_depth;
  SettingProblem err;
  if (!f->options.IsValid(&err)) throw InvalidSetting("command line", err);
}

void AddExtractCommand(CLI::App& app) {
  auto f = std::make_shared<ExtractFlags>();
  CLI::App* cmd = app.add_subcommand("extract", CommandDescription("extract"));
  cmd->add_option("--recordings", f->options.recordings, "folder of the bags and annotations.csv")->required();
  cmd->add_option("--annotations", f->options.annotations, "annotation file (default: RECORDINGS/annotations.csv)");
  cmd->add_option("--out", f->out, "dataset folder")->required();
  cmd->add_option("--window", f->window, "window after onset: seconds (0.5s) or share of the motion (40%)")
      ->capture_default_str();
  AddEnumFlag(cmd, "--onset", &f->options.onset, OnsetChoices(),
              "annotated (the paper's way) or detected (online, from the IMU)");
  cmd->add_option("--topic-map", f->topic_map, "JSON file with other topic names");
  cmd->add_flag("--no-depth", f->no_depth, "leave out the depth modality (much smaller and faster)");
  cmd->add_flag("--allow-missing", f->options.allow_missing,
                "a recording without a modality's topic: mark that modality missing instead of an error");
  cmd->add_option("--split-seed", f->options.split_seed, "seed of the paper's random test split")
      ->capture_default_str();
  f->options.threads = DefaultThreads(8);
  cmd->add_option("--threads", f->options.threads,
                  "bags extracted in parallel (default: this machine's cores, at most 8)")
      ->capture_default_str();
  cmd->callback([f] {
    ResolveExtract(f.get());
    spdlog::info("extracting {} -> {} (window {}, onset {})", f->options.recordings, f->out, f->window,
                 dataset::OnsetSourceName(f->options.onset));
    std::unique_ptr<ProgressLine> progress;
    const auto s =
        dataset::ExtractDataset(f->options, f->out, [&progress](size_t done, size_t total, const std::string& bag) {
          if (!progress) progress = std::make_unique<ProgressLine>("extract", total, "bags");
          if (progress->enabled()) {  // a terminal: one line rewritten in place
            progress->Update(done, bag);
            return;
          }
          spdlog::info("[{}/{}] {}", done, total, bag);
        });
    if (progress) progress->Finish();
    std::printf("%s\n", s.BriefReport().c_str());
  });
}

void AddOnsetsCommand(CLI::App& app) {
  auto rec = std::make_shared<std::string>();
  auto ann = std::make_shared<std::string>();
  auto opt = std::make_shared<features::OnsetOptions>();
  CLI::App* cmd = app.add_subcommand("onsets", CommandDescription("onsets"));
  cmd->add_option("--recordings", *rec, "folder of the bags and annotations.csv")->required();
  cmd->add_option("--annotations", *ann, "annotation file (default: RECORDINGS/annotations.csv)");
  cmd->add_option("--accel-threshold", opt->accel_threshold, "m/s^2 from the resting baseline")->capture_default_str();
  cmd->add_option("--gyro-threshold", opt->gyro_threshold, "rad/s from the resting baseline")->capture_default_str();
  cmd->callback([rec, ann, opt] {
    SettingProblem err;
    if (!opt->IsValid(&err)) throw InvalidSetting("command line", err);
    const auto e = dataset::EvaluateOnsetDetector(*rec, *ann, *opt, TopicMap{});
    std::printf("onsets: %zu annotated, %zu matched, %zu misses, %zu false starts\n", e.annotated, e.matched, e.misses,
                e.false_starts);
    std::printf("detected - annotated: median |error| %.1f ms, 95th percentile %.1f ms, median %.1f ms\n",
                e.median_abs_ms, e.p95_abs_ms, e.median_signed_ms);
  });
}

}  // namespace reachcast::app

namespace reachcast::app {

void AddImportCommand(CLI::App& app) {
  auto o = std::make_shared<dataset::ImportOptions>();
  auto out = std::make_shared<std::string>();
  auto window = std::make_shared<std::string>("0.5s");
  CLI::App* cmd = app.add_subcommand("import", CommandDescription("import"));
  cmd->add_option("--from", o->from, "folder with labels.csv and any of imu/, landmarks/, depth/ (docs/formats.md)")
      ->required();
  cmd->add_option("--out", *out, "dataset folder")->required();
  cmd->add_option("--window", *window, "window after onset: seconds (0.5s), share of the motion (40%) or end")
      ->capture_default_str();
  cmd->add_option("--split-seed", o->split_seed, "seed of the paper's random test split")->capture_default_str();
  cmd->callback([o, out, window] {
    ParseWindow(*window, &o->features);
    const auto s = dataset::ImportDataset(*o, *out);
    std::printf("imported %s into %s\n", s.BriefReport().c_str(), out->c_str());
  });
}

}  // namespace reachcast::app

namespace reachcast::app {

void AddAnnotateCommand(CLI::App& app) {
  auto o = std::make_shared<dataset::AnnotateOptions>();
  auto topic_map = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("annotate", CommandDescription("annotate"));
  cmd->add_option("--recordings", o->recordings, "the session's folder: recordings and annotations.csv")->required();
  cmd->add_option("--annotations", o->annotations, "annotation file (default: RECORDINGS/annotations.csv)");
  cmd->add_option("--out", o->out, "write here instead of back into the annotation file");
  cmd->add_option("--topic-map", *topic_map, "JSON file with other topic names");
  cmd->callback([o, topic_map] {
    if (!topic_map->empty()) o->topics = TopicMap::FromJsonFile(*topic_map);
    std::printf("%s\n", dataset::Annotate(*o).Report().c_str());
  });
}

}  // namespace reachcast::app
