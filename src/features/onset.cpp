// The online onset and end detector (onset.h): the wrist leaving and returning to rest, from past
// samples only, and its evaluation against annotations.
#include "reachcast/features/onset.h"

#include "reachcast/stats/stats.h"

#include <algorithm>
#include <cmath>

namespace reachcast::features {

bool OnsetOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v) {
    if (error) *error = {f, std::to_string(v), "must be positive"};
    return false;
  };
  if (!(rest_s > 0)) return fail("rest_s", rest_s);
  if (!(rest_accel > 0)) return fail("rest_accel", rest_accel);
  if (!(rest_gyro > 0)) return fail("rest_gyro", rest_gyro);
  if (!(accel_threshold > 0)) return fail("accel_threshold", accel_threshold);
  if (!(gyro_threshold > 0)) return fail("gyro_threshold", gyro_threshold);
  if (confirm_samples < 1) return fail("confirm_samples", confirm_samples);
  if (!(backtrack_fraction > 0 && backtrack_fraction < 1)) return fail("backtrack_fraction", backtrack_fraction);
  if (!(rest_tilt_deg > 0 && rest_tilt_deg < 180)) {
    if (error) *error = {"rest_tilt_deg", std::to_string(rest_tilt_deg), "must be 0..180"};
    return false;
  }
  if (!(rest_pressure_pa > 0)) return fail("rest_pressure_pa", rest_pressure_pa);
  if (!(rest_relearn_s > 0)) return fail("rest_relearn_s", rest_relearn_s);
  return true;
}

OnsetDetector::OnsetDetector(const OnsetOptions& o) : o_(o) {}

double OnsetDetector::Activity(const ImuSample& s) const {
  double da = 0, dg = 0;
  for (int k = 0; k < 3; ++k) {
    da += (s.channels[k] - base_[k]) * (s.channels[k] - base_[k]);
    dg += (s.channels[3 + k] - base_[3 + k]) * (s.channels[3 + k] - base_[3 + k]);
  }
  return std::max(std::sqrt(da) / o_.accel_threshold, std::sqrt(dg) / o_.gyro_threshold);
}

bool OnsetDetector::RestPosture(const double* mean, TimeNs now) {
  // Means of the still span: channels 0-2 specific force, 9 pressure (0 when not recorded).
  double g[3] = {mean[0], mean[1], mean[2]};
  const double n = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
  if (n < 1e-6) return true;  // no specific force: nothing to judge by
  for (double& x : g) x /= n;
  const double pressure = mean[9];
  auto learn = [&] {
    std::copy(g, g + 3, gravity_);
    pressure_ = pressure;
    have_posture_ = true;
    other_still_since_ = -1;
    return true;
  };
  if (!o_.posture_check || !have_posture_) return learn();
  const double cos_tilt = g[0] * gravity_[0] + g[1] * gravity_[1] + g[2] * gravity_[2];
  const bool same_tilt = cos_tilt >= std::cos(o_.rest_tilt_deg * M_PI / 180.0);
  const bool same_height =
      !std::isfinite(pressure) || !std::isfinite(pressure_) || std::abs(pressure - pressure_) <= o_.rest_pressure_pa;
  if (same_tilt && same_height) return learn();  // follows slow drift (weather, strap)
  if (other_still_since_ < 0) other_still_since_ = now;
  if (now - other_still_since_ >= SecondsToNs(o_.rest_relearn_s)) return learn();
  return false;
}

std::optional<TimeNs> OnsetDetector::Add(const ImuSample& s) {
  history_.push_back(s);
  const TimeNs span = SecondsToNs(o_.rest_s);
  while (history_.size() > 2 && history_.front().stamp < s.stamp - span - SecondsToNs(0.3)) history_.pop_front();
  if (!armed_) {
    // At rest when every sample of the last rest_s stays near their mean.
    if (history_.front().stamp > s.stamp - span) return std::nullopt;
    double mean[kImuChannels] = {};
    int n = 0;
    for (const ImuSample& h : history_) {
      if (h.stamp < s.stamp - span) continue;
      for (int k = 0; k < kImuChannels; ++k) mean[k] += h.channels[k];
      ++n;
    }
    for (double& m : mean) m /= n;
    bool rest = true;
    for (const ImuSample& h : history_) {
      if (h.stamp < s.stamp - span) continue;
      double da = 0, dg = 0;
      for (int k = 0; k < 3; ++k) {
        da += (h.channels[k] - mean[k]) * (h.channels[k] - mean[k]);
        dg += (h.channels[3 + k] - mean[3 + k]) * (h.channels[3 + k] - mean[3 + k]);
      }
      if (std::sqrt(da) > o_.rest_accel || std::sqrt(dg) > o_.rest_gyro) {
        rest = false;
        break;
      }
    }
    if (!rest) other_still_since_ = -1;
    if (rest && RestPosture(mean, s.stamp)) {
      std::copy(mean, mean + 6, base_);
      armed_ = true;
      above_ = 0;
    }
    return std::nullopt;
  }
  // Armed: follow slow baseline drift while below the rest bands.
  const double act = Activity(s);
  if (act < o_.backtrack_fraction) {
    for (int k = 0; k < 6; ++k) base_[k] += 0.01 * (s.channels[k] - base_[k]);
  }
  above_ = act > 1.0 ? above_ + 1 : 0;
  if (above_ < o_.confirm_samples) return std::nullopt;
  // Date back: the last sample before this run whose activity was below the backtrack level.
  TimeNs onset = history_.front().stamp;
  for (auto it = history_.rbegin(); it != history_.rend(); ++it) {
    if (Activity(*it) < o_.backtrack_fraction) {
      onset = it->stamp;
      break;
    }
  }
  armed_ = false;
  above_ = 0;
  history_.clear();
  return onset;
}

std::vector<TimeNs> DetectOnsets(const std::vector<ImuSample>& samples, const OnsetOptions& o) {
  OnsetDetector d(o);
  std::vector<TimeNs> out;
  for (const ImuSample& s : samples) {
    if (auto t = d.Add(s)) out.push_back(*t);
  }
  return out;
}

namespace {
using stats::Quantile;
void Quantiles(OnsetEvaluation* e) {
  std::vector<double> abs_e;
  for (double x : e->errors_ms) abs_e.push_back(std::abs(x));
  e->median_abs_ms = Quantile(abs_e, 0.5);
  e->p95_abs_ms = Quantile(abs_e, 0.95);
  e->median_signed_ms = Quantile(e->errors_ms, 0.5);
}
}  // namespace

std::vector<std::optional<size_t>> MatchOnsets(const std::vector<TimeNs>& annotated,
                                               const std::vector<TimeNs>& detected, double max_offset_s) {
  const TimeNs tol = SecondsToNs(max_offset_s);
  std::vector<std::optional<size_t>> out(annotated.size());
  std::vector<bool> used(detected.size(), false);
  for (size_t k = 0; k < annotated.size(); ++k) {
    const TimeNs a = annotated[k];
    size_t best = detected.size();
    for (size_t i = 0; i < detected.size(); ++i) {
      if (used[i] || std::llabs(detected[i] - a) > tol) continue;
      if (best == detected.size() || std::llabs(detected[i] - a) < std::llabs(detected[best] - a)) best = i;
    }
    if (best < detected.size()) {
      used[best] = true;
      out[k] = best;
    }
  }
  return out;
}

OnsetEvaluation EvaluateOnsets(const std::vector<TimeNs>& annotated, const std::vector<TimeNs>& detected,
                               double max_offset_s) {
  OnsetEvaluation e;
  e.annotated = annotated.size();
  const auto match = MatchOnsets(annotated, detected, max_offset_s);
  for (size_t k = 0; k < annotated.size(); ++k) {
    if (!match[k]) {
      ++e.misses;
      continue;
    }
    ++e.matched;
    e.errors_ms.push_back(ToSeconds(detected[*match[k]] - annotated[k]) * 1e3);
  }
  e.false_starts = detected.size() - e.matched;
  Quantiles(&e);
  return e;
}

void Pool(OnsetEvaluation* a, const OnsetEvaluation& b) {
  a->annotated += b.annotated;
  a->matched += b.matched;
  a->misses += b.misses;
  a->false_starts += b.false_starts;
  a->errors_ms.insert(a->errors_ms.end(), b.errors_ms.begin(), b.errors_ms.end());
  Quantiles(a);
}

std::optional<TimeNs> DetectEnd(const std::vector<ImuSample>& samples, TimeNs onset, TimeNs limit,
                                const OnsetOptions& o) {
  auto at = [&](TimeNs t) {
    return static_cast<size_t>(
        std::lower_bound(samples.begin(), samples.end(), t, [](const ImuSample& s, TimeNs x) { return s.stamp < x; }) -
        samples.begin());
  };
  // The gyroscope's bias: its mean over the rest before the onset.
  double bias[3] = {0, 0, 0};
  const size_t r0 = at(onset - SecondsToNs(o.rest_s)), r1 = at(onset);
  for (size_t i = r0; i < r1; ++i) {
    for (int k = 0; k < 3; ++k) bias[k] += samples[i].channels[3 + k] / static_cast<double>(r1 - r0);
  }
  auto rate = [&](const ImuSample& s) {
    double g = 0;
    for (int k = 0; k < 3; ++k) g += (s.channels[3 + k] - bias[k]) * (s.channels[3 + k] - bias[k]);
    return std::sqrt(g);
  };
  const size_t n = at(limit);
  // The hold at the cell: a span of confirm_samples + 2 readings whose angular rate is within
  // rest_gyro of rest and whose specific force stays within 2 rest_accel of its mean (the
  // approach decelerates with a changing acceleration; the hand at rest has none), no earlier
  // than 0.2 s after the onset (the shortest reach).
  const size_t span = static_cast<size_t>(o.confirm_samples) + 2;
  auto still = [&](size_t i) {
    double mean[3] = {0, 0, 0};
    for (size_t j = i; j < i + span; ++j) {
      if (rate(samples[j]) >= o.rest_gyro) return false;
      for (int k = 0; k < 3; ++k) mean[k] += samples[j].channels[k] / static_cast<double>(span);
    }
    for (size_t j = i; j < i + span; ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += (samples[j].channels[k] - mean[k]) * (samples[j].channels[k] - mean[k]);
      if (std::sqrt(d) >= 2 * o.rest_accel) return false;
    }
    return true;
  };
  size_t hold = n;
  for (size_t i = at(onset + SecondsToNs(0.2)); i + span <= n; ++i) {
    if (still(i)) {
      hold = i;
      break;
    }
  }
  if (hold >= n) return std::nullopt;
  double base[3] = {0, 0, 0};
  for (size_t i = hold; i < hold + span; ++i) {
    for (int k = 0; k < 3; ++k) base[k] += samples[i].channels[k] / static_cast<double>(span);
  }
  auto deviation = [&](const ImuSample& s) {
    double da = 0;
    for (int k = 0; k < 3; ++k) da += (s.channels[k] - base[k]) * (s.channels[k] - base[k]);
    return std::sqrt(da);
  };
  auto activity = [&](const ImuSample& s) {
    return std::max(deviation(s) / o.accel_threshold, rate(s) / o.gyro_threshold);
  };
  // The retraction: the first reading off the hold's rest (specific force 2 rest_accel from
  // the hold's, or angular rate rest_gyro from rest) that the onset thresholds confirm within
  // the next 0.1 s (confirm_samples readings above them).
  const TimeNs confirm_within = SecondsToNs(0.1);
  for (size_t i = hold + span; i < n; ++i) {
    if (deviation(samples[i]) < 2 * o.rest_accel && rate(samples[i]) < o.rest_gyro) continue;
    int above = 0;
    for (size_t j = i; j < n && samples[j].stamp <= samples[i].stamp + confirm_within; ++j) {
      above = activity(samples[j]) >= 1.0 ? above + 1 : 0;
      if (above >= o.confirm_samples) return samples[i].stamp;
    }
  }
  return std::nullopt;
}

}  // namespace reachcast::features
