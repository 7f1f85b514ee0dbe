// `reachcast analyze` and `report`: the paper's motion analysis of a folder of recordings (Table 1,
// ANOVA, Tukey HSD, SAD images), and the self-contained HTML report of an analysis and its runs.
#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>

#include "commands.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/analysis/report.h"
#include "reachcast/core/error.h"

namespace reachcast::app {

void AddAnalyzeCommand(CLI::App& app) {
  auto o = std::make_shared<analysis::AnalyzeOptions>();
  auto out = std::make_shared<std::string>();
  auto topic_map = std::make_shared<std::string>();
  auto no_sad = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("analyze", CommandDescription("analyze"));
  cmd->add_option("--recordings", o->recordings, "folder of the bags and annotations.csv")->required();
  cmd->add_option("--annotations", o->annotations, "annotation file (default: RECORDINGS/annotations.csv)");
  cmd->add_option("--out", *out, "output folder")->required();
  cmd->add_option("--sad-frames", o->sad_frames, "camera frames after onset for the SAD images")->capture_default_str();
  cmd->add_option("--alpha", o->alpha, "significance level of Tukey's HSD")->capture_default_str();
  cmd->add_option("--topic-map", *topic_map, "JSON file with other topic names");
  cmd->add_flag("--no-sad", *no_sad, "statistics only (no bags are read)");
  cmd->callback([o, out, topic_map, no_sad] {
    if (o->sad_frames < 2 || o->sad_frames > 100) {
      throw InputError("command line", "--sad-frames", std::to_string(o->sad_frames), "must be 2..100");
    }
    if (!(o->alpha > 0 && o->alpha < 1))
      throw InputError("command line", "--alpha", std::to_string(o->alpha), "must be in (0, 1)");
    if (!topic_map->empty()) o->topics = TopicMap::FromJsonFile(*topic_map);
    o->sad = !*no_sad;
    const auto r = analysis::RunAnalysis(*o, *out);
    std::printf("Reaching time by region (s):\n%s%s\n", r.Table1Text().c_str(), r.AnovaLine().c_str());
    int rejected = 0;
    for (const auto& p : r.tukey.pairs) rejected += p.reject;
    std::printf("Tukey HSD: %d of %zu pairs differ at p < %.2f\n", rejected, r.tukey.pairs.size(), o->alpha);
    std::printf("wrote %zu files into %s (SAD images of %d motions)\n", r.files.size(), out->c_str(), r.sad_motions);
  });
}

}  // namespace reachcast::app

namespace reachcast::app {

void AddReportCommand(CLI::App& app) {
  auto o = std::make_shared<analysis::ReportOptions>();
  auto out = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("report", CommandDescription("report"));
  cmd->add_option("--run", o->run, "run folder (reachcast train) or comparison folder (reachcast compare / demo)")
      ->required();
  cmd->add_option("--analysis", o->analysis, "reachcast analyze output (default: RUN/../analysis when present)");
  cmd->add_option("--out", *out, "HTML file (default: RUN/report.html)");
  cmd->add_option("--title", o->title, "page title")->capture_default_str();
  cmd->callback([o, out] {
    const std::string path = out->empty() ? o->run + "/report.html" : *out;
    const auto s = analysis::WriteReport(*o, path);
    std::printf("wrote %s (%d figures, %d tables, self-contained)\n", path.c_str(), s.figures, s.tables);
    for (const auto& m : s.missing) std::printf("  not found, left out: %s\n", m.c_str());
  });
}

}  // namespace reachcast::app
