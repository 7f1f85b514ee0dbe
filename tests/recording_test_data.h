// A small recording with every stream of the study, for the io tests of both formats.
#pragma once

#include <gtest/gtest.h>

#include <string>

#include "reachcast/core/error.h"
#include "reachcast/core/samples.h"
#include "reachcast/io/recording.h"

namespace reachcast::testing_util {

// Runs f and returns the InputError it throws (a test failure when it throws none).
template <typename F>
InputError ExpectInputError(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError";
  return InputError("", "", "", "");
}

inline constexpr TimeNs kTestT0 = 1700000000LL * kNsPerSecond;

// A small recording with every stream, values following simple formulas.
inline Recording MakeTestRecording() {
  Recording r;
  for (int k = 0; k < 3; ++k) {
    DepthFrame f;
    f.stamp = kTestT0 + k * 66'666'667;
    f.frame_id = "depth_camera_link";
    f.width = 6;
    f.height = 4;
    for (int i = 0; i < 24; ++i) f.depth_mm.push_back(static_cast<uint16_t>(500 + i * 7 + k));
    r.depth.push_back(f);
    CameraIntrinsics c;
    c.stamp = f.stamp;
    c.frame_id = f.frame_id;
    c.width = 6;
    c.height = 4;
    c.fx = 3.1;
    c.fy = 3.2;
    c.cx = 2.5;
    c.cy = 1.5;
    r.depth_info.push_back(c);
    FaceMesh m;
    m.stamp = f.stamp + 1000;
    if (k != 1) {
      for (int i = 0; i < kFaceLandmarks * 3; ++i)
        m.xyz.push_back(0.001f * static_cast<float>(i) + static_cast<float>(k));
    }
    r.face.push_back(m);
  }
  for (int k = 0; k < 10; ++k) {
    ImuReading i;
    i.stamp = kTestT0 + k * 10'000'000 + 17;
    i.accel = {0.1 * k, -0.2 * k, 9.81};
    i.gyro = {0.001 * k, 0.0, -0.003 * k};
    r.imu.push_back(i);
    MagReading m;
    m.stamp = i.stamp;
    m.field_t = {3e-5, -1e-6 * k, -3.5e-5};
    r.mag.push_back(m);
    PressureReading p;
    p.stamp = i.stamp;
    p.pascal = 97123.25 + k;
    r.pressure.push_back(p);
  }
  CueEvent c;
  c.stamp = kTestT0 + 3 * kNsPerSecond;
  c.participant = 1;
  c.set = 2;
  c.trial = 3;
  c.target = Region::BR;
  c.countdown_start = kTestT0;
  c.cue_time = c.stamp;
  r.cues.push_back(c);
  return r;
}

// In either format (a rosbag2 folder, or a bare file when path ends in .mcap).
inline void WriteTestRecording(const std::string& path, const Recording& r, RecordingFormat format,
                               RecordingCompression comp) {
  RecordingWriterOptions o;
  o.compression = comp;
  o.format = format;
  RecordingWriter w(path, o);
  for (size_t k = 0; k < r.depth.size(); ++k) {
    w.Write(r.depth_info[k]);
    w.Write(r.depth[k]);
    w.Write(r.face[k]);
  }
  for (size_t k = 0; k < r.imu.size(); ++k) {
    w.Write(r.imu[k]);
    w.Write(r.mag[k]);
    w.Write(r.pressure[k]);
  }
  for (const auto& c : r.cues) w.Write(c);
  w.Close();
}

inline void ExpectSameRecording(const Recording& a, const Recording& b) {
  ASSERT_EQ(a.depth.size(), b.depth.size());
  for (size_t k = 0; k < a.depth.size(); ++k) {
    EXPECT_EQ(a.depth[k].stamp, b.depth[k].stamp);
    EXPECT_EQ(a.depth[k].depth_mm, b.depth[k].depth_mm);
    EXPECT_EQ(a.depth[k].width, b.depth[k].width);
    EXPECT_EQ(a.depth_info[k].fx, b.depth_info[k].fx);
    EXPECT_EQ(a.face[k].stamp, b.face[k].stamp);
    EXPECT_EQ(a.face[k].xyz, b.face[k].xyz);
  }
  ASSERT_EQ(a.imu.size(), b.imu.size());
  for (size_t k = 0; k < a.imu.size(); ++k) {
    EXPECT_EQ(a.imu[k].stamp, b.imu[k].stamp);
    EXPECT_EQ(a.imu[k].accel, b.imu[k].accel);
    EXPECT_EQ(a.imu[k].gyro, b.imu[k].gyro);
    EXPECT_EQ(a.mag[k].field_t, b.mag[k].field_t);
    EXPECT_EQ(a.pressure[k].pascal, b.pressure[k].pascal);
  }
  ASSERT_EQ(a.cues.size(), b.cues.size());
  EXPECT_EQ(a.cues[0].target, b.cues[0].target);
  EXPECT_EQ(a.cues[0].countdown_start, b.cues[0].countdown_start);
  EXPECT_EQ(a.cues[0].trial, b.cues[0].trial);
}

}  // namespace reachcast::testing_util
