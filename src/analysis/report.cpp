// The HTML report (report.h): one self-contained page of a study's analysis and its runs, with
// the figures inlined, so that a result can be mailed or archived as one file.
#include "reachcast/analysis/report.h"

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/core/error.h"
#include "reachcast/io/csv.h"
#include "reachcast/io/files.h"

namespace fs = std::filesystem;

namespace reachcast::analysis {
namespace {

std::string Escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string Base64(const std::string& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((in.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const uint32_t v =
        (static_cast<uint8_t>(in[i]) << 16) | (static_cast<uint8_t>(in[i + 1]) << 8) | static_cast<uint8_t>(in[i + 2]);
    out += k[v >> 18], out += k[(v >> 12) & 63], out += k[(v >> 6) & 63], out += k[v & 63];
  }
  if (i + 1 == in.size()) {
    const uint32_t v = static_cast<uint8_t>(in[i]) << 16;
    out += k[v >> 18], out += k[(v >> 12) & 63], out += "==";
  } else if (i + 2 == in.size()) {
    const uint32_t v = (static_cast<uint8_t>(in[i]) << 16) | (static_cast<uint8_t>(in[i + 1]) << 8);
    out += k[v >> 18], out += k[(v >> 12) & 63], out += k[(v >> 6) & 63], out += '=';
  }
  return out;
}

bool ReadAll(const fs::path& p, std::string* out) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return false;
  std::ostringstream s;
  s << in.rdbuf();
  *out = s.str();
  return true;
}

// Numbers with at most 3 decimals; text as is.
std::string Cell(const std::string& v) {
  if (v.empty()) return v;
  char* end = nullptr;
  const double d = std::strtod(v.c_str(), &end);
  if (end && *end == '\0' && v.find_first_of(".eE") != std::string::npos) {
    char b[32];
    std::snprintf(b, sizeof(b), "%.3f", d);
    return b;
  }
  return Escape(v);
}

class Page {
 public:
  explicit Page(ReportSummary* s) : s_(s) {}
  void H(int level, const std::string& text) { o_ << "<h" << level << ">" << Escape(text) << "</h" << level << ">\n"; }
  void P(const std::string& html) { o_ << "<p>" << html << "</p>\n"; }
  void Missing(const fs::path& p) {
    s_->missing.push_back(p.string());
    o_ << "<p class=missing>not found: " << Escape(p.string()) << "</p>\n";
  }
  void Figure(const fs::path& p, const std::string& caption) {
    std::string bytes;
    if (!ReadAll(p, &bytes)) return Missing(p);
    o_ << "<figure><img alt=\"" << Escape(caption) << "\" src=\"data:image/png;base64," << Base64(bytes)
       << "\"><figcaption>" << Escape(caption) << "</figcaption></figure>\n";
    ++s_->figures;
  }
  void Table(const fs::path& p, const std::string& caption, size_t max_rows = 200) {
    if (!fs::exists(p)) return Missing(p);
    CsvReader csv(p.string());
    o_ << "<table><caption>" << Escape(caption) << "</caption>\n<tr>";
    for (const std::string& h : csv.header()) o_ << "<th>" << Escape(h) << "</th>";
    o_ << "</tr>\n";
    std::vector<std::string> row;
    size_t n = 0;
    while (csv.Next(&row)) {
      if (++n > max_rows) {
        o_ << "<tr><td colspan=" << csv.header().size() << ">... (" << Escape(p.filename().string())
           << " has more rows)</td></tr>\n";
        break;
      }
      o_ << "<tr>";
      for (const std::string& v : row) o_ << "<td>" << Cell(v) << "</td>";
      o_ << "</tr>\n";
    }
    o_ << "</table>\n";
    ++s_->tables;
  }
  void Raw(const std::string& html) { o_ << html; }
  std::string str() const { return o_.str(); }

 private:
  std::ostringstream o_;
  ReportSummary* s_;
};

// Null when the file is not there (the page names it as missing).
nlohmann::json ReadJson(const fs::path& p) {
  if (!fs::exists(p)) return nlohmann::json();
  return ReadJsonFile(p.string(), "cannot open");
}

std::string Num(const nlohmann::json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_number()) return "-";
  char b[32];
  std::snprintf(b, sizeof(b), "%.3f", j[key].get<double>());
  return b;
}

void RunSection(Page& page, const fs::path& run, const std::string& name) {
  page.H(3, "model " + name);
  const nlohmann::json m = ReadJson(run / "metrics.json");
  if (m.is_null()) return page.Missing(run / "metrics.json");
  const nlohmann::json model = m.value("model", nlohmann::json::object());
  if (m.contains("test")) {
    const auto& t = m["test"];
    std::ostringstream s;
    s << "test split, " << t.value("n", 0) << " motions: <b>top-1 " << Num(t, "top1")
      << "</b>, one-vs-rest (the paper's "
      << "accuracy) " << Num(t, "ovr_accuracy_paper") << ", macro precision " << Num(t, "macro_precision")
      << ", recall " << Num(t, "macro_recall") << ", F1 " << Num(t, "macro_f1") << ", column "
      << Num(t, "column_accuracy") << ", row " << Num(t, "row_accuracy");
    page.P(s.str());
  }
  if (m.contains("cv") && m["cv"].value("folds", 0) > 0) {
    const auto& cv = m["cv"];
    auto ms = [&](const char* k) {
      char b[64];
      std::snprintf(b, sizeof(b), "%.3f &plusmn; %.3f", cv[k][0].get<double>(), cv[k][1].get<double>());
      return std::string(b);
    };
    page.P("cross-validation, " + std::to_string(cv["folds"].get<int>()) + " folds: top-1 " + ms("top1") +
           ", one-vs-rest " + ms("ovr_accuracy_paper") + ", macro-F1 " + ms("macro_f1"));
    page.Table(run / "cv_folds.csv", "cross-validation folds (" + name + ")");
  }
  if (fs::exists(run / "lopo.csv")) page.Table(run / "lopo.csv", "leave one participant out (" + name + ")");
  if (m.contains("test") && m["test"].contains("classes")) {
    std::ostringstream t;
    t << "<table><caption>per class, test split (" << Escape(name) << ")</caption><tr><th>class</th><th>support</th>"
      << "<th>precision</th><th>recall</th><th>F1</th></tr>\n";
    for (const auto& c : m["test"]["classes"]) {
      t << "<tr><td>" << Escape(c.value("name", "")) << "</td><td>" << c.value("support", 0) << "</td><td>"
        << Num(c, "precision") << "</td><td>" << Num(c, "recall") << "</td><td>" << Num(c, "f1") << "</td></tr>\n";
    }
    t << "</table>\n";
    page.Raw(t.str());
  }
  if (fs::exists(run / "confusion.png"))
    page.Figure(run / "confusion.png", "confusion matrix, test split (" + name + ")");
  if (fs::exists(run / "learning_curve.png")) {
    page.Figure(run / "learning_curve.png", "learning curves of the deployed network's fit (" + name + ")");
  }
  if (fs::exists(run / "early")) {
    page.Figure(run / "early" / "early.png", "early prediction (" + name + ")");
    page.Table(run / "early" / "early_time.csv", "against the time observed after onset (" + name + ")");
    page.Table(run / "early" / "early_fraction.csv", "against the fraction of the motion (" + name + ")");
    page.Table(run / "early" / "early_stopping.csv", "confidence stopping rule (" + name + ")");
  }
}

}  // namespace

ReportSummary WriteReport(const ReportOptions& o, const std::string& path) {
  const fs::path run(o.run);
  const bool comparison = fs::exists(run / "comparison.csv");
  if (!comparison && !fs::exists(run / "metrics.json")) {
    throw InputError(o.run, "folder", "no metrics.json, no comparison.csv", "neither a run nor a comparison");
  }
  fs::path an = o.analysis.empty() ? run.parent_path() / "analysis" : fs::path(o.analysis);
  ReportSummary s;
  s.path = path;
  Page page(&s);
  char when[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(when, sizeof(when), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  page.Raw("<!doctype html>\n<html lang=en><head><meta charset=utf-8><title>" + Escape(o.title) +
           "</title>\n<style>body{font-family:sans-serif;max-width:1400px;margin:1em auto;padding:0 1em;color:#222}"
           "table{border-collapse:collapse;margin:0.6em 0 1.2em}td,th{border:1px solid #bbb;padding:2px 8px;"
           "text-align:right}th{background:#eee}caption{text-align:left;font-weight:bold;padding:4px 0}"
           "figure{display:inline-block;margin:0.5em}img{max-width:100%;border:1px solid #ddd}"
           ".missing{color:#a00}.note{color:#555;font-size:90%}</style></head><body>\n");
  page.H(1, o.title);
  page.P("written by reachcast " REACHCAST_VERSION " on " + std::string(when) + " from <code>" + Escape(o.run) +
         "</code>" + (fs::exists(an) ? " and <code>" + Escape(an.string()) + "</code>" : std::string()));
  page.Raw(
      "<p class=note>Top-1 is the ordinary accuracy. The paper's \"accuracy\" is the one-vs-rest accuracy averaged "
      "over the classes, which for K classes equals 1 - 2 (1 - top-1) / K (0.802 at chance for nine classes); "
      "both are given, labelled. Column and row: accuracy of the left / centre / right and top / middle / bottom "
      "decisions.</p>\n");
  if (fs::exists(an)) {
    page.H(2, "Motion analysis");
    page.Table(an / "table1.csv", "reaching time by region (Table 1), seconds");
    const nlohmann::json a = ReadJson(an / "anova.json");
    if (!a.is_null()) {
      std::ostringstream t;
      t << "one-way ANOVA across regions: F(" << a.value("df_between", 0) << ", " << a.value("df_within", 0)
        << ") = " << Num(a, "F") << ", p = " << Num(a, "p");
      page.P(Escape(t.str()));
    }
    page.Figure(an / "reaching_times.png", "reaching times by region");
    page.Figure(an / "tukey_shelf.png", "Tukey HSD: which regions differ");
    page.Table(an / "tukey.csv", "Tukey HSD, every pair", 40);
    page.Figure(an / "sad_all.png", "SAD motion image, all motions");
    page.Figure(an / "sad_by_region.png", "SAD motion images by region");
  }
  page.H(2, "Evaluation");
  if (comparison) {
    page.Table(run / "comparison.csv", "the paper's comparison: unimodal baselines and late fusion, same protocol");
    if (fs::exists(run / "paired_test.csv")) {
      page.Table(run / "paired_test.csv",
                 "paired on the test split: each model against its tree baseline, each fusion against its best single "
                 "branch (motions right, motions only one got right, exact McNemar p)");
    }
    if (fs::exists(run / "early_top1.png")) {
      page.Figure(run / "early_top1.png", "early prediction: top-1 accuracy of every model");
      page.Figure(run / "early_column.png", "early prediction: column accuracy of every model");
    }
    std::vector<fs::path> runs;
    for (const auto& e : fs::directory_iterator(run)) {
      if (e.is_directory() && fs::exists(e.path() / "metrics.json")) runs.push_back(e.path());
    }
    std::sort(runs.begin(), runs.end());
    for (const fs::path& r : runs) RunSection(page, r, r.filename().string());
  } else {
    RunSection(page, run, run.filename().string());
  }
  page.Raw("</body></html>\n");
  WriteFileAtomic(path, page.str());
  return s;
}

}  // namespace reachcast::analysis
