// Typed samples of the study's streams (docs/study.md §3), in SI units, each stamped with
// its own clock: streams are not aligned.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <cstdint>
#include <string>
#include <vector>

#include "reachcast/core/region.h"
#include "reachcast/core/time.h"

namespace reachcast {

// Pinhole intrinsics of a camera (plumb-bob distortion coefficients k1 k2 t1 t2 k3).
struct CameraIntrinsics {
  TimeNs stamp = 0;
  std::string frame_id;
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::array<double, 5> distortion{};
};

// One depth frame: Z along the optical axis in millimetres, 0 = no reading (REP-118).
struct DepthFrame {
  TimeNs stamp = 0;
  std::string frame_id;
  int width = 0;
  int height = 0;
  std::vector<uint16_t> depth_mm;  // row-major, width * height

  uint16_t at(int x, int y) const { return depth_mm[static_cast<size_t>(y) * width + x]; }
};

// MediaPipe face mesh: 468 landmarks x (x, y, z) in normalised image coordinates
// (x by width, y by height, z relative to the head centre on the scale of x).
inline constexpr int kFaceLandmarks = 468;
struct FaceMesh {
  TimeNs stamp = 0;
  std::vector<float> xyz;  // empty = no face found in this frame; else 468 * 3
  bool detected() const { return !xyz.empty(); }
};

// sensor_msgs/Imu part: specific force (m/s^2, gravity included) and angular rate (rad/s),
// in the sensor's own frame.
struct ImuReading {
  TimeNs stamp = 0;
  std::array<double, 3> accel{};
  std::array<double, 3> gyro{};
};

struct MagReading {
  TimeNs stamp = 0;
  std::array<double, 3> field_t{};  // tesla, sensor frame
};

struct PressureReading {
  TimeNs stamp = 0;
  double pascal = 0;
};

// The 10-channel IMU sample of the paper: acceleration (3), angular rate (3),
// magnetic field (3, tesla), ambient pressure (1, pascal).
inline constexpr int kImuChannels = 10;
struct ImuSample {
  TimeNs stamp = 0;
  std::array<double, kImuChannels> channels{};
};

// The IMU's channel groups. Most IMUs a lab owns are 6-axis (acceleration and angular rate,
// no magnetometer or barometer): a group a recording lacks is zero in every sample, and the
// dataset and the model record which groups they hold (docs/dataset.md).
enum ImuGroup : unsigned { kImuAccel = 1, kImuGyro = 2, kImuMag = 4, kImuPressure = 8 };
inline constexpr unsigned kImuAllGroups = kImuAccel | kImuGyro | kImuMag | kImuPressure;
inline constexpr unsigned kImuSixAxis = kImuAccel | kImuGyro;
std::string ImuGroupsToString(unsigned groups);  // "accel,gyro,mag,pressure"
// Parses ImuGroupsToString's form (any order); nothing when a name is unknown or accel and
// gyro are not both there (the IMU branch needs them).
std::optional<unsigned> ImuGroupsFromString(const std::string& text);
// Zeroes the channels of the groups not in `groups`.
void KeepImuGroups(ImuSample* s, unsigned groups);

// A cue event of the protocol: the target region of one trial is shown on the display.
struct CueEvent {
  TimeNs stamp = 0;  // when the message was published (the cue time)
  int participant = 0;
  int set = 0;
  int trial = 0;  // 1-based within the set
  Region target = Region::C;
  TimeNs countdown_start = 0;
  TimeNs cue_time = 0;
};

// Everything one recording holds, in arrival order per stream.
struct Recording {
  std::string source;  // file it came from
  std::vector<CameraIntrinsics> depth_info;
  std::vector<DepthFrame> depth;
  std::vector<FaceMesh> face;
  std::vector<ImuReading> imu;
  std::vector<MagReading> mag;
  std::vector<PressureReading> pressure;
  std::vector<CueEvent> cues;
};

// Joins the three IMU topics into 10-channel samples at the rate of the Imu topic: magnetic
// field and pressure are taken from the latest message stamped at or before each Imu sample
// (sample and hold; the first samples before any such message take the first one). A field
// or pressure stream that is empty (a 6-axis IMU) leaves its channels zero; an empty Imu
// stream gives no samples.
std::vector<ImuSample> MergeImu(const std::vector<ImuReading>& imu, const std::vector<MagReading>& mag,
                                const std::vector<PressureReading>& pressure);

// MergeImu, incrementally, for streams that arrive message by message: an Imu reading is
// completed once magnetic field and pressure messages stamped at or after it have arrived
// (then the held values are exactly MergeImu's), or, when those streams lag, after
// max_pending further readings with the values at hand (such a sample is "held": a field or
// pressure message stamped at or before it may still come, and MergeImu would take it).
class ImuJoiner {
 public:
  // groups: those to join; the field and pressure streams are waited for only when in it,
  // and the channels of groups not in it stay zero.
  explicit ImuJoiner(size_t max_pending = 10, unsigned groups = kImuAllGroups)
      : max_pending_(max_pending), want_mag_(groups & kImuMag), want_press_(groups & kImuPressure) {}
  void AddImu(const ImuReading& r);
  void AddMag(const MagReading& m);
  void AddPressure(const PressureReading& p);
  // Next completed sample, in stamp order of the Imu stream; *held (if given) tells whether it
  // was completed without waiting for the field and pressure streams (see above).
  bool Pop(ImuSample* out, bool* held = nullptr);
  // End of the streams: completes what is pending (if any field and pressure were seen).
  void Flush();

 private:
  bool Ready(bool flushing) const;
  ImuSample Complete(const ImuReading& r) const;
  size_t max_pending_;
  std::vector<ImuReading> pending_;
  std::vector<MagReading> mags_;        // recent, stamp order
  std::vector<PressureReading> press_;  // recent, stamp order
  std::vector<ImuSample> done_;
  std::vector<bool> done_held_;
  MagReading first_mag_{};
  PressureReading first_press_{};
  bool want_mag_ = true, want_press_ = true;
  bool have_mag_ = false, have_press_ = false;
  bool flushing_ = false;
};

}  // namespace reachcast
