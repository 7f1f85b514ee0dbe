// Tests of ROS 1 recordings, message conversion, annotations and topic maps: round trips, the
// Python rosbag oracle, and every corrupt or truncated bag an InputError.
#include <gtest/gtest.h>
#include <rosbag/bag.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "reachcast/io/msg_conversion.h"
#include "reachcast/core/error.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/topic_map.h"
#include "recording_test_data.h"
#include "test_util.h"

namespace reachcast {
namespace {

using testing_util::ScratchDir;
constexpr TimeNs kT0 = testing_util::kTestT0;

Recording MakeRecording() { return testing_util::MakeTestRecording(); }
void WriteRecording(const std::string& path, const Recording& r,
                    RecordingCompression comp = RecordingCompression::kLZ4) {
  testing_util::WriteTestRecording(path, r, RecordingFormat::kRos1, comp);
}
using testing_util::ExpectSameRecording;

TEST(Bag, RoundTripKeepsEveryStampAndValue) {
  ScratchDir dir("bag");
  const Recording r = MakeRecording();
  for (RecordingCompression comp : {RecordingCompression::kLZ4, RecordingCompression::kNone}) {
    const std::string path = dir / ("r_" + RecordingCompressionToString(comp) + ".bag");
    WriteRecording(path, r, comp);
    EXPECT_FALSE(std::filesystem::exists(path + ".partial"));
    ExpectSameRecording(r, ReadRecording(path));
  }
}

TEST(Bag, TimeRangeAndStreamSelection) {
  ScratchDir dir("bag");
  const std::string path = dir / "r.bag";
  WriteRecording(path, MakeRecording());
  RecordingReadOptions o;
  o.depth = false;
  o.face = false;
  o.begin = kT0 + 20'000'000;
  o.end = kT0 + 50'000'017;
  Recording got = ReadRecording(path, o);
  EXPECT_TRUE(got.depth.empty());
  ASSERT_EQ(got.imu.size(), 4u);  // samples 2..5 (stamps +17 ns), both ends inclusive
  EXPECT_EQ(got.imu.front().stamp, kT0 + 20'000'017);
  EXPECT_EQ(got.imu.back().stamp, kT0 + 50'000'017);
  RecordingSummary s = SummarizeRecording(path);
  EXPECT_EQ(s.topics.size(), 7u);
  for (const auto& t : s.topics) {
    if (t.topic == "/imu/data") EXPECT_EQ(t.count, 10u);
    if (t.topic == "/depth/image_raw") EXPECT_EQ(t.count, 3u);
  }
}

TEST(Bag, OtherTopicNamesThroughATopicMap) {
  ScratchDir dir("bag");
  const std::string map_path = dir / "topics.json";
  std::ofstream(map_path) << R"({"imu": "/microstrain/imu", "depth": "/k4a/depth/image_raw"})";
  TopicMap map = TopicMap::FromJsonFile(map_path);
  EXPECT_EQ(map.imu, "/microstrain/imu");
  EXPECT_EQ(map.mag, "/imu/mag");
  RecordingWriterOptions wo;
  wo.topics = map;
  {
    RecordingWriter w(dir / "m.bag", wo);
    Recording r = MakeRecording();
    w.Write(r.imu[0]);
    w.Write(r.mag[0]);
    w.Write(r.pressure[0]);
    w.Close();
  }
  RecordingReadOptions ro;
  ro.topics = map;
  ro.depth = ro.face = ro.cues = false;
  EXPECT_EQ(ReadRecording(dir / "m.bag", ro).imu.size(), 1u);
  ro.topics = TopicMap{};
  try {
    ReadRecording(dir / "m.bag", ro);
    FAIL() << "expected a missing-topic error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), "topics.imu");
    EXPECT_EQ(e.value(), "/imu/data");
    EXPECT_NE(std::string(e.what()).find("/microstrain/imu"), std::string::npos);  // lists what is there
  }
}

TEST(TopicMap, BadFilesNameKeyAndValue) {
  ScratchDir dir("tm");
  auto expect_error = [&](const std::string& text, const std::string& needle) {
    const std::string p = dir / "t.json";
    std::ofstream(p) << text;
    try {
      TopicMap::FromJsonFile(p);
      FAIL() << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_EQ(e.file(), p);
    }
  };
  expect_error(R"({"imu": "imu data"})", "topics.imu");
  expect_error(R"({"imus": "/imu"})", "imus");
  expect_error(R"({"imu": 3})", "imu");
  expect_error(R"({"imu": "/a", "mag": "/a"})", "mapped twice");
  expect_error("{not json", "not valid JSON");
}

// ---------------------------------------------------------------- bad input

using testing_util::ExpectInputError;

TEST(BagErrors, MissingFile) {
  auto e = ExpectInputError([] { ReadRecording("/nonexistent/x.bag"); });
  EXPECT_EQ(e.file(), "/nonexistent/x.bag");
  EXPECT_NE(std::string(e.what()).find("no such file"), std::string::npos);
}

TEST(BagErrors, TruncatedBagIsReportedAndLeftUntouched) {
  ScratchDir dir("bad");
  const std::string full = dir / "full.bag";
  WriteRecording(full, MakeRecording(), RecordingCompression::kNone);
  const std::string bytes = testing_util::ReadFileBytes(full);
  const std::string cut = dir / "cut.bag";
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() * 2 / 3);
  auto e = ExpectInputError([&] { ReadRecording(cut); });
  EXPECT_EQ(e.file(), cut);
  EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  EXPECT_EQ(std::filesystem::file_size(cut), bytes.size() * 2 / 3);  // no data lost
}

TEST(BagErrors, CorruptBytesAndNotABag) {
  ScratchDir dir("bad");
  const std::string junk = dir / "junk.bag";
  std::ofstream(junk, std::ios::binary) << "this is not a bag file at all, just text\n";
  auto e = ExpectInputError([&] { ReadRecording(junk); });
  EXPECT_EQ(e.file(), junk);

  const std::string full = dir / "full.bag";
  WriteRecording(full, MakeRecording(), RecordingCompression::kLZ4);
  std::string bytes = testing_util::ReadFileBytes(full);
  // Overwrite the middle of the file (chunk data) with garbage.
  for (size_t i = bytes.size() / 3; i < bytes.size() / 3 + 256 && i < bytes.size(); ++i)
    bytes[i] = static_cast<char>(0xA5);
  const std::string bad = dir / "corrupt.bag";
  std::ofstream(bad, std::ios::binary) << bytes;
  auto e2 = ExpectInputError([&] { ReadRecording(bad); });
  EXPECT_EQ(e2.file(), bad);
}

// Writes raw ROS messages (as another recorder might) for the message-level error cases.
class RawBag {
 public:
  explicit RawBag(const std::string& path) : path_(path) { bag_.open(path, rosbag::bagmode::Write); }
  template <typename M>
  void Put(const std::string& topic, const M& m) {
    bag_.write(topic, ros::Time(1700000000, 0), m);
  }
  std::string Close() {
    bag_.close();
    return path_;
  }

 private:
  std::string path_;
  rosbag::Bag bag_;
};

RecordingReadOptions DepthOnly() {
  RecordingReadOptions o;
  o.face = o.imu = o.cues = false;
  return o;
}

TEST(BagErrors, WrongImageEncoding) {
  ScratchDir dir("bad");
  RawBag b(dir / "enc.bag");
  DepthFrame f = MakeRecording().depth[0];
  sensor_msgs::Image img = ToRosImage(f);
  img.encoding = "rgb8";
  b.Put("/depth/image_raw", img);
  b.Put("/depth/camera_info", ToRosCameraInfo(MakeRecording().depth_info[0]));
  const std::string path = b.Close();
  auto e = ExpectInputError([&] { ReadRecording(path, DepthOnly()); });
  EXPECT_EQ(e.value(), "rgb8");
  EXPECT_NE(e.field().find("encoding"), std::string::npos);
  EXPECT_NE(e.field().find("/depth/image_raw"), std::string::npos);
}

// Adding face meshes to a copy of a recording: the colour stream's encoding and the face
// topic's absence are checked, and nothing is left behind on an error.
TEST(BagErrors, AddingFacesChecksTheColourStream) {
  ScratchDir dir("bad");
  const TopicMap topics;
  auto none = [](const ColourImage&) { return FaceMesh(); };
  {
    RawBag b(dir / "yuv.bag");
    sensor_msgs::Image img;
    img.header.stamp.fromNSec(1000);
    img.width = 4;
    img.height = 2;
    img.encoding = "yuv422";
    img.step = 8;
    img.data.assign(16, 0);
    b.Put(topics.colour, img);
    const std::string path = b.Close();
    auto e = ExpectInputError([&] { AddFaceMeshes(path, dir / "out.bag", topics.colour, topics, none); });
    EXPECT_EQ(e.value(), "yuv422");
    EXPECT_NE(e.field().find(topics.colour), std::string::npos);
    EXPECT_FALSE(std::filesystem::exists(dir / "out.bag"));
    EXPECT_FALSE(std::filesystem::exists(dir / "out.bag.partial"));
  }
  {
    RawBag b(dir / "noface.bag");
    b.Put("/depth/camera_info", ToRosCameraInfo(MakeRecording().depth_info[0]));
    const std::string path = b.Close();
    auto e = ExpectInputError([&] { AddFaceMeshes(path, dir / "out.bag", topics.colour, topics, none); });
    EXPECT_EQ(e.value(), topics.colour);  // no colour stream
  }
  {
    RawBag b(dir / "hasface.bag");
    b.Put(topics.face, ToRosFaceCloud(MakeRecording().face[0]));
    const std::string path = b.Close();
    auto e = ExpectInputError([&] { AddFaceMeshes(path, dir / "out.bag", topics.colour, topics, none); });
    EXPECT_EQ(e.value(), topics.face);  // already has faces
  }
}

TEST(BagErrors, ImageSizeThatDoesNotMatchItsStep) {
  ScratchDir dir("bad");
  RawBag b(dir / "step.bag");
  sensor_msgs::Image img = ToRosImage(MakeRecording().depth[0]);
  img.data.resize(img.data.size() - 2);
  b.Put("/depth/image_raw", img);
  b.Put("/depth/camera_info", ToRosCameraInfo(MakeRecording().depth_info[0]));
  const std::string path = b.Close();
  auto e = ExpectInputError([&] { ReadRecording(path, DepthOnly()); });
  EXPECT_NE(e.field().find("data size"), std::string::npos) << e.what();
  EXPECT_EQ(e.value(), std::to_string(img.data.size()));

  RawBag b2(dir / "step2.bag");
  img = ToRosImage(MakeRecording().depth[0]);
  img.step = 4;  // smaller than width * 2
  b2.Put("/depth/image_raw", img);
  b2.Put("/depth/camera_info", ToRosCameraInfo(MakeRecording().depth_info[0]));
  const std::string path2 = b2.Close();
  auto e2 = ExpectInputError([&] { ReadRecording(path2, DepthOnly()); });
  EXPECT_NE(e2.field().find("step"), std::string::npos);
}

TEST(BagErrors, NanInAnImuMessage) {
  ScratchDir dir("bad");
  RawBag b(dir / "nan.bag");
  Recording r = MakeRecording();
  sensor_msgs::Imu imu = ToRosImu(r.imu[0]);
  imu.linear_acceleration.y = std::nan("");
  b.Put("/imu/data", imu);
  b.Put("/imu/mag", ToRosMag(r.mag[0]));
  b.Put("/imu/pressure", ToRosPressure(r.pressure[0]));
  const std::string path = b.Close();
  RecordingReadOptions o;
  o.depth = o.face = o.cues = false;
  auto e = ExpectInputError([&] { ReadRecording(path, o); });
  EXPECT_EQ(e.file(), path);
  EXPECT_NE(e.field().find("linear_acceleration.y"), std::string::npos) << e.what();
  EXPECT_EQ(e.value(), "nan");
}

TEST(BagErrors, WrongMessageTypeOnATopic) {
  ScratchDir dir("bad");
  RawBag b(dir / "type.bag");
  std_msgs::String s;
  s.data = "x";
  b.Put("/imu/data", s);
  const std::string path = b.Close();
  RecordingReadOptions o;
  o.depth = o.face = o.cues = false;
  auto e = ExpectInputError([&] { ReadRecording(path, o); });
  EXPECT_NE(std::string(e.what()).find("std_msgs/String"), std::string::npos);
}

TEST(MsgConversion, MetresAndBigEndianDepth) {
  sensor_msgs::Image img;
  img.width = 3;
  img.height = 1;
  img.encoding = "32FC1";
  img.step = 12;
  float v[3] = {1.2345f, std::nanf(""), -1.0f};
  img.data.resize(12);
  std::memcpy(img.data.data(), v, 12);
  DepthFrame f = FromRosImage(img, {"f", "/d"});
  EXPECT_EQ(f.depth_mm, (std::vector<uint16_t>{1235, 0, 0}));
  sensor_msgs::Image be;
  be.width = 1;
  be.height = 1;
  be.encoding = "16UC1";
  be.step = 2;
  be.is_bigendian = 1;
  be.data = {0x01, 0x02};
  EXPECT_EQ(FromRosImage(be, {"f", "/d"}).depth_mm[0], 0x0102);
}

TEST(MsgConversion, FaceCloudWithWrongPointCount) {
  FaceMesh m;
  m.xyz.assign(kFaceLandmarks * 3, 0.5f);
  sensor_msgs::PointCloud2 c = ToRosFaceCloud(m);
  c.width = 100;
  c.row_step = 1200;
  auto e = ExpectInputError([&] { FromRosFaceCloud(c, {"f.bag", "/face_mesh/landmarks"}); });
  EXPECT_EQ(e.value(), "100");
}

// ---------------------------------------------------------------- Python interop

TEST(PythonInterop, PythonReadsTheBagWeWrote) {
  ScratchDir dir("py");
  const std::string path = dir / "ours.bag";
  const Recording r = MakeRecording();
  WriteRecording(path, r, RecordingCompression::kLZ4);
  std::string out;
  ASSERT_EQ(testing_util::RunCommand(
                "/usr/bin/python3 " + testing_util::SourcePath("tests/python/rosbag_interop.py") + " summarize " + path,
                &out),
            0)
      << out;
  auto j = nlohmann::json::parse(out);
  ASSERT_EQ(j["/imu/data"]["count"], r.imu.size());
  for (size_t k = 0; k < r.imu.size(); ++k) {
    EXPECT_EQ(j["/imu/data"]["stamps"][k].get<int64_t>(), r.imu[k].stamp);
    auto v = j["/imu/data"]["values"][k];
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(v[c].get<double>(), r.imu[k].accel[c]);
      EXPECT_EQ(v[3 + c].get<double>(), r.imu[k].gyro[c]);
    }
    EXPECT_EQ(j["/imu/mag"]["values"][k][1].get<double>(), r.mag[k].field_t[1]);
    EXPECT_EQ(j["/imu/pressure"]["values"][k][0].get<double>(), r.pressure[k].pascal);
  }
  ASSERT_EQ(j["/depth/image_raw"]["count"], r.depth.size());
  for (size_t k = 0; k < r.depth.size(); ++k) {
    EXPECT_EQ(j["/depth/image_raw"]["stamps"][k].get<int64_t>(), r.depth[k].stamp);
    auto v = j["/depth/image_raw"]["values"][k];
    EXPECT_EQ(v[0], "16UC1");
    uint64_t sum = 0;
    for (uint16_t d : r.depth[k].depth_mm) sum += d;
    EXPECT_EQ(v[3].get<uint64_t>(), sum);
    EXPECT_EQ(v[4].get<int>(), r.depth[k].depth_mm.front());
    EXPECT_EQ(v[5].get<int>(), r.depth[k].depth_mm.back());
    auto fv = j["/face_mesh/landmarks"]["values"][k];
    EXPECT_EQ(fv[0].get<size_t>(), r.face[k].xyz.size() / 3);
    if (r.face[k].detected()) EXPECT_EQ(fv[3].get<float>(), r.face[k].xyz.back());
  }
  EXPECT_EQ(j["/experiment/cue"]["count"], 1);
  EXPECT_EQ(j["/depth/camera_info"]["values"][0][2].get<double>(), 3.1);
}

TEST(PythonInterop, WeReadTheBagPythonWrote) {
  ScratchDir dir("py");
  const std::string path = dir / "python.bag";
  std::string out;
  ASSERT_EQ(
      testing_util::RunCommand(
          "/usr/bin/python3 " + testing_util::SourcePath("tests/python/rosbag_interop.py") + " write " + path, &out),
      0)
      << out;
  Recording r = ReadRecording(path);
  ASSERT_EQ(r.imu.size(), 7u);
  for (int k = 0; k < 7; ++k) {
    EXPECT_EQ(r.imu[k].stamp, kT0 + k * 10'000'000 + 123);
    EXPECT_EQ(r.imu[k].accel[0], k * 0.5);
    EXPECT_EQ(r.imu[k].accel[1], -k * 0.25);
    EXPECT_EQ(r.imu[k].accel[2], 9.80665);
    EXPECT_EQ(r.imu[k].gyro[2], -k * 0.03);
    EXPECT_EQ(r.mag[k].stamp, kT0 + k * 10'000'000 + 124);
    EXPECT_EQ(r.mag[k].field_t[0], 30e-6 + k * 1e-7);
    EXPECT_EQ(r.pressure[k].pascal, 97000.0 + k * 0.5);
  }
  ASSERT_EQ(r.depth.size(), 3u);
  for (int k = 0; k < 2; ++k) {
    for (int i = 0; i < 20; ++i) EXPECT_EQ(r.depth[k].depth_mm[i], i * 10 + k);
  }
  for (int i = 0; i < 20; ++i) EXPECT_EQ(r.depth[2].depth_mm[i], std::lround((0.5f + i * 0.001f) * 1000.0));
  EXPECT_EQ(r.depth_info[0].fy, 101.0);
  ASSERT_EQ(r.face.size(), 3u);
  EXPECT_FALSE(r.face[1].detected());
  ASSERT_TRUE(r.face[2].detected());
  EXPECT_FLOAT_EQ(r.face[2].xyz[10], 10 * 0.001f + 2);
  ASSERT_EQ(r.cues.size(), 1u);
  EXPECT_EQ(r.cues[0].target, Region::CR);
  EXPECT_EQ(r.cues[0].participant, 2);
  EXPECT_EQ(r.cues[0].cue_time, kT0 + 3 * kNsPerSecond);
}

// ---------------------------------------------------------------- annotations

TEST(Annotations, RoundTripExactNanoseconds) {
  ScratchDir dir("ann");
  std::vector<Annotation> rows(2);
  rows[0] = {"p01_s1.bag", 1, 1, 1, Region::TL, kT0 + 3 * kNsPerSecond, kT0 + 3'412'345'678LL, kT0 + 4'987'654'321LL};
  rows[1] = {"p01_s1.bag", 1, 1, 2, Region::BR, kT0 + 9 * kNsPerSecond, kT0 + 9'400'000'001LL, kT0 + 10'800'000'000LL};
  WriteAnnotations(dir / "a.csv", rows);
  auto back = ReadAnnotations(dir / "a.csv");
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[0].onset, rows[0].onset);
  EXPECT_EQ(back[1].end, rows[1].end);
  EXPECT_EQ(back[1].target, Region::BR);
  EXPECT_NEAR(back[0].DurationSeconds(), 1.575308643, 1e-12);
}

TEST(Annotations, NanosecondColumnsAndErrors) {
  ScratchDir dir("ann");
  std::ofstream(dir / "ns.csv") << "bag,participant,set,trial,target,cue_ns,onset_ns,end_ns\nb.bag,1,1,1,C,10,20,30\n";
  auto rows = ReadAnnotations(dir / "ns.csv");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0].onset, 20);
  std::ofstream(dir / "bad.csv") << "bag,participant,set,trial,target,cue_s,onset_s,end_s\nb.bag,1,1,1,XX,1,2,3\n";
  auto e = ExpectInputError([&] { ReadAnnotations(dir / "bad.csv"); });
  EXPECT_EQ(e.field(), "line 2 column target");
  EXPECT_EQ(e.value(), "XX");
  std::ofstream(dir / "bad2.csv") << "bag,participant,set,trial,target,cue_s,onset_s,end_s\nb.bag,1,1,1,C,1,2.5x,3\n";
  auto e2 = ExpectInputError([&] { ReadAnnotations(dir / "bad2.csv"); });
  EXPECT_EQ(e2.value(), "2.5x");
  std::ofstream(dir / "bad3.csv") << "bag,participant,set,trial,target,cue_s,onset_s\n";
  auto e3 = ExpectInputError([&] { ReadAnnotations(dir / "bad3.csv"); });
  EXPECT_NE(std::string(e3.what()).find("end_s"), std::string::npos);
}

// A session's annotation file names its recordings in one format's words; the other format's
// recording of the same session is found: `p01_s1.bag` <-> `ros2 bag record -o p01_s1`.
TEST(Annotations, SessionRecordingPathFindsEitherFormatsName) {
  ScratchDir dir("session_names");
  const std::string d = dir.path().string();
  std::filesystem::create_directories(dir / "p01_s1");  // rosbag2's folder
  std::ofstream(dir / "p02_s1.bag") << "#ROSBAG V2.0\n";
  std::ofstream(dir / "p03_s1.mcap") << "x";
  EXPECT_EQ(SessionRecordingPath(d, "p01_s1"), dir / "p01_s1");
  EXPECT_EQ(SessionRecordingPath(d, "p01_s1.bag"), dir / "p01_s1");
  EXPECT_EQ(SessionRecordingPath(d, "p02_s1"), dir / "p02_s1.bag");
  EXPECT_EQ(SessionRecordingPath(d, "p02_s1.bag"), dir / "p02_s1.bag");
  EXPECT_EQ(SessionRecordingPath(d, "p03_s1.bag"), dir / "p03_s1.mcap");
  auto e = ExpectInputError([&] { SessionRecordingPath(d, "p04_s1.bag"); });
  EXPECT_EQ(e.file(), dir / "p04_s1.bag");
  EXPECT_EQ(e.value(), "missing");
  EXPECT_NE(std::string(e.what()).find("p04_s1.mcap"), std::string::npos) << e.what();
}

}  // namespace
}  // namespace reachcast
