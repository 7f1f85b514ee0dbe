// The annotation file (annotations.h): one CSV row per motion, read with every field checked and
// written with exact stamps.
#include "reachcast/io/annotations.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "reachcast/core/error.h"
#include "reachcast/io/csv.h"
#include "reachcast/io/files.h"

namespace reachcast {

void WriteAnnotations(const std::string& path, const std::vector<Annotation>& rows) {
  std::ostringstream s;
  const bool marks = std::any_of(rows.begin(), rows.end(), [](const Annotation& a) { return !a.detected.empty(); });
  s << "bag,participant,set,trial,target,cue_s,onset_s,end_s" << (marks ? ",detected" : "") << "\n";
  for (const Annotation& a : rows) {
    s << a.bag << ',' << a.participant << ',' << a.set << ',' << a.trial << ',' << RegionToString(a.target) << ','
      << FormatSecondsExact(a.cue) << ',' << (a.has_onset ? FormatSecondsExact(a.onset) : "") << ','
      << (a.has_end ? FormatSecondsExact(a.end) : "");
    if (marks) s << ',' << a.detected;
    s << '\n';
  }
  WriteFileAtomic(path, s.str());
}

std::string MotionId(int participant, int set, int trial) {
  char buf[48];
  std::snprintf(buf, sizeof(buf), "p%02d_s%d_t%02d", participant, set, trial);
  return buf;
}

std::vector<Annotation> ReadAnnotations(const std::string& path, bool allow_unannotated) {
  CsvReader csv(path);
  const std::string& line = csv.header_line();
  const std::vector<std::string>& header = csv.header();
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  const bool ns = col.count("onset_ns") > 0;
  const char* time_cols_s[] = {"cue_s", "onset_s", "end_s"};
  const char* time_cols_ns[] = {"cue_ns", "onset_ns", "end_ns"};
  for (const char* c : {"bag", "participant", "set", "trial", "target"}) {
    if (!col.count(c)) throw InputError(path, "header", line, std::string("missing column '") + c + "'");
  }
  for (int k = 0; k < 3; ++k) {
    const char* c = ns ? time_cols_ns[k] : time_cols_s[k];
    if (!col.count(c)) throw InputError(path, "header", line, std::string("missing column '") + c + "'");
  }
  std::vector<Annotation> rows;
  std::vector<std::string> f;
  while (csv.Next(&f)) {
    const int lineno = csv.line();
    if (f.size() != header.size()) {
      throw InputError(path, "line " + std::to_string(lineno), csv.text(),
                       "has " + std::to_string(f.size()) + " fields, the header " + std::to_string(header.size()));
    }
    auto field = [&](const std::string& name) -> const std::string& { return f[col.at(name)]; };
    auto where = [&](const std::string& name) { return "line " + std::to_string(lineno) + " column " + name; };
    auto integer = [&](const std::string& name) {
      const std::string& v = field(name);
      try {
        size_t used = 0;
        long long x = std::stoll(v, &used);
        if (used != v.size()) throw std::invalid_argument(v);
        return x;
      } catch (const std::exception&) {
        throw InputError(path, where(name), v, "not an integer");
      }
    };
    auto time = [&](int k) {
      const std::string name = ns ? time_cols_ns[k] : time_cols_s[k];
      if (ns) return static_cast<TimeNs>(integer(name));
      TimeNs t = 0;
      if (!ParseSecondsExact(field(name), &t)) {
        throw InputError(path, where(name), field(name), "not a decimal number of seconds (at most 9 fraction digits)");
      }
      return t;
    };
    Annotation a;
    a.bag = field("bag");
    if (a.bag.empty()) throw InputError(path, where("bag"), "", "empty recording name");
    a.participant = static_cast<int>(integer("participant"));
    a.set = static_cast<int>(integer("set"));
    a.trial = static_cast<int>(integer("trial"));
    auto r = RegionFromString(field("target"));
    if (!r) throw InputError(path, where("target"), field("target"), "not a region name (TL TC TR CL C CR BL BC BR)");
    a.target = *r;
    a.cue = time(0);
    auto annotated = [&](int k, bool* has) -> TimeNs {
      const std::string name = ns ? time_cols_ns[k] : time_cols_s[k];
      *has = !field(name).empty();
      if (*has) return time(k);
      if (!allow_unannotated) {
        throw InputError(path, where(name), "",
                         "empty: this motion is not annotated yet (reachcast annotate --recordings DIR fills onset and "
                         "end from the recording, marked for review)");
      }
      return 0;
    };
    a.onset = annotated(1, &a.has_onset);
    a.end = annotated(2, &a.has_end);
    if (col.count("detected")) a.detected = field("detected");
    if (!a.detected.empty() && a.detected != "onset" && a.detected != "end" && a.detected != "onset+end") {
      throw InputError(path, where("detected"), a.detected, "expected empty, onset, end or onset+end");
    }
    if (a.has_onset && a.has_end && a.end <= a.onset) {
      throw InputError(path, where(ns ? "end_ns" : "end_s"), field(ns ? "end_ns" : "end_s"),
                       "end must come after onset");
    }
    rows.push_back(a);
  }
  return rows;
}

}  // namespace reachcast

namespace reachcast {

std::string SessionRecordingPath(const std::string& folder, const std::string& bag) {
  namespace fs = std::filesystem;
  const fs::path named = fs::path(folder) / bag;
  std::error_code ec;
  if (fs::exists(named, ec)) return named.string();
  // The other format's name for the same session: p01_s1.bag <-> p01_s1 (rosbag2 folder) or
  // p01_s1.mcap.
  const fs::path stem =
      named.extension() == ".bag" || named.extension() == ".mcap" ? fs::path(named).replace_extension() : named;
  std::vector<fs::path> tried{named};
  for (const fs::path& p : {stem, fs::path(stem.string() + ".bag"), fs::path(stem.string() + ".mcap")}) {
    if (p == named) continue;
    if (fs::exists(p, ec)) return p.string();
    tried.push_back(p);
  }
  std::string looked;
  for (size_t i = 1; i < tried.size(); ++i) looked += (i > 1 ? ", " : "") + tried[i].filename().string();
  throw InputError(named.string(), "file", "missing",
                   "no such recording in the session's folder (nor " + looked + ", the other format's name for it)");
}

}  // namespace reachcast
