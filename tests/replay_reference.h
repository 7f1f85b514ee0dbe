// What the live nodes' tests compare with: the replay of a small study's recordings
// (tests/small_study.h, DIR/rec and DIR/run) with detected onsets, as the nodes detect them:
// each decided motion's first decision by its onset.
#pragma once

#include <map>
#include <string>

#include "reachcast/realtime/replay.h"

namespace reachcast::testing_util {

inline std::map<TimeNs, realtime::Decision> ReplayedDecisionsByOnset(const std::string& dir) {
  realtime::ReplayOptions rp;
  rp.recordings = dir + "/rec";
  rp.model = dir + "/run/reachnet.ts.pt";
  rp.annotated_onsets = false;
  const realtime::ReplaySummary replay = realtime::Replay(rp, dir + "/replay");
  std::map<TimeNs, realtime::Decision> by_onset;
  for (const auto& r : replay.rows) {
    if (r.decided) by_onset.emplace(r.first.onset, r.first);
  }
  return by_onset;
}

}  // namespace reachcast::testing_util
