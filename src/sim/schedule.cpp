#include "reachcast/sim/schedule.h"

#include <algorithm>
#include <cmath>

#include "reachcast/sim/rng.h"

namespace reachcast::sim {

void LookAngles(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double* yaw, double* pitch) {
  const Eigen::Vector3d d = to - from;
  *yaw = std::atan2(-d.x(), d.y());
  *pitch = std::atan2(d.z(), std::hypot(d.x(), d.y()));
}

namespace {

// Trunk lean that brings the shoulder within comfortable reach (92 % of the arm) of the target,
// plus a small anticipatory lean towards every cell.
Eigen::Vector3d PlanLean(const Participant& p, const Eigen::Vector3d& target, double gain) {
  const double arm = p.upper_arm + p.forearm;
  Eigen::Vector3d d = target - p.shoulder_right;
  const double excess = std::max(0.0, d.norm() - 0.92 * arm);
  Eigen::Vector3d horiz(d.x(), d.y(), 0.0);
  if (horiz.norm() < 1e-6) horiz = Eigen::Vector3d(0, 1, 0);
  horiz.normalize();
  return gain * ((excess + 0.015) * horiz + Eigen::Vector3d(0, 0, 0.3 * excess));
}

}  // namespace

Rng SetRng(uint64_t seed, int participant, int set) {
  return Rng(DeriveSeed(seed, {2, static_cast<uint64_t>(participant), static_cast<uint64_t>(set)}));
}

std::vector<Region> TargetOrder(Rng* rng, int repeats_per_region) {
  std::vector<Region> order;
  for (int k = 0; k < repeats_per_region; ++k) {
    for (Region r : AllRegions()) order.push_back(r);
  }
  // Fisher-Yates with our own generator (std::shuffle differs between libraries).
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng->Below(i)]);
  return order;
}

SetSchedule PlanSet(const Participant& p, int set, TimeNs start, const Lab& lab, const DurationModel& durations,
                    const ProtocolOptions& o, uint64_t seed) {
  Rng rng = SetRng(seed, p.id, set);
  SetSchedule s;
  s.participant = p.id;
  s.set = set;
  s.begin = start;
  const std::vector<Region> order = TargetOrder(&rng, o.repeats_per_region);

  double t = o.lead_in_s;  // seconds after start
  auto at = [start](double sec) { return start + SecondsToNs(sec); };
  Eigen::Vector3d rest = p.wrist_rest;
  double yaw0 = 0, pitch0 = 0;
  LookAngles(p.head_centre, lab.display_position, &yaw0, &pitch0);
  for (size_t i = 0; i < order.size(); ++i) {
    Trial tr;
    tr.index = static_cast<int>(i + 1);
    tr.target = order[i];
    const double countdown = t;
    const double cue = countdown + o.countdown_s;
    const double rt = std::max(0.25, p.reaction_time_s + rng.Normal(0, p.reaction_sd_s));
    const double lead = std::clamp(p.gaze_lead_s + rng.Normal(0, 0.04), 0.10, 0.30);
    const double gaze = cue + std::max(0.15, rt - lead);  // saccade latency >= 150 ms
    const double head = gaze + rng.Uniform(0.02, 0.06);
    const double onset = std::max(cue + rt, gaze + 0.08);
    bool tail = false;
    const double dur = durations.Sample(tr.target, p.speed_factor, rng, &tail);
    const double dwell = std::min(0.3 * dur, std::max(0.05, p.dwell_s + rng.Normal(0, 0.03)));
    const double end = onset + dur;
    const double arrive = end - dwell;
    const double ret = std::max(0.7, p.return_duration_s * rng.Normal(1.0, 0.08));
    tr.countdown_start = at(countdown);
    tr.cue = at(cue);
    tr.gaze_on = at(gaze);
    tr.head_on = at(head);
    tr.onset = at(onset);
    tr.arrive = at(arrive);
    tr.end = at(end);
    tr.back = at(end + ret);
    tr.head_turn_s = rng.Uniform(0.35, 0.5);
    tr.slow_final_approach = tail;

    tr.wrist_start = rest;
    const Eigen::Vector3d cell = lab.CellTarget(tr.target);
    tr.wrist_target = cell + Eigen::Vector3d(rng.Normal(0, p.endpoint_sd), rng.Normal(0, p.endpoint_sd * 0.5),
                                             rng.Normal(0, p.endpoint_sd));
    rest = p.wrist_rest + Eigen::Vector3d(rng.Normal(0, 0.008), rng.Normal(0, 0.01), rng.Normal(0, 0.003));
    tr.wrist_return = rest;
    tr.lean = PlanLean(p, tr.wrist_target, p.lean_gain * rng.Normal(1.0, 0.1));
    tr.lift = p.lift_height * rng.Normal(1.0, 0.2);
    tr.bow = p.lateral_bow + rng.Normal(0, 0.01);
    tr.swivel_rest = p.elbow_swivel_rad;
    // Higher cells: more shoulder abduction, the elbow swings out.
    tr.swivel_cell = p.elbow_swivel_rad + 0.25 * (2 - RegionRow(tr.target)) * 0.5 + rng.Normal(0, 0.05);
    // Cross-body reaches supinate less.
    tr.roll_cell = p.grasp_roll_rad - 0.15 * (2 - RegionColumn(tr.target)) * 0.5 + rng.Normal(0, 0.08);
    double gy = 0, gp = 0;
    LookAngles(p.head_centre, cell + Eigen::Vector3d(0, 0.1, 0), &gy, &gp);
    const double hf = std::clamp(p.head_fraction + rng.Normal(0, 0.05), 0.2, 0.9);
    tr.head_yaw = yaw0 + hf * (gy - yaw0);
    tr.head_pitch = pitch0 + hf * (gp - pitch0);
    s.trials.push_back(tr);
    t = end + ret + o.pause_after_return_s * rng.Normal(1.0, 0.1);
  }
  s.end = at(t - o.pause_after_return_s + o.lead_out_s);
  return s;
}

}  // namespace reachcast::sim
