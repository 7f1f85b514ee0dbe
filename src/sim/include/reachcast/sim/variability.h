// How much real people (and their sensors) vary beyond the tidy model of the study: the
// sources of variability a real study has, each with its distribution (docs/simulator.md
// "Variability"). The paper difficulty is the default; the easy difficulty switches every one
// of them off and gives the tidy study, byte for byte as before they existed (tests that need
// a clean signal use it).
#pragma once

#include <optional>
#include <string>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/error.h"

namespace reachcast::sim {

enum class Difficulty { kPaper, kEasy };
inline constexpr EnumNames<Difficulty, 2> kDifficultyNames{
    {{Difficulty::kPaper, "paper"}, {Difficulty::kEasy, "easy"}}};
std::string DifficultyToString(Difficulty d);
std::optional<Difficulty> DifficultyFromString(const std::string& s);

struct Variability {
  bool enabled = true;  // false: none of the below (the easy, tidy study)

  // Gaze and head (per participant, then per trial). The head joins a gaze shift only beyond
  // an eye-only range that differs widely between people ("head movers" and "non-movers",
  // Fuller 1992; Stahl 1999), and then takes part of the rest.
  double eye_only_range_deg_min = 5.0, eye_only_range_deg_max = 30.0;
  double head_gain_min = 0.3, head_gain_max = 0.9;  // share of the gaze beyond the eye-only range
  double head_gain_trial_cv = 0.35;                 // trial-to-trial, relative
  // The head takes less of vertical gaze shifts than of horizontal ones (Freedman & Sparks
  // 1997): its gain on the vertical part, relative to the horizontal, per participant.
  double vertical_head_min = 0.3, vertical_head_max = 0.8;
  double head_latency_sd_s = 0.05;  // head delay after the eyes, between people
  // A first gaze (and reach plan) towards a neighbouring cell, corrected in flight.
  double wrong_first_p_max = 0.12;                                    // per participant U(0, max)
  double gaze_correction_s_min = 0.15, gaze_correction_s_max = 0.30;  // after the first gaze
  // The hand follows the corrected gaze this long after it (when the reach has begun).
  double hand_correction_s_min = 0.10, hand_correction_s_max = 0.25;
  // Starts on the countdown's beat: the cue comes a known 3 s after the countdown starts, so a
  // participant sometimes leaves the knee before the target could have been chosen. Such a reach
  // heads for the middle of the possible targets, its extent from a central default, and turns
  // to the cell once the target is processed (timed-response reaches: Ghez et al. 1997, Exp
  // Brain Res 115:217; initial paths to the spatial average of the potential targets: Chapman
  // et al. 2010, Cognition 116:168). How often people do so in this protocol is our assumption.
  double anticipation_p_max = 0.5;                              // per participant U(0, max)
  double anticipation_s_min = 0.10, anticipation_s_max = 0.25;  // the hand leaves this long after the cue

  // Posture (per set): where the participant sits and rests the hand.
  double seat_shift_sd_m = 0.02;   // the whole body, sideways and forward
  double slouch_sd_m = 0.015;      // shoulders and head forward or back
  double rest_shift_sd_m = 0.03;   // the hand's start on the thigh, per set
  double rest_trial_sd_m = 0.012;  // and trial to trial beyond the tidy model's scatter

  // Hand paths (per trial, and per participant for the speed profile).
  double lift_extra_cv = 0.3;        // on top of the tidy model's 0.2
  double bow_extra_sd_m = 0.02;      // on top of the tidy model's 0.01 m
  double peak_velocity_mean = 0.45;  // fraction of the movement time at peak speed
  double peak_velocity_person_sd = 0.03, peak_velocity_trial_sd = 0.04;

  // Body size beyond stature: limb and trunk girth (clothing included).
  double girth_cv = 0.10;

  // IMU strap: the sensor sits rotated round the forearm by this much (per participant).
  double strap_roll_sd_deg = 12.0;

  // Face mesh landmarks: MediaPipe's frame-to-frame jitter on a face about 200 px wide.
  double face_jitter_px = 1.5, face_frame_jitter_px = 1.0;

  // The annotator: onset and end marked by hand on the camera frames, with this error
  // before they snap to a frame.
  double annotation_sd_s = 0.035;

  static Variability Easy();
  bool IsValid(SettingProblem* error) const;
};

Variability VariabilityFor(Difficulty d);

}  // namespace reachcast::sim
