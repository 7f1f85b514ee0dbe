// Kinematics of the seated body over a set: where every segment is at any instant.
// Hand paths are minimum-jerk (Flash & Hogan 1985) with a bow upwards (the hand first lifts
// off the knee) and sideways; the elbow follows from the arm's inverse kinematics with a
// swivel angle; the forearm supinates towards the grasp; the trunk leans towards far cells;
// the head turns towards the cell after the eyes and before the hand.
#pragma once

#include <Eigen/Geometry>

#include "reachcast/sim/participant.h"
#include "reachcast/sim/schedule.h"

namespace reachcast::sim {

struct BodyState {
  Eigen::Vector3d lean = Eigen::Vector3d::Zero();  // trunk displacement at shoulder height
  Eigen::Vector3d shoulder, elbow, wrist, hand_tip;
  Eigen::Matrix3d forearm = Eigen::Matrix3d::Identity();  // columns: x along the forearm, z dorsal
  Eigen::Vector3d head_centre;
  Eigen::Matrix3d head = Eigen::Matrix3d::Identity();  // world <- head-neutral frame
  double yaw = 0, pitch = 0;
  int trial = -1;  // index into the schedule's trials of the current or last trial, -1 before the first
};

double MinimumJerk(double tau);  // 10 t^3 - 15 t^4 + 6 t^5 on [0, 1], clamped

class BodyModel {
 public:
  // seed: the study seed (the tremor phase of each set is its own stream).
  BodyModel(const Participant& p, const SetSchedule& s, const Lab& lab, uint64_t seed);
  BodyState At(TimeNs t) const;
  const Participant& participant() const { return p_; }

 private:
  int TrialAt(TimeNs t) const;
  const Participant& p_;
  const SetSchedule& s_;
  double yaw0_ = 0, pitch0_ = 0;
  Eigen::Vector3d tremor_phase_;
};

// Two-link inverse kinematics: elbow position for shoulder S, wrist W, segment lengths and a
// swivel angle about the S-W axis (0 = elbow in the vertical plane below the axis, positive =
// outwards to the right). The wrist is pulled in when out of reach.
Eigen::Vector3d SolveElbow(const Eigen::Vector3d& s, Eigen::Vector3d* w, double l1, double l2, double swivel);

}  // namespace reachcast::sim
