// The virtual study: runs the protocol with virtual participants and writes what a real
// session would: one ROS bag per participant and set, annotations.csv and study.json.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/error.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/recording.h"
#include "reachcast/sim/depth_renderer.h"
#include "reachcast/sim/face_model.h"
#include "reachcast/sim/imu_model.h"
#include "reachcast/sim/participant.h"
#include "reachcast/sim/schedule.h"
#include "reachcast/sim/variability.h"
#include "reachcast/study/facts.h"

namespace reachcast::sim {

// Depth frames for the whole set, or only around each trial (from before the cue to after
// the end of the motion); the IMU, face and cue streams are always continuous.
enum class DepthRecording { kContinuous, kTrials };
inline constexpr EnumNames<DepthRecording, 2> kDepthRecordingNames{
    {{DepthRecording::kTrials, "trials"}, {DepthRecording::kContinuous, "continuous"}}};
std::string DepthRecordingToString(DepthRecording r);
std::optional<DepthRecording> DepthRecordingFromString(const std::string& s);

struct SimConfig {
  int participants = study::kParticipants;  // the paper's cohort
  int sets = study::kSetsPerParticipant;    // per participant
  uint64_t seed = 1;
  DepthMode depth_mode = DepthMode::kNfovUnbinned;
  DepthRecording depth_recording = DepthRecording::kTrials;
  double depth_before_cue_s = 1.0;
  double depth_after_end_s = 0.5;
  RecordingCompression compression = RecordingCompression::kLZ4;
  // ROS 1 bags (p01_s1.bag) or rosbag2 MCAP folders (p01_s1/ with metadata.yaml).
  RecordingFormat format = RecordingFormat::kRos1;
  int threads = 2;
  TimeNs start_time = 1'700'000'000LL * kNsPerSecond;  // first session's clock
  std::string mediapipe_dir;                           // empty: DefaultMediaPipeDir()
  TopicMap topics;
  double sigma_speed = 0.06;  // SD of log speed between participants
  // How much people and sensors vary (variability.h): the paper difficulty by default, the
  // tidy study with easy (SetDifficulty); the difficulty is what the variability says.
  Variability variability;
  void SetDifficulty(Difficulty d) { variability = VariabilityFor(d); }
  Difficulty difficulty() const { return variability.enabled ? Difficulty::kPaper : Difficulty::kEasy; }
  // Write only annotations.csv and study.json: the protocol's schedule, no sensor streams
  // (the annotations are the same as those of a full run with the same seed).
  bool schedule_only = false;
  ProtocolOptions protocol;
  ImuNoise imu;
  DepthArtefacts depth;
  FaceOptions face;

  bool IsValid(SettingProblem* error) const;
  // The full configuration, for the manifest: an object (keys in a stable order).
  nlohmann::ordered_json ToJson() const;
};

// Everything the protocol decides before any sensor is simulated (cheap: no rendering).
struct StudyPlan {
  Lab lab;
  std::vector<Participant> cohort;
  std::vector<SetSchedule> sets;    // participant-major
  std::vector<Participant> seated;  // per set: the participant as seated in it (SeatedForSet)
  const Participant& SeatedIn(size_t set_index) const { return seated[set_index]; }
};
StudyPlan PlanStudy(const SimConfig& config);

// Frame-accurate annotation of a trial, as an annotator marks it on the camera frames: the
// first frame at or after the true onset and the first at or after the start of the retraction
// (each moved first by the trial's annotation error, zero in the easy study).
Annotation Annotate(const Trial& trial, const SetSchedule& set, TimeNs first_frame, const std::string& bag);

struct BagResult {
  std::string file;  // relative to the output folder
  int participant = 0, set = 0, trials = 0;
  uint64_t bytes = 0;
  double stream_seconds = 0;  // recording span
  double wall_seconds = 0;    // time to simulate and write it (one thread)
  uint64_t depth_frames = 0, face_frames = 0, faces_missed = 0, imu_samples = 0, cues = 0;
};

struct SimSummary {
  std::string out_dir;
  std::vector<BagResult> bags;
  std::vector<Annotation> annotations;
  double wall_seconds = 0;
  double RealTimeFactorPerCore() const;  // recording seconds per second of one core
  uint64_t TotalBytes() const;
  std::string BriefReport() const;
};

using ProgressFn = std::function<void(int done, int total, const BagResult& last)>;

// Runs the whole study into out_dir, built under out_dir.partial and moved into place whole at
// the end (an earlier study there is replaced only then; a folder with other contents is
// refused). InputError for a bad configuration, a missing face geometry, or an output that
// cannot be written (nothing is left behind then).
SimSummary RunStudy(const SimConfig& config, const std::string& out_dir, const ProgressFn& progress = {});

// Simulates one set into a bag (used by RunStudy; exposed for tests).
BagResult SimulateSet(const SimConfig& config, const StudyPlan& plan, size_t set_index, const FaceGeometry& face,
                      const std::string& out_dir, std::vector<Annotation>* annotations);

// The recording's name: p01_s1.bag, or p01_s1 (a rosbag2 folder) for MCAP.
std::string BagFileName(int participant, int set, RecordingFormat format = RecordingFormat::kRos1);

// Clock time of a set's first camera frame (its phase against the IMU is random per set).
TimeNs FirstCameraFrame(const SimConfig& config, const SetSchedule& set);

}  // namespace reachcast::sim
