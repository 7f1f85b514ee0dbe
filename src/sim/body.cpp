// The seated body's kinematics (body.h): minimum-jerk hand paths, the arm's inverse kinematics,
// head and trunk motion, at any instant of a set.
#include "reachcast/sim/body.h"

#include <algorithm>
#include <cmath>

#include "reachcast/sim/rng.h"

namespace reachcast::sim {

double MinimumJerk(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  return tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau));
}

Eigen::Vector3d SolveElbow(const Eigen::Vector3d& s, Eigen::Vector3d* w, double l1, double l2, double swivel) {
  Eigen::Vector3d d = *w - s;
  double dist = d.norm();
  const double max_reach = 0.985 * (l1 + l2);
  const double min_reach = std::abs(l1 - l2) + 0.02;
  Eigen::Vector3d n = dist > 1e-9 ? Eigen::Vector3d(d / dist) : Eigen::Vector3d(0, 1, 0);
  if (dist > max_reach || dist < min_reach) {
    dist = std::clamp(dist, min_reach, max_reach);
    *w = s + dist * n;
  }
  const double cos_a = (l1 * l1 + dist * dist - l2 * l2) / (2.0 * l1 * dist);
  const double a = std::acos(std::clamp(cos_a, -1.0, 1.0));
  const Eigen::Vector3d centre = s + l1 * std::cos(a) * n;
  const double r = l1 * std::sin(a);
  // Reference: straight down, orthogonalised to the axis; swivel turns it outwards (+x side).
  Eigen::Vector3d down(0, 0, -1);
  Eigen::Vector3d u = down - down.dot(n) * n;
  if (u.norm() < 1e-6) u = Eigen::Vector3d(1, 0, 0) - n.x() * n;
  u.normalize();
  Eigen::Vector3d v = n.cross(u);
  if (v.x() < 0) v = -v;  // positive swivel = elbow out to the right side
  return centre + r * (std::cos(swivel) * u + std::sin(swivel) * v);
}

BodyModel::BodyModel(const Participant& p, const SetSchedule& s, const Lab& lab, uint64_t seed) : p_(p), s_(s) {
  LookAngles(p.head_centre, lab.display_position, &yaw0_, &pitch0_);
  Rng rng(StreamSeed(seed, Stream::kTremor, {static_cast<uint64_t>(p.id), static_cast<uint64_t>(s.set)}));
  tremor_phase_ = {rng.Uniform(0, 2 * M_PI), rng.Uniform(0, 2 * M_PI), rng.Uniform(0, 2 * M_PI)};
}

int BodyModel::TrialAt(TimeNs t) const {
  // Last trial whose countdown started at or before t.
  auto it = std::upper_bound(s_.trials.begin(), s_.trials.end(), t,
                             [](TimeNs v, const Trial& tr) { return v < tr.countdown_start; });
  return static_cast<int>(it - s_.trials.begin()) - 1;
}

BodyState BodyModel::At(TimeNs t) const {
  BodyState b;
  const int i = TrialAt(t);
  b.trial = i;
  Eigen::Vector3d wrist = i < 0 ? s_.trials.front().wrist_start : s_.trials[i].wrist_start;
  double swivel = p_.elbow_swivel_rad, roll = 0.0, head_w = 0.0;
  double head_yaw = 0.0, head_pitch = 0.0;  // from the display's direction
  double moving = 0.0;                      // 1 while the arm is off the knee
  if (i >= 0) {
    const Trial& tr = s_.trials[i];
    const double sec = ToSeconds(t - tr.onset);
    const double d_move = ToSeconds(tr.arrive - tr.onset);
    const double ret = ToSeconds(tr.back - tr.end);
    const Eigen::Vector3d path = tr.wrist_target - tr.wrist_start;
    const Eigen::Vector3d e = path.normalized();
    Eigen::Vector3d up = Eigen::Vector3d::UnitZ() - e.z() * e;
    up.normalize();
    const Eigen::Vector3d side = e.cross(up);
    if (t >= tr.onset && t < tr.arrive) {
      // Normalised time, warped so that peak speed comes at the trial's share of the movement.
      auto tau = [&](double span) {
        const double x = std::clamp(sec / span, 0.0, 1.0);
        return tr.speed_skew == 0.0 ? x : x + tr.speed_skew * x * (1.0 - x);
      };
      double s = MinimumJerk(tau(d_move));
      if (tr.slow_final_approach) {
        // Most of the path in 70 % of the time, the last 10 % crawled in without a stop.
        s = 0.9 * MinimumJerk(tau(0.7 * d_move)) + 0.1 * MinimumJerk(tau(d_move));
      }
      wrist = tr.wrist_start + path * s + std::sin(M_PI * s) * (tr.lift * up + tr.bow * side);
      if (tr.hand_switch_s > 0) {
        // Planned to the first cell; a second sub-movement from the switch on adds the way
        // from there to the cell (Flash & Henis 1991), ending with the first.
        const Eigen::Vector3d first = tr.wrist_first - tr.wrist_start;
        wrist += (first - path) * s;
        wrist += (path - first) * MinimumJerk((sec - tr.hand_switch_s) / (d_move - tr.hand_switch_s));
      }
      b.lean = tr.lean * MinimumJerk(sec / d_move);
      swivel = tr.swivel_rest + (tr.swivel_cell - tr.swivel_rest) * s;
      roll = tr.roll_cell * MinimumJerk(sec / (0.8 * d_move));
      moving = 1.0;
    } else if (t >= tr.arrive && t < tr.end) {
      wrist = tr.wrist_target;
      b.lean = tr.lean;
      swivel = tr.swivel_cell;
      roll = tr.roll_cell;
      moving = 1.0;
    } else if (t >= tr.end && t < tr.back) {
      const double s = MinimumJerk(ToSeconds(t - tr.end) / ret);
      const Eigen::Vector3d back = tr.wrist_return - tr.wrist_target;
      wrist = tr.wrist_target + back * s + std::sin(M_PI * s) * (0.35 * tr.lift) * Eigen::Vector3d::UnitZ();
      b.lean = tr.lean * (1.0 - s);
      swivel = tr.swivel_cell + (tr.swivel_rest - tr.swivel_cell) * s;
      roll = tr.roll_cell * (1.0 - s);
      moving = 1.0;
    } else if (t >= tr.back) {
      wrist = tr.wrist_return;
    }
    // Head: turns towards the cell (first towards a neighbouring one when the gaze went there
    // first, then on to the cell), back to the display once the retraction starts.
    if (t >= tr.head_on) head_w = MinimumJerk(ToSeconds(t - tr.head_on) / tr.head_turn_s);
    double fix_w = 0.0;
    if (tr.head_correct > tr.head_on && t >= tr.head_correct) {
      fix_w = MinimumJerk(ToSeconds(t - tr.head_correct) / tr.head_turn_s);
    }
    const TimeNs head_back = tr.end + 100 * kNsPerMillisecond;
    if (t >= head_back) {
      const double back_w = 1.0 - MinimumJerk(ToSeconds(t - head_back) / 0.5);
      head_w *= back_w;
      fix_w *= back_w;
    }
    head_yaw = (tr.first_yaw - yaw0_) * head_w + (tr.head_yaw - tr.first_yaw) * fix_w;
    head_pitch = (tr.first_pitch - pitch0_) * head_w + (tr.head_pitch - tr.first_pitch) * fix_w;
  }
  // Physiological tremor (8-12 Hz, tens of micrometres) while the arm is unsupported.
  const double ts = ToSeconds(t - s_.begin);
  const double amp = 2.0e-5 * moving + 3.0e-6;
  wrist += amp * Eigen::Vector3d(std::sin(2 * M_PI * 9.1 * ts + tremor_phase_.x()),
                                 std::sin(2 * M_PI * 10.3 * ts + tremor_phase_.y()),
                                 std::sin(2 * M_PI * 8.7 * ts + tremor_phase_.z()));

  b.shoulder = p_.shoulder_right + b.lean;
  b.elbow = SolveElbow(b.shoulder, &wrist, p_.upper_arm, p_.forearm, swivel);
  b.wrist = wrist;
  // Forearm frame: x along the forearm; z the dorsal side, rolled from "up" by the supination.
  const Eigen::Vector3d x = (b.wrist - b.elbow).normalized();
  Eigen::Vector3d z0 = Eigen::Vector3d::UnitZ() - x.z() * x;
  if (z0.norm() < 1e-3) z0 = Eigen::Vector3d::UnitY() - x.y() * x;
  z0.normalize();
  const Eigen::Vector3d z = Eigen::AngleAxisd(roll, x) * z0;
  b.forearm.col(0) = x;
  b.forearm.col(1) = z.cross(x);
  b.forearm.col(2) = z;
  // Hand: along the forearm, flexed a little downwards, 80 % of its length to the fingertips.
  b.hand_tip = b.wrist + 0.8 * p_.hand * (0.94 * x - 0.34 * z).normalized();

  b.yaw = yaw0_ + head_yaw;
  b.pitch = pitch0_ + head_pitch;
  b.head = Eigen::AngleAxisd(b.yaw, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(b.pitch, Eigen::Vector3d::UnitX());
  b.head_centre = p_.head_centre + 1.15 * b.lean;
  return b;
}

}  // namespace reachcast::sim
