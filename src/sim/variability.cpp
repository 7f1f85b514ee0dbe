// How real people and sensors vary (variability.h): each source with its distribution, the
// paper difficulty and the easy one.
#include "reachcast/sim/variability.h"

#include <cmath>

namespace reachcast::sim {

std::string DifficultyToString(Difficulty d) { return std::string(NameOf(kDifficultyNames, d)); }

std::optional<Difficulty> DifficultyFromString(const std::string& s) { return FindName(kDifficultyNames, s); }

Variability Variability::Easy() {
  Variability v;
  v.enabled = false;
  return v;
}

Variability VariabilityFor(Difficulty d) { return d == Difficulty::kEasy ? Variability::Easy() : Variability{}; }

bool Variability::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& field, double value, const std::string& why) {
    if (error) *error = {"variability." + field, std::to_string(value), why};
    return false;
  };
  auto range = [&](const char* lo_name, double lo, const char* hi_name, double hi, double max) {
    if (!(lo >= 0 && lo <= max)) return fail(lo_name, lo, "must be 0.." + std::to_string(max));
    if (!(hi >= lo && hi <= max))
      return fail(hi_name, hi, std::string("must be ") + lo_name + ".." + std::to_string(max));
    return true;
  };
  if (!range("eye_only_range_deg_min", eye_only_range_deg_min, "eye_only_range_deg_max", eye_only_range_deg_max, 60)) {
    return false;
  }
  if (!range("head_gain_min", head_gain_min, "head_gain_max", head_gain_max, 1.0)) return false;
  if (!range("vertical_head_min", vertical_head_min, "vertical_head_max", vertical_head_max, 1.0)) return false;
  if (!range("gaze_correction_s_min", gaze_correction_s_min, "gaze_correction_s_max", gaze_correction_s_max, 1.0)) {
    return false;
  }
  if (!range("hand_correction_s_min", hand_correction_s_min, "hand_correction_s_max", hand_correction_s_max, 0.6)) {
    return false;
  }
  if (!range("anticipation_s_min", anticipation_s_min, "anticipation_s_max", anticipation_s_max, 0.3)) return false;
  struct Bounded {
    const char* name;
    double value, max;
  };
  for (const Bounded& b :
       {Bounded{"head_gain_trial_cv", head_gain_trial_cv, 1.0}, Bounded{"head_latency_sd_s", head_latency_sd_s, 0.2},
        Bounded{"wrong_first_p_max", wrong_first_p_max, 0.5}, Bounded{"anticipation_p_max", anticipation_p_max, 1.0},
        Bounded{"seat_shift_sd_m", seat_shift_sd_m, 0.1}, Bounded{"slouch_sd_m", slouch_sd_m, 0.05},
        Bounded{"rest_shift_sd_m", rest_shift_sd_m, 0.1}, Bounded{"rest_trial_sd_m", rest_trial_sd_m, 0.05},
        Bounded{"lift_extra_cv", lift_extra_cv, 1.0}, Bounded{"bow_extra_sd_m", bow_extra_sd_m, 0.1},
        Bounded{"peak_velocity_person_sd", peak_velocity_person_sd, 0.1},
        Bounded{"peak_velocity_trial_sd", peak_velocity_trial_sd, 0.1}, Bounded{"girth_cv", girth_cv, 0.3},
        Bounded{"strap_roll_sd_deg", strap_roll_sd_deg, 45}, Bounded{"face_jitter_px", face_jitter_px, 10},
        Bounded{"face_frame_jitter_px", face_frame_jitter_px, 10}, Bounded{"annotation_sd_s", annotation_sd_s, 0.2}}) {
    if (!(b.value >= 0 && b.value <= b.max)) return fail(b.name, b.value, "must be 0.." + std::to_string(b.max));
  }
  if (!(peak_velocity_mean >= 0.3 && peak_velocity_mean <= 0.7)) {
    return fail("peak_velocity_mean", peak_velocity_mean, "must be 0.3..0.7 of the movement time");
  }
  return true;
}

}  // namespace reachcast::sim
