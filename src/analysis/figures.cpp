// The analysis' and the evaluation's figures (figures.h), drawn with OpenCV and written as PNG:
// box plots, the Tukey map on the shelf, confusion matrices, early-prediction and learning curves.
#include "figures.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>

namespace reachcast::analysis {
namespace {

const cv::Scalar kBlack(0, 0, 0), kGrey(170, 170, 170), kLight(225, 225, 225), kRed(40, 40, 210), kBlue(200, 90, 20),
    kWhite(255, 255, 255);

void Text(cv::Mat& m, const std::string& s, cv::Point p, double scale = 0.5, const cv::Scalar& c = kBlack,
          int thick = 1) {
  cv::putText(m, s, p, cv::FONT_HERSHEY_SIMPLEX, scale, c, thick, cv::LINE_AA);
}

using stats::Quantile;

}  // namespace

cv::Mat BoxPlotFigure(const std::vector<std::string>& names, const std::vector<std::vector<double>>& values,
                      const std::vector<double>& paper_means, const std::string& title) {
  const int w = 900, h = 520, left = 70, right = 20, top = 50, bottom = 60;
  cv::Mat m(h, w, CV_8UC3, kWhite);
  double lo = 1e9, hi = -1e9;
  for (const auto& v : values)
    for (double x : v) lo = std::min(lo, x), hi = std::max(hi, x);
  if (lo > hi) lo = 0, hi = 1;
  lo = std::floor(lo * 4) / 4 - 0.25;
  hi = std::ceil(hi * 4) / 4 + 0.25;
  auto y_of = [&](double v) { return static_cast<int>(top + (h - top - bottom) * (hi - v) / (hi - lo)); };
  for (double t = std::ceil(lo * 4) / 4; t <= hi + 1e-9; t += 0.25) {
    cv::line(m, {left, y_of(t)}, {w - right, y_of(t)}, kLight, 1);
    char b[16];
    std::snprintf(b, sizeof(b), "%.2f", t);
    Text(m, b, {10, y_of(t) + 5}, 0.45);
  }
  Text(m, title, {left, 30}, 0.65, kBlack, 2);
  Text(m, "s", {30, top - 10}, 0.5);
  const int n = static_cast<int>(names.size());
  const double slot = double(w - left - right) / std::max(1, n);
  for (int i = 0; i < n; ++i) {
    const int cx = static_cast<int>(left + slot * (i + 0.5));
    Text(m, names[i], {cx - 12, h - bottom + 25}, 0.55);
    const auto& v = values[i];
    if (v.empty()) continue;
    const double q1 = Quantile(v, 0.25), q2 = Quantile(v, 0.5), q3 = Quantile(v, 0.75), iqr = q3 - q1;
    double wlo = q3, whi = q1;
    for (double x : v) {
      if (x >= q1 - 1.5 * iqr) wlo = std::min(wlo, x);
      if (x <= q3 + 1.5 * iqr) whi = std::max(whi, x);
    }
    const int bw = static_cast<int>(slot * 0.28);
    cv::rectangle(m, {cx - bw, y_of(q3)}, {cx + bw, y_of(q1)}, cv::Scalar(235, 206, 135), cv::FILLED);
    cv::rectangle(m, {cx - bw, y_of(q3)}, {cx + bw, y_of(q1)}, kBlack, 1);
    cv::line(m, {cx - bw, y_of(q2)}, {cx + bw, y_of(q2)}, kBlack, 2);
    cv::line(m, {cx, y_of(q3)}, {cx, y_of(whi)}, kBlack, 1);
    cv::line(m, {cx, y_of(q1)}, {cx, y_of(wlo)}, kBlack, 1);
    cv::line(m, {cx - bw / 2, y_of(whi)}, {cx + bw / 2, y_of(whi)}, kBlack, 1);
    cv::line(m, {cx - bw / 2, y_of(wlo)}, {cx + bw / 2, y_of(wlo)}, kBlack, 1);
    for (double x : v) {
      if (x < wlo || x > whi) cv::circle(m, {cx, y_of(x)}, 3, kGrey, 1, cv::LINE_AA);
    }
    if (i < static_cast<int>(paper_means.size())) {
      cv::line(m, {cx + bw + 4, y_of(paper_means[i])}, {cx + bw + 14, y_of(paper_means[i])}, kBlue, 3);
    }
  }
  if (!paper_means.empty()) Text(m, "blue: the paper's mean", {w - 230, 30}, 0.5, kBlue);
  return m;
}

cv::Mat TukeyShelfFigure(const std::vector<std::string>& names, const stats::TukeyResult& t) {
  const int cell = 170, pad = 40;
  cv::Mat m(3 * cell + pad + 30, 3 * cell + 2 * pad, CV_8UC3, kWhite);
  Text(m, "Tukey HSD: cells whose reaching times differ (red)", {pad, 25}, 0.55, kBlack, 1);
  const int n = static_cast<int>(names.size());
  for (int a = 0; a < n && a < 9; ++a) {
    const int ox = pad + (a % 3) * cell, oy = pad + (a / 3) * cell;
    cv::rectangle(m, {ox, oy}, {ox + cell, oy + cell}, kBlack, 2);
    Text(m, names[a], {ox + 8, oy + 24}, 0.65, kBlack, 2);
    const int mini = 34, mx = ox + cell - 3 * mini - 12, my = oy + cell - 3 * mini - 12;
    for (int b = 0; b < n && b < 9; ++b) {
      const cv::Point p0(mx + (b % 3) * mini, my + (b / 3) * mini), p1 = p0 + cv::Point(mini - 3, mini - 3);
      cv::Scalar c = kBlack;
      if (a != b) c = t.Pair(a, b).reject ? kRed : kLight;
      cv::rectangle(m, p0, p1, c, cv::FILLED);
    }
  }
  return m;
}

cv::Mat SadFigure(const cv::Mat& sad_mm, const std::string& title, double max_mm) {
  cv::Mat scaled, colour;
  sad_mm.convertTo(scaled, CV_8UC1, 255.0 / std::max(1.0, max_mm));
  cv::applyColorMap(scaled, colour, cv::COLORMAP_INFERNO);
  cv::Mat out(colour.rows + 30, colour.cols, CV_8UC3, kWhite);
  colour.copyTo(out(cv::Rect(0, 30, colour.cols, colour.rows)));
  char b[128];
  std::snprintf(b, sizeof(b), "%s (0-%.0f mm)", title.c_str(), max_mm);
  Text(out, b, {5, 21}, 0.5);
  return out;
}

cv::Mat ConfusionFigure(const std::vector<std::string>& names, const std::vector<std::vector<int>>& counts,
                        const std::vector<std::vector<double>>& pct) {
  const int k = static_cast<int>(names.size()), cell = 64, left = 70, top = 70;
  cv::Mat m(top + k * cell + 20, left + k * cell + 20, CV_8UC3, kWhite);
  Text(m, "confusion: rows true, columns predicted; % of each predicted column", {10, 22}, 0.5);
  for (int j = 0; j < k; ++j) Text(m, names[j], {left + j * cell + 18, top - 10}, 0.5);
  for (int i = 0; i < k; ++i) {
    Text(m, names[i], {12, top + i * cell + 38}, 0.5);
    for (int j = 0; j < k; ++j) {
      const double p = pct[i][j] / 100.0;
      // White to deep blue with the share.
      const cv::Scalar c(255 - 90 * p, 255 - 200 * p, 255 - 230 * p);
      const cv::Point p0(left + j * cell, top + i * cell);
      cv::rectangle(m, p0, p0 + cv::Point(cell - 2, cell - 2), c, cv::FILLED);
      if (i == j) cv::rectangle(m, p0, p0 + cv::Point(cell - 2, cell - 2), kBlack, 1);
      const cv::Scalar ink = p > 0.55 ? kWhite : kBlack;
      Text(m, std::to_string(counts[i][j]), p0 + cv::Point(6, 24), 0.5, ink);
      char b[16];
      std::snprintf(b, sizeof(b), "%.0f%%", pct[i][j]);
      Text(m, b, p0 + cv::Point(6, 48), 0.45, ink);
    }
  }
  return m;
}

cv::Mat LineChart(const std::string& title, const std::string& x_label, const std::string& y_label,
                  const std::vector<Series>& series, double x_min, double x_max, double y_max) {
  const int w = 640, h = 430, left = 60, right = 150, top = 50, bottom = 50;
  cv::Mat m(h, w, CV_8UC3, kWhite);
  if (!(x_max > x_min)) x_max = x_min + 1;
  auto px = [&](double x) {
    return static_cast<int>(std::lround(left + (w - left - right) * (x - x_min) / (x_max - x_min)));
  };
  if (!(y_max > 0)) y_max = 1;
  auto py = [&](double y) { return static_cast<int>(std::lround(top + (h - top - bottom) * (1.0 - y / y_max))); };
  for (int i = 0; i <= 10; ++i) {
    const double y = y_max * i / 10.0;
    cv::line(m, {left, py(y)}, {w - right, py(y)}, i % 5 == 0 ? kGrey : kLight, 1);
    if (i % 2 == 0) {
      char b[16];
      std::snprintf(b, sizeof(b), y_max >= 10 ? "%.0f" : "%.1f", y);
      Text(m, b, {left - 32, py(y) + 5}, 0.42);
    }
  }
  const double span = x_max - x_min;
  // Ticks of 0.1, 0.25 or 0.5 on the seconds and fractions of the early curves; a 1-2-5 step
  // giving at most 10 ticks on longer axes (epochs).
  double tick = span > 2.5 ? 0.5 : span > 1.2 ? 0.25 : 0.1;
  if (span > 5) {
    const double unit = std::pow(10.0, std::floor(std::log10(span / 10)));
    tick = span / unit <= 10 ? unit : span / unit <= 20 ? 2 * unit : span / unit <= 50 ? 5 * unit : 10 * unit;
  }
  for (double x = std::ceil(x_min / tick) * tick; x <= x_max + 1e-9; x += tick) {
    cv::line(m, {px(x), h - bottom}, {px(x), h - bottom + 5}, kBlack, 1);
    char b[16];
    std::snprintf(b, sizeof(b), "%.2g", x);
    Text(m, b, {px(x) - 10, h - bottom + 20}, 0.42);
  }
  cv::rectangle(m, {left, top}, {w - right, h - bottom}, kBlack, 1);
  Text(m, title, {left, 20}, 0.55, kBlack, 1);
  Text(m, x_label, {left + (w - left - right) / 2 - 60, h - 10}, 0.45);
  Text(m, y_label, {4, top - 8}, 0.42);
  const cv::Scalar palette[] = {{200, 90, 20}, {40, 140, 40},  {40, 40, 210},
                                {30, 30, 30},  {160, 60, 160}, {20, 160, 200}};
  for (size_t k = 0; k < series.size(); ++k) {
    const cv::Scalar c = palette[k % 6];
    const Series& s = series[k];
    for (size_t i = 0; i < s.x.size(); ++i) {
      const cv::Point p(px(s.x[i]), py(std::clamp(s.y[i], 0.0, y_max)));
      cv::circle(m, p, 3, c, cv::FILLED, cv::LINE_AA);
      if (i > 0) cv::line(m, {px(s.x[i - 1]), py(std::clamp(s.y[i - 1], 0.0, y_max))}, p, c, 2, cv::LINE_AA);
    }
    const int ly = top + 16 + 22 * static_cast<int>(k);
    cv::line(m, {w - right + 10, ly - 4}, {w - right + 30, ly - 4}, c, 2, cv::LINE_AA);
    Text(m, s.name, {w - right + 36, ly}, 0.42);
  }
  return m;
}

cv::Mat Montage(const std::vector<cv::Mat>& tiles, int cols) {
  if (tiles.empty()) return {};
  const int tw = tiles[0].cols, th = tiles[0].rows;
  const int rows = (static_cast<int>(tiles.size()) + cols - 1) / cols;
  cv::Mat m(rows * th, cols * tw, CV_8UC3, kWhite);
  for (size_t i = 0; i < tiles.size(); ++i) {
    cv::Mat t;
    cv::resize(tiles[i], t, {tw, th});
    t.copyTo(m(cv::Rect(static_cast<int>(i % cols) * tw, static_cast<int>(i / cols) * th, tw, th)));
  }
  return m;
}

}  // namespace reachcast::analysis
