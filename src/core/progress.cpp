// The progress line (progress.h): rewritten in place on a terminal, one line every N seconds in
// a log, so that long steps are never silent.
#include "reachcast/core/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace reachcast {

ProgressLine::ProgressLine(std::string what, size_t total, std::string unit)
    : what_(std::move(what)), unit_(std::move(unit)), total_(total), enabled_(isatty(STDERR_FILENO) == 1) {
  start_ = last_ = std::chrono::steady_clock::now();
  plain_ = !enabled_;
  if (const char* e = std::getenv("REACHCAST_PROGRESS_SECONDS")) {
    char* end = nullptr;
    const double v = std::strtod(e, &end);
    if (end != e && *end == '\0' && v >= 0 && v < 1e6) plain_every_s = v;
  }
}

ProgressLine::~ProgressLine() { Finish(); }

namespace {
std::string Duration(double s) {
  char b[32];
  if (s < 90) {
    std::snprintf(b, sizeof(b), "%.0f s", s);
  } else if (s < 5400) {
    std::snprintf(b, sizeof(b), "%.0f min", s / 60);
  } else {
    std::snprintf(b, sizeof(b), "%.1f h", s / 3600);
  }
  return b;
}
}  // namespace

std::string ProgressLine::Text(const std::string& what, size_t done, size_t total, const std::string& unit,
                               double elapsed_s, const std::string& detail) {
  std::string s = what + ": ";
  char b[96];
  if (total > 0) {
    std::snprintf(b, sizeof(b), "%zu/%zu %s", done, total, unit.c_str());
    s += b;
    if (done > 0 && elapsed_s > 0) {
      const double rate = static_cast<double>(done) / elapsed_s;
      std::snprintf(b, sizeof(b), ", %.2f %s/s", rate, unit.c_str());
      s += b;
      if (done < total) s += ", ~" + Duration(static_cast<double>(total - done) / rate) + " left";
    }
  } else {
    s += Duration(elapsed_s);
  }
  if (!detail.empty()) s += ", " + detail;
  return s;
}

std::string ProgressLine::Bar(size_t done, size_t total, int width) {
  if (total == 0 || width <= 0) return "";
  const size_t filled = std::min<size_t>(static_cast<size_t>(width), done * static_cast<size_t>(width) / total);
  return "[" + std::string(filled, '#') + std::string(static_cast<size_t>(width) - filled, '.') + "] ";
}

void ProgressLine::Update(size_t done, const std::string& detail) {
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  // With a known total, the time used beside the time left.
  const std::string used = total_ > 0 && elapsed >= 1 ? " (" + Duration(elapsed) + " so far)" : "";
  if (plain_) {
    if (std::chrono::duration<double>(now - last_).count() < plain_every_s) return;
    last_ = now;
    std::fprintf(stderr, "%s%s\n", Text(what_, done, total_, unit_, elapsed, detail).c_str(), used.c_str());
    std::fflush(stderr);
    return;
  }
  if (!enabled_) return;
  if (shown_ && done < total_ && now - last_ < std::chrono::milliseconds(200)) return;
  last_ = now;
  std::string line = Bar(done, total_, 20) + Text(what_, done, total_, unit_, elapsed, detail) + used;
  if (line.size() > 150) line.resize(150);
  // \r and clear to the end of the line: the line is rewritten in place.
  std::fprintf(stderr, "\r%s\033[K", line.c_str());
  std::fflush(stderr);
  shown_ = true;
}

void ProgressLine::Finish() {
  if (enabled_ && shown_) {
    std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }
  shown_ = false;
}

}  // namespace reachcast
