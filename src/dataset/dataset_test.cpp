// Tests of features, onsets, extraction, datasets, import and PNG: rows read back exactly, both
// formats giving the same dataset, the split's proportions, bad files named.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "reachcast/core/error.h"
#include "reachcast/dataset/dataset.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/dataset/import.h"
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include "reachcast/features/features.h"
#include "reachcast/features/onset.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/png.h"
#include "reachcast/sim/simulator.h"
#include "test_util.h"

namespace reachcast::dataset {
namespace {

using testing_util::ScratchDir;

// One simulated participant and set (9 trials, binned depth), of the tidy study: the
// extraction's mechanics are checked against annotations within a frame of the true onset.
sim::SimConfig FixtureConfig() {
  sim::SimConfig c;
  c.SetDifficulty(sim::Difficulty::kEasy);
  c.participants = 1;
  c.sets = 1;
  c.seed = 5;
  c.protocol.repeats_per_region = 1;
  c.depth_mode = sim::DepthMode::kNfovBinned;
  return c;
}

// The fixture study, shared by the tests.
const std::string& Recordings() {
  // One per test process (CTest runs the tests of this file in parallel processes).
  static const std::string dir = [] {
    const std::string d = testing_util::ProcessFixtureDir("dataset_fixture");
    sim::RunStudy(FixtureConfig(), d);
    return d;
  }();
  return dir;
}

ExtractOptions Options() {
  ExtractOptions o;
  o.recordings = Recordings();
  return o;
}

TEST(Features, ShapesAndElapsedTimeColumns) {
  ScratchDir dir("ds");
  const ExtractSummary s = ExtractDataset(Options(), dir / "ds");
  EXPECT_EQ(s.motions, 9u);
  const DatasetInfo info = LoadDatasetInfo(dir / "ds");
  EXPECT_EQ(info.face_size, 1405);
  EXPECT_EQ(info.imu_size, 11);
  EXPECT_EQ(info.depth_size, 256 * 188 + 1);
  EXPECT_EQ(info.classes.size(), 9u);
  ASSERT_EQ(info.motions.size(), 9u);
  for (const MotionEntry& m : info.motions) {
    EXPECT_EQ(m.face.rows, 7);  // 0.5 s = 7 camera frames and 50 IMU samples
    EXPECT_EQ(m.depth.rows, 7);
    EXPECT_EQ(m.imu.rows, 50);
    const auto face = ReadRows(info, m, Modality::kFace);
    const auto imu = ReadRows(info, m, Modality::kImu);
    const auto depth = ReadRows(info, m, Modality::kDepth);
    ASSERT_EQ(face.size(), 7u * 1405);
    ASSERT_EQ(imu.size(), 50u * 11);
    ASSERT_EQ(depth.size(), 7u * (256 * 188 + 1));
    for (int r = 0; r < 7; ++r) {
      const float t = face[r * 1405 + 1404];
      EXPECT_NEAR(t, r / 15.0, 0.01) << m.id;  // the annotated onset is a camera frame
      EXPECT_EQ(depth[static_cast<size_t>(r) * (256 * 188 + 1) + 256 * 188], t);
    }
    for (int r = 0; r < 50; ++r) {
      const float t = imu[r * 11 + 10];
      EXPECT_GE(t, r * 0.01 - 0.0005);
      EXPECT_LT(t, r * 0.01 + 0.0105);
      // Specific force about 1 g at the start of the motion (the hand already speeding up:
      // the annotated onset is up to a frame after the true one).
      if (r == 0) EXPECT_NEAR(std::sqrt(imu[0] * imu[0] + imu[1] * imu[1] + imu[2] * imu[2]), 9.8, 1.5);
    }
    // Depth in metres, the user around 1.2 m from the camera.
    int valid = 0;
    double sum = 0;
    for (int i = 0; i < 256 * 188; ++i) {
      if (depth[i] > 0) {
        ++valid;
        sum += depth[i];
      }
    }
    EXPECT_GT(valid, 256 * 188 / 2);
    EXPECT_GT(sum / valid, 0.6);
    EXPECT_LT(sum / valid, 3.0);
  }
  // The paper's split: 197/1538 of each class held out (here round(1 * 0.128) = 0).
  EXPECT_EQ(s.train + s.test, 9u);
}

TEST(Features, ZeroRowsForMissedFacesKeepTheirElapsedTime) {
  features::FeatureOptions o;
  const TimeNs onset = 1'000'000'000;
  features::WindowAssembler w(o, onset, 0.5, false);
  for (int k = 0; k < 7; ++k) {
    FaceMesh m;
    m.stamp = onset + k * 66'666'667;
    if (k != 3) m.xyz.assign(468 * 3, 0.25f);
    w.AddFace(m);
  }
  const features::MotionFeatures f = w.Finish();
  EXPECT_EQ(f.face_missing, 1);
  EXPECT_EQ(f.face_gaps, 0);
  for (int i = 0; i < 1404; ++i) EXPECT_EQ(f.face[3 * 1405 + i], 0.0f);
  EXPECT_NEAR(f.face[3 * 1405 + 1404], 0.2, 1e-6);
  EXPECT_EQ(f.face[2 * 1405 + 7], 0.25f);
}

TEST(Features, GapsInAStreamBecomeZeroRowsInTheirSlots) {
  features::FeatureOptions o;
  const TimeNs onset = 5'000'000'000;
  features::WindowAssembler w(o, onset, 0.5, false);
  for (int k = 0; k < 60; ++k) {
    if (k >= 10 && k < 13) continue;  // a 30 ms stall of the IMU
    ImuSample s;
    s.stamp = onset + 2'000'000 + k * 10'000'000;
    s.channels.fill(1.0);
    w.AddImu(s);
  }
  // Out of order arrival of the camera stream is accepted.
  for (int k : {1, 0, 2, 4, 3, 5, 6}) {
    FaceMesh m;
    m.stamp = onset + k * 66'666'667;
    m.xyz.assign(468 * 3, 0.5f);
    w.AddFace(m);
  }
  EXPECT_TRUE(w.Complete());
  const features::MotionFeatures f = w.Finish();
  EXPECT_EQ(f.imu_gaps, 3);
  for (int r = 10; r < 13; ++r) {
    EXPECT_EQ(f.imu[r * 11], 0.0f);
    EXPECT_NEAR(f.imu[r * 11 + 10], 0.002 + r * 0.01, 1e-6);
  }
  EXPECT_EQ(f.imu[13 * 11], 1.0f);
  for (int r = 0; r < 7; ++r) EXPECT_NEAR(f.face[r * 1405 + 1404], r / 15.0, 1e-6);
}

TEST(Features, CropIsCentredOnTheUser) {
  features::FeatureOptions o;
  DepthFrame f;
  f.width = 640;
  f.height = 576;
  f.depth_mm.assign(640 * 576, 3000);  // wall at 3 m
  // A person: a block at 1.2 m, right of the image centre, plus a thin near rail.
  for (int y = 100; y < 560; ++y)
    for (int x = 250; x < 450; ++x) f.depth_mm[y * 640 + x] = 1200;
  for (int x = 0; x < 640; ++x) f.depth_mm[300 * 640 + x] = 700;
  const features::CropBox b = FindUserCrop(f, o);
  EXPECT_TRUE(b.found);
  EXPECT_EQ(b.width, 640);  // the whole width, the 256:188 aspect
  EXPECT_EQ(b.height, 470);
  EXPECT_EQ(b.x, 0);
  EXPECT_NEAR(b.y + b.height / 2.0, 330, 1);  // centred on the block, the rail ignored
  std::vector<float> out(o.DepthFeatureSize());
  DepthFeature(f, b, 0, o, out.data());
  EXPECT_NEAR(out[94 * 256 + 128], 1.2f, 1e-4);  // the crop's centre is the person

  // A narrower crop is centred on the block sideways too.
  features::FeatureOptions narrow = o;
  narrow.crop_width_fraction = 0.8;
  const features::CropBox n = FindUserCrop(f, narrow);
  EXPECT_EQ(n.width, 512);
  EXPECT_EQ(n.height, 376);
  EXPECT_NEAR(n.x + n.width / 2.0, 350, 1);
  EXPECT_NEAR(n.y + n.height / 2.0, 330, 1);
}

// The simulated lab as the camera sees it: the room behind the person holds most of the
// central region (its median is the wall), the shelf's frame in front of them a seventh.
// The user is the nearest layer that holds a fifth of it: the person, not the wall.
TEST(Features, CropFindsThePersonWhenTheRoomFillsMostOfTheView) {
  features::FeatureOptions o;
  o.crop_width_fraction = 0.5;
  DepthFrame f;
  f.width = 640;
  f.height = 576;
  f.depth_mm.assign(640 * 576, 2400);
  for (int y = 0; y < 576; ++y)
    for (int x = 0; x < 640; ++x) f.depth_mm[y * 640 + x] = static_cast<uint16_t>(2200 + (y * 7 + x * 3) % 500);
  double sx = 0, sy = 0, n = 0;
  auto person = [&](int x, int y) { return x >= 280 && x < 400 && y >= 200; };
  auto rail = [](int y) { return (y >= 238 && y < 263) || (y >= 388 && y < 413); };
  for (int y = 0; y < 576; ++y) {
    for (int x = 0; x < 640; ++x) {
      uint16_t& d = f.depth_mm[y * 640 + x];
      if (person(x, y)) d = static_cast<uint16_t>(1100 + (x + y) % 200);
      if (rail(y)) d = 700;  // in front of the person
      if (person(x, y) && !rail(y)) sx += x, sy += y, n += 1;
    }
  }
  const features::CropBox b = FindUserCrop(f, o);
  ASSERT_TRUE(b.found);
  EXPECT_NEAR(b.x + b.width / 2.0, sx / n, 1.5);
  EXPECT_NEAR(b.y + b.height / 2.0, std::min(sy / n, 576 - b.height / 2.0), 1.5);
  // The median of the centre is the room: centred on it, the box would sit near the image's
  // middle, not on the person (rows 200 down).
  EXPECT_GT(b.y + b.height / 2.0, 360);

  // A bad share is named.
  o.user_min_share = 0;
  SettingProblem error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.Text().find("user_min_share"), std::string::npos) << error.Text();
}

// The same messages, fed one at a time in another order than the bag's, give the very
// features that extraction wrote.
TEST(Features, OfflineExtractionEqualsFrameByFrameAssembly) {
  ScratchDir dir("ds");
  ExtractDataset(Options(), dir / "ds");
  const DatasetInfo info = LoadDatasetInfo(dir / "ds");
  const Recording rec = ReadRecording(Recordings() + "/p01_s1.bag");
  features::FeatureOptions fo;
  for (const MotionEntry& m : info.motions) {
    features::WindowAssembler w(fo, m.onset, 0.5);
    // Camera streams newest first, then the IMU joined message by message.
    for (auto it = rec.depth.rbegin(); it != rec.depth.rend(); ++it) w.AddDepth(*it);
    for (auto it = rec.face.rbegin(); it != rec.face.rend(); ++it) w.AddFace(*it);
    ImuJoiner j;
    ImuSample s;
    for (size_t i = 0; i < rec.imu.size(); ++i) {
      j.AddImu(rec.imu[i]);
      j.AddMag(rec.mag[i]);
      j.AddPressure(rec.pressure[i]);
      while (j.Pop(&s)) w.AddImu(s);
    }
    EXPECT_TRUE(w.Complete());
    const features::MotionFeatures f = w.Finish();
    EXPECT_EQ(f.face, ReadRows(info, m, Modality::kFace)) << m.id;
    EXPECT_EQ(f.imu, ReadRows(info, m, Modality::kImu)) << m.id;
    EXPECT_EQ(f.depth, ReadRows(info, m, Modality::kDepth)) << m.id;
  }
}

TEST(Onset, DetectorErrorOnASeededStudy) {
  const auto e = EvaluateOnsetDetector(Recordings(), "", features::OnsetOptions{}, TopicMap{});
  EXPECT_EQ(e.annotated, 9u);
  EXPECT_EQ(e.misses, 0u);
  EXPECT_LE(e.false_starts, 1u);
  // Annotations sit on the first camera frame at or after the true onset (0-67 ms late), the
  // detector reacts within tens of ms: errors stay within about a frame.
  EXPECT_LT(e.median_abs_ms, 70.0);
  EXPECT_LT(e.p95_abs_ms, 100.0);
}

TEST(Onset, AStillArmAtTheShelfDoesNotReArmTheDetector) {
  // Rest on the knee, a reach, the arm still at the shelf for a second (a slow final approach:
  // the forearm tilted, the sensor 25 cm higher), the retraction, rest on the knee, a reach.
  std::vector<ImuSample> s;
  TimeNs t = 0;
  auto add = [&](double seconds, std::array<double, 3> g, double pressure, bool moving) {
    for (int k = 0; k < static_cast<int>(seconds * 100); ++k, t += 10'000'000LL) {
      ImuSample x;
      x.stamp = t;
      x.channels = {g[0], g[1], g[2], 0, 0, 0, 30e-6, 0, 30e-6, pressure};
      if (moving) {
        x.channels[0] += 2.0 * std::sin(k * 0.1);
        x.channels[3] += 1.0 * std::sin(k * 0.1);
      }
      s.push_back(x);
    }
  };
  const std::array<double, 3> knee{0.3, 0.0, 9.8}, shelf{6.9, 0.0, 6.9};  // 45 deg apart
  add(1.0, knee, 97000, false);
  add(0.6, knee, 97000, true);     // the reach (onset at 1.0 s)
  add(1.0, shelf, 96997, false);   // still at the shelf
  add(0.6, shelf, 96997, true);    // the retraction
  add(1.0, knee, 97000.1, false);  // back on the knee
  add(0.6, knee, 97000.1, true);   // the next reach (onset at 4.2 s)
  features::OnsetOptions no_check;
  no_check.posture_check = false;
  EXPECT_EQ(features::DetectOnsets(s, no_check).size(), 3u);  // the retraction taken for an onset
  const auto onsets = features::DetectOnsets(s, features::OnsetOptions{});
  ASSERT_EQ(onsets.size(), 2u);
  EXPECT_NEAR(ToSeconds(onsets[0]), 1.0, 0.05);
  EXPECT_NEAR(ToSeconds(onsets[1]), 4.2, 0.05);
  // A still posture held longer than rest_relearn_s becomes the rest posture.
  features::OnsetOptions quick;
  quick.rest_relearn_s = 0.3;
  EXPECT_EQ(features::DetectOnsets(s, quick).size(), 3u);
}

TEST(Onset, OnlineDetectorUsesOnlyThePast) {
  // A synthetic stream: rest, then a ramp of acceleration.
  std::vector<ImuSample> s;
  for (int k = 0; k < 200; ++k) {
    ImuSample x;
    x.stamp = k * 10'000'000LL;
    x.channels = {0, 0, 9.8, 0, 0, 0, 0, 0, 0, 97000};
    if (k >= 120) x.channels[1] = 0.1 * (k - 119);  // motion starts at sample 120 (1.2 s)
    s.push_back(x);
  }
  features::OnsetDetector d;
  std::optional<TimeNs> found;
  int found_at = -1;
  for (int k = 0; k < 200 && !found; ++k) {
    found = d.Add(s[k]);
    found_at = k;
  }
  ASSERT_TRUE(found.has_value());
  EXPECT_GT(found_at, 120);                                       // decided after the motion began
  EXPECT_LE(std::llabs(*found - 1'190'000'000LL), 20'000'000LL);  // dated back to its start
}

TEST(Extract, MissingStreamIsAnErrorOrMarkedMissing) {
  ScratchDir dir("missing");
  // Copy the fixture's bag without its face topic.
  const Recording rec = ReadRecording(Recordings() + "/p01_s1.bag");
  {
    RecordingWriter w(dir / "p01_s1.bag", RecordingWriterOptions{});
    for (size_t i = 0; i < rec.depth.size(); ++i) {
      w.Write(rec.depth_info[i]);
      w.Write(rec.depth[i]);
    }
    for (size_t i = 0; i < rec.imu.size(); ++i) {
      w.Write(rec.imu[i]);
      w.Write(rec.mag[i]);
      w.Write(rec.pressure[i]);
    }
    for (const CueEvent& c : rec.cues) w.Write(c);
    w.Close();
  }
  std::filesystem::copy_file(Recordings() + "/annotations.csv", dir / "annotations.csv");
  ExtractOptions o;
  o.recordings = dir.path().string();
  try {
    ExtractDataset(o, dir / "ds");
    FAIL() << "expected an error for the missing face topic";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "topics.face");
    EXPECT_NE(e.file().find("p01_s1.bag"), std::string::npos);
  }
  o.allow_missing = true;
  const ExtractSummary s = ExtractDataset(o, dir / "ds");
  ASSERT_EQ(s.missing.size(), 1u);
  const DatasetInfo info = LoadDatasetInfo(dir / "ds");
  for (const MotionEntry& m : info.motions) {
    EXPECT_FALSE(m.face.present);
    EXPECT_TRUE(m.imu.present);
    EXPECT_TRUE(ReadRows(info, m, Modality::kFace).empty());
  }
}

// The same simulated study written as ROS 1 bags and as rosbag2 MCAP folders gives the same
// dataset: every feature file byte for byte, the manifest up to the recordings' names.
TEST(Extract, Ros1AndMcapRecordingsGiveTheSameDatasetByteForByte) {
  ScratchDir dir("formats");
  sim::SimConfig c = FixtureConfig();
  c.format = RecordingFormat::kMcap;
  c.compression = RecordingCompression::kZstd;
  sim::RunStudy(c, dir / "mcap");
  ASSERT_TRUE(std::filesystem::is_directory(dir / "mcap/p01_s1"));
  ASSERT_TRUE(std::filesystem::exists(dir / "mcap/p01_s1/metadata.yaml"));
  ExtractDataset(Options(), dir / "ds_ros1");
  ExtractOptions o;
  o.recordings = dir / "mcap";
  ExtractDataset(o, dir / "ds_mcap");
  size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir / "ds_ros1")) {
    const std::string name = e.path().filename().string();
    const std::string a = testing_util::ReadFileBytes(e.path().string());
    const std::string b = testing_util::ReadFileBytes(dir / ("ds_mcap/" + name));
    if (name == "dataset.json") {
      nlohmann::json ja = nlohmann::json::parse(a), jb = nlohmann::json::parse(b);
      // Only the recordings' names and folder may differ.
      std::string ta = ja.dump(), tb = jb.dump();
      auto replace_all = [](std::string& s, const std::string& from, const std::string& to) {
        for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
          s.replace(at, from.size(), to);
      };
      replace_all(ta, "p01_s1.bag", "p01_s1");
      replace_all(ta, Recordings(), "REC");
      replace_all(tb, dir / "mcap", "REC");
      EXPECT_EQ(ta, tb);
    } else {
      EXPECT_TRUE(a == b) << name << " differs";
      EXPECT_FALSE(a.empty()) << name;
    }
    ++files;
  }
  EXPECT_GE(files, 4u);
}

TEST(Dataset, NormalisationComesFromTheTrainingSplitOnly) {
  ScratchDir dir("norm");
  ExtractOptions o = Options();
  o.depth = false;
  ExtractDataset(o, dir / "ds");
  DatasetInfo info = LoadDatasetInfo(dir / "ds");
  // Rewrite with half the motions held out, and check the mean against a direct computation.
  std::vector<MotionEntry> motions = info.motions;
  DatasetInfo fresh = info;
  DatasetWriter w(dir / "ds2", fresh);
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < motions.size(); ++i) {
    MotionEntry m = motions[i];
    m.split = i % 2 ? Split::kTest : Split::kTrain;
    const auto imu = ReadRows(info, motions[i], Modality::kImu);
    if (m.split == Split::kTrain) {
      for (int r = 0; r < m.imu.rows; ++r) sum += imu[r * 11 + 9], ++n;  // pressure
    }
    w.Add(m, ReadRows(info, motions[i], Modality::kFace), imu, {});
  }
  const DatasetInfo done = w.Finish();
  EXPECT_NEAR(done.normalization.imu_mean[9], sum / n, 1e-6);
  const DatasetInfo loaded = LoadDatasetInfo(dir / "ds2");  // read back with the manifest
  EXPECT_NEAR(loaded.normalization.imu_mean[9], sum / n, 1e-6);
  EXPECT_EQ(loaded.normalization.imu_sd.size(), 10u);
  EXPECT_EQ(done.normalization.motions, 5);
  std::ifstream in(dir / "ds2/normalization.json");
  nlohmann::json j;
  in >> j;
  EXPECT_EQ(j["computed_on"], "train split only");
}

TEST(Dataset, PaperSplitIsStratifiedAndSeeded) {
  std::vector<MotionEntry> m(1538);
  for (size_t i = 0; i < m.size(); ++i) m[i].label = static_cast<int>(i % 9);
  AssignPaperSplit(&m, 9, 1);
  std::map<int, int> test;
  int total = 0;
  for (const auto& e : m) {
    if (e.split == Split::kTest) ++test[e.label], ++total;
  }
  EXPECT_NEAR(total, 197, 5);
  for (auto& [c, n] : test) EXPECT_NEAR(n, 197.0 / 9, 1.5);
  std::vector<MotionEntry> again(m.size());
  for (size_t i = 0; i < m.size(); ++i) again[i].label = m[i].label;
  AssignPaperSplit(&again, 9, 1);
  for (size_t i = 0; i < m.size(); ++i) EXPECT_EQ(again[i].split, m[i].split);
}

// A lab with a two-drawer cabinet, a 4-channel wrist sensor, a 5-point pose tracker and a
// depth camera writes plain files; every later stage takes classes and sizes from the dataset.
void WritePlainFiles(const std::filesystem::path& d) {
  namespace fs = std::filesystem;
  fs::create_directories(d / "imu");
  fs::create_directories(d / "landmarks");
  std::ofstream(d / "classes.txt") << "upper\nlower\n";
  std::ofstream labels(d / "labels.csv");
  labels << "motion_id,participant,class,onset\n";
  for (int m = 0; m < 8; ++m) {
    const std::string id = "m" + std::to_string(m);
    const double onset = 10.0 + m;
    labels << id << "," << (m % 2 + 1) << "," << (m % 2 ? "lower" : "upper") << "," << onset << "\n";
    std::ofstream imu(d / "imu" / (id + ".csv"));
    imu << "timestamp,ax,ay,az,gz\n";
    for (int k = -5; k < 80; ++k) imu << onset + k * 0.01 << "," << k << ",0,9.8," << m << "\n";
    std::ofstream lm(d / "landmarks" / (id + ".csv"));
    lm << "timestamp";
    for (int p = 0; p < 5; ++p) lm << ",x" << p << ",y" << p << ",z" << p;
    lm << "\n";
    for (int k = 0; k < 10; ++k) {
      lm << onset + k * 0.1;
      if (k == 2) {
        lm << "\n";  // no detection in this frame
        continue;
      }
      for (int p = 0; p < 15; ++p) lm << "," << 0.1 * p;
      lm << "\n";
    }
    fs::create_directories(d / "depth" / id);
    for (int k = 0; k < 3; ++k) {
      cv::Mat img(120, 160, CV_16UC1, cv::Scalar(2500));
      img(cv::Rect(60, 20, 40, 90)).setTo(1100);
      char name[32];
      std::snprintf(name, sizeof(name), "%.3f.png", onset + 0.2 * k);
      cv::imwrite((d / "depth" / id / name).string(), img);
    }
  }
}

TEST(Import, AnyClassesAndChannelCountsFromPlainFiles) {
  ScratchDir dir("import");
  WritePlainFiles(dir.path() / "lab");
  ImportOptions o;
  o.from = (dir.path() / "lab").string();
  const ImportSummary s = ImportDataset(o, dir / "ds");
  EXPECT_EQ(s.motions, 8u);
  EXPECT_EQ(s.classes, (std::vector<std::string>{"upper", "lower"}));
  EXPECT_EQ(s.imu_channels, 4);
  EXPECT_EQ(s.landmarks, 5);
  const DatasetInfo info = LoadDatasetInfo(dir / "ds");
  EXPECT_EQ(info.classes.size(), 2u);
  EXPECT_EQ(info.imu_size, 5);
  EXPECT_EQ(info.face_size, 16);
  for (const MotionEntry& m : info.motions) {
    EXPECT_EQ(m.imu.rows, 50);  // samples in [onset, onset + 0.5 s)
    EXPECT_EQ(m.face.rows, 5);
    EXPECT_EQ(m.face.missing, 1);
    EXPECT_EQ(m.depth.rows, 3);
    const auto imu = ReadRows(info, m, Modality::kImu);
    EXPECT_FLOAT_EQ(imu[0], 0.0f);    // channel ax at onset
    EXPECT_NEAR(imu[4], 0.0f, 1e-6);  // elapsed
    EXPECT_NEAR(imu[5 * 49 + 4], 0.49f, 1e-5);
    const auto face = ReadRows(info, m, Modality::kFace);
    for (int k = 0; k < 15; ++k) EXPECT_EQ(face[2 * 16 + k], 0.0f);
    const auto depth = ReadRows(info, m, Modality::kDepth);
    EXPECT_NEAR(depth[94 * 256 + 128], 1.1f, 1e-4);  // centred on the near block
  }
}

TEST(Import, BadFilesNameTheFileAndField) {
  ScratchDir dir("import");
  WritePlainFiles(dir.path() / "lab");
  std::ofstream(dir.path() / "lab" / "imu" / "m3.csv") << "timestamp,ax,ay,az,gz\n10.0,1,2,x,4\n";
  ImportOptions o;
  o.from = (dir.path() / "lab").string();
  try {
    ImportDataset(o, dir / "ds");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.file().find("m3.csv"), std::string::npos);
    EXPECT_EQ(e.field(), "line 2 column az");
    EXPECT_EQ(e.value(), "x");
  }
}

// A landmarks-only study as real labs have them: participants named by text, a tracker
// that misses points (0, 0, 0), 30 Hz stamps with jitter, motions of different lengths.
TEST(Import, LandmarksOnlyWithTextIdsMissedPointsAndMeasuredRates) {
  ScratchDir dir("import");
  const std::filesystem::path d = dir.path() / "lab";
  std::filesystem::create_directories(d / "landmarks");
  std::ofstream labels(d / "labels.csv");
  labels << "motion_id,participant,class,onset,end\n";
  const char* people[] = {"P7", "A", "s3"};
  for (int m = 0; m < 9; ++m) {
    const std::string id = "r" + std::to_string(m);
    const double onset = 1.0, end = 1.3 + 0.1 * (m % 3);
    labels << id << "," << people[m % 3] << "," << (m % 2 ? "far" : "near") << "," << onset << "," << end << "\n";
    std::ofstream lm(d / "landmarks" / (id + ".csv"));
    lm << "timestamp,x0,y0,z0,x1,y1,z1\n";
    for (int k = 0; k < 40; ++k) {
      const double t = 0.7 + k / 30.0 + (k % 2 ? 0.002 : -0.002);
      lm << t << "," << 100 + k << "," << 50 << ",0,";
      if (k == 10 || k == 11) {
        lm << "0,0,0\n";  // point 1 missed
      } else {
        lm << 200 + k << ",60,0\n";
      }
    }
  }
  labels.close();
  ImportOptions o;
  o.from = d.string();
  o.features.window_fraction = 1.0;  // onset to end
  const ImportSummary s = ImportDataset(o, dir / "ds");
  EXPECT_EQ(s.motions, 9u);
  EXPECT_EQ(s.participants, 3u);
  EXPECT_EQ(s.imu_channels, 0);
  EXPECT_EQ(s.landmarks, 2);
  EXPECT_NEAR(s.camera_hz, 30.0, 2.0);
  const DatasetInfo info = LoadDatasetInfo(dir / "ds");
  EXPECT_NEAR(info.camera_hz, s.camera_hz, 1e-9);
  EXPECT_EQ(info.motions[0].ParticipantName(), "P7");
  EXPECT_EQ(info.motions[1].ParticipantName(), "A");
  EXPECT_EQ(info.motions[0].participant, info.motions[3].participant);
  EXPECT_NE(info.motions[0].participant, info.motions[1].participant);
  std::set<int> rows;
  for (const MotionEntry& m : info.motions) {
    EXPECT_FALSE(m.imu.present);
    EXPECT_FALSE(m.depth.present);
    rows.insert(m.face.rows);
    // Frames from t = 1.0 (k = 9) on: k = 10 and 11 missed point 1, filled from k = 9.
    EXPECT_EQ(m.face.filled, 2);
    const auto face = ReadRows(info, m, Modality::kFace);
    const int w = 7;
    EXPECT_FLOAT_EQ(face[0 * w + 0], 109.0f);
    EXPECT_FLOAT_EQ(face[1 * w + 3], 209.0f);
    EXPECT_FLOAT_EQ(face[2 * w + 3], 209.0f);
    EXPECT_FLOAT_EQ(face[3 * w + 3], 212.0f);
  }
  EXPECT_EQ(rows.size(), 3u);  // 0.3, 0.4 and 0.5 s of motion
}

TEST(Import, AMotionWithoutItsFileIsNamed) {
  ScratchDir dir("import");
  WritePlainFiles(dir.path() / "lab");
  std::filesystem::remove(dir.path() / "lab" / "landmarks" / "m5.csv");
  ImportOptions o;
  o.from = (dir.path() / "lab").string();
  try {
    ImportDataset(o, dir / "ds");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.file().find("m5.csv"), std::string::npos);
    EXPECT_EQ(e.value(), "missing");
    EXPECT_NE(std::string(e.what()).find("motion 'm5'"), std::string::npos);
  }
  // No modality folder at all.
  std::filesystem::remove_all(dir.path() / "lab" / "imu");
  std::filesystem::remove_all(dir.path() / "lab" / "landmarks");
  std::filesystem::remove_all(dir.path() / "lab" / "depth");
  try {
    ImportDataset(o, dir / "ds");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "modalities");
  }
}

}  // namespace
}  // namespace reachcast::dataset

// The PNG codec (libpng) against OpenCV's as the oracle: the same pixels both ways, for the
// 16-bit depth frames an import reads and the 8-bit colour figures the commands write.
TEST(Png, SamePixelsAsOpenCvBothWays) {
  cv::Mat depth(37, 53, CV_16UC1);
  for (int y = 0; y < depth.rows; ++y)
    for (int x = 0; x < depth.cols; ++x) depth.at<uint16_t>(y, x) = static_cast<uint16_t>(y * 1543 + x * 97 + 3);
  cv::Mat bgr(21, 34, CV_8UC3);
  cv::randu(bgr, cv::Scalar::all(0), cv::Scalar::all(256));
  for (const cv::Mat& m : {depth, bgr}) {
    std::vector<uchar> cv_png;
    ASSERT_TRUE(cv::imencode(".png", m, cv_png));
    const reachcast::PngImage ours = reachcast::DecodePng(std::string(cv_png.begin(), cv_png.end()), "cv.png");
    ASSERT_EQ(ours.width, m.cols);
    ASSERT_EQ(ours.height, m.rows);
    ASSERT_EQ(ours.channels, m.channels());
    ASSERT_EQ(ours.bit_depth, m.depth() == CV_16U ? 16 : 8);
    ASSERT_EQ(ours.pixels.size(), m.total() * m.elemSize());
    EXPECT_EQ(std::memcmp(ours.pixels.data(), m.data, ours.pixels.size()), 0);

    const std::string encoded = reachcast::EncodePng(ours, "ours.png");
    const cv::Mat back = cv::imdecode(std::vector<uchar>(encoded.begin(), encoded.end()), cv::IMREAD_UNCHANGED);
    ASSERT_EQ(back.type(), m.type());
    EXPECT_EQ(cv::norm(back, m, cv::NORM_INF), 0.0);
  }
}

TEST(Png, BrokenFilesNameTheFile) {
  reachcast::PngImage im;
  im.width = 8;
  im.height = 4;
  im.bit_depth = 16;
  im.pixels.assign(8 * 4 * 2, 7);
  const std::string png = reachcast::EncodePng(im, "x.png");
  EXPECT_EQ(reachcast::DecodePng(png, "x.png").pixels, im.pixels);
  for (size_t cut : {size_t{4}, size_t{30}, png.size() / 2, png.size() - 5}) {
    try {
      reachcast::DecodePng(png.substr(0, cut), "frame.png");
      ADD_FAILURE() << "a PNG cut at " << cut << " of " << png.size() << " bytes decoded";
    } catch (const reachcast::InputError& e) {
      EXPECT_EQ(e.file(), "frame.png");
    }
  }
  EXPECT_THROW(reachcast::DecodePng("GIF89a not a png at all", "frame.png"), reachcast::InputError);
  im.pixels.pop_back();
  EXPECT_THROW(reachcast::EncodePng(im, "x.png"), reachcast::InputError);
}
