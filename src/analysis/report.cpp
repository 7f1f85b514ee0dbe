// The HTML report (report.h): one self-contained page of a study's analysis and its runs, with
// the figures inlined, so that a result can be mailed or archived as one file.
#include "reachcast/analysis/report.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <map>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/core/build_info.h"
#include "reachcast/core/error.h"
#include "reachcast/io/csv.h"
#include "reachcast/io/files.h"
#include "reachcast/study/facts.h"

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

// An id for an anchor: letters, digits and '-' kept, anything else '-'.
std::string Anchor(const std::string& s) {
  std::string o;
  for (char c : s) o += std::isalnum(static_cast<unsigned char>(c)) ? c : '-';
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
    o_ << "<div class=scroll><table><caption>" << Escape(caption) << "</caption>\n<tr>";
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
    o_ << "</table></div>\n";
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

std::string Fixed3(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.3f", v);
  return b;
}

// "0.512 ± 0.034" from a [mean, sd] pair; "-" when absent.
std::string MeanSd(const nlohmann::json& cv, const char* key) {
  if (!cv.contains(key) || !cv[key].is_array() || cv[key].size() != 2 || !cv[key][0].is_number()) return "-";
  return Fixed3(cv[key][0].get<double>()) + " &plusmn; " + Fixed3(cv[key][1].get<double>());
}

std::string Num(const nlohmann::json& j, const char* key) {
  if (!j.contains(key) || !j[key].is_number()) return "-";
  return Fixed3(j[key].get<double>());
}

// ---------------------------------------------------------------- interactive figures

// One line of an interactive chart.
struct Series {
  std::string name;
  std::vector<double> x, y;
};

// The page's one script: every <div class=chart> holds its data as JSON and is drawn as an
// SVG line chart; a point shows its values on hover (and in its <title>), a legend entry
// hides and shows its series. Inline, so the page works offline from the one file.
const char* kChartScript = R"js(
(function () {
  var NS = 'http://www.w3.org/2000/svg';
  var colours = ['#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b', '#e377c2', '#17becf', '#7f7f7f'];
  function el(name, attrs, parent) {
    var e = document.createElementNS(NS, name);
    for (var k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function fmt(v) { return Math.abs(v) >= 100 ? v.toFixed(0) : v.toFixed(3); }
  document.querySelectorAll('div.chart').forEach(function (box) {
    var spec = JSON.parse(box.querySelector('script').textContent);
    var W = 640, H = 320, L = 56, R = 16, T = 28, B = 44;
    var xs = [], ys = [];
    spec.series.forEach(function (s) { xs = xs.concat(s.x); ys = ys.concat(s.y); });
    var x0 = Math.min.apply(null, xs), x1 = Math.max.apply(null, xs);
    var y0 = Math.min(0, Math.min.apply(null, ys)), y1 = Math.max.apply(null, ys);
    if (spec.ymax !== undefined) y1 = Math.max(y1, spec.ymax);
    if (x1 === x0) x1 = x0 + 1;
    if (y1 === y0) y1 = y0 + 1;
    var px = function (v) { return L + (v - x0) / (x1 - x0) * (W - L - R); };
    var py = function (v) { return H - B - (v - y0) / (y1 - y0) * (H - T - B); };
    var svg = el('svg', {viewBox: '0 0 ' + W + ' ' + H, width: W, height: H, role: 'img'});
    el('text', {x: L, y: 16, 'font-weight': 'bold', 'font-size': 13}, svg).textContent = spec.title;
    for (var i = 0; i <= 4; ++i) {
      var yv = y0 + (y1 - y0) * i / 4, xv = x0 + (x1 - x0) * i / 4;
      el('line', {x1: L, x2: W - R, y1: py(yv), y2: py(yv), stroke: '#ddd'}, svg);
      el('text', {x: L - 6, y: py(yv) + 4, 'text-anchor': 'end', 'font-size': 11}, svg).textContent = fmt(yv);
      el('text', {x: px(xv), y: H - B + 16, 'text-anchor': 'middle', 'font-size': 11}, svg).textContent = fmt(xv);
    }
    el('text', {x: (L + W - R) / 2, y: H - 8, 'text-anchor': 'middle', 'font-size': 12}, svg).textContent = spec.xlabel;
    el('text', {x: 14, y: (T + H - B) / 2, 'text-anchor': 'middle', 'font-size': 12,
                transform: 'rotate(-90 14 ' + (T + H - B) / 2 + ')'}, svg).textContent = spec.ylabel;
    var tip = document.createElement('div');
    tip.className = 'tip';
    var legend = document.createElement('div');
    legend.className = 'legend';
    spec.series.forEach(function (s, k) {
      var c = colours[k % colours.length];
      var g = el('g', {'class': 'series', 'data-series': s.name}, svg);
      el('polyline', {fill: 'none', stroke: c, 'stroke-width': 2,
                      points: s.x.map(function (x, j) { return px(x) + ',' + py(s.y[j]); }).join(' ')}, g);
      s.x.forEach(function (x, j) {
        var text = s.name + ': ' + spec.xlabel + ' ' + fmt(x) + ', ' + spec.ylabel + ' ' + fmt(s.y[j]);
        var p = el('circle', {cx: px(x), cy: py(s.y[j]), r: 4, fill: c, 'class': 'point', 'data-value': text}, g);
        el('title', {}, p).textContent = text;
        p.addEventListener('mouseenter', function () { tip.textContent = text; tip.style.visibility = 'visible'; });
        p.addEventListener('mouseleave', function () { tip.style.visibility = 'hidden'; });
      });
      var b = document.createElement('button');
      b.type = 'button';
      b.setAttribute('aria-pressed', 'true');
      b.setAttribute('data-series', s.name);
      b.innerHTML = '<span style="background:' + c + '"></span>';
      b.appendChild(document.createTextNode(s.name));
      b.addEventListener('click', function () {
        var shown = b.getAttribute('aria-pressed') === 'true';
        b.setAttribute('aria-pressed', shown ? 'false' : 'true');
        g.style.display = shown ? 'none' : '';
      });
      legend.appendChild(b);
    });
    box.appendChild(svg);
    box.appendChild(legend);
    box.appendChild(tip);
    box.setAttribute('data-drawn', spec.series.length);
  });
})();
)js";

std::string JsonNumbers(const std::vector<double>& v) {
  std::string o = "[";
  for (size_t i = 0; i < v.size(); ++i) {
    char b[32];
    std::snprintf(b, sizeof(b), "%s%.6g", i ? "," : "", v[i]);
    o += b;
  }
  return o + "]";
}

// A chart's box: its data as JSON, drawn by kChartScript (a note where scripts do not run).
void Chart(Page& page, const std::string& id, const std::string& title, const std::string& xlabel,
           const std::string& ylabel, const std::vector<Series>& series, double ymax = 1.0) {
  if (series.empty()) return;
  std::ostringstream o;
  o << "<div class=chart id=\"" << Anchor(id)
    << "\"><script type=\"application/json\">{\"title\":" << nlohmann::json(title).dump()
    << ",\"xlabel\":" << nlohmann::json(xlabel).dump() << ",\"ylabel\":" << nlohmann::json(ylabel).dump()
    << ",\"ymax\":" << ymax << ",\"series\":[";
  for (size_t i = 0; i < series.size(); ++i) {
    o << (i ? "," : "") << "{\"name\":" << nlohmann::json(series[i].name).dump()
      << ",\"x\":" << JsonNumbers(series[i].x) << ",\"y\":" << JsonNumbers(series[i].y) << "}";
  }
  std::string text = o.str();
  // "</" inside the data would end its <script> element early.
  for (size_t at = text.find("</", text.find("application/json")); at != std::string::npos;
       at = text.find("</", at + 2))
    text.replace(at, 2, "<\\/");
  page.Raw(text + "]}</script><noscript>" + Escape(title) + ": the page's script draws this figure</noscript></div>\n");
}

// Series from a CSV: one per distinct value of `by` (all rows in one when by is empty), x and
// y from the named columns, rows kept where `where` (column, value) holds.
std::vector<Series> CsvSeries(const fs::path& p, const std::string& by, const std::string& x, const std::string& y,
                              const std::pair<std::string, std::string>& where = {}) {
  std::vector<Series> out;
  if (!fs::exists(p)) return out;
  CsvReader csv(p.string());
  const auto& h = csv.header();
  auto col = [&](const std::string& n) { return static_cast<size_t>(std::find(h.begin(), h.end(), n) - h.begin()); };
  const size_t cb = by.empty() ? 0 : col(by), cx = col(x), cy = col(y), cw = where.first.empty() ? 0 : col(where.first);
  if (cx >= h.size() || cy >= h.size() || (!by.empty() && cb >= h.size()) || (!where.first.empty() && cw >= h.size()))
    return out;
  std::vector<std::string> row;
  while (csv.Next(&row)) {
    if (!where.first.empty() && row[cw] != where.second) continue;
    // A row whose x or y is not a number (early's "full" motion) is not a point of the line.
    char *ex = nullptr, *ey = nullptr;
    const double vx = std::strtod(row[cx].c_str(), &ex), vy = std::strtod(row[cy].c_str(), &ey);
    if (row[cx].empty() || row[cy].empty() || *ex != '\0' || *ey != '\0' || !std::isfinite(vx) || !std::isfinite(vy))
      continue;
    const std::string name = by.empty() ? y : row[cb];
    auto it = std::find_if(out.begin(), out.end(), [&](const Series& s) { return s.name == name; });
    if (it == out.end()) it = out.insert(out.end(), Series{name, {}, {}});
    it->x.push_back(vx);
    it->y.push_back(vy);
  }
  return out;
}

void RunSection(Page& page, const fs::path& run, const std::string& name) {
  page.Raw("<section id=\"" + Anchor("model-" + name) + "\">");
  page.H(3, "model " + name);
  const nlohmann::json m = ReadJson(run / "metrics.json");
  if (m.is_null()) return page.Missing(run / "metrics.json");
  const nlohmann::json model = m.value("model", nlohmann::json::object());
  if (m.contains("test")) {
    const auto& t = m["test"];
    std::ostringstream s;
    s << "test split, " << t.value("n", 0) << " motions: <b>top-1 " << Num(t, "top1_accuracy")
      << "</b>, one-vs-rest (the paper's "
      << "accuracy) " << Num(t, "ovr_accuracy_paper") << ", macro precision " << Num(t, "macro_precision")
      << ", recall " << Num(t, "macro_recall") << ", F1 " << Num(t, "macro_f1") << ", column "
      << Num(t, "column_accuracy") << ", row " << Num(t, "row_accuracy");
    page.P(s.str());
  }
  if (m.contains("cv") && m["cv"].value("folds", 0) > 0) {
    const auto& cv = m["cv"];
    page.P("cross-validation, " + std::to_string(cv["folds"].get<int>()) + " folds: top-1 " + MeanSd(cv, "top1") +
           ", one-vs-rest " + MeanSd(cv, "ovr_accuracy_paper") + ", macro-F1 " + MeanSd(cv, "macro_f1"));
    page.Table(run / "cv_folds.csv", "cross-validation folds (" + name + ")");
  }
  if (fs::exists(run / "lopo.csv")) page.Table(run / "lopo.csv", "leave one participant out (" + name + ")");
  if (m.contains("test") && m["test"].contains("classes")) {
    std::ostringstream t;
    t << "<div class=scroll><table><caption>per class, test split (" << Escape(name)
      << ")</caption><tr><th>class</th><th>support</th>"
      << "<th>precision</th><th>recall</th><th>F1</th></tr>\n";
    for (const auto& c : m["test"]["classes"]) {
      t << "<tr><td>" << Escape(c.value("name", "")) << "</td><td>" << c.value("support", 0) << "</td><td>"
        << Num(c, "precision") << "</td><td>" << Num(c, "recall") << "</td><td>" << Num(c, "f1") << "</td></tr>\n";
    }
    t << "</table></div>\n";
    page.Raw(t.str());
  }
  if (fs::exists(run / "confusion.png"))
    page.Figure(run / "confusion.png", "confusion matrix, test split (" + name + ")");
  if (fs::exists(run / "history.csv")) {
    std::vector<Series> loss = CsvSeries(run / "history.csv", "", "epoch", "train_loss");
    std::vector<Series> val = CsvSeries(run / "history.csv", "", "epoch", "val_loss");
    for (Series& c : loss) c.name = "training";
    for (Series& c : val) c.name = "validation";
    loss.insert(loss.end(), val.begin(), val.end());
    Chart(page, "learning-" + name, "learning curves of the deployed network's fit (" + name + ")", "epoch", "loss",
          loss, 0.0);
  } else if (fs::exists(run / "learning_curve.png")) {
    page.Figure(run / "learning_curve.png", "learning curves of the deployed network's fit (" + name + ")");
  }
  if (fs::exists(run / "early")) {
    page.Figure(run / "early" / "early.png", "early prediction (" + name + ")");
    page.Table(run / "early" / "early_time.csv", "against the time observed after onset (" + name + ")");
    page.Table(run / "early" / "early_fraction.csv", "against the fraction of the motion (" + name + ")");
    page.Table(run / "early" / "early_stopping.csv", "confidence stopping rule (" + name + ")");
  }
  page.Raw("</section>\n");
}

// One model of the page: its folder, its name, its metrics.json and run.json (null when
// missing: a baseline writes no run.json).
struct ModelRun {
  fs::path dir;
  std::string name;
  nlohmann::json metrics, run;
};

const nlohmann::json& Field(const nlohmann::json& j, const char* key) {
  static const nlohmann::json kNull;
  return j.is_object() && j.contains(key) ? j[key] : kNull;
}

std::string Text(const nlohmann::json& j, const char* key) {
  const nlohmann::json& v = Field(j, key);
  if (v.is_string()) return v.get<std::string>();
  if (v.is_number_float()) {
    char b[32];
    std::snprintf(b, sizeof(b), "%g", v.get<double>());
    return b;
  }
  if (v.is_number() || v.is_boolean()) return v.dump();
  return "";
}

// What a run deployed, in words ("blend (network weight 0.8)"), and why (metrics.json's
// choice); a baseline's metrics.json names its model ("gradient-boosted trees (XGBoost ...)").
std::pair<std::string, std::string> Deployed(const nlohmann::json& m) {
  if (Field(m, "model").is_string()) return {m["model"].get<std::string>(), ""};
  const nlohmann::json& d = Field(m, "deployed");
  if (d.is_string()) return {d.get<std::string>(), ""};
  std::string kind = Text(d, "deployed");
  if (kind == "blend" && Field(d, "network_weight").is_number()) {
    char b[48];
    std::snprintf(b, sizeof(b), " (network weight %.2g)", Field(d, "network_weight").get<double>());
    kind += b;
  }
  return {kind.empty() ? "network" : kind, Text(d, "reason")};
}

// The sensors a run used: "face,imu,depth" (a network run's model config, a baseline's own).
std::string Sensors(const nlohmann::json& m) {
  const std::string own = Text(m, "modalities");
  return own.empty() ? Text(Field(m, "model"), "modalities") : own;
}

// The dataset a run was trained on, read back for the summary (null when it is not there).
nlohmann::json DatasetOf(const nlohmann::json& m) {
  const std::string dir = Text(m, "dataset");
  if (dir.empty()) return nlohmann::json();
  return ReadJson(fs::path(dir) / "dataset.json");
}

// The summary: what was trained on what, and one row per model with its test and
// cross-validation figures; the paper's Table 3 beside them where the data is the simulated study.
void Summary(Page& page, const std::vector<ModelRun>& runs) {
  page.Raw("<section id=summary>");
  page.H(2, "Summary");
  const nlohmann::json* first = nullptr;
  for (const ModelRun& r : runs) {
    if (r.metrics.is_object()) {
      first = &r.metrics;
      break;
    }
  }
  std::string study;
  if (first) {
    const nlohmann::json ds = DatasetOf(*first);
    std::ostringstream t;
    t << "Trained on <code>" << Escape(Text(*first, "dataset")) << "</code>";
    if (ds.is_object()) {
      study = Text(ds, "study");
      std::vector<int> people;
      size_t motions = 0;
      for (const auto& mo : Field(ds, "motions")) {
        ++motions;
        if (mo.contains("participant") && mo["participant"].is_number_integer()) people.push_back(mo["participant"]);
      }
      std::sort(people.begin(), people.end());
      people.erase(std::unique(people.begin(), people.end()), people.end());
      t << " (" << (study.empty() ? "recordings" : Escape(study)) << ": " << motions << " motions of " << people.size()
        << " participant" << (people.size() == 1 ? "" : "s") << ", windows of " << Escape(Text(ds, "window")) << ")";
    }
    t << "; protocol " << Escape(Text(*first, "protocol")) << ", preset "
      << Escape(Text(Field(*first, "model"), "preset")) << ", seed " << Escape(Text(*first, "seed"))
      << ". Each model deploys what its validation chose (network, trees or a blend); the xgboost_ rows are the "
         "tree baselines.";
    page.P(t.str());
  }
  const bool paper = study.rfind("simulated study (paper", 0) == 0;
  std::ostringstream t;
  t << "<div class=scroll><table id=summary-table><caption>the models: test split and cross-validation";
  if (paper) t << ", beside the paper's Table 3 (macro-F1 and one-vs-rest accuracy, 0.5 s windows)";
  t << "</caption>\n<tr><th>model</th><th>sensors</th><th>deployed</th><th>test motions</th><th>test top-1</th>"
    << "<th>test macro-F1</th><th>cross-validation top-1</th><th>cross-validation macro-F1</th>";
  if (paper) t << "<th>paper macro-F1</th><th>test one-vs-rest</th><th>paper accuracy</th>";
  t << "</tr>\n";
  for (const ModelRun& r : runs) {
    const nlohmann::json& m = r.metrics;
    const nlohmann::json& test = Field(m, "test");
    const nlohmann::json& cv = Field(m, "cv");
    const bool folds = Field(cv, "folds").is_number() && cv["folds"].get<int>() > 0;  // cross-validated
    const auto [kind, reason] = Deployed(m);
    t << "<tr data-model=\"" << Escape(r.name) << "\"><td><a href=\"#" << Anchor("model-" + r.name) << "\">"
      << Escape(r.name) << "</a></td><td>" << Escape(Sensors(m)) << "</td><td"
      << (reason.empty() ? "" : " title=\"" + Escape(reason) + "\"") << ">" << Escape(kind) << "</td><td>"
      << Text(test, "n") << "</td><td data-key=test-top1>" << Num(test, "top1_accuracy")
      << "</td><td data-key=test-macro-f1>" << Num(test, "macro_f1") << "</td><td data-key=cv-top1>"
      << (folds ? MeanSd(cv, "top1") : "-") << "</td><td data-key=cv-macro-f1>"
      << (folds ? MeanSd(cv, "macro_f1") : "-") << "</td>";
    if (paper) {
      std::string key = Sensors(m);
      std::replace(key.begin(), key.end(), ',', '+');
      const study::PaperScores* ps = nullptr;
      for (const study::PaperScores& p : study::PaperTable3()) {
        if (p.model == key) ps = &p;
      }
      t << "<td data-key=paper-macro-f1>" << (ps ? Fixed3(ps->macro_f1) : "-") << "</td><td>"
        << Num(test, "ovr_accuracy_paper") << "</td><td>" << (ps ? Fixed3(ps->ovr_accuracy) : "-") << "</td>";
    }
    t << "</tr>\n";
  }
  t << "</table></div>\n";
  page.Raw(t.str());
  if (!study.empty() && !paper) {
    page.P("The data is a " + Escape(study) +
           ", not the paper's difficulty: its figures are not the paper's Table 3's.");
  }
  // Choices for new people that could not be made across people (one training participant).
  for (const ModelRun& r : runs) {
    int within = 0, choices = 0;
    auto count = [&](const nlohmann::json& choice) {
      const std::string v = Text(choice, "validation");
      if (v.empty()) return;
      ++choices;
      within += v.find("not across people") != std::string::npos ? 1 : 0;
    };
    count(Field(r.metrics, "deployed"));
    for (const auto& person : Field(r.metrics, "participants")) count(Field(person, "choice"));
    if (within > 0) {
      page.P("<b>" + Escape(r.name) + "</b>: " + std::to_string(within) + " of " + std::to_string(choices) +
             " deployed-model choices had one training participant, so they were made on folds of that person's "
             "own motions, not across people: they cannot show how a candidate does on someone else.");
    }
  }
  page.Raw("</section>\n");
}

// Per participant: each model's test-split top-1 on each person's motions (predictions.csv).
void Participants(Page& page, const std::vector<ModelRun>& runs) {
  std::map<std::string, std::map<std::string, std::pair<int, int>>> right;  // participant -> model -> (right, n)
  std::vector<std::string> models;
  for (const ModelRun& r : runs) {
    const fs::path p = r.dir / "predictions.csv";
    if (!fs::exists(p)) continue;
    CsvReader csv(p.string());
    const auto& h = csv.header();
    const auto col = [&](const char* name) {
      return static_cast<size_t>(std::find(h.begin(), h.end(), name) - h.begin());
    };
    const size_t who = col("participant"), truth = col("true"), said = col("predicted");
    if (who >= h.size() || truth >= h.size() || said >= h.size()) continue;
    models.push_back(r.name);
    std::vector<std::string> row;
    while (csv.Next(&row)) {
      auto& c = right[row[who]][r.name];
      c.first += row[truth] == row[said];
      ++c.second;
    }
  }
  page.Raw("<section id=participants>");
  page.H(2, "Per participant");
  if (models.empty()) {
    page.P("No model wrote predictions of its test split (predictions.csv).");
    return page.Raw("</section>\n");
  }
  std::ostringstream t;
  t << "<div class=scroll><table id=participants-table><caption>test-split top-1 on each participant's motions "
       "(right / motions)</caption>\n<tr><th>participant</th>";
  for (const std::string& m : models) t << "<th>" << Escape(m) << "</th>";
  t << "</tr>\n";
  for (const auto& [who, by] : right) {
    t << "<tr><td>" << Escape(who) << "</td>";
    for (const std::string& m : models) {
      const auto it = by.find(m);
      if (it == by.end()) {
        t << "<td>-</td>";
      } else {
        t << "<td>" << Fixed3(static_cast<double>(it->second.first) / it->second.second) << " (" << it->second.first
          << " / " << it->second.second << ")</td>";
      }
    }
    t << "</tr>\n";
  }
  t << "</table></div>\n";
  page.Raw(t.str());
  page.Raw("</section>\n");
}

// The runs' settings and provenance: hyperparameters, software revision and command line.
void Settings(Page& page, const std::vector<ModelRun>& runs) {
  page.Raw("<section id=settings>");
  page.H(2, "Run settings");
  for (const ModelRun& r : runs) {
    // A run's settings are in its run.json; a baseline's in its metrics.json.
    const nlohmann::json& from = r.run.is_object() ? r.run : r.metrics;
    if (!from.is_object()) continue;
    const nlohmann::json& h = r.run.is_object() ? Field(r.run, "hyperparameters") : Field(r.metrics, "parameters");
    const nlohmann::json& sw = Field(from, "software");
    std::ostringstream t;
    t << "<details><summary>" << Escape(r.name);
    if (sw.is_object()) {
      t << ": reachcast " << Escape(Text(sw, "version")) << ", revision <code>" << Escape(Text(sw, "git_revision"))
        << "</code>";
    }
    t << "</summary>\n";
    if (!Text(from, "command_line").empty()) t << "<p><code>" << Escape(Text(from, "command_line")) << "</code></p>\n";
    t << "<div class=scroll><table class=settings><tr><th>setting</th><th>value</th></tr>\n";
    if (h.is_object()) {
      for (const auto& [k, v] : h.items()) {
        t << "<tr><td>" << Escape(k) << "</td><td>" << Escape(v.is_string() ? v.get<std::string>() : v.dump())
          << "</td></tr>\n";
      }
    }
    t << "</table></div></details>\n";
    page.Raw(t.str());
  }
  page.Raw("</section>\n");
}

}  // namespace

ReportSummary WriteReport(const ReportOptions& o, const std::string& path) {
  const fs::path run(o.run);
  const bool comparison = fs::exists(run / "comparison.csv");
  if (!comparison && !fs::exists(run / "metrics.json")) {
    throw InputError(o.run, "folder", "no metrics.json, no comparison.csv", "neither a run nor a comparison");
  }
  fs::path an = o.analysis.empty() ? run.parent_path() / "analysis" : fs::path(o.analysis);
  const bool analysis = fs::exists(an);
  std::vector<ModelRun> runs;
  if (comparison) {
    for (const auto& e : fs::directory_iterator(run)) {
      if (e.is_directory() && fs::exists(e.path() / "metrics.json"))
        runs.push_back({e.path(), e.path().filename().string(), {}});
    }
    std::sort(runs.begin(), runs.end(), [](const ModelRun& a, const ModelRun& b) { return a.name < b.name; });
  } else {
    runs.push_back({run, run.filename().string(), {}});
  }
  for (ModelRun& r : runs) {
    r.metrics = ReadJson(r.dir / "metrics.json");
    r.run = ReadJson(r.dir / "run.json");
  }
  ReportSummary s;
  s.path = path;
  Page page(&s);
  char when[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(when, sizeof(when), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
  page.Raw(
      "<!doctype html>\n<html lang=en><head><meta charset=utf-8>"
      "<meta name=viewport content=\"width=device-width, initial-scale=1\"><title>" +
      Escape(o.title) +
      "</title>\n<style>body{font-family:sans-serif;max-width:1400px;margin:1em auto;padding:0 1em;color:#222}"
      "table{border-collapse:collapse;margin:0.6em 0 1.2em;font-size:90%}td,th{border:1px solid #bbb;"
      "padding:2px 6px;text-align:right}th{background:#eee}caption{text-align:left;font-weight:bold;"
      "padding:4px 0}.scroll{max-width:100%;overflow-x:auto}"
      "figure{display:inline-block;margin:0.5em;max-width:100%}img{max-width:100%;border:1px solid #ddd}"
      "nav ol{columns:2}details{margin:0.4em 0}summary{cursor:pointer}table.settings td,td:first-child{text-align:left}"
      ".missing{color:#a00}.note{color:#555;font-size:90%}"
      "div.chart{display:inline-block;position:relative;margin:0.5em;max-width:100%}div.chart svg{max-width:100%;"
      "height:auto}.legend button{margin:2px;border:1px solid #bbb;background:#fff;cursor:pointer}"
      ".legend button[aria-pressed=false]{opacity:0.4}.legend span{display:inline-block;width:10px;height:10px;"
      "margin-right:4px}.tip{visibility:hidden;position:absolute;top:0;right:0;background:#333;color:#fff;"
      "padding:2px 6px;font-size:12px}</style></head><body>\n");
  page.H(1, o.title);
  page.P("written by reachcast " REACHCAST_VERSION " (revision <code>" + Escape(GitRevision()) + "</code>) on " +
         std::string(when) + " from <code>" + Escape(o.run) + "</code>" +
         (analysis ? " and <code>" + Escape(an.string()) + "</code>" : std::string()));
  std::ostringstream nav;
  nav << "<nav><h2>Contents</h2><ol><li><a href=\"#summary\">Summary</a></li>";
  if (analysis) nav << "<li><a href=\"#analysis\">Motion analysis</a></li>";
  nav << "<li><a href=\"#evaluation\">Evaluation</a></li><li><a href=\"#participants\">Per participant</a></li>";
  for (const ModelRun& r : runs) {
    nav << "<li><a href=\"#" << Anchor("model-" + r.name) << "\">model " << Escape(r.name) << "</a></li>";
  }
  nav << "<li><a href=\"#settings\">Run settings</a></li></ol></nav>\n";
  page.Raw(nav.str());
  Summary(page, runs);
  page.Raw(
      "<p class=note>Top-1 is the ordinary accuracy. The paper's \"accuracy\" is the one-vs-rest accuracy averaged "
      "over the classes, which for K classes equals 1 - 2 (1 - top-1) / K (0.802 at chance for nine classes); "
      "both are given, labelled. Column and row: accuracy of the left / centre / right and top / middle / bottom "
      "decisions.</p>\n");
  if (analysis) {
    page.Raw("<section id=analysis>");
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
    page.Raw("<details><summary>Tukey HSD, every pair</summary>");
    page.Table(an / "tukey.csv", "Tukey HSD, every pair", 40);
    page.Raw("</details>\n");
    page.Figure(an / "sad_all.png", "SAD motion image, all motions");
    page.Figure(an / "sad_by_region.png", "SAD motion images by region");
    page.Raw("</section>\n");
  }
  page.Raw("<section id=evaluation>");
  page.H(2, "Evaluation");
  if (comparison) {
    page.Table(run / "comparison.csv", "the paper's comparison: unimodal baselines and late fusion, same protocol");
    if (fs::exists(run / "paired_test.csv")) {
      page.Table(run / "paired_test.csv",
                 "paired on the test split: each model against its tree baseline, each fusion against its best single "
                 "branch (motions right, motions only one got right, exact McNemar p)");
    }
    if (fs::exists(run / "early_comparison.csv")) {
      const fs::path early = run / "early_comparison.csv";
      Chart(page, "early-top1", "early prediction: top-1 accuracy of every model", "seconds observed after onset",
            "top-1", CsvSeries(early, "model", "at", "top1", {"axis", "time"}));
      Chart(page, "early-column", "early prediction: column accuracy of every model", "seconds observed after onset",
            "column accuracy", CsvSeries(early, "model", "at", "column_accuracy", {"axis", "time"}));
    } else if (fs::exists(run / "early_top1.png")) {
      page.Figure(run / "early_top1.png", "early prediction: top-1 accuracy of every model");
      page.Figure(run / "early_column.png", "early prediction: column accuracy of every model");
    }
  }
  page.Raw("</section>\n");
  Participants(page, runs);
  for (const ModelRun& r : runs) RunSection(page, r.dir, r.name);
  Settings(page, runs);
  page.Raw(std::string("<script>") + kChartScript + "</script>\n</body></html>\n");
  WriteFileAtomic(path, page.str());
  return s;
}

}  // namespace reachcast::analysis
