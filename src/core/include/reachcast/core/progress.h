// A progress line for long steps (simulate, extract, replay, train, training in compare and
// demo): what is done of how much (a bar), the rate, the time used and the time left, rewritten in place on standard
// error at most five times a second. When standard error is not a terminal (a log, CI,
// nohup) the same text is written as an ordinary line every 30 s instead
// (REACHCAST_PROGRESS_SECONDS sets the interval; 0: every update), so a long step is never
// silent for minutes.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>

namespace reachcast {

class ProgressLine {
 public:
  // total 0: unknown (the line then shows the elapsed time and the latest detail only).
  ProgressLine(std::string what, size_t total, std::string unit);
  ~ProgressLine();
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;
  bool enabled() const { return enabled_; }  // a terminal (the line rewritten in place)
  void Update(size_t done, const std::string& detail = "");
  void Finish();  // ends the line (the destructor does too)

  // The line's text after `elapsed_s` seconds, e.g. "extract: 3/12 bags, 0.40 bags/s, ~23 s
  // left, p01_s2.bag".
  static std::string Text(const std::string& what, size_t done, size_t total, const std::string& unit, double elapsed_s,
                          const std::string& detail);
  // The bar a terminal shows before the text, e.g. "[#####...............] " (total 0: none).
  static std::string Bar(size_t done, size_t total, int width);

 private:
  std::string what_, unit_;
  size_t total_ = 0;
  bool enabled_ = false, shown_ = false;
  bool plain_ = false;  // not a terminal: whole lines every plain_every_s
  double plain_every_s = 30;
  std::chrono::steady_clock::time_point start_, last_;
};

}  // namespace reachcast
