// Extraction (extract.h): every annotated motion cut out of its recording, in parallel over
// recordings, and its features written into a dataset with the paper's split.
#include "reachcast/dataset/extract.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "reachcast/core/error.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/files.h"
#include "reachcast/io/recording.h"

namespace fs = std::filesystem;

namespace reachcast::dataset {

using features::MotionFeatures;
using features::WindowAssembler;

bool ExtractOptions::IsValid(SettingProblem* error) const {
  if (recordings.empty()) {
    if (error) *error = {"recordings", "", "a folder of bags is required"};
    return false;
  }
  if (threads < 1 || threads > 64) {
    if (error) *error = {"threads", std::to_string(threads), "must be 1..64"};
    return false;
  }
  return features.IsValid(error) && onset_options.IsValid(error) && topics.IsValid(error);
}

namespace {

// Joins a bag's three IMU topics into 10-channel samples as their messages arrive.
struct JoinedImuVisitor : RecordingVisitor {
  explicit JoinedImuVisitor(unsigned groups) : joiner(10, groups) {}
  ImuJoiner joiner;
  virtual void OnSample(const ImuSample& s) = 0;
  void Drain() {
    ImuSample s;
    while (joiner.Pop(&s)) OnSample(s);
  }
  void Finish() {
    joiner.Flush();
    Drain();
  }
  void OnImu(ImuReading&& r) override {
    joiner.AddImu(r);
    Drain();
  }
  void OnMag(MagReading&& m) override {
    joiner.AddMag(m);
    Drain();
  }
  void OnPressure(PressureReading&& p) override {
    joiner.AddPressure(p);
    Drain();
  }
};

// The IMU stream of a whole bag.
struct ImuCollector : JoinedImuVisitor {
  using JoinedImuVisitor::JoinedImuVisitor;
  std::vector<ImuSample> samples;
  void OnSample(const ImuSample& s) override { samples.push_back(s); }
};

}  // namespace

unsigned RecordingImuGroups(const std::string& path, const TopicMap& topics) {
  unsigned groups = 0;
  for (const TopicSummary& t : SummarizeRecording(path).topics) {
    if (t.topic == topics.imu) groups |= kImuSixAxis;
    if (t.topic == topics.mag) groups |= kImuMag;
    if (t.topic == topics.pressure) groups |= kImuPressure;
  }
  return (groups & kImuSixAxis) ? groups : 0;
}

std::vector<ImuSample> ReadImuStream(const std::string& bag, const TopicMap& topics, unsigned groups) {
  if (groups == 0) groups = RecordingImuGroups(bag, topics);
  RecordingReadOptions o;
  o.topics = topics;
  o.depth = o.face = o.cues = false;
  ImuCollector c(groups == 0 ? kImuAllGroups : groups);
  VisitRecording(bag, o, c);
  c.Finish();
  return c.samples;
}

namespace {

// Routes a bag's messages to the assemblers of the motions whose windows they fall in.
struct Router : JoinedImuVisitor {
  std::vector<WindowAssembler>* windows;
  std::vector<TimeNs> begins, ends;  // per window, with a margin for late streams
  Router(std::vector<WindowAssembler>* w, unsigned groups) : JoinedImuVisitor(groups), windows(w) {}
  template <typename F>
  void ForWindows(TimeNs t, F f) {
    for (size_t i = 0; i < windows->size(); ++i) {
      if (t >= begins[i] && t <= ends[i]) f((*windows)[i]);
    }
  }
  void OnSample(const ImuSample& s) override {
    ForWindows(s.stamp, [&](WindowAssembler& w) { w.AddImu(s); });
  }
  void OnFace(FaceMesh&& m) override {
    ForWindows(m.stamp, [&](WindowAssembler& w) { w.AddFace(m); });
  }
  void OnDepth(DepthFrame&& f) override {
    ForWindows(f.stamp, [&](WindowAssembler& w) { w.AddDepth(f); });
  }
};

struct BagJob {
  std::string bag;
  std::vector<Annotation> rows;
};

struct BagOutput {
  std::vector<MotionEntry> entries;
  std::vector<MotionFeatures> features;
  std::vector<std::string> missing;
  std::vector<TimeNs> annotated, detected;
  double span_s = 0;
};

// imu_groups: the dataset's (the groups every recording has); the others are left zero.
BagOutput ExtractBag(const ExtractOptions& o, const BagJob& job, const std::map<std::string, Split>& splits,
                     const std::vector<std::string>& classes, unsigned imu_groups) {
  BagOutput out;
  const std::string path = SessionRecordingPath(o.recordings, job.bag);
  std::vector<TimeNs> onsets;
  for (const Annotation& a : job.rows) onsets.push_back(a.onset);
  std::vector<std::optional<TimeNs>> chosen(onsets.begin(), onsets.end());
  if (o.onset == OnsetSource::kDetected) {
    const std::vector<ImuSample> imu = ReadImuStream(path, o.topics, imu_groups);
    out.detected = features::DetectOnsets(imu, o.onset_options);
    out.annotated = onsets;
    const auto match = features::MatchOnsets(onsets, out.detected);
    for (size_t i = 0; i < onsets.size(); ++i)
      chosen[i] = match[i] ? std::optional<TimeNs>(out.detected[*match[i]]) : std::nullopt;
  }
  std::vector<WindowAssembler> windows;
  std::vector<size_t> which;  // annotation index per window
  RecordingReadOptions ro;
  ro.topics = o.topics;
  ro.depth = o.depth;
  ro.cues = false;
  ro.tolerate_missing = o.allow_missing;
  ro.missing = &out.missing;
  for (size_t i = 0; i < job.rows.size(); ++i) {
    if (!chosen[i]) continue;  // a miss of the detector: no motion
    const Annotation& a = job.rows[i];
    const double w = features::WindowSeconds(o.features, a.DurationSeconds());
    windows.emplace_back(o.features, *chosen[i], w, o.depth);
    which.push_back(i);
  }
  Router router(&windows, imu_groups);
  for (size_t k = 0; k < windows.size(); ++k) {
    router.begins.push_back(*chosen[which[k]] - SecondsToNs(0.05));
    router.ends.push_back(windows[k].window_end() + SecondsToNs(0.2));
    ro.ranges.emplace_back(router.begins.back(), router.ends.back());
  }
  // Merge overlapping ranges (windows of long fractions can touch).
  std::sort(ro.ranges.begin(), ro.ranges.end());
  std::vector<std::pair<TimeNs, TimeNs>> merged;
  for (const auto& r : ro.ranges) {
    if (!merged.empty() && r.first <= merged.back().second) {
      merged.back().second = std::max(merged.back().second, r.second);
    } else {
      merged.push_back(r);
    }
  }
  ro.ranges = merged;
  if (!windows.empty()) VisitRecording(path, ro, router);
  const auto [first, last] = RecordingTimeRange(path);
  out.span_s = ToSeconds(last - first);
  router.Finish();
  const bool has_face = std::find(out.missing.begin(), out.missing.end(), "face") == out.missing.end();
  // The IMU branch needs acceleration and angular rate; field and pressure are optional.
  const bool has_imu = std::find(out.missing.begin(), out.missing.end(), "imu") == out.missing.end();
  out.missing.erase(std::remove_if(out.missing.begin(), out.missing.end(),
                                   [](const std::string& m) { return m == "mag" || m == "pressure"; }),
                    out.missing.end());
  const bool has_depth = o.depth && std::find(out.missing.begin(), out.missing.end(), "depth") == out.missing.end();
  for (size_t k = 0; k < windows.size(); ++k) {
    const Annotation& a = job.rows[which[k]];
    MotionFeatures f = windows[k].Finish();
    MotionEntry e;
    e.id = MotionId(a.participant, a.set, a.trial);
    e.participant = a.participant;
    e.set = a.set;
    e.trial = a.trial;
    const std::string cls(RegionToString(a.target));
    e.label = static_cast<int>(std::find(classes.begin(), classes.end(), cls) - classes.begin());
    e.source = job.bag;
    e.cue = a.cue;
    e.onset = *chosen[which[k]];
    e.annotated_onset = a.onset;
    e.end = a.end;
    e.onset_source = o.onset;
    e.duration_s = a.DurationSeconds();
    e.window_s = ToSeconds(windows[k].window_end() - e.onset);
    e.split = splits.at(e.id);
    e.face = {has_face, 0, f.face_frames, f.face_missing, f.face_gaps};
    e.imu = {has_imu, 0, f.imu_samples, 0, f.imu_gaps};
    e.depth = {has_depth, 0, has_depth ? f.depth_frames : 0, 0, f.depth_gaps};
    e.crop[0] = f.crop.x;
    e.crop[1] = f.crop.y;
    e.crop[2] = f.crop.width;
    e.crop[3] = f.crop.height;
    if (!has_face) f.face.clear();
    if (!has_imu) f.imu.clear();
    if (!has_depth) f.depth.clear();
    out.entries.push_back(e);
    out.features.push_back(std::move(f));
  }
  return out;
}

}  // namespace

std::string ExtractSummary::BriefReport() const {
  char buf[512];
  int n = std::snprintf(buf, sizeof(buf),
                        "%zu motions (%zu train, %zu test) from %zu bags into %s in %.1f s (%.0fx real time)", motions,
                        train, test, bags, out.c_str(), seconds, seconds > 0 ? recording_seconds / seconds : 0.0);
  std::string s(buf, static_cast<size_t>(n));
  if (detected) {
    std::snprintf(
        buf, sizeof(buf),
        "\nonset detection vs annotation: %zu of %zu matched, %zu misses, %zu false starts; |error| median %.1f ms, "
        "p95 %.1f ms (signed median %.1f ms)",
        onsets.matched, onsets.annotated, onsets.misses, onsets.false_starts, onsets.median_abs_ms, onsets.p95_abs_ms,
        onsets.median_signed_ms);
    s += buf;
  }
  for (const std::string& m : missing) s += "\nmissing modality (marked missing): " + m;
  return s;
}

namespace {

// "simulated study (paper difficulty)" where the recordings are the simulator's: its study.json
// beside them says so; "" otherwise.
std::string StudyOfRecordings(const std::string& recordings) {
  const fs::path p = fs::path(recordings) / "study.json";
  std::error_code ec;
  if (!fs::exists(p, ec)) return "";
  const nlohmann::json j = ReadJsonFile(p.string(), "cannot read the study's manifest");
  if (!j.is_object() || j.value("kind", "") != "simulated study") return "";
  const nlohmann::json config = j.value("config", nlohmann::json::object());
  const std::string difficulty = config.is_object() ? config.value("difficulty", "") : "";
  return difficulty.empty() ? "simulated study" : "simulated study (" + difficulty + " difficulty)";
}

}  // namespace

ExtractSummary ExtractDataset(const ExtractOptions& o, const std::string& out, const ExtractProgress& progress) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting("extract", err);
  const auto t0 = std::chrono::steady_clock::now();
  const std::string ann_path =
      o.annotations.empty() ? (fs::path(o.recordings) / "annotations.csv").string() : o.annotations;
  const std::vector<Annotation> rows = ReadAnnotations(ann_path);
  if (rows.empty()) throw InputError(ann_path, "rows", "0", "no motions in the annotation file");
  std::vector<std::string> classes;
  for (Region r : AllRegions()) classes.emplace_back(RegionToString(r));

  // Split first (on all annotated motions), so normalisation sees training data only.
  std::vector<MotionEntry> all;
  for (const Annotation& a : rows) {
    MotionEntry e;
    e.id = MotionId(a.participant, a.set, a.trial);
    e.label = RegionIndex(a.target);
    all.push_back(e);
  }
  AssignPaperSplit(&all, static_cast<int>(classes.size()), o.split_seed);
  std::map<std::string, Split> splits;
  for (const MotionEntry& e : all) {
    if (!splits.emplace(e.id, e.split).second) throw InputError(ann_path, "motion", e.id, "appears twice");
  }

  std::vector<BagJob> jobs;
  std::map<std::string, size_t> job_of;
  for (const Annotation& a : rows) {
    auto it = job_of.find(a.bag);
    if (it == job_of.end()) {
      it = job_of.emplace(a.bag, jobs.size()).first;
      jobs.push_back({a.bag, {}});
    }
    jobs[it->second].rows.push_back(a);
  }
  for (auto& j : jobs) {
    std::sort(j.rows.begin(), j.rows.end(), [](const Annotation& x, const Annotation& y) { return x.onset < y.onset; });
  }

  // The IMU channel groups every recording with an IMU has (a 6-axis IMU: no field, no
  // pressure): the dataset holds those, the others are zero in every motion.
  unsigned imu_groups = kImuAllGroups;
  for (const BagJob& j : jobs) {
    const unsigned g = RecordingImuGroups(SessionRecordingPath(o.recordings, j.bag), o.topics);
    if (g) imu_groups &= g;
  }

  const features::FeatureOptions& fo = o.features;
  DatasetInfo info;
  info.imu_groups = ImuGroupsToString(imu_groups);
  info.classes = classes;
  info.face_size = features::kFaceFeature;
  info.imu_size = features::kImuFeature;
  info.imu_channels = kImuChannels;
  info.depth_size = fo.DepthFeatureSize();
  info.depth_width = fo.depth_width;
  info.depth_height = fo.depth_height;
  info.depth_crop = features::DepthCropRule(fo);
  info.camera_hz = fo.camera_hz;
  info.imu_hz = fo.imu_hz;
  info.window = {fo.window_fraction > 0 ? 0.0 : fo.window_s, fo.window_fraction > 0 ? fo.window_fraction : 0.0};
  info.split_seed = o.split_seed;
  info.created_by = "reachcast extract (onset " + std::string(OnsetSourceName(o.onset)) + ")";
  info.study = StudyOfRecordings(o.recordings);
  DatasetWriter writer(out, info);

  ExtractSummary summary;
  summary.out = out;
  summary.annotated = rows.size();
  summary.bags = jobs.size();
  summary.detected = o.onset == OnsetSource::kDetected;
  std::vector<TimeNs> all_annotated, all_detected;
  // Bags in parallel, written in order, a batch of `threads` at a time (bounded memory).
  for (size_t start = 0; start < jobs.size(); start += static_cast<size_t>(o.threads)) {
    const size_t stop = std::min(jobs.size(), start + static_cast<size_t>(o.threads));
    std::vector<BagOutput> outs(stop - start);
    std::vector<std::exception_ptr> errors(stop - start);
    std::vector<std::thread> pool;
    for (size_t i = start; i < stop; ++i) {
      pool.emplace_back([&, i] {
        try {
          outs[i - start] = ExtractBag(o, jobs[i], splits, classes, imu_groups);
        } catch (...) {
          errors[i - start] = std::current_exception();
        }
      });
    }
    for (auto& t : pool) t.join();
    for (auto& e : errors) {
      if (e) std::rethrow_exception(e);
    }
    for (size_t i = start; i < stop; ++i) {
      BagOutput& b = outs[i - start];
      for (const std::string& m : b.missing) summary.missing.push_back(jobs[i].bag + ": " + m);
      for (size_t k = 0; k < b.entries.size(); ++k) {
        writer.Add(b.entries[k], b.features[k].face, b.features[k].imu, b.features[k].depth);
        ++summary.motions;
      }
      // Detections of one bag can only match its own annotations: evaluate per bag, pool.
      if (summary.detected) features::Pool(&summary.onsets, features::EvaluateOnsets(b.annotated, b.detected));
      summary.recording_seconds += b.span_s;
      if (progress) progress(i + 1, jobs.size(), jobs[i].bag);
    }
  }
  const DatasetInfo done = writer.Finish();
  for (const MotionEntry& m : done.motions) (m.split == Split::kTest ? summary.test : summary.train)++;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return summary;
}

features::OnsetEvaluation EvaluateOnsetDetector(const std::string& recordings, const std::string& annotations,
                                                const features::OnsetOptions& o, const TopicMap& topics) {
  const std::string ann_path = annotations.empty() ? (fs::path(recordings) / "annotations.csv").string() : annotations;
  std::map<std::string, std::vector<TimeNs>> by_bag;
  for (const Annotation& a : ReadAnnotations(ann_path)) by_bag[a.bag].push_back(a.onset);
  features::OnsetEvaluation total;
  for (auto& [bag, onsets] : by_bag) {
    const auto imu = ReadImuStream((fs::path(recordings) / bag).string(), topics);
    features::Pool(&total, features::EvaluateOnsets(onsets, features::DetectOnsets(imu, o)));
  }
  return total;
}

}  // namespace reachcast::dataset
