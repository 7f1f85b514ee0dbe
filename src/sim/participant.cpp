// Virtual participants (participant.h): body sizes and the habits that make one person's
// reaches differ from another's, drawn from the cohort's seed.
#include "reachcast/sim/participant.h"

#include <cmath>

#include "reachcast/sim/rng.h"

namespace reachcast::sim {
namespace {

Eigen::Matrix3d SmallRotation(Rng& rng, double sd_rad) {
  Eigen::Vector3d w(rng.Normal(0, sd_rad), rng.Normal(0, sd_rad), rng.Normal(0, sd_rad));
  const double a = w.norm();
  if (a < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// The paper difficulty's habits (docs/simulator.md "Variability"), from their own stream.
void DrawVariableHabits(const Variability& v, uint64_t seed, Participant* p) {
  Rng rng(seed);
  constexpr double kDeg = M_PI / 180.0;
  p->eye_head_model = true;
  p->eye_only_range_rad = rng.Uniform(v.eye_only_range_deg_min, v.eye_only_range_deg_max) * kDeg;
  p->head_gain = rng.Uniform(v.head_gain_min, v.head_gain_max);
  p->head_latency_s = rng.TruncatedNormal(0.0, v.head_latency_sd_s, -0.05, 0.15);
  p->wrong_first_p = rng.Uniform(0.0, v.wrong_first_p_max);
  p->peak_velocity = rng.TruncatedNormal(v.peak_velocity_mean, v.peak_velocity_person_sd, 0.35, 0.55);
  p->girth = rng.TruncatedNormal(1.0, v.girth_cv, 0.75, 1.3);
  p->vertical_head = rng.Uniform(v.vertical_head_min, v.vertical_head_max);
  // The strap turned round the forearm (sensor x along it).
  const double roll = rng.Normal(0.0, v.strap_roll_sd_deg * kDeg);
  p->imu_misalignment = Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX()).toRotationMatrix() * p->imu_misalignment;
  p->anticipation_p = rng.Uniform(0.0, v.anticipation_p_max);  // drawn last: the draws above stay as they were
}

}  // namespace

Participant SeatedForSet(const Participant& p, int set, uint64_t seed, const Variability& v) {
  if (!v.enabled) return p;
  Rng rng(StreamSeed(seed, Stream::kSeating, {static_cast<uint64_t>(p.id), static_cast<uint64_t>(set)}));
  Participant s = p;
  const Eigen::Vector3d seat(rng.Normal(0, v.seat_shift_sd_m), rng.Normal(0, v.seat_shift_sd_m), 0.0);
  const Eigen::Vector3d slouch(0.0, rng.Normal(0, v.slouch_sd_m), 0.0);
  const Eigen::Vector3d rest(rng.Normal(0, v.rest_shift_sd_m), rng.Normal(0, v.rest_shift_sd_m), 0.0);
  for (Eigen::Vector3d* q :
       {&s.hip_right, &s.hip_left, &s.knee_right, &s.knee_left, &s.ankle_right, &s.ankle_left, &s.wrist_rest}) {
    *q += seat;
  }
  for (Eigen::Vector3d* q : {&s.shoulder_right, &s.shoulder_left, &s.neck_base, &s.head_centre}) *q += seat + slouch;
  s.wrist_rest += rest;
  return s;
}

std::vector<Participant> MakeCohort(int n, uint64_t seed, const Lab& lab, double sigma_speed, const Variability& v) {
  std::vector<Participant> cohort;
  std::vector<double> speed_z;
  for (int i = 0; i < n; ++i) {
    Rng rng(StreamSeed(seed, Stream::kParticipants, {static_cast<uint64_t>(i + 1)}));
    Participant p;
    p.id = i + 1;
    // Japanese adults aged 20-24 (both sexes pooled): mean about 1.65 m, SD about 0.08 m.
    p.stature = rng.TruncatedNormal(1.65, 0.08, 1.48, 1.88);
    const double h = p.stature;
    p.upper_arm = 0.186 * h * rng.Normal(1.0, 0.02);
    p.forearm = 0.146 * h * rng.Normal(1.0, 0.02);
    p.hand = 0.108 * h * rng.Normal(1.0, 0.02);
    p.face_scale = h / 1.70 * rng.Normal(1.0, 0.03);
    p.head_radius = 0.057 * h;

    // Seated: hip joints 9 cm above the seat; shoulder 0.288 H above the hip (Winter: 0.818 H
    // - 0.530 H); biacromial half-breadth 0.129 H less 2.5 cm to the joint centre.
    const double hip_z = lab.seat_height + 0.09;
    const double hip_x = 0.094 * h * 0.5 + 0.01;
    p.hip_right = {hip_x, 0.0, hip_z};
    p.hip_left = {-hip_x, 0.0, hip_z};
    const double sh_x = 0.129 * h - 0.025;
    const double sh_z = hip_z + 0.288 * h + rng.Normal(0, 0.01);
    const double sh_y = rng.Normal(0.0, 0.015);  // upright or slightly slouched
    p.shoulder_right = {sh_x, sh_y, sh_z};
    p.shoulder_left = {-sh_x, sh_y, sh_z};
    p.neck_base = {0.0, sh_y, sh_z + 0.02};
    p.head_centre = {0.0, sh_y + 0.02, sh_z + 0.062 * h + 0.08};
    // Thighs horizontal and forward, shanks down to the floor.
    const double thigh = 0.245 * h, shank = 0.246 * h;
    p.knee_right = {hip_x + 0.02, thigh, hip_z - 0.02};
    p.knee_left = {-hip_x - 0.02, thigh, hip_z - 0.02};
    p.ankle_right = {hip_x + 0.03, thigh + 0.05, std::max(0.06, hip_z - 0.02 - shank)};
    p.ankle_left = {-hip_x - 0.03, thigh + 0.05, std::max(0.06, hip_z - 0.02 - shank)};
    // Palm on the knee, the wrist a palm's length behind it, on the thigh.
    p.wrist_rest = p.knee_right + Eigen::Vector3d(0.0, -0.45 * p.hand - 0.03, 0.085);

    // Habits (docs/simulator.md).
    speed_z.push_back(rng.Normal());
    p.reaction_time_s = rng.TruncatedNormal(0.45, 0.05, 0.32, 0.60);  // 9-choice RT
    p.reaction_sd_s = rng.TruncatedNormal(0.06, 0.015, 0.03, 0.10);
    p.gaze_lead_s = rng.TruncatedNormal(0.20, 0.04, 0.10, 0.30);
    p.head_fraction = rng.Uniform(0.35, 0.75);
    p.lift_height = rng.TruncatedNormal(0.06, 0.015, 0.03, 0.10);
    p.lateral_bow = rng.Normal(0.0, 0.02);
    p.elbow_swivel_rad = rng.TruncatedNormal(0.35, 0.10, 0.10, 0.65);
    p.grasp_roll_rad = rng.TruncatedNormal(1.20, 0.15, 0.80, 1.55);
    p.endpoint_sd = rng.TruncatedNormal(0.012, 0.003, 0.006, 0.02);
    p.dwell_s = rng.TruncatedNormal(0.12, 0.03, 0.06, 0.20);
    p.return_duration_s = rng.TruncatedNormal(1.1, 0.12, 0.8, 1.5);
    p.lean_gain = rng.TruncatedNormal(1.0, 0.15, 0.6, 1.4);

    // IMU strapped by hand: a few degrees off the nominal mount; biases of a
    // 3DM-GX5-45-class sensor after factory calibration.
    p.imu_misalignment = SmallRotation(rng, 4.0 * M_PI / 180.0);
    p.accel_bias = {rng.Normal(0, 0.02), rng.Normal(0, 0.02), rng.Normal(0, 0.02)};       // m/s^2
    p.gyro_bias = {rng.Normal(0, 0.0015), rng.Normal(0, 0.0015), rng.Normal(0, 0.0015)};  // rad/s
    p.hard_iron = {rng.Normal(0, 2e-6), rng.Normal(0, 2e-6), rng.Normal(0, 2e-6)};        // tesla
    if (v.enabled) DrawVariableHabits(v, StreamSeed(seed, Stream::kHabits, {static_cast<uint64_t>(i + 1)}), &p);
    cohort.push_back(p);
  }
  // Centre and scale the speed habits over the cohort (duration_model.h).
  double mean = 0, sq = 0;
  for (double z : speed_z) mean += z;
  mean /= std::max<size_t>(1, speed_z.size());
  for (double z : speed_z) sq += (z - mean) * (z - mean);
  const double sd = speed_z.size() > 1 ? std::sqrt(sq / speed_z.size()) : 0.0;
  for (size_t i = 0; i < cohort.size(); ++i) {
    const double u = sd > 1e-9 ? (speed_z[i] - mean) / sd : 0.0;
    cohort[i].speed_factor = std::exp(sigma_speed * u);
  }
  return cohort;
}

}  // namespace reachcast::sim
