// The annotation file: one row per motion, human-readable CSV.
//
//   bag,participant,set,trial,target,cue_s,onset_s,end_s
//   p01_s1.bag,1,1,1,TL,1700000006.000000000,1700000006.412345678,1700000007.987654321
//
// A session recorded with `reachcast protocol` has onset_s and end_s empty until
// `reachcast annotate` fills them from the recording; it then adds a column `detected`
// naming what it filled in each row (onset, end or onset+end) for a person to review (who
// corrects the value and clears the mark). A value a person entered is never overwritten.
//
// Times are seconds on the bag's clock (ROS time), written with exactly 9 fraction digits so
// that they convert to nanoseconds without rounding; files with the columns cue_ns, onset_ns,
// end_ns (integers) are read too. Definitions (docs/study.md §5): onset = the hand resting
// on the knee begins to move; end = the extended arm starts to retract at the reaching position.
#pragma once

#include <string>
#include <vector>

#include "reachcast/core/region.h"
#include "reachcast/core/time.h"

namespace reachcast {

struct Annotation {
  std::string bag;  // the recording's name, relative to the session's folder (SessionRecordingPath)
  int participant = 0;
  int set = 0;
  int trial = 0;
  Region target = Region::C;
  TimeNs cue = 0;
  TimeNs onset = 0;
  TimeNs end = 0;
  bool has_onset = true, has_end = true;  // false: the field is empty (not annotated yet)
  std::string detected;                   // "", "onset", "end" or "onset+end": filled by annotate

  double DurationSeconds() const { return ToSeconds(end - onset); }
};

// The motion's id in a dataset and a replay: "p01_s1_t03".
std::string MotionId(int participant, int set, int trial);

// The `detected` column is written when a row has a mark; empty onset/end stay empty.
void WriteAnnotations(const std::string& path, const std::vector<Annotation>& rows);
// InputError names the file, line and column of anything malformed. An empty onset_s or
// end_s is an error (naming `reachcast annotate`) unless allow_unannotated.
std::vector<Annotation> ReadAnnotations(const std::string& path, bool allow_unannotated = false);

// The recording an annotation's `bag` names in the session's folder: `folder/bag` where that
// exists; otherwise the same recording as the other tool names it: a ROS 1 bag `p01_s1.bag` and
// the rosbag2 recording `ros2 bag record -o p01_s1` makes (the folder `p01_s1`, or a lone
// `p01_s1.mcap`) name one session, so an annotation file written for either format finds the
// other. InputError naming every place looked at when none exists.
std::string SessionRecordingPath(const std::string& folder, const std::string& bag);

}  // namespace reachcast
