// Virtual participants: body sizes from anthropometric segment ratios, and the habits that
// make one person's reaches differ from another's (docs/simulator.md "People").
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "reachcast/sim/lab.h"
#include "reachcast/sim/variability.h"

namespace reachcast::sim {

struct Participant {
  int id = 1;             // 1-based
  double stature = 1.66;  // m
  // Segment lengths (Drillis & Contini ratios as tabulated by Winter, Biomechanics and Motor
  // Control of Human Movement, 4th ed., table 4.1).
  double upper_arm = 0, forearm = 0, hand = 0;
  double face_scale = 1.0;  // relative to MediaPipe's canonical face
  double head_radius = 0.095;

  // Seated posture, world frame.
  Eigen::Vector3d hip_right, hip_left;
  Eigen::Vector3d shoulder_right, shoulder_left;
  Eigen::Vector3d neck_base, head_centre;
  Eigen::Vector3d knee_right, knee_left, ankle_right, ankle_left;
  Eigen::Vector3d wrist_rest;  // right wrist with the hand resting on the right knee

  // Habits.
  double speed_factor = 1.0;      // multiplies reaching durations (>1: slower)
  double reaction_time_s = 0.45;  // mean cue -> hand onset
  double reaction_sd_s = 0.06;
  double gaze_lead_s = 0.20;       // eyes start this long before the hand
  double head_fraction = 0.55;     // share of the gaze rotation done by the head
  double lift_height = 0.06;       // hand path bows up by this much (m)
  double lateral_bow = 0.02;       // and sideways by this much (m)
  double elbow_swivel_rad = 0.35;  // elbow out of the vertical plane, at rest
  double grasp_roll_rad = 1.2;     // forearm supination at the cell
  double endpoint_sd = 0.012;      // motor noise of the end point (m)
  double dwell_s = 0.12;           // hold at the cell before retracting
  double return_duration_s = 1.1;
  double lean_gain = 1.0;

  // Habits of the paper difficulty (variability.h); the values here leave the tidy model as is.
  bool eye_head_model = false;  // the head joins a gaze shift only beyond the eye-only range
  double eye_only_range_rad = 0.0;
  double head_gain = 1.0;       // share of the gaze beyond the eye-only range
  double vertical_head = 1.0;   // the head's gain on vertical gaze, relative to horizontal
  double head_latency_s = 0.0;  // extra delay of the head after the eyes
  double wrong_first_p = 0.0;   // probability of a first gaze at a neighbouring cell
  double anticipation_p = 0.0;  // probability of leaving the knee before the target is chosen
  double peak_velocity = 0.5;   // fraction of the movement time at peak hand speed
  double girth = 1.0;           // limb and trunk radii, relative

  // IMU mounting: sensor frame relative to the nominal dorsal-wrist mount.
  Eigen::Matrix3d imu_misalignment = Eigen::Matrix3d::Identity();
  Eigen::Vector3d accel_bias, gyro_bias, hard_iron;
};

// n participants drawn from the study's population (able-bodied right-handed adults aged
// 22-25, both sexes). Speed habits are centred and scaled over the cohort (duration_model.h).
// The variability's habits come from their own random streams, so the easy study's draws
// are those of the tidy model.
std::vector<Participant> MakeCohort(int n, uint64_t seed, const Lab& lab, double sigma_speed,
                                    const Variability& variability = Variability::Easy());

// The participant as seated in one set: the whole body shifted on the chair, the shoulders
// forward or back, the hand's rest on the thigh moved (the participant itself when the
// variability is off).
Participant SeatedForSet(const Participant& p, int set, uint64_t seed, const Variability& variability);

}  // namespace reachcast::sim
