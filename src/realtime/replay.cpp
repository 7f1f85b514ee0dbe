// Replay (replay.h): a folder of recordings streamed through the predictor in bag-time order,
// with the decisions, their latencies and the grace time written per motion.
#include "reachcast/realtime/replay.h"

#include "reachcast/core/allocator.h"
#include "reachcast/core/json_text.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <set>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/cpu_clock.h"
#include "reachcast/core/error.h"
#include "reachcast/core/progress.h"
#include "reachcast/features/onset.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/files.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "reachcast/model/threads.h"
#include "reachcast/stats/stats.h"

namespace fs = std::filesystem;

namespace reachcast::realtime {
namespace {

// Feeds one bag's messages to the predictor, announcing annotated onsets as the stream
// reaches them, and collects the decisions.
struct Feeder : RecordingVisitor {
  StreamingPredictor* p;
  std::vector<TimeNs> onsets;  // to announce (sorted); empty with the detector
  size_t next = 0;
  bool realtime = false;
  double rate = 1.0;
  TimeNs first_stamp = 0;
  std::chrono::steady_clock::time_point start;
  std::vector<Decision> decisions;

  void Before(TimeNs t) {
    if (realtime) {
      if (first_stamp == 0) {
        first_stamp = t;
        start = std::chrono::steady_clock::now();
      }
      const auto due =
          start + std::chrono::nanoseconds(static_cast<int64_t>(static_cast<double>(t - first_stamp) / rate));
      std::this_thread::sleep_until(due);
    }
    while (next < onsets.size() && onsets[next] <= t) p->SetOnset(onsets[next++]);
  }
  void After() {
    for (Decision& d : p->Poll()) decisions.push_back(std::move(d));
  }
  void OnDepth(DepthFrame&& f) override {
    Before(f.stamp);
    p->AddDepth(f);
    After();
  }
  void OnFace(FaceMesh&& m) override {
    Before(m.stamp);
    p->AddFace(m);
    After();
  }
  void OnImu(ImuReading&& r) override {
    Before(r.stamp);
    p->AddImu(r);
    After();
  }
  void OnMag(MagReading&& m) override {
    Before(m.stamp);
    p->AddMag(m);
    After();
  }
  void OnPressure(PressureReading&& x) override {
    Before(x.stamp);
    p->AddPressure(x);
    After();
  }
};

}  // namespace

namespace {

// The latencies gathered over every bag, summarised at the end.
struct ReplayLatencies {
  std::vector<double> total, arrival, convert, infer, grace, cpu;
  ArrivalWork work;
};

// A model that reads the field or pressure refuses a recording without them (a 6-axis IMU),
// naming the channels and their topics.
void CheckImuChannels(const model::DeployedModel& m, const std::string& path, const TopicMap& t) {
  if (!m.config().imu) return;
  const unsigned want = m.config().ImuGroups();
  std::set<std::string> present;
  for (const TopicSummary& x : SummarizeRecording(path).topics) present.insert(x.topic);
  const std::string lacking =
      LackingImuChannels(m.config(), present.count(t.mag) > 0, present.count(t.pressure) > 0, t);
  if (!lacking.empty()) {
    throw InputError(
        path, "IMU channels", lacking,
        "the model (" + m.path() + ") reads these IMU channels (it learnt from " + ImuGroupsToString(want) +
            "), which the recording lacks: train a model on recordings of this IMU (a 6-axis IMU's dataset "
            "holds accel,gyro)");
  }
}

// One bag streamed through a fresh predictor; its decisions, its counters and arrival work
// added to the summary's.
std::vector<Decision> ReplayBag(const std::shared_ptr<const model::DeployedModel>& model, const ReplayOptions& o,
                                const std::string& bag, const std::vector<Annotation>& motions, ReplaySummary* s,
                                ReplayLatencies* lat) {
  PredictorOptions po = o.predictor;
  po.detect_onsets = !o.annotated_onsets;
  po.record_work = true;
  StreamingPredictor predictor(model, po);
  Feeder f;
  f.p = &predictor;
  f.realtime = o.realtime;
  f.rate = o.rate;
  if (o.annotated_onsets) {
    for (const Annotation& a : motions) f.onsets.push_back(a.onset);
  }
  CheckImuChannels(*model, SessionRecordingPath(o.recordings, bag), o.topics);
  RecordingReadOptions ro;
  ro.topics = o.topics;
  ro.cues = false;
  ro.depth = model->config().depth;
  ro.face = model->config().face;
  VisitRecording(SessionRecordingPath(o.recordings, bag), ro, f);
  for (Decision& d : predictor.Flush()) f.decisions.push_back(std::move(d));
  const PredictorCounters& c = predictor.counters();
  s->counters.messages += c.messages;
  s->counters.late_dropped += c.late_dropped;
  s->counters.clock_jumps += c.clock_jumps;
  s->counters.onsets_detected += c.onsets_detected;
  s->counters.onsets_ignored += c.onsets_ignored;
  s->counters.recomputed += c.recomputed;
  const ArrivalWork& w = predictor.work_ms();
  lat->work.face.insert(lat->work.face.end(), w.face.begin(), w.face.end());
  lat->work.depth.insert(lat->work.depth.end(), w.depth.begin(), w.depth.end());
  lat->work.imu.insert(lat->work.imu.end(), w.imu.begin(), w.imu.end());
  return std::move(f.decisions);
}

// A bag's decisions to its motions, by onset (exact with annotated onsets; nearest within
// 0.3 s with detected ones): a row per motion, its latencies gathered.
void MatchDecisions(const std::vector<Annotation>& motions, const std::vector<Decision>& decisions, ReplaySummary* s,
                    ReplayLatencies* lat) {
  std::vector<TimeNs> annotated, decided;
  std::vector<const Decision*> firsts;
  for (const Decision& d : decisions) {
    if (d.refinement == 0) {
      decided.push_back(d.onset);
      firsts.push_back(&d);
    }
  }
  for (const Annotation& a : motions) annotated.push_back(a.onset);
  const auto match = features::MatchOnsets(annotated, decided, 0.3);
  std::vector<bool> used(decided.size(), false);
  for (size_t i = 0; i < motions.size(); ++i) {
    ReplayRow r;
    r.motion = motions[i];
    r.id = MotionId(motions[i].participant, motions[i].set, motions[i].trial);
    if (match[i]) {
      const size_t k = *match[i];
      used[k] = true;
      r.decided = true;
      r.first = *firsts[k];
      for (const Decision& d : decisions) {
        if (d.refinement > 0 && d.onset == r.first.onset) r.refined.push_back(d);
      }
      r.decision_s = ToSeconds(r.first.last_input - motions[i].onset) + r.first.total_ms / 1000.0;
      r.grace_s = ToSeconds(motions[i].end - motions[i].onset) - r.decision_s;
      ++s->decided;
      s->correct += r.first.region == RegionToString(motions[i].target);
      s->partial += r.first.partial;
      lat->total.push_back(r.first.total_ms);
      lat->arrival.push_back(r.first.arrival_ms);
      lat->convert.push_back(r.first.convert_ms);
      lat->infer.push_back(r.first.infer_ms);
      lat->cpu.push_back(r.first.cpu_ms);
      lat->grace.push_back(r.grace_s);
    }
    s->rows.push_back(std::move(r));
  }
  for (bool u : used) s->unmatched_decisions += !u;
}

void Summarize(const ReplayLatencies& lat, const ReplayOptions& o, ReplaySummary* s) {
  s->total = stats::SummarizeLatency(lat.total);
  s->arrival = stats::SummarizeLatency(lat.arrival);
  s->convert = stats::SummarizeLatency(lat.convert);
  if (!lat.work.face.empty()) s->face_work = stats::SummarizeLatency(lat.work.face);
  if (!lat.work.depth.empty()) s->depth_work = stats::SummarizeLatency(lat.work.depth);
  if (!lat.work.imu.empty()) s->imu_work = stats::SummarizeLatency(lat.work.imu);
  s->camera_period_ms = 1000.0 / o.predictor.features.camera_hz;
  s->imu_period_ms = 1000.0 / o.predictor.features.imu_hz;
  s->infer = stats::SummarizeLatency(lat.infer);
  s->cpu = stats::SummarizeLatency(lat.cpu);
  // The slowest decisions, with what the scheduler did in them.
  std::vector<size_t> decided;
  for (size_t i = 0; i < s->rows.size(); ++i) {
    if (s->rows[i].decided) decided.push_back(i);
  }
  const size_t n = std::min<size_t>(decided.size(), 5);
  const auto& rows = s->rows;
  std::partial_sort(decided.begin(), decided.begin() + static_cast<std::ptrdiff_t>(n), decided.end(),
                    [&](size_t a, size_t b) { return rows[a].first.total_ms > rows[b].first.total_ms; });
  s->slowest.assign(decided.begin(), decided.begin() + static_cast<std::ptrdiff_t>(n));
  const stats::Descriptive g = stats::Describe(lat.grace);
  s->grace_mean_s = g.mean;
  s->grace_min_s = g.min;
}

// OUT/replay.csv: a row per motion, its decision and probabilities.
std::string ReplayCsv(const ReplaySummary& s, const std::vector<std::string>& classes) {
  std::ostringstream csv;
  csv << "motion_id,participant,true,decided,onset_s,window_closed_s,decision_s,grace_s,predicted,confidence,"
         "partial,gaps,depth_at_decision,arrival_ms,convert_ms,infer_ms,total_ms,cpu_ms,preemptions";
  for (const auto& c : classes) csv << ",p_" << c;
  csv << ",refined,off_window\n";
  for (const ReplayRow& r : s.rows) {
    csv << r.id << ',' << r.motion.participant << ',' << RegionToString(r.motion.target) << ',' << r.decided << ','
        << FormatSecondsExact(r.motion.onset);
    if (!r.decided) {
      csv << ",,,,,,,,,,,,,,";
      for (size_t k = 0; k < classes.size(); ++k) csv << ',';
      csv << ",,\n";
      continue;
    }
    const Decision& d = r.first;
    csv << ',' << FormatSecondsExact(d.last_input) << ',' << r.decision_s << ',' << r.grace_s << ',' << d.region << ','
        << d.confidence << ',' << d.partial << ',' << d.gaps << ',' << d.depth_at_decision << ',' << d.arrival_ms << ','
        << d.convert_ms << ',' << d.infer_ms << ',' << d.total_ms << ',' << d.cpu_ms << ',' << d.preemptions;
    for (float p : d.probabilities) csv << ',' << p;
    csv << ',';
    for (size_t k = 0; k < r.refined.size(); ++k) {
      csv << (k ? " " : "") << r.refined[k].observed_s << "s:" << r.refined[k].region;
    }
    csv << ',' << d.off_window << '\n';
  }
  return csv.str();
}

// OUT/replay.json: the options, the counts, the latencies and the counters.
nlohmann::ordered_json ReplayJson(const ReplaySummary& s, const ReplayOptions& o) {
  auto lat = [](const stats::LatencySummary& l) {
    return nlohmann::json{{"n", l.n}, {"mean", l.mean}, {"sd", l.sd}, {"p50", l.p50}, {"p99", l.p99}, {"max", l.max}};
  };
  nlohmann::ordered_json j;
  j["recordings"] = o.recordings;
  j["model"] = o.model;
  j["mode"] = o.realtime ? "realtime" : "fast";
  if (o.realtime) j["rate"] = o.rate;
  j["onsets"] = o.annotated_onsets ? "annotated" : "detected";
  j["window_s"] = o.predictor.features.window_s;
  j["deployed"] = s.deployed;
  j["trained_window_s"] = s.trained_window_s;
  j["off_window"] = s.off_window;
  j["motions"] = s.rows.size();
  j["decided"] = s.decided;
  j["correct"] = s.correct;
  j["partial"] = s.partial;
  j["unmatched_decisions"] = s.unmatched_decisions;
  j["latency_ms"] = {{"total", lat(s.total)},
                     {"arrival", lat(s.arrival)},
                     {"convert", lat(s.convert)},
                     {"infer", lat(s.infer)},
                     {"deciding_thread_cpu", lat(s.cpu)}};
  nlohmann::json slowest = nlohmann::json::array();
  for (size_t i : s.slowest) {
    const ReplayRow& r = s.rows[i];
    slowest.push_back({{"motion_id", r.id},
                       {"total_ms", r.first.total_ms},
                       {"arrival_ms", r.first.arrival_ms},
                       {"infer_ms", r.first.infer_ms},
                       {"cpu_ms", r.first.cpu_ms},
                       {"preemptions", r.first.preemptions}});
  }
  j["slowest"] = slowest;
  j["scheduler"] = {{"involuntary_switches", s.involuntary_switches},
                    {"host_steal_s", s.host_steal_s},
                    {"host_steal_share", s.host_steal_share}};
  j["arrival_work_ms"] = {{"face", lat(s.face_work)},
                          {"depth", lat(s.depth_work)},
                          {"imu", lat(s.imu_work)},
                          {"camera_period", s.camera_period_ms},
                          {"imu_period", s.imu_period_ms}};
  j["grace_s"] = {{"mean", s.grace_mean_s}, {"min", s.grace_min_s}};
  j["counters"] = {{"messages", s.counters.messages},
                   {"late_dropped", s.counters.late_dropped},
                   {"clock_jumps", s.counters.clock_jumps},
                   {"onsets_detected", s.counters.onsets_detected},
                   {"onsets_ignored", s.counters.onsets_ignored},
                   {"recomputed_rows", s.counters.recomputed}};
  j["memory"] = s.memory;
  j["threads"] = s.threads;
  j["scheduling"] = s.scheduling;
  j["major_page_faults"] = s.major_faults;
  j["seconds"] = s.seconds;
  return j;
}

}  // namespace

namespace {
// The deciding threads: their count and scheduling (ReplayOptions::threads, ::scheduling).
int StartDecisionThreads(const ReplayOptions& o, std::string* text) {
  SchedulingOptions so = o.scheduling;
  if (!o.realtime && so.policy == Scheduling::kAuto) so.policy = Scheduling::kNice;
  return model::StartDecisionThreads(o.threads, so, text);
}
}  // namespace

ReplaySummary Replay(const ReplayOptions& options, const std::string& out) {
  ReplayOptions o = options;
  const auto t0 = std::chrono::steady_clock::now();
  const std::string ann = o.annotations.empty() ? (fs::path(o.recordings) / "annotations.csv").string() : o.annotations;
  const std::vector<Annotation> rows = ReadAnnotations(ann);
  if (rows.empty()) throw InputError(ann, "rows", "0", "no motions in the annotation file");
  if (o.threads < 0) throw InputError("replay", "--threads", std::to_string(o.threads), "0 (auto) or more");
  SettingProblem why;
  if (!o.scheduling.IsValid(&why)) throw InvalidSetting("replay", why);
  if (!(o.rate > 0 && o.rate <= 1000))
    throw InputError("replay", "--rate", std::to_string(o.rate), "must be in (0, 1000]");
  auto model = std::make_shared<const model::DeployedModel>(o.model);
  ReplaySummary s;
  // The window: the artefact's, or one given on purpose (its decisions marked off-window).
  o.predictor.features.window_s =
      model::DeployedWindow(model->info(), o.model, o.window_s, o.window_on_purpose, &s.off_window);
  s.deployed = std::string(model::DeployKindName(model->info().kind));
  s.trained_window_s = model->info().window_s;
  s.threads = StartDecisionThreads(o, &s.scheduling);
  std::map<std::string, std::vector<Annotation>> by_bag;
  for (const Annotation& a : rows) by_bag[a.bag].push_back(a);
  if (o.lock_memory) s.memory = LockMemory();
  const long faults_before = MajorPageFaults();
  const CpuClock clock_before = ReadCpuClock();
  const double steal_before = HostStealSeconds();
  ReplayLatencies lat;
  ProgressLine progress("replay", by_bag.size(), "bags");  // on a terminal only
  size_t bags_done = 0;
  for (auto& [bag, motions] : by_bag) {
    progress.Update(bags_done++, bag);
    std::sort(motions.begin(), motions.end(),
              [](const Annotation& a, const Annotation& b) { return a.onset < b.onset; });
    const std::vector<Decision> decisions = ReplayBag(model, o, bag, motions, &s, &lat);
    MatchDecisions(motions, decisions, &s, &lat);
    s.stream_seconds += ToSeconds(motions.back().end - motions.front().cue);
  }
  Summarize(lat, o, &s);
  s.major_faults = faults_before < 0 ? -1 : MajorPageFaults() - faults_before;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  s.involuntary_switches = ReadCpuClock().involuntary_switches - clock_before.involuntary_switches;
  const double steal_after = HostStealSeconds();
  if (steal_before >= 0 && steal_after >= 0) {
    s.host_steal_s = steal_after - steal_before;
    const unsigned cpus = std::max(1u, std::thread::hardware_concurrency());
    s.host_steal_share = s.seconds > 0 ? s.host_steal_s / (s.seconds * cpus) : 0;
  }

  // One output: the folder appears whole (an earlier replay there is replaced then).
  AtomicDirectory dir(out, [](const std::string& p) { return fs::exists(fs::path(p) / "replay.json"); });
  WriteFileAtomic(dir / "replay.csv", ReplayCsv(s, model->classes()));
  WriteFileAtomic(dir / "replay.json", JsonText(ReplayJson(s, o), dir / "replay.json", 2) + "\n");
  dir.Commit();
  return s;
}

namespace {
std::string TwoDecimals(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.2f", v);
  return b;
}
}  // namespace

std::string ReplaySummary::Report() const {
  char b[1536];
  const double camera_work = face_work.p99 + depth_work.p99;
  std::snprintf(
      b, sizeof(b),
      "%zu motions, %d decided (%d correct, %d partial), %d decisions matching no motion\n"
      "latency, window's last input in to decision (ms): mean %.2f, SD %.2f, p50 %.2f, p99 %.2f, max %.2f\n"
      "  that input's arrival work: mean %.2f, p99 %.2f; conversion and trimming: mean %.2f, p99 %.2f;\n"
      "  the rest of the network: mean %.2f, p99 %.2f\n"
      "arrival work per message (ms, p99 / max): face %.2f / %.2f, depth %.2f / %.2f (camera period %.1f: %s),\n"
      "  imu %.2f / %.2f (period %.1f: %s)\n"
      "grace time left to the robot (motion end - decision): mean %.3f s, min %.3f s\n"
      "  [paper: 8.6 ms mean, 3.6 SD, 22 ms max over 100 inputs (RTX A5000, TensorRT); grace about 0.96 s]\n"
      "messages %ld, late %ld, clock jumps %ld, rows rerun %ld; %.1f s of recording replayed in %.1f s; "
      "major page faults %ld",
      rows.size(), decided, correct, partial, unmatched_decisions, total.mean, total.sd, total.p50, total.p99,
      total.max, arrival.mean, arrival.p99, convert.mean, convert.p99, infer.mean, infer.p99, face_work.p99,
      face_work.max, depth_work.p99, depth_work.max, camera_period_ms,
      camera_work < camera_period_ms ? "keeps up" : "falls behind", imu_work.p99, imu_work.max, imu_period_ms,
      imu_work.p99 < imu_period_ms ? "keeps up" : "falls behind", grace_mean_s, grace_min_s, counters.messages,
      counters.late_dropped, counters.clock_jumps, counters.recomputed, stream_seconds, seconds, major_faults);
  std::string text(b);
  // Where the slowest decisions' time went: on the deciding thread's CPU, or off it.
  text += "\nthe deciding thread's own CPU time (ms): p99 " + TwoDecimals(cpu.p99) + ", max " + TwoDecimals(cpu.max) +
          "; the slowest decisions (total / CPU ms, preemptions):";
  for (size_t i : slowest) {
    const Decision& d = rows[i].first;
    text += " " + rows[i].id + " " + TwoDecimals(d.total_ms) + " / " + TwoDecimals(d.cpu_ms) + ", " +
            std::to_string(d.preemptions) + ";";
  }
  text += "\nscheduler over the replay: " + std::to_string(involuntary_switches) + " involuntary context switches";
  if (host_steal_s >= 0) {
    text += ", host steal " + TwoDecimals(host_steal_s) + " s (" + TwoDecimals(100 * host_steal_share) +
            " % of the CPUs' time)";
  }
  text += "\n" + std::to_string(threads) + " thread" + (threads == 1 ? "" : "s") + ", " + scheduling;
  return memory.empty() ? text : text + "\n" + memory;
}

}  // namespace reachcast::realtime
