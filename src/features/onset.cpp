#include "reachcast/features/onset.h"

#include "reachcast/stats/stats.h"

#include <algorithm>
#include <cmath>

namespace reachcast::features {

bool OnsetOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& f, double v) {
    if (error) *error = f + " = '" + std::to_string(v) + "': must be positive";
    return false;
  };
  if (!(rest_s > 0)) return fail("rest_s", rest_s);
  if (!(rest_accel > 0)) return fail("rest_accel", rest_accel);
  if (!(rest_gyro > 0)) return fail("rest_gyro", rest_gyro);
  if (!(accel_threshold > 0)) return fail("accel_threshold", accel_threshold);
  if (!(gyro_threshold > 0)) return fail("gyro_threshold", gyro_threshold);
  if (confirm_samples < 1) return fail("confirm_samples", confirm_samples);
  if (!(backtrack_fraction > 0 && backtrack_fraction < 1)) return fail("backtrack_fraction", backtrack_fraction);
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

std::optional<TimeNs> OnsetDetector::Add(const ImuSample& s) {
  history_.push_back(s);
  const TimeNs span = SecondsToNs(o_.rest_s);
  while (history_.size() > 2 && history_.front().stamp < s.stamp - span - SecondsToNs(0.3)) history_.pop_front();
  if (!armed_) {
    // At rest when every sample of the last rest_s stays near their mean.
    if (history_.front().stamp > s.stamp - span) return std::nullopt;
    double mean[6] = {0, 0, 0, 0, 0, 0};
    int n = 0;
    for (const ImuSample& h : history_) {
      if (h.stamp < s.stamp - span) continue;
      for (int k = 0; k < 6; ++k) mean[k] += h.channels[k];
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
    if (rest) {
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

std::vector<std::optional<size_t>> MatchOnsets(const std::vector<TimeNs>& annotated, const std::vector<TimeNs>& detected,
                                               double max_offset_s) {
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

}  // namespace reachcast::features
