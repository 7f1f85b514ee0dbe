// The virtual study (simulator.h): every participant's sets run in parallel and written as
// recordings, annotations.csv and study.json.
#include "reachcast/sim/simulator.h"

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/io/files.h"

#ifndef REACHCAST_VERSION
#define REACHCAST_VERSION "0.0.0"
#endif

namespace fs = std::filesystem;

namespace reachcast::sim {

std::string DepthRecordingToString(DepthRecording r) { return std::string(NameOf(kDepthRecordingNames, r)); }
std::optional<DepthRecording> DepthRecordingFromString(const std::string& s) {
  return FindName(kDepthRecordingNames, s);
}

bool SimConfig::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& field, const std::string& value, const std::string& why) {
    if (error) *error = {field, value, why};
    return false;
  };
  if (participants < 1 || participants > 99) return fail("participants", std::to_string(participants), "must be 1..99");
  if (sets < 1 || sets > 99) return fail("sets", std::to_string(sets), "must be 1..99");
  if (threads < 1 || threads > 64) return fail("threads", std::to_string(threads), "must be 1..64");
  if (protocol.repeats_per_region < 1 || protocol.repeats_per_region > 20) {
    return fail("repeats_per_region", std::to_string(protocol.repeats_per_region), "must be 1..20");
  }
  if (!(depth_before_cue_s >= 0 && depth_before_cue_s <= 3.0)) {
    return fail("depth_before_cue_s", std::to_string(depth_before_cue_s), "must be 0..3 s (the countdown)");
  }
  if (!(depth_after_end_s >= 0 && depth_after_end_s <= 5.0)) {
    return fail("depth_after_end_s", std::to_string(depth_after_end_s), "must be 0..5 s");
  }
  if (!(sigma_speed >= 0 && sigma_speed < 0.3))
    return fail("sigma_speed", std::to_string(sigma_speed), "must be 0..0.3");
  if (start_time <= 0) return fail("start_time", std::to_string(start_time), "must be a positive ROS time");
  if (compression == RecordingCompression::kZstd && format == RecordingFormat::kRos1) {
    return fail("compression", "zstd", "ROS 1 bags take lz4 or none (zstd is for --format mcap)");
  }
  // The topic map's and the variability's fields name themselves (topics.imu, variability.*).
  if (!topics.IsValid(error) || !variability.IsValid(error)) return false;
  return true;
}

nlohmann::ordered_json SimConfig::ToJson() const {
  nlohmann::ordered_json j;
  j["participants"] = participants;
  j["sets"] = sets;
  j["seed"] = seed;
  j["depth_mode"] = DepthModeToString(depth_mode);
  j["depth_recording"] = DepthRecordingToString(depth_recording);
  j["depth_before_cue_s"] = depth_before_cue_s;
  j["depth_after_end_s"] = depth_after_end_s;
  j["compression"] = RecordingCompressionToString(compression);
  j["format"] = RecordingFormatToString(format);
  j["start_time"] = FormatSecondsExact(start_time);
  j["sigma_speed"] = sigma_speed;
  j["difficulty"] = DifficultyToString(difficulty());
  const Variability& v = variability;
  if (v.enabled) {
    j["variability"] = {{"eye_only_range_deg", {v.eye_only_range_deg_min, v.eye_only_range_deg_max}},
                        {"head_gain", {v.head_gain_min, v.head_gain_max}},
                        {"head_gain_trial_cv", v.head_gain_trial_cv},
                        {"vertical_head", {v.vertical_head_min, v.vertical_head_max}},
                        {"head_latency_sd_s", v.head_latency_sd_s},
                        {"wrong_first_p_max", v.wrong_first_p_max},
                        {"gaze_correction_s", {v.gaze_correction_s_min, v.gaze_correction_s_max}},
                        {"hand_correction_s", {v.hand_correction_s_min, v.hand_correction_s_max}},
                        {"anticipation_p_max", v.anticipation_p_max},
                        {"anticipation_s", {v.anticipation_s_min, v.anticipation_s_max}},
                        {"seat_shift_sd_m", v.seat_shift_sd_m},
                        {"slouch_sd_m", v.slouch_sd_m},
                        {"rest_shift_sd_m", v.rest_shift_sd_m},
                        {"rest_trial_sd_m", v.rest_trial_sd_m},
                        {"lift_extra_cv", v.lift_extra_cv},
                        {"bow_extra_sd_m", v.bow_extra_sd_m},
                        {"peak_velocity_mean", v.peak_velocity_mean},
                        {"peak_velocity_person_sd", v.peak_velocity_person_sd},
                        {"peak_velocity_trial_sd", v.peak_velocity_trial_sd},
                        {"girth_cv", v.girth_cv},
                        {"strap_roll_sd_deg", v.strap_roll_sd_deg},
                        {"face_jitter_px", v.face_jitter_px},
                        {"face_frame_jitter_px", v.face_frame_jitter_px},
                        {"annotation_sd_s", v.annotation_sd_s}};
  } else {
    j["variability"] = nullptr;
  }
  j["schedule_only"] = schedule_only;
  j["topics"] = topics.ToJson();
  j["protocol"] = {{"repeats_per_region", protocol.repeats_per_region},
                   {"countdown_s", protocol.countdown_s},
                   {"pause_after_return_s", protocol.pause_after_return_s},
                   {"lead_in_s", protocol.lead_in_s},
                   {"lead_out_s", protocol.lead_out_s}};
  j["imu"] = {{"accel_sd", imu.accel_sd},
              {"gyro_sd", imu.gyro_sd},
              {"mag_sd", imu.mag_sd},
              {"pressure_sd", imu.pressure_sd},
              {"stamp_jitter_ns", imu.stamp_jitter_ns},
              {"clock_drift_ppm_sd", imu.clock_drift_ppm_sd},
              {"weather_pa_per_hour_sd", imu.weather_pa_per_hour_sd}};
  j["depth"] = {{"noise_mm_at_0", depth.noise_mm_at_0}, {"noise_mm_per_m2", depth.noise_mm_per_m2},
                {"edge_jump_m", depth.edge_jump_m},     {"edge_invalid_p", depth.edge_invalid_p},
                {"edge_flying_p", depth.edge_flying_p}, {"random_invalid_p", depth.random_invalid_p}};
  j["face"] = {{"jitter_px", face.jitter_px},
               {"frame_jitter_px", face.frame_jitter_px},
               {"max_yaw_deg", face.max_yaw_deg},
               {"max_pitch_deg", face.max_pitch_deg},
               {"occluded_miss_fraction", face.occluded_miss_fraction},
               {"random_miss_p", face.random_miss_p}};
  return j;
}

StudyPlan PlanStudy(const SimConfig& config) {
  StudyPlan plan;
  plan.cohort = MakeCohort(config.participants, config.seed, plan.lab, config.sigma_speed, config.variability);
  const DurationModel durations(config.sigma_speed);
  for (const Participant& p : plan.cohort) {
    for (int set = 1; set <= config.sets; ++set) {
      // One session per participant per day, sets 10 minutes apart.
      const TimeNs start = config.start_time + static_cast<TimeNs>(p.id - 1) * 86400 * kNsPerSecond +
                           static_cast<TimeNs>(set - 1) * 600 * kNsPerSecond;
      plan.seated.push_back(SeatedForSet(p, set, config.seed, config.variability));
      plan.sets.push_back(PlanSet(plan.seated.back(), set, start, plan.lab, durations, config.protocol, config.seed,
                                  config.variability));
    }
  }
  return plan;
}

std::string BagFileName(int participant, int set, RecordingFormat format) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "p%02d_s%d", participant, set);
  return RecordingFileName(buf, format);
}

namespace {
constexpr double kCameraHz = 15.0;
TimeNs FrameTime(TimeNs first, int64_t k) { return first + static_cast<TimeNs>(std::llround(k * 1e9 / kCameraHz)); }
TimeNs FirstFrameAtOrAfter(TimeNs first, TimeNs t) {
  int64_t k = static_cast<int64_t>(std::ceil(ToSeconds(t - first) * kCameraHz)) - 1;
  if (k < 0) k = 0;
  while (FrameTime(first, k) < t) ++k;
  return FrameTime(first, k);
}
}  // namespace

TimeNs FirstCameraFrame(const SimConfig& config, const SetSchedule& set) {
  Rng rng(StreamSeed(config.seed, Stream::kFirstFrame,
                     {static_cast<uint64_t>(set.participant), static_cast<uint64_t>(set.set)}));
  return set.begin + static_cast<TimeNs>(rng.Uniform(0, 1e9 / kCameraHz));
}

Annotation Annotate(const Trial& trial, const SetSchedule& set, TimeNs first_frame, const std::string& bag) {
  Annotation a;
  a.bag = bag;
  a.participant = set.participant;
  a.set = set.set;
  a.trial = trial.index;
  a.target = trial.target;
  a.cue = trial.cue;
  a.onset = FirstFrameAtOrAfter(first_frame, trial.onset + SecondsToNs(trial.annotation_onset_error_s));
  a.end = FirstFrameAtOrAfter(first_frame, trial.end + SecondsToNs(trial.annotation_end_error_s));
  return a;
}

BagResult SimulateSet(const SimConfig& config, const StudyPlan& plan, size_t set_index, const FaceGeometry& geometry,
                      const std::string& out_dir, std::vector<Annotation>* annotations) {
  const auto t_start = std::chrono::steady_clock::now();
  const SetSchedule& sched = plan.sets[set_index];
  const Participant& p = plan.SeatedIn(set_index);
  const Lab& lab = plan.lab;
  const uint64_t pid = static_cast<uint64_t>(p.id), sid = static_cast<uint64_t>(sched.set);
  BagResult res;
  res.file = BagFileName(p.id, sched.set, config.format);
  res.participant = p.id;
  res.set = sched.set;
  res.trials = static_cast<int>(sched.trials.size());
  res.stream_seconds = ToSeconds(sched.end - sched.begin);

  BodyModel body(p, sched, lab, config.seed);
  ImuModel imu(body, lab, config.imu, StreamSeed(config.seed, Stream::kImu, {pid, sid}), sched.begin);
  const PinholeCamera depth_cam = PinholeCamera::Depth(config.depth_mode);
  DepthRenderer depth(depth_cam, lab, config.depth, StreamSeed(config.seed, Stream::kDepth, {pid, sid}));
  depth.SetStaticScene(StaticScene(p, lab));
  FaceOptions face_options = config.face;
  if (config.variability.enabled) {
    face_options.jitter_px = config.variability.face_jitter_px;
    face_options.frame_jitter_px = config.variability.face_frame_jitter_px;
  }
  FaceMeshModel face(geometry, PinholeCamera::Colour(), lab, face_options,
                     StreamSeed(config.seed, Stream::kFaceMesh, {pid, sid}));
  const TimeNs first_frame = FirstCameraFrame(config, sched);

  RecordingWriterOptions wo;
  wo.topics = config.topics;
  wo.compression = config.compression;
  wo.format = config.format;
  RecordingWriter writer((fs::path(out_dir) / res.file).string(), wo);

  auto depth_wanted = [&](TimeNs t) {
    if (config.depth_recording == DepthRecording::kContinuous) return true;
    for (const Trial& tr : sched.trials) {
      if (t >= tr.cue - SecondsToNs(config.depth_before_cue_s) && t <= tr.end + SecondsToNs(config.depth_after_end_s)) {
        return true;
      }
      if (tr.cue > t + 10 * kNsPerSecond) break;
    }
    return false;
  };

  int64_t n_imu = 0, k_cam = 0;
  size_t next_cue = 0;
  DepthFrame frame;
  while (true) {
    const TimeNs t_imu = imu.SampleTime(n_imu);
    const TimeNs t_cam = FrameTime(first_frame, k_cam);
    const TimeNs t_cue = next_cue < sched.trials.size() ? sched.trials[next_cue].cue : INT64_MAX;
    const TimeNs t = std::min({t_imu, t_cam, t_cue});
    if (t > sched.end) break;
    if (t == t_cue) {
      const Trial& tr = sched.trials[next_cue++];
      CueEvent c;
      c.stamp = tr.cue;
      c.participant = p.id;
      c.set = sched.set;
      c.trial = tr.index;
      c.target = tr.target;
      c.countdown_start = tr.countdown_start;
      c.cue_time = tr.cue;
      writer.Write(c);
      ++res.cues;
    } else if (t == t_imu) {
      ImuReading r;
      MagReading m;
      PressureReading pr;
      imu.Sample(n_imu++, &r, &m, &pr);
      writer.Write(r);
      writer.Write(m);
      writer.Write(pr);
      ++res.imu_samples;
    } else {
      const BodyState b = body.At(t_cam);
      if (depth_wanted(t_cam)) {
        depth.Render(BodyCapsules(p, b), t_cam, &frame);
        writer.Write(depth_cam.Intrinsics(t_cam, "depth_camera_link"));
        writer.Write(frame);
        ++res.depth_frames;
      }
      const FaceMesh mesh = face.Observe(p, b, t_cam);
      writer.Write(mesh);
      ++res.face_frames;
      if (!mesh.detected()) ++res.faces_missed;
      ++k_cam;
    }
  }
  writer.Close();
  for (const Trial& tr : sched.trials) annotations->push_back(Annotate(tr, sched, first_frame, res.file));
  res.bytes = RecordingBytes((fs::path(out_dir) / res.file).string());
  res.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return res;
}

double SimSummary::RealTimeFactorPerCore() const {
  double stream = 0, wall = 0;
  for (const BagResult& b : bags) {
    stream += b.stream_seconds;
    wall += b.wall_seconds;
  }
  return wall > 0 ? stream / wall : 0.0;
}

uint64_t SimSummary::TotalBytes() const {
  uint64_t n = 0;
  for (const BagResult& b : bags) n += b.bytes;
  return n;
}

std::string SimSummary::BriefReport() const {
  double stream = 0;
  uint64_t depth = 0, face = 0, missed = 0, imu = 0;
  for (const BagResult& b : bags) {
    stream += b.stream_seconds;
    depth += b.depth_frames;
    face += b.face_frames;
    missed += b.faces_missed;
    imu += b.imu_samples;
  }
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "%zu bags, %zu motions, %.1f s of recording, %.1f MB in %s\n"
                "streams: %llu depth frames, %llu face frames (%.1f %% no face), %llu IMU samples\n"
                "simulated in %.1f s wall: %.1fx real time per core",
                bags.size(), annotations.size(), stream, TotalBytes() / 1e6, out_dir.c_str(),
                static_cast<unsigned long long>(depth), static_cast<unsigned long long>(face),
                face ? 100.0 * missed / face : 0.0, static_cast<unsigned long long>(imu), wall_seconds,
                RealTimeFactorPerCore());
  return buf;
}

namespace {

std::string ManifestJson(const SimConfig& config, const StudyPlan& plan, const SimSummary& s,
                         const std::string& geometry_source) {
  nlohmann::ordered_json j;
  j["software"] = {{"name", "reachcast"}, {"version", REACHCAST_VERSION}};
  j["kind"] = "simulated study";
  j["seed"] = config.seed;
  j["config"] = config.ToJson();
  j["face_geometry"] = geometry_source;
  const PinholeCamera dc = PinholeCamera::Depth(config.depth_mode);
  j["streams"] = {{"depth", {{"rate_hz", 15}, {"width", dc.width}, {"height", dc.height}, {"encoding", "16UC1"}}},
                  {"face", {{"rate_hz", 15}, {"landmarks", kFaceLandmarks}}},
                  {"imu", {{"rate_hz", 100}, {"channels", kImuChannels}}}};
  j["participants"] = nlohmann::json::array();
  for (const Participant& p : plan.cohort) {
    j["participants"].push_back({{"id", p.id},
                                 {"stature_m", p.stature},
                                 {"upper_arm_m", p.upper_arm},
                                 {"forearm_m", p.forearm},
                                 {"hand_m", p.hand},
                                 {"speed_factor", p.speed_factor},
                                 {"reaction_time_s", p.reaction_time_s},
                                 {"head_fraction", p.head_fraction}});
    if (p.eye_head_model) {
      auto& q = j["participants"].back();
      q["head_fraction"] = nullptr;  // the eye-only range and the head gain decide instead
      q["eye_only_range_deg"] = p.eye_only_range_rad * 180.0 / M_PI;
      q["head_gain"] = p.head_gain;
      q["vertical_head"] = p.vertical_head;
      q["head_latency_s"] = p.head_latency_s;
      q["wrong_first_p"] = p.wrong_first_p;
      q["anticipation_p"] = p.anticipation_p;
      q["peak_velocity"] = p.peak_velocity;
      q["girth"] = p.girth;
    }
  }
  j["bags"] = nlohmann::json::array();
  for (const BagResult& b : s.bags) {
    j["bags"].push_back({{"file", b.file},
                         {"participant", b.participant},
                         {"set", b.set},
                         {"trials", b.trials},
                         {"bytes", b.bytes},
                         {"seconds", b.stream_seconds},
                         {"depth_frames", b.depth_frames},
                         {"face_frames", b.face_frames},
                         {"faces_missed", b.faces_missed},
                         {"imu_samples", b.imu_samples}});
  }
  j["annotations"] = "annotations.csv";
  return j.dump(2) + "\n";
}

}  // namespace

SimSummary RunStudy(const SimConfig& config, const std::string& out_dir, const ProgressFn& progress) {
  SettingProblem err;
  if (!config.IsValid(&err)) throw InvalidSetting("simulate", err);
  const std::string mp_dir = config.mediapipe_dir.empty() ? DefaultMediaPipeDir() : config.mediapipe_dir;
  const FaceGeometry geometry = config.schedule_only ? FaceGeometry{} : LoadMediaPipeFaceGeometry(mp_dir);
  // The study is one output: built under OUT.partial and moved into place whole when every
  // recording, the annotations and the manifest are written (an earlier study of the same
  // name is replaced only then; a failed or killed run leaves nothing that looks complete).
  AtomicDirectory out(out_dir, [](const std::string& p) {
    return fs::exists(fs::path(p) / "study.json") || fs::exists(fs::path(p) / "annotations.csv");
  });
  const std::string stage = out.staging();
  const auto t0 = std::chrono::steady_clock::now();
  const StudyPlan plan = PlanStudy(config);
  SimSummary summary;
  summary.out_dir = out_dir;
  if (config.schedule_only) {
    for (const SetSchedule& set : plan.sets) {
      const TimeNs first = FirstCameraFrame(config, set);
      for (const Trial& tr : set.trials) {
        summary.annotations.push_back(Annotate(tr, set, first, BagFileName(set.participant, set.set, config.format)));
      }
    }
    WriteAnnotations((fs::path(stage) / "annotations.csv").string(), summary.annotations);
    summary.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    WriteFileAtomic((fs::path(stage) / "study.json").string(), ManifestJson(config, plan, summary, "none"));
    out.Commit();
    return summary;
  }
  summary.bags.resize(plan.sets.size());
  std::vector<std::vector<Annotation>> ann(plan.sets.size());
  std::atomic<size_t> next{0};
  std::atomic<int> done{0};
  std::mutex mu;
  std::exception_ptr failure;
  auto worker = [&] {
    for (size_t i = next++; i < plan.sets.size(); i = next++) {
      try {
        summary.bags[i] = SimulateSet(config, plan, i, geometry, stage, &ann[i]);
        std::lock_guard<std::mutex> lock(mu);
        ++done;
        if (progress) progress(done, static_cast<int>(plan.sets.size()), summary.bags[i]);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!failure) failure = std::current_exception();
        next = plan.sets.size();
      }
    }
  };
  std::vector<std::thread> pool;
  const int n = std::min<int>(config.threads, static_cast<int>(plan.sets.size()));
  for (int k = 0; k < n; ++k) pool.emplace_back(worker);
  for (auto& th : pool) th.join();
  if (failure) std::rethrow_exception(failure);
  for (auto& a : ann) summary.annotations.insert(summary.annotations.end(), a.begin(), a.end());
  WriteAnnotations((fs::path(stage) / "annotations.csv").string(), summary.annotations);
  summary.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  WriteFileAtomic((fs::path(stage) / "study.json").string(), ManifestJson(config, plan, summary, geometry.source));
  out.Commit();
  return summary;
}

}  // namespace reachcast::sim
