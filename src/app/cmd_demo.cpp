// The main job on the simulated default: a small virtual study, and what it holds.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>

#include "commands.h"
#include "reachcast/io/bag.h"
#include "reachcast/sim/duration_model.h"
#include "sim_options.h"

namespace reachcast::app {
namespace {

struct Moments {
  size_t n = 0;
  double mean = 0, sd = 0, min = 0, max = 0;
};

Moments Describe(std::vector<double> v) {
  Moments m;
  m.n = v.size();
  if (v.empty()) return m;
  double s = 0;
  for (double x : v) s += x;
  m.mean = s / v.size();
  double q = 0;
  for (double x : v) q += (x - m.mean) * (x - m.mean);
  m.sd = v.size() > 1 ? std::sqrt(q / (v.size() - 1)) : 0.0;
  m.min = *std::min_element(v.begin(), v.end());
  m.max = *std::max_element(v.begin(), v.end());
  return m;
}

void PrintDurations(const std::vector<Annotation>& rows) {
  std::map<int, std::vector<double>> by_region;
  std::vector<double> all;
  for (const Annotation& a : rows) {
    by_region[RegionIndex(a.target)].push_back(a.DurationSeconds());
    all.push_back(a.DurationSeconds());
  }
  std::printf("\nReaching time (onset -> end, annotated on camera frames), seconds; paper's Table 1 in brackets\n");
  std::printf("  %-3s %4s  %-14s %-14s %-14s %-14s\n", "", "N", "mean", "SD", "min", "max");
  for (Region r : AllRegions()) {
    const Moments m = Describe(by_region[RegionIndex(r)]);
    const sim::RegionTiming& p = sim::PaperTable1()[RegionIndex(r)];
    std::printf("  %-3s %4zu  %5.2f [%5.2f]  %5.3f [%5.3f]  %5.2f [%5.2f]  %5.2f [%5.2f]\n",
                std::string(RegionToString(r)).c_str(), m.n, m.mean, p.mean, m.sd, p.sd, m.min, p.min, m.max, p.max);
  }
  const Moments m = Describe(all);
  std::printf("  all %4zu  %5.2f [ 1.47]\n", m.n, m.mean);
}

void PrintStreams(const std::string& bag) {
  const BagSummary s = SummarizeBag(bag);
  std::printf("\nStreams in %s (%.1f MB, %.1f s)\n", std::filesystem::path(bag).filename().c_str(), s.file_bytes / 1e6,
              ToSeconds(s.end - s.begin));
  for (const auto& t : s.topics) {
    std::printf("  %-24s %-28s %7llu msgs  %6.2f Hz\n", t.topic.c_str(), t.type.c_str(),
                static_cast<unsigned long long>(t.count), t.median_interval_s > 0 ? 1.0 / t.median_interval_s : 0.0);
  }
}

}  // namespace

void AddDemoCommand(CLI::App& app) {
  auto flags = std::make_shared<SimFlags>();
  auto out = std::make_shared<std::string>("reachcast_demo");
  flags->config.participants = 3;
  flags->config.sets = 1;
  flags->depth_mode = "nfov_binned";
  CLI::App* cmd = app.add_subcommand("demo", "the main job, end to end, on a small simulated study");
  cmd->add_option("--out", *out, "output folder")->capture_default_str();
  AddSimFlags(cmd, flags.get());
  cmd->callback([flags, out] {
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
    PrintDurations(s.annotations);
    if (!s.bags.empty()) PrintStreams((fs::path(rec) / s.bags.front().file).string());
    std::printf("\nWrote:\n");
    for (const auto& b : s.bags) {
      std::printf("  %s/%s  %.1f MB  %d trials  %.0f s\n", rec.c_str(), b.file.c_str(), b.bytes / 1e6, b.trials,
                  b.stream_seconds);
    }
    std::printf("  %s/annotations.csv  %zu motions\n  %s/study.json\n", rec.c_str(), s.annotations.size(), rec.c_str());
    std::printf("\n%s\n", s.BriefReport().c_str());
  });
}

}  // namespace reachcast::app
