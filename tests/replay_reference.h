// What the live nodes' tests compare with: the replay of a small study's recordings
// (tests/small_study.h, DIR/rec and DIR/run) with detected onsets, as the nodes detect them:
// each decided motion's first decision by its onset.
#pragma once

#include <gtest/gtest.h>

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "reachcast/core/region.h"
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

struct ReplayMatch {
  int matched = 0;  // decisions whose onset the replay decided at too
  int partial = 0;  // of them, taken without waiting for a lagging stream where the replay waited, or the reverse
};

// Each decision of a node (its JSON) against the replay's for the same onset: the same region,
// and, unless one of the two is partial (on a loaded machine one topic's messages may trail
// another's by more than ~stall, and the node decides on a window the replay did not see),
// the same probabilities within 1e-5. Decisions at onsets the replay has none for (a motion
// cut by the end of what was played) are left out.
inline ReplayMatch ExpectAsReplayed(const std::vector<nlohmann::json>& got,
                                    const std::map<TimeNs, realtime::Decision>& by_onset) {
  ReplayMatch m;
  for (const nlohmann::json& j : got) {
    TimeNs onset = 0;
    EXPECT_TRUE(ParseSecondsExact(j.at("onset").get<std::string>(), &onset)) << j.dump();
    const auto it = by_onset.find(onset);
    if (it == by_onset.end()) continue;
    ++m.matched;
    EXPECT_EQ(j.at("region").get<std::string>(), it->second.region) << j.dump();
    if (j.at("partial").get<bool>() != it->second.partial) {
      ++m.partial;
      continue;
    }
    for (size_t k = 0; k < 9; ++k) {
      const std::string region(RegionToString(AllRegions()[k]));
      EXPECT_NEAR(j.at("probabilities").at(region).get<double>(), it->second.probabilities[k], 1e-5)
          << j.dump() << " gaps " << it->second.gaps;
    }
  }
  return m;
}

}  // namespace reachcast::testing_util
