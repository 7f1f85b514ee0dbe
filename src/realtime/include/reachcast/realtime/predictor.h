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
// Work that depends on one input only runs as that input arrives (docs/realtime.md): each
// depth frame's CNN (its latent vector, cached by stamp and crop), and for the face and IMU
// branches the input normalisation, the forward direction of the bidirectional LSTM,
// resumed row by row, the reverse direction's input projection of the row and the
// attention's q/k/v projection of its forward output; the depth LSTM runs frame by frame over
// the cached latents. At the decision what needs the whole window is left (the model's
// LogitsDirect): the reverse recurrence, the reverse half of the q/k/v projection, the
// attention, and the classifier. An
// out-of-order arrival that changes rows already run is caught by comparing rows: the
// forward direction is rerun from before the change (counted in recomputed).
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

#include <array>
#include <chrono>
#include <deque>
#include <map>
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
  bool record_work = false;           // keep each message's arrival work time (work_ms())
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
  int depth_at_decision = 0;  // depth frames whose CNN ran at the decision (not on arrival)
  // Latency, measured from the moment the window's last input is in (wall clock: the entry
  // of the Add call that brought it; 0 for arrival_ms when the window was decided by Flush):
  double arrival_ms = 0;      // that input's own work on arrival (its CNN or LSTM step)
  double convert_ms = 0;      // features and trimming into the model's input
  double infer_ms = 0;        // the network: what is left of it
  double total_ms = 0;        // all of it, input in to decision out
};

struct PredictorCounters {
  long messages = 0, late_dropped = 0, clock_jumps = 0, onsets_detected = 0, onsets_ignored = 0;
  long recomputed = 0;  // forward-direction rows rerun after an out-of-order arrival
};

// Wall time of each message's arrival work (ms), by stream (record_work): the messages
// that met an open window (the others have no model work to do).
struct ArrivalWork {
  std::vector<double> face, depth, imu;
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
  const ArrivalWork& work_ms() const { return work_; }
  const std::vector<std::string>& classes() const;

 private:
  struct Pending;
  struct Sequence;
  void Advance(Sequence* s, const std::string& branch, const std::vector<float>& rows, int upto, int width);
  void AdvanceFace(Pending& p);
  void AdvanceImu(Pending& p);
  void AdvanceDepth(Pending& p);
  // The depth LSTM's rows [latent, elapsed] per slot; returns the settled count; counts in
  // *at_decision the latents not computed before (nullptr: not counted).
  int DepthRows(Pending& p, std::vector<float>* rows, int* at_decision);
  // A depth frame's latent for a crop (and, for a depth_relative model, the window's first
  // frame, nullptr while it has not arrived), from the cache or computed now (counted in
  // *computed).
  const std::vector<float>& Latent(const DepthFrame& f, const DepthFrame* first, const features::CropBox& crop,
                                   int* computed = nullptr);
  // The arrival work of the Add call under way, when record_work and a window was or is open.
  void RecordWork(std::vector<double>* log, bool was_open);
  void Warm();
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
  // Depth latents by (frame stamp, first frame's stamp or -1, crop x, y, width, height),
  // shared by every window.
  std::map<std::array<long long, 6>, std::vector<float>> latents_;
  std::array<long long, 6> first_key_{};  // the first frame whose pixels first_pixels_ holds
  std::vector<float> first_pixels_;
  std::vector<float> zero_latent_;  // a gap's (a zero row's) latent
  std::vector<float> scratch_;      // one depth row
  std::chrono::steady_clock::time_point arrived_;  // entry of the latest Add call
  bool arrived_since_poll_ = false;
  ArrivalWork work_;
};

// Summary statistics of latencies (ms): mean, SD, quantiles, max.
struct LatencySummary {
  size_t n = 0;
  double mean = 0, sd = 0, p50 = 0, p99 = 0, max = 0;
};
LatencySummary SummarizeLatency(const std::vector<double>& ms);

}  // namespace reachcast::realtime
