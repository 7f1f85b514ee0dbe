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
// the cached latents. A branch's contribution to the classifier needs its own window only:
// it is computed once that window is complete (the face and depth windows close with their
// last camera frame, before the IMU's last sample; their contributions run in the next IMU
// sample's work): the reverse recurrence, the reverse half of the q/k/v projection, the
// attention, and the output projection folded into the classifier's first layer. At the decision what is left is the
// branches not complete before it (the model's LogitsDirect) and the classifier's other layers. An out-of-order arrival
// that changes rows already run is caught by comparing rows: the forward direction is rerun from before the change
// (counted in recomputed), and the branch's contribution computed again.
//
// Defined behaviour in the stream:
// - out of order within a stream: accepted (each stamp decides its slot);
// - a dropped frame: its slot is a zero row (counted in the decision's gaps);
// - a late message for a window already decided: dropped, counted (late_dropped);
// - a stream that is silent (stalled or absent) while another has moved stall_s past the
//   window's end: the window is decided without waiting (partial = true, padded);
// - the field or pressure stream lagging the Imu stream by more than stall_s: its readings
//   are completed with the values at hand (ImuJoiner), and a window holding one is partial;
// - a burst after a stall: messages are taken by their stamps, as any others;
// - a clock jump (a stamp more than jump_s before the newest seen, or after it): buffers
//   and pending windows are cleared, the detector re-armed (clock_jumps counts them).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/core/samples.h"
#include "reachcast/features/features.h"
#include "reachcast/model/config.h"
#include "reachcast/features/onset.h"
#include "reachcast/io/topic_map.h"

namespace reachcast::model {
class DeployedModel;
}

namespace reachcast::realtime {

struct PredictorOptions {
  features::FeatureOptions features;  // window_s: the first decision's window (the paper: 0.5 s)
  features::OnsetOptions onset;
  bool detect_onsets = true;     // false: onsets only from SetOnset
  std::vector<double> refine_s;  // further decisions at these observed times (ascending)
  double keep_s = 3.0;           // history kept before the newest stamp
  double stall_s = 0.3;          // waiting for a silent stream past the window's end
  double jump_s = 5.0;           // a stamp this far from the newest: a clock jump
  bool record_work = false;      // keep each message's arrival work time (work_ms())
  bool IsValid(SettingProblem* error) const;
};

struct Decision {
  TimeNs onset = 0;
  double observed_s = 0;  // window length
  int refinement = 0;     // 0: the first decision, then 1, 2, ... for refine_s
  // Decided at a window the model was not trained on (a window given on purpose, or a
  // refinement outside an anytime model's range): the artefact's window_s and anytime_s.
  bool off_window = false;
  TimeNs window_end = 0;  // stamp of the window's end
  TimeNs last_input = 0;  // newest stamp seen when the window closed
  std::vector<float> probabilities;
  int top = 0;
  std::string region;
  float confidence = 0;         // top probability
  float column[3] = {0, 0, 0};  // left, centre, right (nine classes in the 3 x 3 order)
  float row[3] = {0, 0, 0};     // top, middle, bottom
  bool partial = false;         // decided without a stalled or absent stream
  int gaps = 0;                 // zero rows for samples absent from the streams
  int face_missing = 0;
  int depth_at_decision = 0;  // depth frames whose CNN ran at the decision (not on arrival)
  // Latency, measured from the moment the window's last input is in (wall clock: the entry
  // of the Add call that brought it; 0 for arrival_ms when the window was decided by Flush):
  double arrival_ms = 0;  // that input's own work on arrival (its CNN or LSTM step)
  double convert_ms = 0;  // features and trimming into the model's input
  double infer_ms = 0;    // the network: what is left of it
  double total_ms = 0;    // all of it, input in to decision out
  // Over the same span: the deciding thread's own CPU time, and how often the scheduler took
  // a CPU from the process (involuntary context switches, every thread). total_ms far above
  // cpu_ms with preemptions > 0: the time went to another process or the host, not the work.
  double cpu_ms = 0;
  long preemptions = 0;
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
  // The model: the deployed artefact (RUN/reachnet.ts.pt: a network, trees or a blend,
  // model/deploy.h). The network's work runs as its inputs arrive; the trees' features are
  // the window's rows, computed at the decision.
  StreamingPredictor(std::shared_ptr<const model::DeployedModel> model, const PredictorOptions& o);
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

  const PredictorCounters& counters() const;
  const ArrivalWork& work_ms() const;
  const std::vector<std::string>& classes() const;

 private:
  struct Impl;  // the buffers, pending windows, caches and the steps (predictor.cpp)
  std::unique_ptr<Impl> impl_;
};

// The IMU channels a model reads (its imu_groups) that a source without the field or the
// pressure lacks, as the refusals name them: "mag (/imu/mag), pressure (/imu/pressure)";
// empty when it lacks none (or the model reads no IMU).
std::string LackingImuChannels(const model::ModelConfig& c, bool has_mag, bool has_pressure, const TopicMap& topics);

}  // namespace reachcast::realtime
