// Tests of the core layer: regions, timestamps, the named random streams, the IMU joiner, the
// progress line, JSON text and thread scheduling.
#include <gtest/gtest.h>

#include <chrono>
#include <set>
#include <thread>
#include <string_view>

#include "reachcast/core/cpu_clock.h"
#include "reachcast/core/error.h"
#include "reachcast/core/json_text.h"
#include "reachcast/core/progress.h"
#include "reachcast/core/region.h"
#include "reachcast/core/rng.h"
#include "reachcast/core/samples.h"
#include "reachcast/core/scheduling.h"
#include "reachcast/core/time.h"

namespace reachcast {
namespace {

TEST(Region, NamesRoundTripInClassOrder) {
  const char* names[] = {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"};
  for (int i = 0; i < kNumRegions; ++i) {
    Region r = RegionFromIndex(i);
    EXPECT_EQ(RegionToString(r), names[i]);
    EXPECT_EQ(RegionFromString(names[i]), r);
    EXPECT_EQ(RegionFromString(std::to_string(i)), r);
    EXPECT_EQ(RegionIndex(AllRegions()[i]), i);
  }
  EXPECT_EQ(RegionFromString("br"), Region::BR);
  EXPECT_FALSE(RegionFromString("XX").has_value());
  EXPECT_FALSE(RegionFromString("9").has_value());
  EXPECT_EQ(RegionRow(Region::CR), 1);
  EXPECT_EQ(RegionColumn(Region::CR), 2);
}

TEST(Rng, EveryStreamHasItsOwnIdNameAndSeed) {
  std::set<uint64_t> ids, seeds;
  std::set<std::string_view> names;
  for (Stream s : AllStreams()) {
    EXPECT_TRUE(ids.insert(static_cast<uint64_t>(s)).second) << StreamName(s);
    EXPECT_TRUE(names.insert(StreamName(s)).second) << StreamName(s);
    EXPECT_TRUE(seeds.insert(StreamSeed(7, s, {1, 2})).second) << StreamName(s);
    // A stream's seed is the id first on the path: the seeds of earlier versions stay.
    EXPECT_EQ(StreamSeed(7, s, {1, 2}), DeriveSeed(7, {static_cast<uint64_t>(s), 1, 2}));
    EXPECT_NE(StreamSeed(7, s), StreamSeed(8, s));
  }
  EXPECT_EQ(ids.size(), 18u);
  EXPECT_EQ(StreamName(Stream::kSchedule), "schedule");
}

TEST(Time, ExactDecimalSecondsRoundTrip) {
  const TimeNs values[] = {0, 1, 999999999, 1700000000123456789LL, -1500000000LL};
  for (TimeNs t : values) {
    TimeNs back = 0;
    ASSERT_TRUE(ParseSecondsExact(FormatSecondsExact(t), &back)) << t;
    EXPECT_EQ(back, t);
  }
  TimeNs v = 0;
  EXPECT_TRUE(ParseSecondsExact("12.5", &v));
  EXPECT_EQ(v, 12'500'000'000LL);
  EXPECT_FALSE(ParseSecondsExact("1.2345678901", &v));
  EXPECT_FALSE(ParseSecondsExact("abc", &v));
  EXPECT_FALSE(ParseSecondsExact("", &v));
}

TEST(InputError, NamesFileFieldAndValue) {
  InputError e("a.bag", "/imu/data.linear_acceleration.x", "nan", "not a finite number");
  std::string what = e.what();
  EXPECT_NE(what.find("a.bag"), std::string::npos);
  EXPECT_NE(what.find("linear_acceleration.x"), std::string::npos);
  EXPECT_NE(what.find("'nan'"), std::string::npos);
}

TEST(JsonText, ANameThatIsNotUtf8IsAnInputErrorNamingTheFile) {
  nlohmann::ordered_json j;
  j["recordings"] = "/data/caf\xe9";  // Latin-1, as an old file system may hold it
  try {
    JsonText(j, "OUT/replay.json", 2);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "OUT/replay.json");
    EXPECT_NE(std::string(e.what()).find("UTF-8"), std::string::npos) << e.what();
  }
  j["recordings"] = "/data/caf\xc3\xa9";
  EXPECT_EQ(JsonText(j, "OUT/replay.json"), "{\"recordings\":\"/data/caf\xc3\xa9\"}");
}

TEST(MergeImu, HoldsLatestMagAndPressure) {
  std::vector<ImuReading> imu(3);
  imu[0].stamp = 10;
  imu[1].stamp = 20;
  imu[2].stamp = 30;
  imu[1].accel = {1, 2, 3};
  std::vector<MagReading> mag(2);
  mag[0].stamp = 12;
  mag[0].field_t = {1e-6, 0, 0};
  mag[1].stamp = 25;
  mag[1].field_t = {2e-6, 0, 0};
  std::vector<PressureReading> p(1);
  p[0].stamp = 5;
  p[0].pascal = 97000;
  auto s = MergeImu(imu, mag, p);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_DOUBLE_EQ(s[0].channels[6], 1e-6);  // before the first mag: the first one
  EXPECT_DOUBLE_EQ(s[1].channels[6], 1e-6);
  EXPECT_DOUBLE_EQ(s[2].channels[6], 2e-6);
  EXPECT_DOUBLE_EQ(s[1].channels[1], 2);
  EXPECT_DOUBLE_EQ(s[2].channels[9], 97000);
  // A 6-axis IMU: no field, no pressure; their channels stay zero. No Imu stream: no samples.
  const std::vector<ImuSample> six = MergeImu(imu, {}, {});
  ASSERT_EQ(six.size(), imu.size());
  EXPECT_DOUBLE_EQ(six[1].channels[1], 2);
  EXPECT_DOUBLE_EQ(six[1].channels[6], 0);
  EXPECT_DOUBLE_EQ(six[1].channels[9], 0);
  EXPECT_TRUE(MergeImu({}, {}, p).empty());
}

TEST(ImuJoiner, StreamingEqualsMergeImuWhateverTheArrivalOrder) {
  std::vector<ImuReading> imu;
  std::vector<MagReading> mag;
  std::vector<PressureReading> p;
  for (int k = 0; k < 50; ++k) {
    ImuReading r;
    r.stamp = 1000 + 10 * k;
    r.accel = {double(k), 0, 9.8};
    imu.push_back(r);
    if (k % 2 == 0) {  // field at half the rate, pressure at a quarter, offset stamps
      MagReading m;
      m.stamp = r.stamp + 3;
      m.field_t = {1e-6 * k, 0, 0};
      mag.push_back(m);
    }
    if (k % 4 == 1) {
      PressureReading q;
      q.stamp = r.stamp - 2;
      q.pascal = 97000 + k;
      p.push_back(q);
    }
  }
  const std::vector<ImuSample> batch = MergeImu(imu, mag, p);
  ImuJoiner j(100);
  std::vector<ImuSample> streamed;
  size_t im = 0, ip = 0;
  ImuSample s;
  for (const ImuReading& r : imu) {  // Imu first, the others as their stamps come due
    j.AddImu(r);
    while (im < mag.size() && mag[im].stamp <= r.stamp + 5) j.AddMag(mag[im++]);
    while (ip < p.size() && p[ip].stamp <= r.stamp + 5) j.AddPressure(p[ip++]);
    while (j.Pop(&s)) streamed.push_back(s);
  }
  j.Flush();
  while (j.Pop(&s)) streamed.push_back(s);
  ASSERT_EQ(streamed.size(), batch.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    EXPECT_EQ(streamed[i].stamp, batch[i].stamp);
    EXPECT_EQ(streamed[i].channels, batch[i].channels) << i;
  }
}

// A field stream that lags the Imu stream beyond max_pending: those readings are completed
// with the value at hand and said to be held; a stream in step holds none.
// A 6-axis IMU: a joiner of acceleration and angular rate completes each reading at once,
// not held, with the field and pressure zero even when such messages come (a model of a
// 6-axis IMU run on a 9-axis one sees what it learnt from).
TEST(ImuJoiner, ASixAxisJoinerWaitsForNoFieldOrPressure) {
  ImuJoiner j(3, kImuSixAxis);
  ImuReading r;
  r.stamp = 10;
  r.accel = {0, 0, 9.8};
  r.gyro = {0.5, 0, 0};
  MagReading m;
  m.field_t = {1, 0, 0};
  j.AddMag(m);
  j.AddImu(r);
  ImuSample s;
  bool held = true;
  ASSERT_TRUE(j.Pop(&s, &held));
  EXPECT_FALSE(held);
  EXPECT_EQ(s.channels[2], 9.8);
  EXPECT_EQ(s.channels[3], 0.5);
  EXPECT_EQ(s.channels[6], 0.0);
  EXPECT_EQ(s.channels[9], 0.0);
  EXPECT_EQ(ImuGroupsToString(kImuSixAxis), "accel,gyro");
  EXPECT_EQ(ImuGroupsFromString("accel,gyro,mag,pressure"), std::optional<unsigned>(kImuAllGroups));
  EXPECT_EQ(ImuGroupsFromString("gyro,accel"), std::optional<unsigned>(kImuSixAxis));
  EXPECT_FALSE(ImuGroupsFromString("accel,mag"));  // the IMU branch needs both motion sensors
  EXPECT_FALSE(ImuGroupsFromString("accel,gyro,compass"));
}

TEST(ImuJoiner, ReadingsCompletedWithoutALaggingStreamAreHeld) {
  ImuJoiner j(3);
  auto reading = [](TimeNs t) {
    ImuReading r;
    r.stamp = t;
    return r;
  };
  MagReading m;
  m.stamp = 0;
  m.field_t = {1, 0, 0};
  PressureReading q;
  q.stamp = 0;
  q.pascal = 97000;
  j.AddMag(m);
  j.AddPressure(q);
  ImuSample s;
  bool held = true;
  j.AddImu(reading(0));
  ASSERT_TRUE(j.Pop(&s, &held));
  EXPECT_FALSE(held);  // both streams reached its stamp
  // Pressure keeps up, the field stops: after 3 pending readings they go out held.
  std::vector<bool> flags;
  for (TimeNs t = 10; t <= 60; t += 10) {
    j.AddImu(reading(t));
    q.stamp = t;
    j.AddPressure(q);
    while (j.Pop(&s, &held)) {
      flags.push_back(held);
      EXPECT_EQ(s.channels[6], 1.0) << s.stamp;  // the field at hand
    }
  }
  ASSERT_EQ(flags.size(), 3u);  // 10, 20, 30 went out; 40, 50, 60 still wait
  for (bool f : flags) EXPECT_TRUE(f);
  m.stamp = 60;
  m.field_t = {2, 0, 0};
  j.AddMag(m);
  flags.clear();
  while (j.Pop(&s, &held)) flags.push_back(held);
  ASSERT_EQ(flags.size(), 3u);
  for (bool f : flags) EXPECT_FALSE(f);  // the field caught up: what MergeImu takes
  // At the streams' end what is pending goes out as MergeImu would take it: not held.
  j.AddImu(reading(70));
  j.Flush();
  ASSERT_TRUE(j.Pop(&s, &held));
  EXPECT_FALSE(held);
}

// The progress line's text: done of total, rate, time left; elapsed only without a total.
// Not a terminal (a log, CI, nohup): whole lines, one per interval (here 0 s: each update),
// never silent for the length of a long step; on the default interval, none in the first 30 s.
TEST(ProgressLine, WritesWholeLinesWhenNotATerminal) {
  testing::internal::CaptureStderr();
  {
    setenv("REACHCAST_PROGRESS_SECONDS", "0", 1);
    ProgressLine p("training", 0, "");
    p.Update(0, "face: epoch 1/40");
    p.Update(0, "face: epoch 2/40");
    unsetenv("REACHCAST_PROGRESS_SECONDS");
    ProgressLine q("training", 0, "");
    q.Update(0, "imu: epoch 1/40");
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("training: 0 s, face: epoch 1/40\n"), std::string::npos) << err;
  EXPECT_NE(err.find("face: epoch 2/40\n"), std::string::npos) << err;
  EXPECT_EQ(err.find("imu:"), std::string::npos) << err;
  EXPECT_EQ(err.find('\r'), std::string::npos) << err;
}

TEST(ProgressLine, SaysWhatIsDoneTheRateAndTheTimeLeft) {
  EXPECT_EQ(ProgressLine::Text("extract", 3, 12, "bags", 7.2, "p01_s2.bag"),
            "extract: 3/12 bags, 0.42 bags/s, ~22 s left, p01_s2.bag");
  EXPECT_EQ(ProgressLine::Text("simulate", 0, 12, "bags", 0.0, ""), "simulate: 0/12 bags");
  EXPECT_EQ(ProgressLine::Text("simulate", 12, 12, "bags", 60.0, ""), "simulate: 12/12 bags, 0.20 bags/s");
  EXPECT_EQ(ProgressLine::Text("replay", 1, 1000, "motions", 6.0, ""),
            "replay: 1/1000 motions, 0.17 motions/s, ~1.7 h left");
  EXPECT_EQ(ProgressLine::Text("compare", 0, 0, "", 125.0, "imu: epoch 3"), "compare: 2 min, imu: epoch 3");
  EXPECT_EQ(ProgressLine::Bar(3, 12, 8), "[##......] ");
  EXPECT_EQ(ProgressLine::Bar(12, 12, 4), "[####] ");
  EXPECT_EQ(ProgressLine::Bar(1, 0, 4), "");
}

// The thread's CPU clock advances with its own work and not while it sleeps; the process's
// involuntary switches and the host's steal time only grow.
TEST(CpuClock, CountsTheThreadsWorkNotItsSleep) {
  const CpuClock a = ReadCpuClock();
  const auto wall0 = std::chrono::steady_clock::now();
  volatile double sink = 0;
  CpuClock b = a;
  // Work until the thread itself has run 5 ms (however long the machine makes that take).
  while (b.thread_cpu_ns - a.thread_cpu_ns < 5000000) {
    for (int i = 0; i < 10000; ++i) sink = sink + 1e-9 * i;
    b = ReadCpuClock();
    ASSERT_LT(std::chrono::steady_clock::now() - wall0, std::chrono::seconds(60))
        << "the thread's CPU clock does not advance";
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const CpuClock c = ReadCpuClock();
  EXPECT_LT(c.thread_cpu_ns - b.thread_cpu_ns, 25000000) << "a 50 ms sleep counted as the thread's CPU time";
  EXPECT_GE(c.involuntary_switches, a.involuntary_switches);
  const double s0 = HostStealSeconds();
  const double s1 = HostStealSeconds();
  ASSERT_GE(s0, 0) << "/proc/stat's steal column unreadable";
  EXPECT_GE(s1, s0);
}

// Scheduling policies by name both ways; bad options named; what a thread gets is what it
// then runs with, whatever this machine permits (root gets SCHED_FIFO, a user without an
// rtprio limit nice or nothing), each in its own thread so the test's own stays as it was.
TEST(Scheduling, NamesRoundTripAndAThreadRunsWithWhatItWasGranted) {
  for (Scheduling s : {Scheduling::kAuto, Scheduling::kRealtime, Scheduling::kNice, Scheduling::kNormal}) {
    EXPECT_EQ(SchedulingFromName(SchedulingName(s)), s);
  }
  EXPECT_FALSE(SchedulingFromName("fifo"));
  SettingProblem err;
  SchedulingOptions bad;
  bad.priority = 0;
  EXPECT_FALSE(bad.IsValid(&err));
  EXPECT_NE(err.Text().find("priority = '0'"), std::string::npos) << err.Text();
  bad = SchedulingOptions{};
  bad.nice = -21;
  EXPECT_FALSE(bad.IsValid(&err));
  for (Scheduling policy : {Scheduling::kNormal, Scheduling::kNice, Scheduling::kAuto, Scheduling::kRealtime}) {
    SchedulingResult r;
    std::string now;
    std::thread t([&] {
      SchedulingOptions o;
      o.policy = policy;
      o.nice = 5;  // permitted to every user: raising one's own nice value
      r = ApplyScheduling(o);
      now = CurrentScheduling();
    });
    t.join();
    EXPECT_FALSE(r.text.empty());
    if (r.got == Scheduling::kRealtime) EXPECT_EQ(now, "SCHED_FIFO 10") << r.text;
    if (r.got == Scheduling::kNice) EXPECT_EQ(now, "SCHED_OTHER nice 5") << r.text;
    if (r.got == Scheduling::kNormal) EXPECT_EQ(now.rfind("SCHED_OTHER", 0), 0u) << r.text;
    if (policy == Scheduling::kNormal) EXPECT_EQ(r.got, Scheduling::kNormal);
    if (policy == Scheduling::kNice) EXPECT_EQ(r.got, Scheduling::kNice) << r.text;    // nice 5 is always permitted
    if (policy == Scheduling::kAuto) EXPECT_NE(r.got, Scheduling::kNormal) << r.text;  // at worst nice 5
  }
}

}  // namespace
}  // namespace reachcast
