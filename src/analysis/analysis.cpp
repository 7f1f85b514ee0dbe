// The motion analysis (analysis.h): Table 1's timing statistics, the one-way ANOVA, Tukey's HSD
// and the SAD motion images, computed from a study's recordings and written as CSV, JSON and figures.
#include "reachcast/analysis/analysis.h"
#include "reachcast/core/json_text.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "figures.h"
#include "reachcast/core/error.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/recording.h"
#include "reachcast/study/facts.h"
#include "reachcast/io/files.h"
#include "reachcast/io/png.h"

namespace fs = std::filesystem;

namespace reachcast::analysis {

AnalysisResult AnalyzeDurations(const std::vector<Annotation>& rows, double alpha) {
  AnalysisResult r;
  std::vector<std::vector<double>> groups(kNumRegions);
  std::vector<double> all;
  for (const Annotation& a : rows) {
    groups[RegionIndex(a.target)].push_back(a.DurationSeconds());
    all.push_back(a.DurationSeconds());
  }
  for (Region g : AllRegions()) r.classes.emplace_back(RegionToString(g));
  for (const auto& g : groups) r.table.push_back(stats::Describe(g));
  r.all = stats::Describe(all);
  std::vector<std::vector<double>> present;
  for (const auto& g : groups) {
    if (!g.empty()) present.push_back(g);
  }
  if (present.size() != groups.size()) {
    throw InputError("annotations", "target", "", "every region needs at least one motion for the ANOVA and Tukey HSD");
  }
  r.anova = stats::OneWayAnova(groups);
  r.tukey = stats::TukeyHsd(groups, alpha);
  return r;
}

std::string AnalysisResult::Table1Text() const {
  std::ostringstream s;
  char b[160];
  std::snprintf(b, sizeof(b), "  %-4s %5s %6s %6s %6s %6s %6s\n", "", "N", "mean", "median", "max", "min", "SD");
  s << b;
  for (size_t i = 0; i < classes.size(); ++i) {
    const auto& d = table[i];
    std::snprintf(b, sizeof(b), "  %-4s %5zu %6.2f %6.2f %6.2f %6.3f %6.3f\n", classes[i].c_str(), d.n, d.mean,
                  d.median, d.max, d.min, d.sd);
    s << b;
  }
  std::snprintf(b, sizeof(b), "  %-4s %5zu %6.2f\n", "all", all.n, all.mean);
  s << b;
  return s.str();
}

std::string AnalysisResult::AnovaLine() const {
  char b[160];
  std::snprintf(b, sizeof(b), "one-way ANOVA across regions: F(%d, %d) = %.2f, p = %.3g", anova.df_between,
                anova.df_within, anova.f, anova.p);
  return b;
}

namespace {

// Collects the first n depth frames at or after each onset of a bag.
struct SadCollector : RecordingVisitor {
  std::vector<TimeNs> onsets;
  int n = 10;
  std::vector<std::vector<DepthFrame>> frames;
  void OnDepth(DepthFrame&& f) override {
    for (size_t i = 0; i < onsets.size(); ++i) {
      if (f.stamp >= onsets[i] && static_cast<int>(frames[i].size()) < n) frames[i].push_back(f);
    }
  }
};

// Sum over consecutive frames of |D_k - D_(k-1)| in millimetres, where both read.
cv::Mat Sad(const std::vector<DepthFrame>& fr) {
  cv::Mat sad = cv::Mat::zeros(fr.front().height, fr.front().width, CV_32F);
  for (size_t k = 1; k < fr.size(); ++k) {
    if (fr[k].width != fr[0].width || fr[k].height != fr[0].height) continue;
    float* out = sad.ptr<float>();
    for (size_t i = 0; i < fr[k].depth_mm.size(); ++i) {
      const uint16_t a = fr[k].depth_mm[i], b = fr[k - 1].depth_mm[i];
      if (a && b) out[i] += static_cast<float>(std::abs(int(a) - int(b)));
    }
  }
  return sad;
}

double Percentile(const cv::Mat& m, double q) {
  std::vector<float> v(m.begin<float>(), m.end<float>());
  if (v.empty()) return 1.0;
  std::nth_element(v.begin(), v.begin() + static_cast<long>(q * (v.size() - 1)), v.end());
  return std::max(1.0f, v[static_cast<size_t>(q * (v.size() - 1))]);
}

void WriteCsvAndJson(const AnalysisResult& r, const std::string& out, std::vector<std::string>* files) {
  std::ostringstream t1;
  t1 << "region,n,mean_s,median_s,max_s,min_s,sd_s\n";
  nlohmann::ordered_json j1 = nlohmann::json::array();
  for (size_t i = 0; i < r.classes.size(); ++i) {
    const auto& d = r.table[i];
    char b[200];
    std::snprintf(b, sizeof(b), "%s,%zu,%.6f,%.6f,%.6f,%.6f,%.6f\n", r.classes[i].c_str(), d.n, d.mean, d.median, d.max,
                  d.min, d.sd);
    t1 << b;
    const study::RegionTiming& p = study::PaperTable1()[i];
    j1.push_back(
        {{"region", r.classes[i]},
         {"n", d.n},
         {"mean", d.mean},
         {"median", d.median},
         {"max", d.max},
         {"min", d.min},
         {"sd", d.sd},
         {"paper",
          {{"n", p.n}, {"mean", p.mean}, {"median", p.median}, {"max", p.max}, {"min", p.min}, {"sd", p.sd}}}});
  }
  WriteFileAtomic((fs::path(out) / "table1.csv").string(), t1.str());
  nlohmann::ordered_json t1j = {{"unit", "seconds, annotated onset to end"},
                                {"regions", j1},
                                {"all", {{"n", r.all.n}, {"mean", r.all.mean}, {"sd", r.all.sd}}}};
  WriteFileAtomic((fs::path(out) / "table1.json").string(),
                  JsonText(t1j, (fs::path(out) / "table1.json").string(), 2) + "\n");
  nlohmann::ordered_json a = {{"test", "one-way ANOVA of reaching time across regions"},
                              {"F", r.anova.f},
                              {"df_between", r.anova.df_between},
                              {"df_within", r.anova.df_within},
                              {"p", r.anova.p},
                              {"ss_between", r.anova.ss_between},
                              {"ss_within", r.anova.ss_within},
                              {"paper",
                               {{"F", study::PaperAnova::kF},
                                {"df_between", study::PaperAnova::kDfBetween},
                                {"df_within", study::PaperAnova::kDfWithin},
                                {"p", "< .001"}}}};
  WriteFileAtomic((fs::path(out) / "anova.json").string(),
                  JsonText(a, (fs::path(out) / "anova.json").string(), 2) + "\n");
  std::ostringstream tk;
  tk << "group1,group2,meandiff_s,p_adj,lower_s,upper_s,reject\n";
  nlohmann::ordered_json tj = nlohmann::json::array();
  for (const auto& p : r.tukey.pairs) {
    char b[200];
    std::snprintf(b, sizeof(b), "%s,%s,%.6f,%.6g,%.6f,%.6f,%s\n", r.classes[p.i].c_str(), r.classes[p.j].c_str(),
                  p.mean_diff, p.p_adj, p.ci_low, p.ci_high, p.reject ? "true" : "false");
    tk << b;
    tj.push_back({{"group1", r.classes[p.i]},
                  {"group2", r.classes[p.j]},
                  {"meandiff", p.mean_diff},
                  {"p_adj", p.p_adj},
                  {"lower", p.ci_low},
                  {"upper", p.ci_high},
                  {"reject", p.reject}});
  }
  WriteFileAtomic((fs::path(out) / "tukey.csv").string(), tk.str());
  nlohmann::ordered_json tkj = {
      {"alpha", r.tukey.alpha},
      {"q_critical", r.tukey.q_critical},
      {"pairs", tj},
      {"note", "meandiff = mean(group1) - mean(group2); Tukey-Kramer; p from the studentized range"}};
  WriteFileAtomic((fs::path(out) / "tukey.json").string(),
                  JsonText(tkj, (fs::path(out) / "tukey.json").string(), 2) + "\n");
  for (const char* f : {"table1.csv", "table1.json", "anova.json", "tukey.csv", "tukey.json"}) files->push_back(f);
}

void WritePng(const std::string& out, const std::string& name, const cv::Mat& m, std::vector<std::string>* files) {
  WritePngFile((fs::path(out) / name).string(), m);
  files->push_back(name);
}

}  // namespace

void WritePngFile(const std::string& path, const cv::Mat& image) {
  const int depth = image.depth();
  if (image.dims != 2 || (depth != CV_8U && depth != CV_16U)) {
    throw InputError(path, "image type", std::to_string(image.type()), "a PNG holds 8- or 16-bit unsigned samples");
  }
  PngImage png;
  png.width = image.cols;
  png.height = image.rows;
  png.channels = image.channels();
  png.bit_depth = depth == CV_8U ? 8 : 16;
  const size_t row = image.cols * image.elemSize();
  png.pixels.resize(row * image.rows);
  for (int y = 0; y < image.rows; ++y) std::memcpy(png.pixels.data() + row * y, image.ptr(y), row);
  WriteFileAtomic(path, EncodePng(png, path));
}

void WriteConfusionFigure(const std::vector<std::string>& names, const std::vector<std::vector<int>>& counts,
                          const std::vector<std::vector<double>>& pct, const std::string& path) {
  WritePngFile(path, ConfusionFigure(names, counts, pct));
}

namespace {
// Curves as the line chart's series, and the range of their x values (0..1 when empty).
std::vector<Series> ToSeries(const std::vector<Curve>& curves, double* lo, double* hi) {
  std::vector<Series> s;
  *lo = 1e9;
  *hi = -1e9;
  for (const Curve& c : curves) {
    s.push_back({c.name, c.x, c.y});
    for (double x : c.x) *lo = std::min(*lo, x), *hi = std::max(*hi, x);
  }
  if (*lo > *hi) *lo = 0, *hi = 1;
  return s;
}
}  // namespace

void WriteLearningCurveFigure(const std::vector<Curve>& losses, const std::vector<Curve>& scores,
                              const std::string& path) {
  double l0, l1, s0, s1;
  const auto sl = ToSeries(losses, &l0, &l1), ss = ToSeries(scores, &s0, &s1);
  const double x1 = std::max({10.0, l1, s1});  // at least ten epochs wide: whole-epoch ticks
  double y_max = 0;
  for (const Curve& c : losses) {
    for (double y : c.y) {
      if (std::isfinite(y)) y_max = std::max(y_max, y);
    }
  }
  // The loss axis up to the next half unit above the largest finite loss.
  y_max = std::max(0.5, std::ceil(y_max * 2) / 2);
  const cv::Mat a = LineChart("loss against the epoch", "epoch", "cross-entropy", sl, 1.0, x1, y_max);
  const cv::Mat b = LineChart("validation score against the epoch", "epoch", "macro-F1", ss, 1.0, x1);
  cv::Mat m;
  cv::hconcat(a, b, m);
  WritePngFile(path, m);
}

void WriteEarlyFigure(const std::string& score, const std::vector<Curve>& by_time,
                      const std::vector<Curve>& by_fraction, const std::string& path) {
  double t0, t1, f0, f1;
  const auto st = ToSeries(by_time, &t0, &t1), sf = ToSeries(by_fraction, &f0, &f1);
  const cv::Mat a =
      LineChart(score + " against the time observed after onset", "observed time after onset, s", score, st, 0.0, t1);
  const cv::Mat b = LineChart(score + " against the share of the motion observed", "fraction of the motion completed",
                              score, sf, 0.0, 1.0);
  cv::Mat m;
  cv::hconcat(a, b, m);
  WritePngFile(path, m);
}

AnalysisResult RunAnalysis(const AnalyzeOptions& o, const std::string& final_out) {
  const std::string ann = o.annotations.empty() ? (fs::path(o.recordings) / "annotations.csv").string() : o.annotations;
  const std::vector<Annotation> rows = ReadAnnotations(ann);
  if (rows.empty()) throw InputError(ann, "rows", "0", "no motions in the annotation file");
  AnalysisResult r = AnalyzeDurations(rows, o.alpha);
  // One output: built under OUT.partial, the folder appears whole (an earlier analysis there
  // is replaced then).
  AtomicDirectory dir(final_out, [](const std::string& p) { return fs::exists(fs::path(p) / "table1.csv"); });
  const std::string& out = dir.staging();
  std::error_code ec;
  WriteCsvAndJson(r, out, &r.files);

  std::vector<std::vector<double>> groups(kNumRegions);
  for (const Annotation& a : rows) groups[RegionIndex(a.target)].push_back(a.DurationSeconds());
  std::vector<double> paper;
  for (const auto& p : study::PaperTable1()) paper.push_back(p.mean);
  WritePng(out, "reaching_times.png", BoxPlotFigure(r.classes, groups, paper, "Reaching time by region"), &r.files);
  WritePng(out, "tukey_shelf.png", TukeyShelfFigure(r.classes, r.tukey), &r.files);

  if (o.sad) {
    std::map<std::string, std::vector<Annotation>> by_bag;
    for (const Annotation& a : rows) by_bag[a.bag].push_back(a);
    cv::Mat total;
    std::vector<cv::Mat> region_sum(kNumRegions);
    std::vector<int> region_n(kNumRegions, 0);
    if (o.sad_per_motion) fs::create_directories(fs::path(out) / "sad", ec);
    for (auto& [bag, motions] : by_bag) {
      SadCollector c;
      c.n = o.sad_frames;
      RecordingReadOptions ro;
      ro.topics = o.topics;
      ro.face = ro.imu = ro.cues = false;
      for (const Annotation& a : motions) {
        c.onsets.push_back(a.onset);
        ro.ranges.emplace_back(a.onset, a.onset + SecondsToNs((o.sad_frames + 0.5) / 15.0));
      }
      std::sort(ro.ranges.begin(), ro.ranges.end());
      c.frames.resize(motions.size());
      VisitRecording(SessionRecordingPath(o.recordings, bag), ro, c);
      for (size_t i = 0; i < motions.size(); ++i) {
        if (c.frames[i].size() < 2) continue;
        const cv::Mat sad = Sad(c.frames[i]);
        if (total.empty()) total = cv::Mat::zeros(sad.size(), CV_32F);
        if (sad.size() != total.size()) continue;
        total += sad;
        const int g = RegionIndex(motions[i].target);
        if (region_sum[g].empty()) region_sum[g] = cv::Mat::zeros(sad.size(), CV_32F);
        region_sum[g] += sad;
        ++region_n[g];
        ++r.sad_motions;
        if (o.sad_per_motion) {
          char name[64];
          std::snprintf(name, sizeof(name), "sad/p%02d_s%d_t%02d_%s.png", motions[i].participant, motions[i].set,
                        motions[i].trial, std::string(RegionToString(motions[i].target)).c_str());
          WritePng(out, name, SadFigure(sad, name + 4, Percentile(sad, 0.99)), &r.files);
        }
      }
    }
    if (r.sad_motions > 0) {
      const cv::Mat mean = total / r.sad_motions;
      WritePng(out, "sad_all.png",
               SadFigure(mean, "SAD, mean of " + std::to_string(r.sad_motions) + " motions", Percentile(mean, 0.99)),
               &r.files);
      std::vector<cv::Mat> tiles;
      double scale = 1;
      for (int g = 0; g < kNumRegions; ++g) {
        if (region_n[g]) scale = std::max(scale, Percentile(region_sum[g] / region_n[g], 0.99));
      }
      for (int g = 0; g < kNumRegions; ++g) {
        const cv::Mat m = region_n[g] ? cv::Mat(region_sum[g] / region_n[g]) : cv::Mat::zeros(total.size(), CV_32F);
        tiles.push_back(SadFigure(m, r.classes[g] + " (" + std::to_string(region_n[g]) + ")", scale));
      }
      WritePng(out, "sad_by_region.png", Montage(tiles, 3), &r.files);
    }
  }
  dir.Commit();
  return r;
}

}  // namespace reachcast::analysis
