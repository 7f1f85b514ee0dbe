// The protocol of one set (docs/study.md §2) for one participant: 36 trials (each region
// 4 times) in random order, each with a 3 s countdown, the cue, the reaction, the reach, a
// brief hold, the retraction and a pause. Every time is absolute, on the recording's clock.
#pragma once

#include <Eigen/Geometry>
#include <vector>

#include "reachcast/core/region.h"
#include "reachcast/core/rng.h"
#include "reachcast/core/time.h"
#include "reachcast/sim/duration_model.h"
#include "reachcast/sim/lab.h"
#include "reachcast/sim/participant.h"
#include "reachcast/sim/variability.h"

namespace reachcast::sim {

struct ProtocolOptions {
  int repeats_per_region = study::kRepeatsPerRegion;  // per set (36 trials)
  double countdown_s = study::kCountdownS;
  double pause_after_return_s = 0.8;  // from the hand back on the knee to the next countdown
  double lead_in_s = 1.0;             // recording before the first countdown
  double lead_out_s = 1.0;            // and after the last return
};

struct Trial {
  int index = 1;  // 1-based in the set
  Region target = Region::C;
  TimeNs countdown_start = 0, cue = 0;
  // Continuous (true) times of the motion, seconds after the cue converted to ns.
  TimeNs gaze_on = 0;  // eyes start towards the cell
  TimeNs head_on = 0;  // head starts turning
  TimeNs onset = 0;    // the hand leaves the knee
  TimeNs arrive = 0;   // the hand comes to rest at the cell
  TimeNs end = 0;      // the retraction starts (docs/study.md §5)
  TimeNs back = 0;     // the hand is back on the knee
  double head_turn_s = 0.4;
  bool slow_final_approach = false;
  // Motion parameters of this trial.
  Eigen::Vector3d wrist_start, wrist_target, wrist_return;
  Eigen::Vector3d lean;  // shoulder displacement at the cell
  double lift = 0, bow = 0;
  double swivel_rest = 0, swivel_cell = 0;
  double roll_cell = 0;
  double head_yaw = 0, head_pitch = 0;  // head angles at the cell (rad)
  // A first gaze at a neighbouring cell (the paper difficulty): the head turns towards
  // first_yaw/first_pitch, then from head_correct on to the cell; the hand heads for
  // wrist_first and from hand_switch_s after the onset a second minimum-jerk sub-movement takes
  // it to the cell (Flash & Henis 1991). Otherwise first = cell and nothing is corrected.
  Region first_look = Region::C;  // the cell the gaze went to first (the target but for a correction)
  double first_yaw = 0, first_pitch = 0;
  TimeNs head_correct = 0;
  Eigen::Vector3d wrist_first;
  double hand_switch_s = 0;
  // The hand left on the countdown's beat, before the target was chosen (the paper difficulty):
  // it heads for the shelf's middle cell first and turns to the cell at hand_switch_s, the time
  // it would have left otherwise (wrist_first is then the middle cell's, whatever the gaze does).
  bool anticipated = false;
  // The reach's normalised time runs as tau + skew tau (1 - tau): peak speed earlier when > 0.
  double speed_skew = 0.0;
  // The annotator's error on onset and end, before they snap to a camera frame (s).
  double annotation_onset_error_s = 0, annotation_end_error_s = 0;
};

struct SetSchedule {
  int participant = 1;
  int set = 1;
  TimeNs begin = 0, end = 0;  // the recording's span
  std::vector<Trial> trials;
};

// Head angles (yaw left-positive, pitch up-positive) that point the face at a point.
void LookAngles(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double* yaw, double* pitch);

// Plans one set; its targets come first from study::SetRng (study/facts.h). start: clock
// time of the recording's first instant. p: the participant as seated in this set. The variability's trial draws come
// from their own stream, so the easy study's schedule is that of the tidy model.
SetSchedule PlanSet(const Participant& p, int set, TimeNs start, const Lab& lab, const DurationModel& durations,
                    const ProtocolOptions& options, uint64_t seed,
                    const Variability& variability = Variability::Easy());

}  // namespace reachcast::sim
