// Online detection of motion onset (the paper's stated future work): the wrist IMU leaving
// rest. Uses only past samples. The detector learns the resting baseline (specific force and
// angular rate, which include the sensor's biases) while the hand lies on the knee; a motion
// starts when the deviation from that baseline stays above threshold for a few samples; the
// onset is then dated back to the last sample whose deviation was below a quarter of the
// threshold. After a detection it re-arms only once the hand has rested again.
#pragma once

#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/core/samples.h"

namespace reachcast::features {

struct OnsetOptions {
  double rest_s = 0.5;               // rest needed to (re)arm, and the baseline's span
  double rest_accel = 0.15;          // m/s^2: deviation that still counts as rest
  double rest_gyro = 0.10;           // rad/s
  double accel_threshold = 0.6;      // m/s^2 from the baseline
  double gyro_threshold = 0.35;      // rad/s from the baseline
  int confirm_samples = 3;           // consecutive samples above threshold
  double backtrack_fraction = 0.25;  // date the onset back to where activity was below this share
  // Rest check before re-arming: a still arm counts as rest only in the posture of the hand on
  // the knee (the first rest of the recording), judged by the gravity direction in the sensor
  // frame and the pressure (the sensor's height). A still arm at the shelf (a slow approach,
  // a long hold) does not re-arm, so its retraction is not taken for an onset. A still posture
  // that lasts longer than rest_relearn_s becomes the new rest posture (the person moved).
  bool posture_check = true;
  double rest_tilt_deg = 20.0;    // gravity direction from the knee posture's
  double rest_pressure_pa = 1.5;  // pressure from the knee posture's (about 13 cm of height)
  double rest_relearn_s = 5.0;
  bool IsValid(SettingProblem* error) const;
};

class OnsetDetector {
 public:
  explicit OnsetDetector(const OnsetOptions& o = {});
  // Feeds one sample (stamp order); returns the onset stamp when a motion is detected now.
  std::optional<TimeNs> Add(const ImuSample& s);
  bool armed() const { return armed_; }

 private:
  double Activity(const ImuSample& s) const;
  // Whether a still span with these channel means is the hand resting on the knee.
  bool RestPosture(const double* mean, TimeNs now);
  OnsetOptions o_;
  std::deque<ImuSample> history_;  // the last rest_s + a margin
  bool armed_ = false;
  double base_[6] = {0, 0, 0, 0, 0, 0};
  int above_ = 0;
  // The knee posture: gravity direction in the sensor frame and pressure, from the last rest.
  bool have_posture_ = false;
  double gravity_[3] = {0, 0, 1};
  double pressure_ = 0;
  TimeNs other_still_since_ = -1;  // a still span in another posture began here
};

// Runs the detector over a whole stream.
std::vector<TimeNs> DetectOnsets(const std::vector<ImuSample>& samples, const OnsetOptions& o = {});

// The motion's end (docs/study.md §5: the extended arm starts to retract at the reaching
// position), offline, from the wrist IMU after a known onset: the hand first comes to rest at
// the cell (angular rate back at its resting value, the gyroscope's bias taken from the
// rest before the onset), and the end is where it leaves that rest again, dated back as
// onsets are (the retraction's activity against the hold's specific force and the bias,
// above the onset thresholds for confirm_samples, back to below backtrack_fraction of them).
// Nothing when no rest and retraction come before `limit`.
std::optional<TimeNs> DetectEnd(const std::vector<ImuSample>& samples, TimeNs onset, TimeNs limit,
                                const OnsetOptions& o = {});

// Error of detected onsets against annotated ones.
struct OnsetEvaluation {
  size_t annotated = 0, matched = 0, misses = 0, false_starts = 0;
  double median_abs_ms = 0, p95_abs_ms = 0, median_signed_ms = 0;  // detected - annotated
  std::vector<double> errors_ms;                                   // per matched motion
};
// For each annotated onset, in order, the index of the nearest still unused detection within
// +-max_offset_s (each detection is used once), or nothing.
std::vector<std::optional<size_t>> MatchOnsets(const std::vector<TimeNs>& annotated,
                                               const std::vector<TimeNs>& detected, double max_offset_s = 0.3);

// A detection matches as MatchOnsets decides; annotations
// without one are misses, detections matching none are false starts.
OnsetEvaluation EvaluateOnsets(const std::vector<TimeNs>& annotated, const std::vector<TimeNs>& detected,
                               double max_offset_s = 0.3);
// Adds b's counts and errors to a and recomputes the quantiles (pooling recordings).
void Pool(OnsetEvaluation* a, const OnsetEvaluation& b);

}  // namespace reachcast::features
