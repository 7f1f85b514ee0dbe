// Figures of the analysis, drawn with OpenCV (private to the analysis layer).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "reachcast/stats/stats.h"

namespace reachcast::analysis {

// Box plots of reaching times by region (box: quartiles, line: median, whiskers: 1.5 IQR,
// dots: outliers); the paper's means as blue ticks when given.
cv::Mat BoxPlotFigure(const std::vector<std::string>& names, const std::vector<std::vector<double>>& values,
                      const std::vector<double>& paper_means, const std::string& title);
// The 3 x 3 shelf; in each cell a small 3 x 3 map of the cells it differs from (red: Tukey
// p < alpha, grey: not significant, black: itself).
cv::Mat TukeyShelfFigure(const std::vector<std::string>& names, const stats::TukeyResult& t);
// A SAD image (float, millimetres) as a colour map with a scale note.
cv::Mat SadFigure(const cv::Mat& sad_mm, const std::string& title, double max_mm);
// Confusion matrix heatmap (cell colour: % of the predicted column; text: count and %).
cv::Mat ConfusionFigure(const std::vector<std::string>& names, const std::vector<std::vector<int>>& counts,
                        const std::vector<std::vector<double>>& pct);
// A line chart: one curve per series (x ascending), y from 0 to 1, a legend.
struct Series {
  std::string name;
  std::vector<double> x, y;
};
cv::Mat LineChart(const std::string& title, const std::string& x_label, const std::string& y_label,
                  const std::vector<Series>& series, double x_min, double x_max, double y_max = 1.0);
// Tiles images into rows x cols with captions.
cv::Mat Montage(const std::vector<cv::Mat>& tiles, int cols);

// Encodes an image as PNG and writes it atomically (core/atomic_file.h).
void WritePngFile(const std::string& path, const cv::Mat& image);

}  // namespace reachcast::analysis
