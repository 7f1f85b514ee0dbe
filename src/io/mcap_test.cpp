// MCAP, CDR and rosbag2 recordings: our reader and writer against each other, against the
// format's rules (known bytes, CRCs, truncation and corruption), against ROS 1 bags (the same
// samples, lossless conversion both ways) and against Foxglove's own readers and writers
// (tests/mcap_oracle, Node.js).
#include <gtest/gtest.h>
#include <rosbag/bag.h>
#include <rosbag/view.h>
#include <sensor_msgs/Temperature.h>
#include <yaml-cpp/yaml.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "cdr.h"
#include "reachcast/io/msg_conversion.h"
#include "reachcast/core/error.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/mcap.h"
#include "recording_test_data.h"
#include "test_util.h"

namespace reachcast {
namespace {

namespace fs = std::filesystem;
using testing_util::ScratchDir;

std::vector<uint8_t> Payload(int k, size_t n) {
  std::vector<uint8_t> p(n);
  for (size_t i = 0; i < n; ++i) p[i] = static_cast<uint8_t>(k * 31 + i * 7);
  return p;
}

using testing_util::ExpectInputError;

void WriteBytes(const std::string& path, const std::string& bytes) { std::ofstream(path, std::ios::binary) << bytes; }

// ---------------------------------------------------------------- MCAP records

TEST(Mcap, RoundTripInEveryCompression) {
  ScratchDir dir("mcap");
  for (McapCompression comp : {McapCompression::kNone, McapCompression::kLZ4, McapCompression::kZstd}) {
    const std::string path = dir / ("f_" + McapCompressionName(comp) + ".mcap");
    McapWriterOptions o;
    o.compression = comp;
    o.chunk_size = 4000;  // many chunks
    {
      McapWriter w(path, o);
      const uint16_t s = w.AddSchema("test_msgs/msg/Blob", "ros2msg", "uint8[] data\n");
      const uint16_t a = w.AddChannel(s, "/a", "cdr", {{"offered_qos_profiles", ""}});
      const uint16_t b = w.AddChannel(s, "/b", "cdr", {});
      for (int k = 0; k < 200; ++k) {
        const auto p = Payload(k, 10 + static_cast<size_t>(k) * 5);
        w.Write(k % 3 == 0 ? b : a, 1000 + static_cast<uint64_t>(k) * 10, 7, p.data(), p.size());
      }
      EXPECT_FALSE(fs::exists(path));  // only PATH.partial until closed
      w.Close();
    }
    EXPECT_FALSE(fs::exists(path + ".partial"));
    McapReader r(path);
    EXPECT_EQ(r.profile(), "ros2");
    ASSERT_EQ(r.channels().size(), 2u);
    EXPECT_EQ(r.schemas().at(1).name, "test_msgs/msg/Blob");
    EXPECT_EQ(r.channels().at(0).metadata.at("offered_qos_profiles"), "");
    const McapStatistics& st = r.statistics();
    EXPECT_EQ(st.message_count, 200u);
    EXPECT_GT(st.chunk_count, 10u);
    EXPECT_EQ(st.message_start_time, 1000u);
    EXPECT_EQ(st.message_end_time, 1000u + 199 * 10);
    int k = 0;
    r.ReadMessages({}, {}, [&](const McapMessageView& m) {
      const auto p = Payload(k, 10 + static_cast<size_t>(k) * 5);
      EXPECT_EQ(m.log_time, 1000u + static_cast<uint64_t>(k) * 10);
      EXPECT_EQ(m.publish_time, 7u);
      EXPECT_EQ(m.channel_id, k % 3 == 0 ? 1 : 0);
      EXPECT_EQ(std::vector<uint8_t>(m.data, m.data + m.size), p);
      ++k;
    });
    EXPECT_EQ(k, 200);
    // A channel and a time range (inclusive): only the chunks that can hold them are read.
    std::vector<uint64_t> got;
    r.ReadMessages({1}, {{1300, 1600}}, [&](const McapMessageView& m) { got.push_back(m.log_time); });
    std::vector<uint64_t> want;
    for (int i = 30; i <= 60; ++i) {
      if (i % 3 == 0) want.push_back(1000u + static_cast<uint64_t>(i) * 10);
    }
    EXPECT_EQ(got, want);
    // Log times from the message indexes alone.
    std::vector<uint64_t> all_b;
    for (int i = 0; i < 200; i += 3) all_b.push_back(1000u + static_cast<uint64_t>(i) * 10);
    EXPECT_EQ(r.LogTimes(1), all_b);
  }
}

TEST(Mcap, MessagesComeOutInLogTimeOrderAcrossOverlappingChunks) {
  ScratchDir dir("mcap");
  const std::string path = dir / "o.mcap";
  McapWriterOptions o;
  o.chunk_size = 300;
  {
    McapWriter w(path, o);
    const uint16_t c = w.AddChannel(0, "/x", "cdr", {});
    // Late arrivals: each block of messages reaches back before the previous chunk's end.
    for (int k = 0; k < 60; ++k) {
      const uint64_t t = 100 + static_cast<uint64_t>(k) * 10 - (k % 4 == 3 ? 35 : 0);
      const auto p = Payload(k, 40);
      w.Write(c, t, t, p.data(), p.size());
    }
    w.Close();
  }
  McapReader r(path);
  std::vector<uint64_t> times;
  r.ReadMessages({}, {}, [&](const McapMessageView& m) { times.push_back(m.log_time); });
  ASSERT_EQ(times.size(), 60u);
  EXPECT_TRUE(std::is_sorted(times.begin(), times.end()));
}

TEST(Mcap, AFileWithoutSummaryIsIndexedByAScan) {
  ScratchDir dir("mcap");
  const std::string path = dir / "s.mcap";
  McapWriterOptions o;
  o.chunk_size = 500;
  {
    McapWriter w(path, o);
    const uint16_t s = w.AddSchema("std_msgs/msg/String", "ros2msg", "string data\n");
    const uint16_t c = w.AddChannel(s, "/s", "cdr", {});
    for (int k = 0; k < 50; ++k) {
      const auto p = Payload(k, 33);
      w.Write(c, 10 + static_cast<uint64_t>(k), 0, p.data(), p.size());
    }
    w.Close();
  }
  // The footer says "no summary" (offsets and CRC 0): schemas, channels and chunks must be
  // found in the data section, inside the chunks.
  std::string bytes = testing_util::ReadFileBytes(path);
  const size_t footer = bytes.size() - 8 - 29;
  std::memset(&bytes[footer + 9], 0, 20);
  WriteBytes(path, bytes);
  McapReader r(path);
  EXPECT_EQ(r.channels().at(0).topic, "/s");
  EXPECT_EQ(r.schemas().at(1).name, "std_msgs/msg/String");
  EXPECT_EQ(r.statistics().message_count, 50u);
  int n = 0;
  r.ReadMessages({}, {}, [&](const McapMessageView& m) {
    EXPECT_EQ(m.log_time, 10u + static_cast<uint64_t>(n));
    ++n;
  });
  EXPECT_EQ(n, 50);
}

TEST(Mcap, TruncatedAndCorruptFilesNameTheFileAndTheRecord) {
  ScratchDir dir("mcap");
  const std::string good = dir / "g.mcap";
  {
    McapWriter w(good, McapWriterOptions{});
    const uint16_t c = w.AddChannel(0, "/x", "cdr", {});
    for (int k = 0; k < 20; ++k) {
      const auto p = Payload(k, 100);
      w.Write(c, static_cast<uint64_t>(k), 0, p.data(), p.size());
    }
    w.Close();
  }
  const std::string bytes = testing_util::ReadFileBytes(good);
  auto read_all = [](const std::string& p) {
    McapReader r(p);
    r.ReadMessages({}, {}, [](const McapMessageView&) {});
  };
  // Truncated: no footer.
  const std::string cut = dir / "cut.mcap";
  WriteBytes(cut, bytes.substr(0, bytes.size() / 2));
  InputError e = ExpectInputError([&] { read_all(cut); });
  EXPECT_EQ(e.file(), cut);
  EXPECT_EQ(e.field(), "footer");
  EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  // Not MCAP.
  const std::string junk = dir / "junk.mcap";
  WriteBytes(junk, std::string(200, 'x'));
  e = ExpectInputError([&] { read_all(junk); });
  EXPECT_EQ(e.field(), "magic");
  // A flipped byte inside the (zstd) chunk: decompression or the chunk's CRC catches it.
  std::string flipped = bytes;
  flipped[120] = static_cast<char>(flipped[120] ^ 0x5a);  // inside the compressed records
  const std::string bad = dir / "bad.mcap";
  WriteBytes(bad, flipped);
  e = ExpectInputError([&] { read_all(bad); });
  EXPECT_NE(e.field().find("chunk"), std::string::npos) << e.what();
  // A flipped byte in the summary: its CRC.
  std::string summary = bytes;
  const size_t at = summary.size() - 8 - 29 - 20;
  summary[at] = static_cast<char>(summary[at] ^ 0x01);
  WriteBytes(bad, summary);
  e = ExpectInputError([&] { read_all(bad); });
  EXPECT_NE(e.field().find("summary_crc"), std::string::npos) << e.what();
}

// `reachcast check`: every record read, where opening the file (its footer and summary) finds
// nothing wrong; the first bad record is named by its byte offset.
TEST(Mcap, CheckReadsEveryRecordAndNamesTheFirstBadOne) {
  ScratchDir dir("mcap_check");
  const std::string good = dir / "g.mcap";
  {
    McapWriter w(good, McapWriterOptions{});
    const uint16_t schema = w.AddSchema("std_msgs/msg/String", "ros2msg", "string data\n");
    const uint16_t c = w.AddChannel(schema, "/x", "cdr", {});
    for (int k = 0; k < 20; ++k) {
      const auto p = Payload(k, 100);
      w.Write(c, static_cast<uint64_t>(k), 0, p.data(), p.size());
    }
    w.Close();
  }
  const McapReader::Check c = McapReader(good).CheckEveryRecord();
  EXPECT_EQ(c.messages, 20u);
  EXPECT_GE(c.chunks, 1u);
  EXPECT_GT(c.records, c.messages);
  EXPECT_TRUE(c.data_crc);
  const std::string bytes = testing_util::ReadFileBytes(good);
  std::string flipped = bytes;
  flipped[120] = static_cast<char>(flipped[120] ^ 0x5a);  // inside the first chunk's records
  const std::string bad = dir / "bad.mcap";
  WriteBytes(bad, flipped);
  EXPECT_NO_THROW(McapReader{bad});  // its footer and summary are sound
  const InputError e = ExpectInputError([&] { CheckRecording(bad); });
  EXPECT_EQ(e.file(), bad);
  EXPECT_NE(e.field().find("chunk record (opcode 0x6) at byte "), std::string::npos) << e.what();

  // A rosbag2 folder: each file; a ROS 1 bag: every message read whole.
  const Recording r = testing_util::MakeTestRecording();
  testing_util::WriteTestRecording(dir / "rec", r, RecordingFormat::kMcap, RecordingCompression::kZstd);
  testing_util::WriteTestRecording(dir / "rec.bag", r, RecordingFormat::kRos1, RecordingCompression::kLZ4);
  const RecordingCheck a = CheckRecording(dir / "rec");
  const RecordingCheck b = CheckRecording(dir / "rec.bag");
  EXPECT_EQ(a.files, 1u);
  EXPECT_EQ(a.data_crcs, 1u);
  EXPECT_GT(a.messages, 0u);
  EXPECT_EQ(a.messages, b.messages);
  EXPECT_NE(a.Report().find("sound (MCAP)"), std::string::npos) << a.Report();
  const std::string bag = testing_util::ReadFileBytes(dir / "rec.bag");
  WriteBytes(dir / "cut.bag", bag.substr(0, bag.size() * 2 / 3));
  const InputError f = ExpectInputError([&] { CheckRecording(dir / "cut.bag"); });
  EXPECT_NE(std::string(f.what()).find("at byte "), std::string::npos) << f.what();
}

// Random mutations of a valid recording (truncation, flipped bytes, 4-byte fields set to 0
// or 0xFFFFFFFF) through every reading entry point: an InputError or a clean read, never a
// crash, another exception, or an allocation the file cannot need.
TEST(Mcap, MutatedFilesGiveInputErrorsNotCrashes) {
  ScratchDir dir("mcap");
  const std::string folder = dir / "rec";
  testing_util::WriteTestRecording(folder, testing_util::MakeTestRecording(), RecordingFormat::kMcap,
                                   RecordingCompression::kLZ4);
  const std::string file = Rosbag2Files(folder).front();
  const std::string bytes = testing_util::ReadFileBytes(file);
  std::mt19937 rng(7);
  int errors = 0, clean = 0;
  for (int i = 0; i < 300; ++i) {
    std::string m = bytes;
    const int kind = i % 3;
    if (kind == 0) {
      m.resize(std::uniform_int_distribution<size_t>(0, m.size() - 1)(rng));
    } else if (kind == 1) {
      for (int j = 0; j < 4; ++j) {
        const size_t at = std::uniform_int_distribution<size_t>(0, m.size() - 1)(rng);
        m[at] = static_cast<char>(m[at] ^ (1 << (rng() % 8)));
      }
    } else {
      const size_t at = std::uniform_int_distribution<size_t>(0, m.size() - 4)(rng);
      std::memset(&m[at], rng() % 2 ? 0xff : 0x00, 4);
    }
    const std::string p = dir / "m.mcap";
    WriteBytes(p, m);
    try {
      ReadRecording(p);
      SummarizeRecording(p);
      CheckRecording(p);
      ++clean;
    } catch (const InputError&) {
      ++errors;
    } catch (const std::exception& ex) {
      ADD_FAILURE() << "mutation " << i << ": " << typeid(ex).name() << ": " << ex.what();
    }
  }
  EXPECT_GT(errors, 100);
  std::printf("300 mutations: %d InputErrors, %d read cleanly\n", errors, clean);
}

// ---------------------------------------------------------------- CDR

TEST(Cdr, KnownBytesAndAlignment) {
  std_msgs::String s;
  s.data = "hi";
  EXPECT_EQ(cdr::Encode(s), (std::vector<uint8_t>{0, 1, 0, 0, 3, 0, 0, 0, 'h', 'i', 0}));
  // Header (sec 1, nanosec 2, frame_id ""), then float64s aligned to 8 from the end of the
  // 4-byte encapsulation header: 13 bytes of header fields, 3 of padding.
  sensor_msgs::FluidPressure p;
  p.header.stamp.sec = 1;
  p.header.stamp.nsec = 2;
  p.fluid_pressure = 1.5;
  p.variance = 0;
  const std::vector<uint8_t> b = cdr::Encode(p);
  ASSERT_EQ(b.size(), 4u + 16 + 16);
  EXPECT_EQ(std::vector<uint8_t>(b.begin(), b.begin() + 17),
            (std::vector<uint8_t>{0, 1, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 1, 0, 0, 0, 0}));
  double v;
  std::memcpy(&v, &b[20], 8);
  EXPECT_EQ(v, 1.5);
}

TEST(Cdr, EveryStudyTypeRoundTripsAndBigEndianDecodes) {
  const Recording r = testing_util::MakeTestRecording();
  const sensor_msgs::Image img = ToRosImage(r.depth[0]);
  EXPECT_EQ(cdr::Decode<sensor_msgs::Image>(cdr::Encode(img).data(), cdr::Encode(img).size(), "f", "w"), img);
  const sensor_msgs::CameraInfo info = ToRosCameraInfo(r.depth_info[0]);
  const auto ib = cdr::Encode(info);
  EXPECT_EQ(cdr::Decode<sensor_msgs::CameraInfo>(ib.data(), ib.size(), "f", "w"), info);
  const sensor_msgs::Imu imu = ToRosImu(r.imu[3]);
  const auto mb = cdr::Encode(imu);
  EXPECT_EQ(cdr::Decode<sensor_msgs::Imu>(mb.data(), mb.size(), "f", "w"), imu);
  const sensor_msgs::PointCloud2 cloud = ToRosFaceCloud(r.face[0]);
  const auto cb = cdr::Encode(cloud);
  EXPECT_EQ(cdr::Decode<sensor_msgs::PointCloud2>(cb.data(), cb.size(), "f", "w"), cloud);
  sensor_msgs::CompressedImage ci;
  ci.format = "png";
  ci.data = {1, 2, 3};
  const auto zb = cdr::Encode(ci);
  EXPECT_EQ(cdr::Decode<sensor_msgs::CompressedImage>(zb.data(), zb.size(), "f", "w"), ci);
  // Big-endian CDR (0x0000): a MagneticField by hand.
  std::vector<uint8_t> be = {0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 6, 0, 0, 0, 1, 0, 0, 0, 0};  // sec 5, nsec 6, ""
  auto put_be = [&](double d) {
    uint8_t raw[8];
    std::memcpy(raw, &d, 8);
    for (int i = 7; i >= 0; --i) be.push_back(raw[i]);
  };
  for (int i = 0; i < 3 + 9; ++i) put_be(i == 1 ? -2.5e-5 : 0.0);
  const auto mag = cdr::Decode<sensor_msgs::MagneticField>(be.data(), be.size(), "f", "w");
  EXPECT_EQ(mag.header.stamp.sec, 5u);
  EXPECT_EQ(mag.header.stamp.nsec, 6u);
  EXPECT_EQ(mag.magnetic_field.y, -2.5e-5);
}

// The live node's outputs: the same struct back from ROS 2's CDR (whose Marker has texture and
// mesh-file fields ROS 1's lacks: written empty, skipped on reading) and from ROS 1's
// serialisation. The ROS 2 interop test (ros2_test) checks the CDR against Cyclone DDS.
TEST(Cdr, TheNodesOutputsRoundTripInBothWireFormats) {
  visualization_msgs::MarkerArray a;
  for (int k = 0; k < 2; ++k) {
    visualization_msgs::Marker m;
    m.header.frame_id = "shelf";
    m.header.stamp.sec = 7;
    m.ns = "cells";
    m.id = k;
    m.type = visualization_msgs::Marker::TEXT_VIEW_FACING;
    m.pose.position.y = 0.35 * k;
    m.pose.orientation.w = 1;
    m.scale.z = 0.06;
    m.color.r = 0.5f;
    m.color.a = 1;
    m.lifetime.nsec = 5;
    m.points.resize(static_cast<size_t>(k));
    m.text = "TL 40%";
    a.markers.push_back(m);
  }
  const auto b = cdr::Encode(a);
  EXPECT_EQ(cdr::Decode<visualization_msgs::MarkerArray>(b.data(), b.size(), "f", "w"), a);
  std::vector<uint8_t> r1(ros::serialization::serializationLength(a));
  ros::serialization::OStream os(r1.data(), static_cast<uint32_t>(r1.size()));
  ros::serialization::serialize(os, a);
  EXPECT_EQ(cdr::DecodeRos1<visualization_msgs::MarkerArray>(r1.data(), r1.size(), "f", "w"), a);
  diagnostic_msgs::DiagnosticArray d;
  d.status.resize(1);
  d.status[0].level = diagnostic_msgs::DiagnosticStatus::WARN;
  d.status[0].name = "reachcast: predictor";
  d.status[0].values.resize(2);
  d.status[0].values[1].key = "decisions";
  d.status[0].values[1].value = "3";
  const auto db = cdr::Encode(d);
  EXPECT_EQ(cdr::Decode<diagnostic_msgs::DiagnosticArray>(db.data(), db.size(), "f", "w"), d);
  std_msgs::Float32MultiArray p;
  p.layout.dim.resize(1);
  p.layout.dim[0].label = "TL,TC";
  p.layout.dim[0].size = p.layout.dim[0].stride = 2;
  p.data = {0.25f, 0.75f};
  const auto pb = cdr::Encode(p);
  EXPECT_EQ(cdr::Decode<std_msgs::Float32MultiArray>(pb.data(), pb.size(), "f", "w"), p);
  EXPECT_EQ(cdr::Ros1Name("visualization_msgs/msg/MarkerArray"), "visualization_msgs/MarkerArray");
}

TEST(Cdr, ShortOrLyingPayloadsNameTheField) {
  const sensor_msgs::Image img = ToRosImage(testing_util::MakeTestRecording().depth[0]);
  std::vector<uint8_t> b = cdr::Encode(img);
  b.resize(b.size() - 5);
  InputError e = ExpectInputError([&] { cdr::Decode<sensor_msgs::Image>(b.data(), b.size(), "x.mcap", "/depth @ 1"); });
  EXPECT_EQ(e.file(), "x.mcap");
  EXPECT_EQ(e.field(), "/depth @ 1 data");
  // A sequence count larger than the payload: refused before anything is allocated.
  std::vector<uint8_t> lie = {0, 1, 0, 0, 0xff, 0xff, 0xff, 0x7f};
  e = ExpectInputError([&] { cdr::Decode<std_msgs::String>(lie.data(), lie.size(), "x.mcap", "/cue @ 1"); });
  EXPECT_EQ(e.field(), "/cue @ 1 data");
  std::vector<uint8_t> pl = {0, 2, 0, 0, 1, 0, 0, 0, 0};
  e = ExpectInputError([&] { cdr::Decode<std_msgs::String>(pl.data(), pl.size(), "x.mcap", "/cue @ 1"); });
  EXPECT_EQ(e.field(), "/cue @ 1 encapsulation");
}

// ---------------------------------------------------------------- rosbag2 recordings

TEST(Rosbag2, RecordingsReadAsTheSameSamplesAsBags) {
  ScratchDir dir("r2");
  const Recording r = testing_util::MakeTestRecording();
  testing_util::WriteTestRecording(dir / "r.bag", r, RecordingFormat::kRos1, RecordingCompression::kLZ4);
  const Recording from_bag = ReadRecording(dir / "r.bag");
  for (RecordingCompression comp :
       {RecordingCompression::kLZ4, RecordingCompression::kZstd, RecordingCompression::kNone}) {
    const std::string folder = dir / ("r_" + RecordingCompressionToString(comp));
    testing_util::WriteTestRecording(folder, r, RecordingFormat::kMcap, comp);
    EXPECT_FALSE(fs::exists(folder + ".partial"));
    EXPECT_EQ(DetectRecordingFormat(folder), RecordingFormat::kMcap);
    testing_util::ExpectSameRecording(r, ReadRecording(folder));
    testing_util::ExpectSameRecording(from_bag, ReadRecording(folder));
  }
  // A bare .mcap file, and the file inside the folder, read the same.
  testing_util::WriteTestRecording(dir / "bare.mcap", r, RecordingFormat::kMcap, RecordingCompression::kLZ4);
  EXPECT_EQ(DetectRecordingFormat(dir / "bare.mcap"), RecordingFormat::kMcap);
  testing_util::ExpectSameRecording(r, ReadRecording(dir / "bare.mcap"));
  testing_util::ExpectSameRecording(r, ReadRecording(dir / "r_lz4/r_lz4_0.mcap"));
  EXPECT_EQ(DetectRecordingFormat(dir / "r.bag"), RecordingFormat::kRos1);
  // Time ranges select the same messages as in the bag.
  RecordingReadOptions o;
  o.depth = o.face = false;
  o.begin = testing_util::kTestT0 + 20'000'000;
  o.end = testing_util::kTestT0 + 50'000'017;
  EXPECT_EQ(ReadRecording(dir / "r_lz4", o).imu.size(), ReadRecording(dir / "r.bag", o).imu.size());
  EXPECT_EQ(ReadRecording(dir / "r_lz4", o).imu.size(), 4u);
  EXPECT_EQ(RecordingTimeRange(dir / "r_lz4"), RecordingTimeRange(dir / "r.bag"));
  // The summary names ROS 2 types, with the bag's counts.
  const RecordingSummary s2 = SummarizeRecording(dir / "r_lz4"), s1 = SummarizeRecording(dir / "r.bag");
  ASSERT_EQ(s2.topics.size(), s1.topics.size());
  for (size_t i = 0; i < s1.topics.size(); ++i) {
    EXPECT_EQ(s2.topics[i].topic, s1.topics[i].topic);
    EXPECT_EQ(s2.topics[i].type, cdr::Ros2Name(s1.topics[i].type));
    EXPECT_EQ(s2.topics[i].count, s1.topics[i].count);
    EXPECT_NEAR(s2.topics[i].median_interval_s, s1.topics[i].median_interval_s, 1e-9);
  }
}

TEST(Rosbag2, MetadataYamlIsWhatRosbag2Writes) {
  ScratchDir dir("r2");
  const Recording r = testing_util::MakeTestRecording();
  testing_util::WriteTestRecording(dir / "p01_s1", r, RecordingFormat::kMcap, RecordingCompression::kZstd);
  const YAML::Node info = YAML::LoadFile(dir / "p01_s1/metadata.yaml")["rosbag2_bagfile_information"];
  ASSERT_TRUE(info.IsMap());
  EXPECT_EQ(info["version"].as<int>(), 5);
  EXPECT_EQ(info["storage_identifier"].as<std::string>(), "mcap");
  EXPECT_EQ(info["relative_file_paths"][0].as<std::string>(), "p01_s1_0.mcap");
  EXPECT_EQ(info["files"][0]["path"].as<std::string>(), "p01_s1_0.mcap");
  const uint64_t total = r.depth.size() * 3 + r.imu.size() * 3 + r.cues.size();
  EXPECT_EQ(info["message_count"].as<uint64_t>(), total);
  EXPECT_EQ(info["files"][0]["message_count"].as<uint64_t>(), total);
  const RecordingSummary s = SummarizeRecording(dir / "p01_s1");
  EXPECT_EQ(info["starting_time"]["nanoseconds_since_epoch"].as<uint64_t>(), static_cast<uint64_t>(s.begin));
  EXPECT_EQ(info["duration"]["nanoseconds"].as<uint64_t>(), static_cast<uint64_t>(s.end - s.begin));
  EXPECT_EQ(info["compression_format"].as<std::string>(), "");
  std::map<std::string, std::string> types;
  for (const YAML::Node& t : info["topics_with_message_count"]) {
    const YAML::Node m = t["topic_metadata"];
    types[m["name"].as<std::string>()] = m["type"].as<std::string>();
    EXPECT_EQ(m["serialization_format"].as<std::string>(), "cdr");
    // offered_qos_profiles is itself YAML: a list of profiles.
    EXPECT_TRUE(YAML::Load(m["offered_qos_profiles"].as<std::string>()).IsSequence());
  }
  EXPECT_EQ(types.at("/imu/data"), "sensor_msgs/msg/Imu");
  EXPECT_EQ(types.at("/face_mesh/landmarks"), "sensor_msgs/msg/PointCloud2");
  EXPECT_EQ(types.at("/experiment/cue"), "std_msgs/msg/String");
  // A rewritten recording replaces the old one whole.
  testing_util::WriteTestRecording(dir / "p01_s1", r, RecordingFormat::kMcap, RecordingCompression::kLZ4);
  EXPECT_FALSE(fs::exists(dir / "p01_s1.old"));
  testing_util::ExpectSameRecording(r, ReadRecording(dir / "p01_s1"));
}

TEST(Rosbag2, ConvertBothWaysIsLossless) {
  ScratchDir dir("r2");
  const Recording r = testing_util::MakeTestRecording();
  testing_util::WriteTestRecording(dir / "a.bag", r, RecordingFormat::kRos1, RecordingCompression::kLZ4);
  ConvertOptions to_mcap;
  to_mcap.to = RecordingFormat::kMcap;
  const ConvertSummary s1 = ConvertRecording(dir / "a.bag", dir / "a", to_mcap);
  EXPECT_EQ(s1.from, RecordingFormat::kRos1);
  ConvertOptions to_ros1;
  to_ros1.to = RecordingFormat::kRos1;
  const ConvertSummary s2 = ConvertRecording(dir / "a", dir / "b.bag", to_ros1);
  EXPECT_EQ(s1.messages, s2.messages);
  EXPECT_EQ(s1.messages, r.depth.size() * 3 + r.imu.size() * 3 + r.cues.size());
  testing_util::ExpectSameRecording(r, ReadRecording(dir / "a"));
  // Message by message, the ROS 1 bag that comes back equals the original: topics, record
  // times, every field (header.seq is 0 in both). rosbag orders messages of equal time by
  // connection, so both sides are compared in (time, topic) order.
  rosbag::Bag a, b;
  a.open(dir / "a.bag", rosbag::bagmode::Read);
  b.open(dir / "b.bag", rosbag::bagmode::Read);
  rosbag::View view_a(a), view_b(b);
  const std::vector<rosbag::MessageInstance> va(view_a.begin(), view_a.end()), vb(view_b.begin(), view_b.end());
  auto order = [](const std::vector<rosbag::MessageInstance>& v) {
    std::vector<size_t> idx(v.size());
    for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
    std::stable_sort(idx.begin(), idx.end(), [&](size_t x, size_t y) {
      return v[x].getTime() != v[y].getTime() ? v[x].getTime() < v[y].getTime() : v[x].getTopic() < v[y].getTopic();
    });
    return idx;
  };
  const std::vector<size_t> oa = order(va), ob = order(vb);
  ASSERT_EQ(va.size(), vb.size());
  for (size_t i = 0; i < va.size(); ++i) {
    const rosbag::MessageInstance &ma = va[oa[i]], &mb = vb[ob[i]];
    ASSERT_EQ(ma.getTopic(), mb.getTopic());
    EXPECT_EQ(ma.getTime(), mb.getTime());
    EXPECT_EQ(ma.getDataType(), mb.getDataType());
    EXPECT_EQ(ma.getMD5Sum(), mb.getMD5Sum());
    EXPECT_EQ(ma.size(), mb.size());
    const bool known = cdr::WithType(ma.getDataType(), [&](auto tag) {
      using M = decltype(tag);
      EXPECT_EQ(*ma.instantiate<M>(), *mb.instantiate<M>()) << ma.getTopic();
    });
    EXPECT_TRUE(known);
  }
  // MCAP -> ROS 1 -> MCAP gives the same CDR payloads, byte for byte (as sets: messages of
  // equal time come back in rosbag's connection order).
  ConvertRecording(dir / "b.bag", dir / "c", to_mcap);
  McapReader ra(Rosbag2Files(dir / "a").front()), rc(Rosbag2Files(dir / "c").front());
  std::vector<std::vector<uint8_t>> pa, pc;
  ra.ReadMessages({}, {}, [&](const McapMessageView& m) { pa.emplace_back(m.data, m.data + m.size); });
  rc.ReadMessages({}, {}, [&](const McapMessageView& m) { pc.emplace_back(m.data, m.data + m.size); });
  std::sort(pa.begin(), pa.end());
  std::sort(pc.begin(), pc.end());
  EXPECT_EQ(pa.size(), pc.size());
  EXPECT_TRUE(pa == pc);
  // Converting to the format it already has, or onto itself, is refused.
  EXPECT_EQ(ExpectInputError([&] { ConvertRecording(dir / "a.bag", dir / "z.bag", to_ros1); }).field(), "format");
}

TEST(Rosbag2, UnknownTypesAreNamedOrSkipped) {
  ScratchDir dir("r2");
  {
    rosbag::Bag b;
    b.open(dir / "u.bag", rosbag::bagmode::Write);
    sensor_msgs::Temperature t;
    t.temperature = 21;
    ros::Time when(1700000000, 0);
    b.write("/temp", when, t);
    std_msgs::String s;
    s.data = "x";
    b.write("/note", when, s);
    b.close();
  }
  ConvertOptions o;
  InputError e = ExpectInputError([&] { ConvertRecording(dir / "u.bag", dir / "u", o); });
  EXPECT_EQ(e.field(), "/temp");
  EXPECT_EQ(e.value(), "sensor_msgs/Temperature");
  EXPECT_FALSE(fs::exists(dir / "u"));
  EXPECT_FALSE(fs::exists(dir / "u.partial"));
  o.skip_unknown = true;
  const ConvertSummary s = ConvertRecording(dir / "u.bag", dir / "u", o);
  EXPECT_EQ(s.messages, 1u);
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_EQ(s.skipped[0], "/temp (sensor_msgs/Temperature): 1 messages");
}

TEST(Rosbag2, MissingTopicsWrongTypesAndBadFolders) {
  ScratchDir dir("r2");
  testing_util::WriteTestRecording(dir / "r", testing_util::MakeTestRecording(), RecordingFormat::kMcap,
                                   RecordingCompression::kLZ4);
  RecordingReadOptions o;
  o.topics.imu = "/microstrain/imu";
  InputError e = ExpectInputError([&] { ReadRecording(dir / "r", o); });
  EXPECT_EQ(e.field(), "topics.imu");
  EXPECT_EQ(e.value(), "/microstrain/imu");
  EXPECT_NE(std::string(e.what()).find("/imu/data"), std::string::npos);
  RecordingReadOptions swapped;
  swapped.topics.imu = "/imu/mag";
  swapped.topics.mag = "/imu/data";
  e = ExpectInputError([&] { ReadRecording(dir / "r", swapped); });
  EXPECT_NE(std::string(e.what()).find("sensor_msgs/msg/MagneticField"), std::string::npos) << e.what();
  // An empty folder, a folder whose metadata names a missing file or another storage.
  fs::create_directories(dir / "empty");
  EXPECT_EQ(ExpectInputError([&] { ReadRecording(dir / "empty"); }).file(), dir / "empty");
  fs::create_directories(dir / "sq");
  std::ofstream(dir / "sq/metadata.yaml")
      << "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  relative_file_paths: [a.db3]\n";
  e = ExpectInputError([&] { ReadRecording(dir / "sq"); });
  EXPECT_EQ(e.field(), "storage_identifier");
  EXPECT_EQ(e.value(), "sqlite3");
  std::ofstream(dir / "sq/metadata.yaml") << "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n "
                                             " relative_file_paths: [gone_0.mcap]\n";
  e = ExpectInputError([&] { ReadRecording(dir / "sq"); });
  EXPECT_EQ(e.value(), "gone_0.mcap");
  // Not a recording at all.
  std::ofstream(dir / "x.txt") << "hello world, this is text";
  EXPECT_EQ(ExpectInputError([&] { ReadRecording(dir / "x.txt"); }).field(), "format");
}

TEST(Rosbag2, AddingFaceMeshesCopiesEveryMessageByteForByte) {
  ScratchDir dir("r2");
  const std::string in = dir / "in";
  const TopicMap topics;
  {
    RecordingWriterOptions o;
    o.format = RecordingFormat::kMcap;
    RecordingWriter w(in, o);
    Recording r = testing_util::MakeTestRecording();
    for (const auto& i : r.imu) w.Write(i);
    for (int k = 0; k < 3; ++k) {
      ColourImage c;
      c.stamp = testing_util::kTestT0 + k * 66'666'667;
      c.width = 4;
      c.height = 2;
      c.rgb.assign(24, static_cast<uint8_t>(10 * k));
      w.Write(topics.colour, c, "bgra8");
    }
    w.Close();
  }
  int calls = 0;
  const AddFacesSummary s = AddFaceMeshes(in, dir / "out", topics.colour, topics, [&](const ColourImage& c) {
    EXPECT_EQ(c.width, 4);
    FaceMesh f;
    if (calls++ != 1) f.xyz.assign(kFaceLandmarks * 3, 0.25f);
    return f;
  });
  EXPECT_EQ(s.colour_frames, 3);
  EXPECT_EQ(s.faces, 2);
  EXPECT_EQ(s.messages, 10 + 3);
  RecordingReadOptions o;
  o.depth = o.imu = o.cues = false;
  const Recording got = ReadRecording(dir / "out", o);
  ASSERT_EQ(got.face.size(), 3u);
  EXPECT_FALSE(got.face[1].detected());
  EXPECT_EQ(got.face[2].stamp, testing_util::kTestT0 + 2 * 66'666'667);
  McapReader a(Rosbag2Files(in).front()), b(Rosbag2Files(dir / "out").front());
  std::vector<std::vector<uint8_t>> pa, pb;
  a.ReadMessages({}, {}, [&](const McapMessageView& m) { pa.emplace_back(m.data, m.data + m.size); });
  const std::string face = topics.face;
  b.ReadMessages({}, {}, [&](const McapMessageView& m) {
    if (b.channels().at(m.channel_id).topic != face) pb.emplace_back(m.data, m.data + m.size);
  });
  EXPECT_EQ(pa.size(), pb.size());
  EXPECT_TRUE(pa == pb);
}

// ---------------------------------------------------------------- Foxglove's libraries

std::string Oracle() { return testing_util::SourcePath("tests/mcap_oracle/oracle.js"); }

bool OracleInstalled() {
  return fs::exists(testing_util::SourcePath("tests/mcap_oracle/node_modules/@mcap/core/package.json")) &&
         testing_util::RunCommand("node --version > /dev/null 2>&1", nullptr) == 0;
}

TEST(Rosbag2Oracle, FoxgloveReadsOurFilesAndDecodesEveryMessage) {
  if (!OracleInstalled()) GTEST_FAIL() << "tests/mcap_oracle is not installed: run scripts/fetch-assets.sh";
  ScratchDir dir("oracle");
  const Recording r = testing_util::MakeTestRecording();
  for (RecordingCompression comp :
       {RecordingCompression::kLZ4, RecordingCompression::kZstd, RecordingCompression::kNone}) {
    const std::string folder = dir / ("r_" + RecordingCompressionToString(comp));
    testing_util::WriteTestRecording(folder, r, RecordingFormat::kMcap, comp);
    std::string out;
    ASSERT_EQ(testing_util::RunCommand("node " + Oracle() + " read " + Rosbag2Files(folder).front() + " 2>&1", &out), 0)
        << out;
    const nlohmann::json j = nlohmann::json::parse(out);
    EXPECT_EQ(j["profile"], "ros2");
    EXPECT_TRUE(j["in_log_time_order"].get<bool>());
    const uint64_t total = r.depth.size() * 3 + r.imu.size() * 3 + r.cues.size();
    EXPECT_EQ(j["statistics"]["message_count"], std::to_string(total));
    EXPECT_EQ(j["streamed_messages"].get<uint64_t>(), total);
    EXPECT_NE(j["data_section_crc"].get<uint64_t>(), 0u);
    const RecordingSummary s = SummarizeRecording(folder);
    ASSERT_EQ(j["topics"].size(), s.topics.size());
    for (const TopicSummary& t : s.topics) {
      const auto& o = j["topics"][t.topic];
      EXPECT_EQ(o["type"], t.type);
      EXPECT_EQ(o["schema_encoding"], "ros2msg");
      EXPECT_EQ(o["message_encoding"], "cdr");
      EXPECT_EQ(o["count"].get<uint64_t>(), t.count);
      // Foxglove's serializer gives the very bytes we wrote, for every message.
      EXPECT_EQ(o["reencoded_identical"].get<uint64_t>(), t.count) << t.topic;
      EXPECT_TRUE(o["metadata"].contains("offered_qos_profiles"));
    }
    // A few decoded fields, read by Foxglove.
    const auto& imu = j["topics"]["/imu/data"]["first"];
    EXPECT_EQ(imu["linear_acceleration"]["z"].get<double>(), r.imu[0].accel[2]);
    EXPECT_EQ(imu["header"]["stamp"]["sec"].get<int64_t>(), r.imu[0].stamp / kNsPerSecond);
    EXPECT_EQ(imu["header"]["stamp"]["nanosec"].get<int64_t>(), r.imu[0].stamp % kNsPerSecond);
    const auto& depth = j["topics"]["/depth/image_raw"]["first"];
    EXPECT_EQ(depth["encoding"], "16UC1");
    EXPECT_EQ(depth["width"].get<int>(), r.depth[0].width);
    EXPECT_EQ(depth["data"]["bytes"].get<size_t>(), r.depth[0].depth_mm.size() * 2);
    const auto& info = j["topics"]["/depth/camera_info"]["first"];
    EXPECT_EQ(info["k"][0].get<double>(), r.depth_info[0].fx);
    const auto& cue = j["topics"]["/experiment/cue"]["first"];
    EXPECT_EQ(cue["data"], CueToJson(r.cues[0]));
    const auto& face = j["topics"]["/face_mesh/landmarks"]["first"];
    EXPECT_EQ(face["width"].get<int>(), kFaceLandmarks);
    EXPECT_EQ(face["fields"][2]["name"], "z");
  }
}

// What `reachcast record` writes of the live node's outputs (SerializedWriter, each type with
// the schema we wrote by hand): Foxglove decodes every message by that schema and its
// serializer gives back the very bytes (a field out of place in a schema would not).
TEST(Rosbag2Oracle, FoxgloveDecodesTheNodesOutputsByOurSchemas) {
  if (!OracleInstalled()) GTEST_FAIL() << "tests/mcap_oracle is not installed: run scripts/fetch-assets.sh";
  ScratchDir dir("oracle_outputs");
  visualization_msgs::MarkerArray shelf;
  shelf.markers.resize(2);
  shelf.markers[0].ns = "cells";
  shelf.markers[0].header.frame_id = "shelf";
  shelf.markers[0].pose.orientation.w = 1;
  shelf.markers[0].color.r = 0.25f;
  shelf.markers[1].ns = "labels";
  shelf.markers[1].type = visualization_msgs::Marker::TEXT_VIEW_FACING;
  shelf.markers[1].text = "TL 42%";
  shelf.markers[1].points.resize(1);
  diagnostic_msgs::DiagnosticArray diag;
  diag.status.resize(1);
  diag.status[0].level = diagnostic_msgs::DiagnosticStatus::WARN;
  diag.status[0].name = "reachcast: predictor";
  diag.status[0].values.resize(1);
  diag.status[0].values[0].key = "decisions";
  diag.status[0].values[0].value = "7";
  std_msgs::Float32MultiArray probs;
  probs.layout.dim.resize(1);
  probs.layout.dim[0].label = "TL,TC";
  probs.layout.dim[0].size = probs.layout.dim[0].stride = 2;
  probs.data = {0.25f, 0.75f};
  std_msgs::String decision;
  decision.data = "{\"region\":\"TC\"}";
  {
    SerializedWriter w(dir / "out.mcap");
    auto put = [&](const std::string& topic, const auto& m, TimeNs t) {
      const auto b = cdr::Encode(m);
      w.Write(topic, cdr::Type<std::decay_t<decltype(m)>>::kRos2, t, b.data(), b.size());
    };
    put("/reachcast/shelf", shelf, SecondsToNs(1.0));
    put("/diagnostics", diag, SecondsToNs(1.1));
    put("/reachcast/probabilities", probs, SecondsToNs(1.2));
    put("/reachcast/decision", decision, SecondsToNs(1.3));
    w.Close();
  }
  std::string out;
  ASSERT_EQ(testing_util::RunCommand("node " + Oracle() + " read " + (dir / "out.mcap") + " 2>&1", &out), 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  for (const char* t : {"/reachcast/shelf", "/diagnostics", "/reachcast/probabilities", "/reachcast/decision"}) {
    EXPECT_EQ(j["topics"][t]["reencoded_identical"].get<uint64_t>(), 1u) << t << " " << out;
  }
  EXPECT_EQ(j["topics"]["/reachcast/shelf"]["first"]["markers"][1]["text"], "TL 42%");
  EXPECT_EQ(j["topics"]["/reachcast/shelf"]["first"]["markers"][1]["type"].get<int>(), 9);
  EXPECT_EQ(j["topics"]["/diagnostics"]["first"]["status"][0]["values"][0]["value"], "7");
  EXPECT_EQ(j["topics"]["/reachcast/probabilities"]["first"]["data"][1].get<double>(), 0.75);
}

// A recorded topic keeps the QoS its writer offered: the node's shelf is transient local in
// metadata.yaml and in the MCAP channel, its decisions volatile.
TEST(Rosbag2, SerializedWriterRecordsTheOfferedQos) {
  ScratchDir dir("offered_qos");
  std_msgs::String decision;
  decision.data = "{}";
  visualization_msgs::MarkerArray shelf;
  {
    SerializedWriter w(dir / "rec");
    const auto a = cdr::Encode(decision);
    const auto b = cdr::Encode(shelf);
    w.Write("/reachcast/decision", "std_msgs/msg/String", SecondsToNs(1.0), a.data(), a.size());
    w.Write("/reachcast/shelf", "visualization_msgs/msg/MarkerArray", SecondsToNs(1.1), b.data(), b.size(),
            Rosbag2OfferedQos(true, true));
    w.Close();
  }
  const YAML::Node info = YAML::LoadFile(dir / "rec/metadata.yaml")["rosbag2_bagfile_information"];
  std::map<std::string, YAML::Node> qos;
  for (const YAML::Node& t : info["topics_with_message_count"]) {
    const YAML::Node m = t["topic_metadata"];
    qos[m["name"].as<std::string>()] = YAML::Load(m["offered_qos_profiles"].as<std::string>())[0];
  }
  EXPECT_EQ(qos.at("/reachcast/shelf")["durability"].as<int>(), 1);  // transient local
  EXPECT_EQ(qos.at("/reachcast/shelf")["reliability"].as<int>(), 1);
  EXPECT_EQ(qos.at("/reachcast/decision")["durability"].as<int>(), 2);  // volatile
  McapReader r(Rosbag2Files(dir / "rec").front());
  for (const auto& [id, c] : r.channels()) {
    const int durability = YAML::Load(c.metadata.at("offered_qos_profiles"))[0]["durability"].as<int>();
    EXPECT_EQ(durability, c.topic == "/reachcast/shelf" ? 1 : 2) << c.topic;
  }
}

TEST(Rosbag2Oracle, WeReadWhatFoxgloveWrites) {
  if (!OracleInstalled()) GTEST_FAIL() << "tests/mcap_oracle is not installed: run scripts/fetch-assets.sh";
  ScratchDir dir("oracle");
  const Recording r = testing_util::MakeTestRecording();
  testing_util::WriteTestRecording(dir / "ours", r, RecordingFormat::kMcap, RecordingCompression::kLZ4);
  for (const std::string comp : {"zstd", "none"}) {
    const std::string theirs = dir / ("theirs_" + comp + ".mcap");
    std::string out;
    ASSERT_EQ(testing_util::RunCommand("node " + Oracle() + " rewrite " + Rosbag2Files(dir / "ours").front() + " " +
                                           theirs + " " + comp + " 2>&1",
                                       &out),
              0)
        << out;
    EXPECT_EQ(DetectRecordingFormat(theirs), RecordingFormat::kMcap);
    testing_util::ExpectSameRecording(r, ReadRecording(theirs));
    McapReader m(theirs);
    EXPECT_EQ(m.library(), "foxglove mcap oracle");
    // Foxglove's file converts to a ROS 1 bag with the same samples.
    ConvertOptions o;
    o.to = RecordingFormat::kRos1;
    ConvertRecording(theirs, dir / ("theirs_" + comp + ".bag"), o);
    testing_util::ExpectSameRecording(r, ReadRecording(dir / ("theirs_" + comp + ".bag")));
  }
}

}  // namespace
}  // namespace reachcast
