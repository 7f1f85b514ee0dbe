// A set's protocol (schedule.h): 36 trials in a seeded order with their countdown, cue, reaction,
// reach, hold, retraction and pause times.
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

// Head angles for a gaze shift from the display to the point: the head takes part of the gaze
// beyond the participant's eye-only range (Stahl 1999), less of its vertical part (Freedman &
// Sparks 1997), the eyes the rest.
void HeadFor(const Participant& p, const Eigen::Vector3d& point, double yaw0, double pitch0, double gain, double* yaw,
             double* pitch) {
  double gy = 0, gp = 0;
  LookAngles(p.head_centre, point, &gy, &gp);
  const double dy = gy - yaw0, dp = gp - pitch0;
  const double amplitude = std::hypot(dy, dp);
  const double head = amplitude > 1e-9 ? gain * std::max(0.0, amplitude - p.eye_only_range_rad) / amplitude : 0.0;
  *yaw = yaw0 + head * dy;
  *pitch = pitch0 + head * p.vertical_head * dp;
}

// The skew a of tau' = tau + a tau (1 - tau) that puts the minimum-jerk profile's peak speed at
// the given fraction of the movement time (bisection: the peak comes earlier as a grows).
double SkewForPeak(double peak) {
  auto peak_of = [](double a) {
    double best = 0, at = 0.5;
    for (int k = 1; k < 400; ++k) {
      const double x = k / 400.0, y = x + a * x * (1.0 - x);
      const double v = y * y * (1.0 - y) * (1.0 - y) * (1.0 + a * (1.0 - 2.0 * x));  // MJ'(y) y'(x) / 30
      if (v > best) {
        best = v;
        at = x;
      }
    }
    return at;
  };
  double lo = -0.9, hi = 0.9;
  for (int i = 0; i < 30; ++i) {
    const double mid = 0.5 * (lo + hi);
    (peak_of(mid) > peak ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// A neighbouring cell (same row or column, one step), uniformly.
Region Neighbour(Region r, Rng* rng) {
  const int row = RegionRow(r), col = RegionColumn(r);
  std::vector<Region> n;
  for (Region q : AllRegions()) {
    if (std::abs(RegionRow(q) - row) + std::abs(RegionColumn(q) - col) == 1) n.push_back(q);
  }
  return n[rng->Below(n.size())];
}

// The paper difficulty's trial-to-trial variability (docs/simulator.md "Variability"), drawn
// from its own stream in a fixed order whatever happens in the trial.
void AddVariability(const Participant& p, const Lab& lab, const Variability& v, double yaw0, double pitch0, Rng* rng,
                    Trial* tr) {
  const Eigen::Vector3d look(0, 0.1, 0);  // the eyes go to the cell's inside
  const double gain = std::clamp(p.head_gain * rng->Normal(1.0, v.head_gain_trial_cv), 0.0, 1.0);
  const double head_delay = p.head_latency_s + rng->Normal(0, 0.03);
  const bool wrong = rng->Uniform() < p.wrong_first_p;
  const Region first = Neighbour(tr->target, rng);
  const double gaze_fix = rng->Uniform(v.gaze_correction_s_min, v.gaze_correction_s_max);
  const double hand_fix = rng->Uniform(v.hand_correction_s_min, v.hand_correction_s_max);
  const double peak = std::clamp(p.peak_velocity + rng->Normal(0, v.peak_velocity_trial_sd), 0.35, 0.6);
  const double lift = std::max(0.3, rng->Normal(1.0, v.lift_extra_cv));
  const double bow = rng->Normal(0, v.bow_extra_sd_m);
  const Eigen::Vector3d rest(rng->Normal(0, v.rest_trial_sd_m), rng->Normal(0, v.rest_trial_sd_m), 0.0);
  const double onset_err = rng->Normal(0, v.annotation_sd_s), end_err = rng->Normal(0, v.annotation_sd_s);

  const Eigen::Vector3d cell = lab.CellTarget(tr->target);
  HeadFor(p, cell + look, yaw0, pitch0, gain, &tr->head_yaw, &tr->head_pitch);
  tr->first_yaw = tr->head_yaw;
  tr->first_pitch = tr->head_pitch;
  // The head may also start before the eyes (as in natural tasks, Pelz et al. 2001), though
  // not before a choice reaction could have begun.
  tr->head_on = std::max(tr->cue + SecondsToNs(0.15), tr->head_on + SecondsToNs(head_delay));
  tr->head_correct = tr->head_on;
  if (wrong) {
    tr->first_look = first;
    const Eigen::Vector3d other = lab.CellTarget(first);
    HeadFor(p, other + look, yaw0, pitch0, gain, &tr->first_yaw, &tr->first_pitch);
    const TimeNs gaze_correct = tr->gaze_on + SecondsToNs(gaze_fix);
    tr->head_correct = gaze_correct + (tr->head_on - tr->gaze_on);
    // The reach was planned to the first cell when the hand leaves before the correction
    // reaches it; the hand then turns to the cell in flight.
    const double sw = ToSeconds(gaze_correct - tr->onset) + hand_fix;
    const double d_move = ToSeconds(tr->arrive - tr->onset);
    if (sw > 0) {
      tr->wrist_first = other + (tr->wrist_target - cell);
      tr->hand_switch_s = std::min(sw, 0.5 * d_move);
    }
  }
  tr->speed_skew = SkewForPeak(peak);
  tr->lift *= lift;
  tr->bow += bow;
  tr->wrist_return += rest;
  tr->annotation_onset_error_s = onset_err;
  tr->annotation_end_error_s = end_err;
}

// A start on the countdown's beat (docs/simulator.md "Variability"), from its own stream, two
// draws per trial whatever happens: the hand leaves soon after the cue, before a choice could be
// made, towards the middle of the shelf (extent and direction from a central default: Ghez et
// al. 1997; Chapman et al. 2010), and a second sub-movement takes it to the cell from the time it
// would have left otherwise, when the target has been processed. The durations of Table 1 run
// from the (earlier) onset, so the motion keeps its length and ends earlier; the gaze and the
// head keep their timing after the cue.
void Anticipate(const Participant& p, const Lab& lab, const Variability& v, Rng* rng, Trial* tr) {
  const bool early = rng->Uniform() < p.anticipation_p;
  const double leave = rng->Uniform(v.anticipation_s_min, v.anticipation_s_max);
  const TimeNs onset = tr->cue + SecondsToNs(leave);
  if (!early || onset >= tr->onset) return;
  const TimeNs shift = tr->onset - onset;
  tr->onset -= shift;
  tr->arrive -= shift;
  tr->end -= shift;
  tr->back -= shift;
  tr->anticipated = true;
  if (tr->target == Region::C) {  // the default is the cell: nothing to correct
    tr->wrist_first = tr->wrist_target;
    tr->hand_switch_s = 0.0;
    return;
  }
  tr->wrist_first = lab.CellTarget(Region::C) + (tr->wrist_target - lab.CellTarget(tr->target));
  tr->hand_switch_s = std::min(ToSeconds(shift), 0.5 * ToSeconds(tr->arrive - tr->onset));
}

}  // namespace

SetSchedule PlanSet(const Participant& p, int set, TimeNs start, const Lab& lab, const DurationModel& durations,
                    const ProtocolOptions& o, uint64_t seed, const Variability& v) {
  Rng rng = study::SetRng(seed, p.id, set);
  Rng vrng(StreamSeed(seed, Stream::kTrialVariability, {static_cast<uint64_t>(p.id), static_cast<uint64_t>(set)}));
  // The starts on the countdown's beat: a stream of their own, so the other draws stay as they were.
  Rng arng(StreamSeed(seed, Stream::kTrialVariability, {static_cast<uint64_t>(p.id), static_cast<uint64_t>(set), 1}));
  SetSchedule s;
  s.participant = p.id;
  s.set = set;
  s.begin = start;
  const std::vector<Region> order = study::TargetOrder(&rng, o.repeats_per_region);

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
    tr.first_look = tr.target;
    tr.first_yaw = tr.head_yaw;
    tr.first_pitch = tr.head_pitch;
    tr.head_correct = tr.head_on;
    tr.wrist_first = tr.wrist_target;
    if (v.enabled) {
      AddVariability(p, lab, v, yaw0, pitch0, &vrng, &tr);
      Anticipate(p, lab, v, &arng, &tr);
      rest = tr.wrist_return;
    }
    s.trials.push_back(tr);
    t = end + ret + o.pause_after_return_s * rng.Normal(1.0, 0.1);
  }
  s.end = at(t - o.pause_after_return_s + o.lead_out_s);
  return s;
}

}  // namespace reachcast::sim
