// The streaming predictor (no ROS dependency): messages in, decisions out.
//
// Streams are buffered by each message's own stamp (they are not aligned, can arrive late
// or out of order, and can drop frames). A motion's onset comes from the online onset
// detector on the joined IMU stream, or from outside (an annotation: SetOnset). For each
// onset a window is assembled by the same code as offline extraction (WindowAssembler),
// from the buffered messages and those that follow; when every stream has delivered the
// window (or has moved past it), the features go through the model and a decision comes
// out: the class probabilities, the top region, the column and row marginals, a confidence.
// With refine_s, anytime models give refined decisions as more of the motion arrives.
//
// Defined behaviour in the stream:
// - out of order within a stream: accepted (each stamp decides its slot);
// - a dropped frame: its slot is a zero row (counted in the decision's gaps);
// - a late message for a window already decided: dropped, counted (late_dropped);
// - a stream that is silent (stalled or absent) while another has moved stall_s past the
//   window's end: the window is decided without waiting (partial = true, padded);
// - a burst after a stall: messages are taken by their stamps, as any others;
// - a clock jump (a stamp more than jump_s before the newest seen, or after it): buffers
//   and pending windows are cleared, the detector re-armed (clock_jumps counts them).
#pragma once

#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "reachcast/core/samples.h"
#include "reachcast/features/features.h"
#include "reachcast/features/onset.h"

namespace reachcast::model {
class ScriptedReachNet;
}

namespace reachcast::realtime {

struct PredictorOptions {
  features::FeatureOptions features;  // window_s: the first decision's window (the paper: 0.5 s)
  features::OnsetOptions onset;
  bool detect_onsets = true;          // false: onsets only from SetOnset
  std::vector<double> refine_s;       // further decisions at these observed times (ascending)
  double keep_s = 3.0;                // history kept before the newest stamp
  double stall_s = 0.3;               // waiting for a silent stream past the window's end
  double jump_s = 5.0;                // a stamp this far from the newest: a clock jump
  bool IsValid(std::string* error) const;
};

struct Decision {
  TimeNs onset = 0;
  double observed_s = 0;      // window length
  int refinement = 0;         // 0: the first decision, then 1, 2, ... for refine_s
  TimeNs window_end = 0;      // stamp of the window's end
  TimeNs last_input = 0;      // newest stamp seen when the window closed
  std::vector<float> probabilities;
  int top = 0;
  std::string region;
  float confidence = 0;       // top probability
  float column[3] = {0, 0, 0};  // left, centre, right (nine classes in the 3 x 3 order)
  float row[3] = {0, 0, 0};     // top, middle, bottom
  bool partial = false;       // decided without a stalled or absent stream
  int gaps = 0;               // zero rows for samples absent from the streams
  int face_missing = 0;
  // Latency, measured from the moment the window's last input is in (wall clock):
  double convert_ms = 0;      // features and trimming into the model's input
  double infer_ms = 0;        // the network
  double total_ms = 0;
};

struct PredictorCounters {
  long messages = 0, late_dropped = 0, clock_jumps = 0, onsets_detected = 0, onsets_ignored = 0;
};

class StreamingPredictor {
 public:
  // The model: a TorchScript artefact (reachcast model export / RUN/reachnet.ts.pt).
  StreamingPredictor(std::shared_ptr<model::ScriptedReachNet> model, const PredictorOptions& o);
  ~StreamingPredictor();

  void AddFace(const FaceMesh& m);
  void AddDepth(const DepthFrame& f);
  void AddImu(const ImuReading& r);
  void AddMag(const MagReading& m);
  void AddPressure(const PressureReading& p);
  // An onset from outside (e.g. an annotation); with detect_onsets the detector's too.
  void SetOnset(TimeNs onset);
  // Decisions whose windows closed since the last call.
  std::vector<Decision> Poll();
  // End of the streams: every pending window is decided with what arrived.
  std::vector<Decision> Flush();

  const PredictorCounters& counters() const { return counters_; }
  const std::vector<std::string>& classes() const;

 private:
  struct Pending;
  void Observe(TimeNs stamp);
  void CountLate(TimeNs stamp, bool camera);
  void OnImuSample(const ImuSample& s);
  void DrainJoiner();  // the joined IMU samples that are complete, to OnImuSample
  void StartWindows(TimeNs onset);
  Decision Decide(Pending& p);
  std::vector<Decision> Collect(bool flushing);

  std::shared_ptr<model::ScriptedReachNet> model_;
  PredictorOptions o_;
  features::OnsetDetector detector_;
  ImuJoiner joiner_;
  std::deque<FaceMesh> face_;
  std::deque<DepthFrame> depth_;
  std::deque<ImuSample> imu_;
  TimeNs newest_ = 0, newest_face_ = 0, newest_depth_ = 0, newest_imu_ = 0;
  bool seen_ = false;
  std::vector<std::unique_ptr<Pending>> pending_;
  std::vector<TimeNs> decided_onsets_;  // onsets with windows (recent), to ignore duplicates
  struct ClosedWindow {
    TimeNs onset, camera_until, imu_until;
  };
  std::vector<ClosedWindow> closed_;  // decided windows (recent): inputs for their slots are late
  std::vector<Decision> ready_;
  PredictorCounters counters_;
  bool want_face_, want_imu_, want_depth_;
};

// Summary statistics of latencies (ms): mean, SD, quantiles, max.
struct LatencySummary {
  size_t n = 0;
  double mean = 0, sd = 0, p50 = 0, p99 = 0, max = 0;
};
LatencySummary SummarizeLatency(const std::vector<double>& ms);

}  // namespace reachcast::realtime
