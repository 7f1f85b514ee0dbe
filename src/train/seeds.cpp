// Several seeds of one run (seeds.h): each seed's run folder, and every model's scores per
// seed with their mean and SD over the seeds.
#include "reachcast/train/seeds.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/core/json_text.h"

namespace fs = std::filesystem;

namespace reachcast::train {

std::vector<uint64_t> ParseSeedList(const std::string& text, const std::string& flag) {
  std::vector<uint64_t> seeds;
  std::stringstream in(text);
  for (std::string item; std::getline(in, item, ',');) {
    size_t used = 0;
    unsigned long long v = 0;
    try {
      v = std::stoull(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (item.empty() || used != item.size() || item[0] == '-') {
      throw InputError("command line", flag, text, "expected seeds separated by commas, e.g. 1,2,3");
    }
    if (std::find(seeds.begin(), seeds.end(), v) != seeds.end()) {
      throw InputError("command line", flag, text, "seed " + item + " is given twice");
    }
    seeds.push_back(v);
  }
  if (seeds.size() < 2) throw InputError("command line", flag, text, "give two seeds or more (one: --seed)");
  return seeds;
}

namespace {

// One model's score in one run: where it was scored and its top-1 and macro-F1.
struct Score {
  std::string model, scored_on;
  double top1 = 0, macro_f1 = 0;
};

std::vector<Score> Scores(const RunSummary& s) {
  std::vector<Score> v;
  const bool lopo = s.protocol == Protocol::kLopo;
  // The deployed model's folds (lopo: the people) and, for the paper protocol, its test split.
  if (!s.folds.empty()) v.push_back({"deployed", lopo ? "lopo" : "cv", s.cv_top1.mean, s.cv_macro_f1.mean});
  if (!lopo && s.test.n > 0) v.push_back({"deployed", "test", s.test.top1, s.test.macro_f1});
  for (const CandidateSummary& c : s.candidates) {
    if (!c.folds.empty()) v.push_back({c.name, lopo ? "lopo" : "cv", c.cv_top1.mean, c.cv_macro_f1.mean});
    if (!lopo && c.test.n > 0) v.push_back({c.name, "test", c.test.top1, c.test.macro_f1});
  }
  return v;
}

// The rows of every run, keyed by (model, scored_on) in the first run's order.
struct Collected {
  std::vector<std::pair<std::string, std::string>> keys;
  std::map<std::pair<std::string, std::string>, std::vector<Score>> by_key;
};

Collected Collect(const std::vector<RunSummary>& runs) {
  Collected c;
  for (const RunSummary& r : runs) {
    for (const Score& s : Scores(r)) {
      const auto key = std::make_pair(s.model, s.scored_on);
      if (!c.by_key.count(key)) c.keys.push_back(key);
      c.by_key[key].push_back(s);
    }
  }
  return c;
}

MeanSd Of(const std::vector<Score>& v, double Score::*field) {
  std::vector<double> x;
  for (const Score& s : v) x.push_back(s.*field);
  return Summarize(x);
}

}  // namespace

std::string SeedRuns::Table() const {
  const Collected c = Collect(runs);
  std::ostringstream t;
  char b[160];
  std::snprintf(b, sizeof(b), "%zu seeds (", seeds.size());
  t << b;
  for (size_t i = 0; i < seeds.size(); ++i) t << (i ? ", " : "") << seeds[i];
  t << "), top-1 / macro-F1";
  t << (protocol == Protocol::kLopo ? " over the left-out participants" : "") << ":\n";
  for (const auto& key : c.keys) {
    const auto& v = c.by_key.at(key);
    std::snprintf(b, sizeof(b), "  %-8s %-5s", key.first.c_str(), key.second.c_str());
    t << b;
    for (const Score& s : v) {
      std::snprintf(b, sizeof(b), "  %.3f / %.3f", s.top1, s.macro_f1);
      t << b;
    }
    const MeanSd top1 = Of(v, &Score::top1), f1 = Of(v, &Score::macro_f1);
    std::snprintf(b, sizeof(b), "  | mean %.3f / %.3f, SD %.3f / %.3f", top1.mean, f1.mean, top1.sd, f1.sd);
    t << b;
    if (v.size() < runs.size()) t << " (" << v.size() << " of " << runs.size() << " seeds)";
    t << '\n';
  }
  return t.str();
}

SeedRuns RunSeeds(const RunOptions& o, const std::vector<uint64_t>& seeds, const std::string& out, const LogFn& log) {
  RC_CHECK(seeds.size() >= 2, "RunSeeds needs two seeds or more");
  if (o.only_fold > 0) throw InputError("train", "--only-fold", std::to_string(o.only_fold), "not with --seeds");
  SeedRuns r;
  r.protocol = o.protocol;
  r.seeds = seeds;
  fs::create_directories(out);
  std::ostringstream csv;
  csv << "seed,model,scored_on,top1,macro_f1\n";
  for (uint64_t seed : seeds) {
    RunOptions one = o;
    one.train.seed = seed;
    const std::string dir = (fs::path(out) / ("seed" + std::to_string(seed))).string();
    if (log) log("seed " + std::to_string(seed) + ": " + dir);
    r.runs.push_back(RunProtocol(one, dir, log));
    for (const Score& s : Scores(r.runs.back())) {
      char b[160];
      std::snprintf(b, sizeof(b), "%llu,%s,%s,%.6f,%.6f\n", static_cast<unsigned long long>(seed), s.model.c_str(),
                    s.scored_on.c_str(), s.top1, s.macro_f1);
      csv << b;
    }
  }
  WriteFileAtomic((fs::path(out) / "seeds.csv").string(), csv.str());
  nlohmann::ordered_json j;
  j["protocol"] = std::string(ProtocolName(o.protocol));
  j["seeds"] = seeds;
  j["models"] = nlohmann::json::array();
  const Collected c = Collect(r.runs);
  for (const auto& key : c.keys) {
    const auto& v = c.by_key.at(key);
    nlohmann::ordered_json m = {{"model", key.first}, {"scored_on", key.second}};
    m["top1"] = nlohmann::json::array();
    m["macro_f1"] = nlohmann::json::array();
    for (const Score& s : v) {
      m["top1"].push_back(s.top1);
      m["macro_f1"].push_back(s.macro_f1);
    }
    const MeanSd top1 = Of(v, &Score::top1), f1 = Of(v, &Score::macro_f1);
    m["mean"] = {{"top1", top1.mean}, {"macro_f1", f1.mean}};
    m["sd"] = {{"top1", top1.sd}, {"macro_f1", f1.sd}};
    j["models"].push_back(m);
  }
  const std::string path = (fs::path(out) / "seeds.json").string();
  WriteFileAtomic(path, JsonText(j, path, 2) + "\n");
  return r;
}

}  // namespace reachcast::train
