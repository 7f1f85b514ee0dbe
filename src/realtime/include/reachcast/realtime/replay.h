// Bag replay through the streaming predictor: every recording of a folder, message by
// message in bag-time order, with its original timing (realtime) or as fast as possible.
// Per motion: onset, decision time, decision and the latency breakdown measured as the
// paper measured it (from the moment the window's last input is in, to the decision), and
// the grace time left to the robot (motion end minus decision time).
#pragma once

#include <string>
#include <vector>

#include "reachcast/io/annotations.h"
#include "reachcast/io/topic_map.h"
#include "reachcast/core/scheduling.h"
#include "reachcast/realtime/predictor.h"
#include "reachcast/stats/stats.h"

namespace reachcast::realtime {

struct ReplayOptions {
  std::string recordings;   // bags + annotations.csv
  std::string annotations;  // default RECORDINGS/annotations.csv
  std::string model;        // TorchScript artefact (RUN/reachnet.ts.pt)
  TopicMap topics;
  bool realtime = false;         // sleep to the recording's timing
  double rate = 1.0;             // with realtime: the recording's timing sped up this many times (ros2 bag play --rate)
  bool annotated_onsets = true;  // onsets from the annotations (as the offline evaluation); else the detector's
  // LibTorch threads; 0 (auto): two where the deciding threads got real-time scheduling
  // (they then hold their latency on a busy machine), else one (two threads that share busy
  // cores with other processes wait on each other: docs/realtime.md).
  int threads = 0;
  // The deciding threads' scheduling (core/scheduling.h). As fast as possible (not realtime),
  // auto asks for nice only: a SCHED_FIFO thread that never sleeps would starve the machine.
  SchedulingOptions scheduling;
  bool lock_memory = false;  // mlockall once the model is loaded (core/allocator.h's LockMemory)
  // The first decision's window (s): 0, the one the artefact was trained on (its
  // reachcast_deploy.window_s); another is refused, naming both, unless window_on_purpose
  // (--window given), and its decisions are then marked off_window. predictor's window_s
  // is set from it.
  double window_s = 0;
  bool window_on_purpose = false;
  PredictorOptions predictor;
};

struct ReplayRow {
  Annotation motion;
  std::string id;
  bool decided = false;
  Decision first;                 // the decision at the predictor's window
  std::vector<Decision> refined;  // anytime refinements
  double decision_s = 0;          // after onset, stream time: window closed + total latency
  double grace_s = 0;             // motion end minus decision time
};

struct ReplaySummary {
  std::vector<ReplayRow> rows;
  stats::LatencySummary total, arrival, convert, infer;
  stats::LatencySummary cpu;    // the deciding thread's CPU time over total's span
  std::vector<size_t> slowest;  // rows' indices: the decisions of largest total, slowest first
  // Each message's work on arrival (its depth CNN, its LSTM step), by stream, against the
  // stream's period: the predictor keeps up while this stays under it.
  stats::LatencySummary face_work, depth_work, imu_work;
  double camera_period_ms = 0, imu_period_ms = 0;
  double grace_mean_s = 0, grace_min_s = 0;
  int decided = 0, correct = 0, partial = 0, unmatched_decisions = 0;
  PredictorCounters counters;
  double seconds = 0, stream_seconds = 0;
  std::string memory;             // what LockMemory did ("" when not asked)
  std::string scheduling;         // what the deciding threads got (ScheduleDecisionThreads)
  int threads = 1;                // LibTorch threads it ran on
  std::string deployed;           // the artefact's kind: network, trees or blend
  double trained_window_s = 0;    // the window it was trained on (0: not recorded)
  bool off_window = false;        // decided at another window, on purpose
  long major_faults = -1;         // major page faults during the replay, after the model was loaded
  long involuntary_switches = 0;  // the process's, over the replay
  double host_steal_s = -1;       // the host's steal time over the replay, all CPUs (-1: unknown)
  double host_steal_share = 0;    // as a share of the CPUs' time
  std::string Report() const;
};

// Writes OUT/replay.csv (per motion) and OUT/replay.json (the summary).
ReplaySummary Replay(const ReplayOptions& options, const std::string& out);

}  // namespace reachcast::realtime
