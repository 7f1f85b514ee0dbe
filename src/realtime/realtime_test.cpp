// Tests of the streaming predictor and replay: decisions equal the offline evaluation's (network,
// trees and blend), late, dropped and missing streams, clock jumps, and the latency watch.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <deque>
#include <random>

#include "reachcast/train/run_artefacts.h"
#include "reachcast/core/error.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/io/csv.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "reachcast/realtime/latency_watch.h"
#include "reachcast/realtime/predictor.h"
#include "reachcast/realtime/replay.h"
#include "reachcast/sim/simulator.h"
#include "reachcast/train/run.h"
#include "small_study.h"
#include "reachcast/io/recording.h"
#include "test_util.h"

namespace reachcast::realtime {
namespace {

using testing_util::ScratchDir;

// A randomly initialised compact fusion model as a TorchScript artefact.
// face_relative: landmarks as displacements from the window's first row with landmarks.
std::shared_ptr<const model::DeployedModel> RandomModel(const std::string& dir, bool face_relative = false) {
  auto make = [&] {
    torch::manual_seed(11);
    model::ModelConfig c = model::ModelConfig::For(model::Preset::kCompact);
    c.face_relative = face_relative;
    c.depth_crop = features::DepthCropRule(features::FeatureOptions{});  // as a dataset of today records it
    model::ReachNet net(c);
    net->eval();
    const std::string path = dir + (face_relative ? "/random_relative.ts.pt" : "/random.ts.pt");
    model::ExportTorchScript(net, {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"}, path);
    return std::make_shared<const model::DeployedModel>(path);
  };
  if (face_relative) {
    static std::shared_ptr<const model::DeployedModel> relative = make();
    return relative;
  }
  static std::shared_ptr<const model::DeployedModel> m = make();
  return m;
}

// Synthetic streams: camera (face + depth) at 15 Hz, IMU (with field and pressure) at
// 100 Hz; each message's content is a function of its stamp, so that any delivery order
// carries the same data.
enum Kind { kFace, kDepth, kImu };
struct Msg {
  Kind kind;
  TimeNs t;
};

std::vector<Msg> Session(double seconds, TimeNs t0 = SecondsToNs(100.0)) {
  std::vector<Msg> m;
  for (int i = 0; i * (1.0 / 15) < seconds; ++i) {
    const TimeNs t = t0 + SecondsToNs(i / 15.0);
    m.push_back({kFace, t});
    m.push_back({kDepth, t + SecondsToNs(0.002)});
  }
  for (int i = 0; i * 0.01 < seconds; ++i) m.push_back({kImu, t0 + SecondsToNs(i * 0.01)});
  std::stable_sort(m.begin(), m.end(), [](const Msg& a, const Msg& b) { return a.t < b.t; });
  return m;
}

void Deliver(StreamingPredictor& p, const Msg& m, bool with_pressure = true) {
  std::mt19937 rng(static_cast<uint32_t>(m.t / 1000));
  std::uniform_real_distribution<float> u(0, 1);
  if (m.kind == kFace) {
    FaceMesh f;
    f.stamp = m.t;
    f.xyz.resize(kFaceLandmarks * 3);
    for (float& v : f.xyz) v = 0.3f + 0.4f * u(rng);
    p.AddFace(f);
  } else if (m.kind == kDepth) {
    DepthFrame d;
    d.stamp = m.t;
    d.width = 320;
    d.height = 288;
    d.depth_mm.assign(320 * 288, 2500);
    for (int y = 80; y < 220; ++y)
      for (int x = 120; x < 200; ++x)
        d.depth_mm[static_cast<size_t>(y) * 320 + x] = static_cast<uint16_t>(1400 + 200 * u(rng));
    p.AddDepth(d);
  } else {
    ImuReading r;
    r.stamp = m.t;
    for (int k = 0; k < 3; ++k) r.accel[k] = u(rng), r.gyro[k] = u(rng) - 0.5;
    r.accel[2] += 9.8;
    MagReading g;
    g.stamp = m.t;
    g.field_t = {2e-5, 1e-5, -4e-5};
    PressureReading pr;
    pr.stamp = m.t;
    pr.pascal = 101325 + u(rng);
    p.AddMag(g);
    if (with_pressure) p.AddPressure(pr);
    p.AddImu(r);
  }
}

PredictorOptions Options() {
  PredictorOptions o;
  o.detect_onsets = false;
  return o;
}

std::vector<Decision> Stream(StreamingPredictor& p, const std::vector<Msg>& msgs, TimeNs onset) {
  std::vector<Decision> out;
  bool announced = false;
  for (const Msg& m : msgs) {
    if (!announced && m.t >= onset) {
      p.SetOnset(onset);
      announced = true;
    }
    Deliver(p, m);
    for (auto& d : p.Poll()) out.push_back(d);
  }
  for (auto& d : p.Flush()) out.push_back(d);
  return out;
}

const TimeNs kOnset = SecondsToNs(101.0);

// A decision is stretched by the host when it was preempted and spent well over its own CPU
// time off the CPU; each diagnostics period reports its own decisions and the slowest.
TEST(LatencyWatch, CountsTheDecisionsTheHostStretched) {
  auto d = [](double total, double cpu, long preemptions) {
    Decision x;
    x.total_ms = total;
    x.cpu_ms = cpu;
    x.preemptions = preemptions;
    return x;
  };
  EXPECT_FALSE(LatencyWatch::Stretched(d(2.0, 1.9, 3)));  // its own work
  EXPECT_FALSE(LatencyWatch::Stretched(d(9.0, 2.0, 0)));  // no preemption: waited for something else
  EXPECT_FALSE(LatencyWatch::Stretched(d(0.9, 0.5, 1)));  // off the CPU under 0.5 ms
  EXPECT_TRUE(LatencyWatch::Stretched(d(7.0, 2.0, 2)));
  LatencyWatch w;
  w.Add(d(2.0, 1.9, 0));
  w.Add(d(7.0, 2.0, 2));
  LatencyWatch::Period p = w.Take();
  EXPECT_EQ(p.decisions, 2);
  EXPECT_EQ(p.stretched, 1);
  EXPECT_DOUBLE_EQ(p.max_total_ms, 7.0);
  EXPECT_DOUBLE_EQ(p.max_cpu_ms, 2.0);
  EXPECT_EQ(p.preemptions, 2);
  EXPECT_NE(LatencyWatch::Describe(p).find("stretched by the host: 1 of 2"), std::string::npos);
  w.Add(d(2.0, 1.9, 0));
  p = w.Take();
  EXPECT_EQ(p.decisions, 1);
  EXPECT_EQ(p.stretched, 0);
  EXPECT_EQ(w.decisions(), 3);
  EXPECT_EQ(w.stretched(), 1);
}

TEST(Predictor, DecidesOnceTheWindowIsInWithMarginals) {
  ScratchDir dir("rt1");
  StreamingPredictor p(RandomModel(dir.path().string()), Options());
  const auto d = Stream(p, Session(2.5), kOnset);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].onset, kOnset);
  EXPECT_FALSE(d[0].partial);
  EXPECT_EQ(d[0].gaps, 0);
  // Decided as soon as every stream moved past 0.5 s, long before the session ended.
  EXPECT_LT(ToSeconds(d[0].last_input - kOnset), 0.6);
  float sum = 0, col = 0, row = 0;
  for (int k = 0; k < 9; ++k) sum += d[0].probabilities[k];
  for (int k = 0; k < 3; ++k) col += d[0].column[k], row += d[0].row[k];
  EXPECT_NEAR(sum, 1.0f, 1e-5);
  EXPECT_NEAR(col, 1.0f, 1e-5);
  EXPECT_NEAR(row, 1.0f, 1e-5);
  EXPECT_EQ(d[0].confidence, *std::max_element(d[0].probabilities.begin(), d[0].probabilities.end()));
  EXPECT_GT(d[0].total_ms, 0);
  // The deciding thread's CPU time is part of the same span; it cannot exceed the wall time
  // (a microsecond between the two clocks' reads allowed).
  EXPECT_GT(d[0].cpu_ms, 0);
  EXPECT_LE(d[0].cpu_ms, d[0].total_ms + 0.05);
  EXPECT_GE(d[0].preemptions, 0);
}

// Streams that are not aligned: the camera streams arrive 0.25 s behind the IMU, and
// inside the window neighbouring messages of each stream swap places. The decision is the
// one of the ordered streams.
void LateAndOutOfOrder(bool face_relative);

// Also for a face_relative model, whose every face row depends on the window's first one:
// the first two face rows arrive swapped.
TEST(Predictor, LateAndOutOfOrderStreamsGiveTheSameDecision) {
  for (const bool relative : {false, true}) {
    SCOPED_TRACE(relative ? "face_relative" : "face positions");
    LateAndOutOfOrder(relative);
  }
}

void LateAndOutOfOrder(bool face_relative) {
  ScratchDir dir("rt2");
  const auto msgs = Session(2.5);
  StreamingPredictor a(RandomModel(dir.path().string(), face_relative), Options());
  const auto in_order = Stream(a, msgs, kOnset);
  struct Timed {
    TimeNs arrival;
    Msg m;
  };
  std::vector<Timed> t;
  for (const Msg& m : msgs) t.push_back({m.kind == kImu ? m.t : m.t + SecondsToNs(0.25), m});
  std::stable_sort(t.begin(), t.end(), [](const Timed& x, const Timed& y) { return x.arrival < y.arrival; });
  std::vector<Msg> order;
  for (const Timed& x : t) order.push_back(x.m);
  // Swap neighbours of the same stream inside the window, not the window's last sample.
  for (Kind k : {kFace, kDepth, kImu}) {
    std::vector<size_t> at;
    for (size_t i = 0; i < order.size(); ++i) {
      if (order[i].kind == k && order[i].t >= kOnset && order[i].t < kOnset + SecondsToNs(0.4)) at.push_back(i);
    }
    for (size_t j = 0; j + 1 < at.size(); j += 2) std::swap(order[at[j]], order[at[j + 1]]);
  }
  StreamingPredictor b(RandomModel(dir.path().string(), face_relative), Options());
  std::vector<Decision> out;
  b.SetOnset(kOnset);
  for (const Msg& m : order) {
    Deliver(b, m);
    for (auto& d : b.Poll()) out.push_back(d);
  }
  ASSERT_EQ(out.size(), 1u);
  ASSERT_EQ(in_order.size(), 1u);
  EXPECT_EQ(out[0].probabilities, in_order[0].probabilities);
  EXPECT_FALSE(out[0].partial);
  EXPECT_EQ(b.counters().late_dropped, 0);
  // In order, every depth frame's CNN and every forward LSTM row ran on arrival; out of
  // order, the swapped rows were caught and rerun.
  EXPECT_EQ(in_order[0].depth_at_decision, 0);
  EXPECT_EQ(a.counters().recomputed, 0);
  EXPECT_GT(b.counters().recomputed, 0);
  EXPECT_EQ(out[0].depth_at_decision, 0);
}

TEST(Predictor, DroppedFrameBecomesAGapAndMissingModalityIsPartial) {
  ScratchDir dir("rt3");
  auto msgs = Session(2.5);
  // Drop the third depth frame of the window.
  int seen = 0;
  msgs.erase(std::remove_if(msgs.begin(), msgs.end(),
                            [&](const Msg& m) { return m.kind == kDepth && m.t >= kOnset && ++seen == 3; }),
             msgs.end());
  StreamingPredictor p(RandomModel(dir.path().string()), Options());
  const auto d = Stream(p, msgs, kOnset);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].gaps, 1);
  EXPECT_FALSE(d[0].partial);
  // No face stream at all: decided once the others are stall_s past the window, padded.
  auto no_face = Session(2.5);
  no_face.erase(std::remove_if(no_face.begin(), no_face.end(), [](const Msg& m) { return m.kind == kFace; }),
                no_face.end());
  StreamingPredictor q(RandomModel(dir.path().string()), Options());
  const auto e = Stream(q, no_face, kOnset);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_TRUE(e[0].partial);
  EXPECT_GE(ToSeconds(e[0].last_input - kOnset), 0.5 + Options().stall_s - 0.02);
}

TEST(Predictor, StallThenBurstAndLateMessagesAreCounted) {
  ScratchDir dir("rt4");
  // The depth stream stalls inside the window and its backlog bursts in 0.6 s later.
  const auto msgs = Session(3.0);
  std::vector<Msg> stalled, backlog;
  for (const Msg& m : msgs) {
    const bool held = m.kind == kDepth && m.t >= kOnset + SecondsToNs(0.2) && m.t < kOnset + SecondsToNs(1.2);
    (held ? backlog : stalled).push_back(m);
  }
  std::vector<Msg> order;
  bool burst = false;
  for (const Msg& m : stalled) {
    if (!burst && m.t >= kOnset + SecondsToNs(1.2)) {
      order.insert(order.end(), backlog.begin(), backlog.end());
      burst = true;
    }
    order.push_back(m);
  }
  StreamingPredictor p(RandomModel(dir.path().string()), Options());
  std::vector<Decision> out;
  p.SetOnset(kOnset);
  for (const Msg& m : order) {
    Deliver(p, m);
    for (auto& d : p.Poll()) out.push_back(d);
  }
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].partial);              // did not wait for the stalled stream beyond stall_s
  EXPECT_GT(p.counters().late_dropped, 0);  // the burst's in-window frames came after the decision
}

// The pressure stream falls behind the Imu stream by more than stall_s (its connection
// lags): the joiner completes the readings with the pressure at hand, and the decision says
// it did not see the recording's window (partial), as it does for a stalled camera stream.
TEST(Predictor, ImuRowsNotWaitedForMakeTheDecisionPartial) {
  ScratchDir dir("rt4b");
  const auto msgs = Session(3.0);
  auto pressure = [](TimeNs t) {  // a pressure that changes: held values are not the recorded ones
    PressureReading pr;
    pr.stamp = t;
    pr.pascal = 101325 + 200 * ToSeconds(t - SecondsToNs(100.0));
    return pr;
  };
  auto run = [&](double lag_s) {
    StreamingPredictor p(RandomModel(dir.path().string()), Options());
    std::vector<Decision> out;
    std::deque<TimeNs> behind;
    p.SetOnset(kOnset);
    for (const Msg& m : msgs) {
      Deliver(p, m, false);
      if (m.kind == kImu) behind.push_back(m.t);
      while (!behind.empty() && behind.front() + SecondsToNs(lag_s) <= m.t) {
        p.AddPressure(pressure(behind.front()));
        behind.pop_front();
      }
      for (auto& d : p.Poll()) out.push_back(d);
    }
    for (auto& d : p.Flush()) out.push_back(d);
    return out;
  };
  const auto in_step = run(0.0), lagging = run(0.5);
  ASSERT_EQ(in_step.size(), 1u);
  ASSERT_EQ(lagging.size(), 1u);
  EXPECT_FALSE(in_step[0].partial);
  EXPECT_TRUE(lagging[0].partial);  // (this untrained model's gates saturate on raw pascals:
                                    // its probabilities barely move; the joiner's test checks the values)
  // A lag within stall_s is waited for: the recording's window, not partial.
  const auto waited = run(0.2);
  ASSERT_EQ(waited.size(), 1u);
  EXPECT_FALSE(waited[0].partial);
  EXPECT_EQ(waited[0].probabilities, in_step[0].probabilities);
}

TEST(Predictor, ClockJumpClearsAndRecovers) {
  ScratchDir dir("rt5");
  StreamingPredictor p(RandomModel(dir.path().string()), Options());
  auto first = Session(1.2);
  for (const Msg& m : first) Deliver(p, m);
  p.SetOnset(kOnset);  // a window is pending when the clock jumps back 90 s
  const TimeNs t1 = SecondsToNs(10.0);
  const auto later = Session(2.5, t1);
  std::vector<Decision> out;
  bool announced = false;
  for (const Msg& m : later) {
    if (!announced && m.t >= t1 + SecondsToNs(1.0)) {
      p.SetOnset(t1 + SecondsToNs(1.0));
      announced = true;
    }
    Deliver(p, m);
    for (auto& d : p.Poll()) out.push_back(d);
  }
  EXPECT_EQ(p.counters().clock_jumps, 1);
  ASSERT_EQ(out.size(), 1u);  // the pending window was dropped, the new motion decided
  EXPECT_EQ(out[0].onset, t1 + SecondsToNs(1.0));
  EXPECT_FALSE(out[0].partial);
}

TEST(Predictor, RefinementsAndBadOptions) {
  ScratchDir dir("rt6");
  PredictorOptions o = Options();
  o.refine_s = {0.8, 1.1};
  StreamingPredictor p(RandomModel(dir.path().string()), o);
  const auto d = Stream(p, Session(3.0), kOnset);
  ASSERT_EQ(d.size(), 3u);
  EXPECT_EQ(d[0].refinement, 0);
  EXPECT_EQ(d[2].refinement, 2);
  EXPECT_DOUBLE_EQ(d[2].observed_s, 1.1);
  o.refine_s = {0.3};
  EXPECT_THROW(StreamingPredictor(RandomModel(dir.path().string()), o), InputError);
}

// A depth model whose frames were cropped by another rule than the predictor's (here: one
// from a dataset that did not record its rule) is refused, naming the field, before any
// message.
TEST(Predictor, ADepthModelOfAnotherCropRuleIsRefused) {
  ScratchDir dir("rt7");
  torch::manual_seed(11);
  model::ModelConfig c = model::ModelConfig::For(model::Preset::kCompact);
  ASSERT_TRUE(c.depth);
  model::ReachNet net(c);
  net->eval();
  const std::string path = dir.path().string() + "/old_crop.ts.pt";
  model::ExportTorchScript(net, {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"}, path);
  try {
    StreamingPredictor p(std::make_shared<const model::DeployedModel>(path), Options());
    FAIL() << "a model of another crop rule was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("depth_crop"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
  // Without a depth branch the crop does not matter.
  model::ModalitySet face_imu;
  std::string err;
  ASSERT_TRUE(model::ModalitySet::Parse("face,imu", &face_imu, &err)) << err;
  c.SetModalities(face_imu);
  model::ReachNet no_depth(c);
  no_depth->eval();
  model::ExportTorchScript(no_depth, {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"}, path);
  EXPECT_NO_THROW(StreamingPredictor(std::make_shared<const model::DeployedModel>(path), Options()));
}

// Replay gives the offline evaluation's predictions for the same motions, and its latency.
TEST(Replay, DecisionsEqualTheOfflineEvaluation) {
  ScratchDir dir("replay");
  const std::string d = dir.path().string();
  testing_util::SmallStudyWithModel(d, 5, 2);
  train::EvaluateRun(d + "/run", "", "all", d + "/eval");
  ReplayOptions o;
  o.recordings = d + "/rec";
  o.model = d + "/run/reachnet.ts.pt";
  const ReplaySummary s = Replay(o, d + "/replay");
  EXPECT_EQ(s.decided, 36);
  EXPECT_EQ(s.partial, 0);
  EXPECT_EQ(s.unmatched_decisions, 0);
  EXPECT_EQ(s.total.n, 36u);
  EXPECT_GT(s.grace_mean_s, 0.3);
  std::map<std::string, std::vector<std::string>> offline;
  {
    CsvReader r(d + "/eval/predictions.csv");
    std::vector<std::string> row;
    while (r.Next(&row)) offline[row[0]] = row;
  }
  ASSERT_EQ(offline.size(), 36u);
  for (const ReplayRow& r : s.rows) {
    ASSERT_TRUE(r.decided) << r.id;
    const auto& off = offline.at(r.id);
    EXPECT_EQ(r.first.region, off[3]) << r.id;
    for (size_t k = 0; k < 9; ++k) EXPECT_NEAR(r.first.probabilities[k], std::stod(off[4 + k]), 1e-5) << r.id;
  }
  EXPECT_TRUE(std::filesystem::exists(d + "/replay/replay.csv"));
  EXPECT_TRUE(std::filesystem::exists(d + "/replay/replay.json"));
  // The same study as a ROS 2 recording (rosbag2 MCAP) replays to the same decisions.
  ConvertOptions co;
  co.to = RecordingFormat::kMcap;
  ConvertStudy(d + "/rec", d + "/rec_mcap", co);
  o.recordings = d + "/rec_mcap";
  const ReplaySummary m = Replay(o, d + "/replay_mcap");
  ASSERT_EQ(m.rows.size(), s.rows.size());
  EXPECT_EQ(m.decided, 36);
  for (size_t i = 0; i < m.rows.size(); ++i) {
    EXPECT_EQ(m.rows[i].id, s.rows[i].id);
    EXPECT_EQ(m.rows[i].first.region, s.rows[i].first.region) << s.rows[i].id;
    EXPECT_EQ(m.rows[i].first.probabilities, s.rows[i].first.probabilities) << s.rows[i].id;
  }
}

// A trees or a blend artefact replays, through the streaming predictor, to the offline
// evaluation's decisions on the same windows (the trees' features from the rows as they came;
// the blend's trees, a fusion's, are the face's alone, the streams its choice took);
// a window other than the trained one is refused, naming both, unless asked for on purpose,
// and then every decision is marked off the window.
TEST(Replay, TreesAndBlendDecideAsTheOfflineEvaluationAtTheirWindow) {
  ScratchDir dir("replay_trees");
  const std::string d = dir.path().string();
  testing_util::SmallStudyWithModel(d, 6, 2, train::ModelChoice::kTrees);
  train::RunOptions ro;
  ro.dataset = d + "/ds";
  ro.folds = 0;
  ro.train.epochs = 2;
  ro.train.min_epochs = 0;
  ro.model = train::ModelChoice::kBlend;
  train::RunProtocol(ro, d + "/blend");
  for (const std::string run : {d + "/run", d + "/blend"}) {
    const model::DeployedModel m(run + "/reachnet.ts.pt");
    EXPECT_EQ(m.info().kind, run == d + "/run" ? model::DeployKind::kTrees : model::DeployKind::kBlend);
    EXPECT_DOUBLE_EQ(m.info().window_s, 0.5);
    // The fusion's trees read the streams the choice took (the blend here takes the face's
    // trees alone: the replay then computes the face's features only).
    const std::string streams = m.info().chosen.value("trees_streams", std::string("all"));
    ASSERT_NE(m.trees(), nullptr);
    EXPECT_EQ(m.trees()->spec().face, streams == "all" || streams == "face") << streams;
    EXPECT_EQ(m.trees()->spec().imu, streams == "all" || streams == "imu") << streams;
    EXPECT_EQ(m.trees()->spec().depth, streams == "all" || streams == "depth") << streams;
    train::EvaluateRun(run, "", "all", run + "/eval");
    ReplayOptions o;
    o.recordings = d + "/rec";
    o.model = run + "/reachnet.ts.pt";
    const ReplaySummary s = Replay(o, run + "/replay");
    EXPECT_EQ(s.decided, 36) << run;
    EXPECT_EQ(s.partial, 0) << run;
    EXPECT_EQ(s.deployed, run == d + "/run" ? "trees" : "blend");
    EXPECT_FALSE(s.off_window);
    std::map<std::string, std::vector<std::string>> offline;
    CsvReader r(run + "/eval/predictions.csv");
    std::vector<std::string> row;
    while (r.Next(&row)) offline[row[0]] = row;
    ASSERT_EQ(offline.size(), 36u);
    for (const ReplayRow& x : s.rows) {
      ASSERT_TRUE(x.decided) << x.id;
      EXPECT_FALSE(x.first.off_window);
      const auto& off = offline.at(x.id);
      EXPECT_EQ(x.first.region, off[3]) << run << " " << x.id;
      for (size_t k = 0; k < 9; ++k) EXPECT_NEAR(x.first.probabilities[k], std::stod(off[4 + k]), 1e-5) << x.id;
    }
    // Another window: refused, naming both, unless on purpose.
    o.window_s = 0.4;
    try {
      Replay(o, run + "/replay_other");
      ADD_FAILURE() << "a window other than the trained one was accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("0.400 s"), std::string::npos) << what;
      EXPECT_NE(what.find("0.500 s"), std::string::npos) << what;
      EXPECT_NE(what.find(o.model), std::string::npos) << what;
    }
    EXPECT_FALSE(std::filesystem::exists(run + "/replay_other"));
    o.window_on_purpose = true;
    const ReplaySummary other = Replay(o, run + "/replay_other");
    EXPECT_TRUE(other.off_window);
    for (const ReplayRow& x : other.rows) EXPECT_TRUE(x.first.off_window) << x.id;
  }
}

}  // namespace
}  // namespace reachcast::realtime
