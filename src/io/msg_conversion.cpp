// ROS messages to samples and back (msg_conversion.h): the one place that knows both, validating
// every message (encodings, sizes, NaN) with errors naming the topic and stamp.
#include "reachcast/io/msg_conversion.h"

#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>

#include "reachcast/core/error.h"

namespace reachcast {
namespace {

ros::Time ToRosTime(TimeNs t) {
  ros::Time rt;
  rt.fromNSec(static_cast<uint64_t>(t));
  return rt;
}
TimeNs FromRosTime(const ros::Time& t) { return static_cast<TimeNs>(t.toNSec()); }

std::string Where(const MsgContext& ctx, TimeNs stamp) { return ctx.topic + " @ " + FormatSecondsExact(stamp); }

std::string Num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

void CheckFinite(double v, const MsgContext& ctx, TimeNs stamp, const char* field) {
  if (!std::isfinite(v)) throw InputError(ctx.file, Where(ctx, stamp) + " " + field, Num(v), "not a finite number");
}

void CheckVector3(const geometry_msgs::Vector3& v, const MsgContext& ctx, TimeNs stamp, const std::string& name) {
  CheckFinite(v.x, ctx, stamp, (name + ".x").c_str());
  CheckFinite(v.y, ctx, stamp, (name + ".y").c_str());
  CheckFinite(v.z, ctx, stamp, (name + ".z").c_str());
}

}  // namespace

sensor_msgs::Image ToRosImage(const DepthFrame& frame) {
  sensor_msgs::Image msg;
  msg.header.stamp = ToRosTime(frame.stamp);
  msg.header.frame_id = frame.frame_id;
  msg.height = static_cast<uint32_t>(frame.height);
  msg.width = static_cast<uint32_t>(frame.width);
  msg.encoding = "16UC1";
  msg.is_bigendian = 0;
  msg.step = static_cast<uint32_t>(frame.width * 2);
  msg.data.resize(frame.depth_mm.size() * 2);
  std::memcpy(msg.data.data(), frame.depth_mm.data(), msg.data.size());
  return msg;
}

DepthFrame FromRosImage(const sensor_msgs::Image& msg, const MsgContext& ctx) {
  DepthFrame f;
  f.stamp = FromRosTime(msg.header.stamp);
  f.frame_id = msg.header.frame_id;
  const std::string where = Where(ctx, f.stamp);
  const bool mm = msg.encoding == "16UC1" || msg.encoding == "mono16";
  const bool metres = msg.encoding == "32FC1";
  if (!mm && !metres) {
    throw InputError(ctx.file, where + " encoding", msg.encoding,
                     "depth images must be 16UC1 (millimetres) or 32FC1 (metres)");
  }
  if (msg.width == 0 || msg.height == 0) {
    throw InputError(ctx.file, where + " width x height", std::to_string(msg.width) + "x" + std::to_string(msg.height),
                     "empty depth image");
  }
  const size_t bpp = mm ? 2 : 4;
  if (msg.step < msg.width * bpp) {
    throw InputError(ctx.file, where + " step", std::to_string(msg.step),
                     "smaller than width * " + std::to_string(bpp) + " = " + std::to_string(msg.width * bpp));
  }
  if (msg.data.size() != static_cast<size_t>(msg.step) * msg.height) {
    throw InputError(ctx.file, where + " data size", std::to_string(msg.data.size()),
                     "does not match step * height = " + std::to_string(static_cast<size_t>(msg.step) * msg.height));
  }
  f.width = static_cast<int>(msg.width);
  f.height = static_cast<int>(msg.height);
  f.depth_mm.resize(static_cast<size_t>(f.width) * f.height);
  const bool swap = msg.is_bigendian != 0;
  for (int y = 0; y < f.height; ++y) {
    const uint8_t* row = msg.data.data() + static_cast<size_t>(y) * msg.step;
    uint16_t* out = f.depth_mm.data() + static_cast<size_t>(y) * f.width;
    for (int x = 0; x < f.width; ++x) {
      if (mm) {
        uint8_t b[2] = {row[2 * x], row[2 * x + 1]};
        if (swap) std::swap(b[0], b[1]);
        uint16_t v;
        std::memcpy(&v, b, 2);
        out[x] = v;
      } else {
        uint8_t b[4] = {row[4 * x], row[4 * x + 1], row[4 * x + 2], row[4 * x + 3]};
        if (swap) {
          std::swap(b[0], b[3]);
          std::swap(b[1], b[2]);
        }
        float m;
        std::memcpy(&m, b, 4);
        const double v = std::isfinite(m) && m > 0 ? std::round(m * 1000.0) : 0.0;
        out[x] = v > 65535.0 ? 0 : static_cast<uint16_t>(v);
      }
    }
  }
  return f;
}

sensor_msgs::CameraInfo ToRosCameraInfo(const CameraIntrinsics& info) {
  sensor_msgs::CameraInfo msg;
  msg.header.stamp = ToRosTime(info.stamp);
  msg.header.frame_id = info.frame_id;
  msg.width = static_cast<uint32_t>(info.width);
  msg.height = static_cast<uint32_t>(info.height);
  msg.distortion_model = "plumb_bob";
  msg.D.assign(info.distortion.begin(), info.distortion.end());
  msg.K = {info.fx, 0, info.cx, 0, info.fy, info.cy, 0, 0, 1};
  msg.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  msg.P = {info.fx, 0, info.cx, 0, 0, info.fy, info.cy, 0, 0, 0, 1, 0};
  return msg;
}

CameraIntrinsics FromRosCameraInfo(const sensor_msgs::CameraInfo& msg, const MsgContext& ctx) {
  CameraIntrinsics c;
  c.stamp = FromRosTime(msg.header.stamp);
  c.frame_id = msg.header.frame_id;
  c.width = static_cast<int>(msg.width);
  c.height = static_cast<int>(msg.height);
  c.fx = msg.K[0];
  c.cx = msg.K[2];
  c.fy = msg.K[4];
  c.cy = msg.K[5];
  for (size_t i = 0; i < c.distortion.size() && i < msg.D.size(); ++i) c.distortion[i] = msg.D[i];
  const std::string where = Where(ctx, c.stamp);
  if (!(std::isfinite(c.fx) && c.fx > 0) || !(std::isfinite(c.fy) && c.fy > 0)) {
    throw InputError(ctx.file, where + " K (fx, fy)", Num(c.fx) + ", " + Num(c.fy), "focal lengths must be positive");
  }
  if (c.width <= 0 || c.height <= 0) {
    throw InputError(ctx.file, where + " width x height", std::to_string(msg.width) + "x" + std::to_string(msg.height),
                     "camera info without an image size");
  }
  return c;
}

sensor_msgs::Imu ToRosImu(const ImuReading& r) {
  sensor_msgs::Imu msg;
  msg.header.stamp = ToRosTime(r.stamp);
  msg.header.frame_id = "imu_link";
  msg.orientation_covariance[0] = -1.0;  // REP-145: no orientation estimate
  msg.angular_velocity.x = r.gyro[0];
  msg.angular_velocity.y = r.gyro[1];
  msg.angular_velocity.z = r.gyro[2];
  msg.linear_acceleration.x = r.accel[0];
  msg.linear_acceleration.y = r.accel[1];
  msg.linear_acceleration.z = r.accel[2];
  return msg;
}

ImuReading FromRosImu(const sensor_msgs::Imu& msg, const MsgContext& ctx) {
  ImuReading r;
  r.stamp = FromRosTime(msg.header.stamp);
  CheckVector3(msg.linear_acceleration, ctx, r.stamp, "linear_acceleration");
  CheckVector3(msg.angular_velocity, ctx, r.stamp, "angular_velocity");
  r.accel = {msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z};
  r.gyro = {msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z};
  return r;
}

sensor_msgs::MagneticField ToRosMag(const MagReading& r) {
  sensor_msgs::MagneticField msg;
  msg.header.stamp = ToRosTime(r.stamp);
  msg.header.frame_id = "imu_link";
  msg.magnetic_field.x = r.field_t[0];
  msg.magnetic_field.y = r.field_t[1];
  msg.magnetic_field.z = r.field_t[2];
  return msg;
}

MagReading FromRosMag(const sensor_msgs::MagneticField& msg, const MsgContext& ctx) {
  MagReading r;
  r.stamp = FromRosTime(msg.header.stamp);
  CheckVector3(msg.magnetic_field, ctx, r.stamp, "magnetic_field");
  r.field_t = {msg.magnetic_field.x, msg.magnetic_field.y, msg.magnetic_field.z};
  return r;
}

sensor_msgs::FluidPressure ToRosPressure(const PressureReading& r) {
  sensor_msgs::FluidPressure msg;
  msg.header.stamp = ToRosTime(r.stamp);
  msg.header.frame_id = "imu_link";
  msg.fluid_pressure = r.pascal;
  return msg;
}

PressureReading FromRosPressure(const sensor_msgs::FluidPressure& msg, const MsgContext& ctx) {
  PressureReading r;
  r.stamp = FromRosTime(msg.header.stamp);
  CheckFinite(msg.fluid_pressure, ctx, r.stamp, "fluid_pressure");
  r.pascal = msg.fluid_pressure;
  return r;
}

sensor_msgs::PointCloud2 ToRosFaceCloud(const FaceMesh& mesh) {
  sensor_msgs::PointCloud2 msg;
  msg.header.stamp = ToRosTime(mesh.stamp);
  msg.header.frame_id = "rgb_camera_link";
  const char* names[3] = {"x", "y", "z"};
  for (uint32_t k = 0; k < 3; ++k) {
    sensor_msgs::PointField f;
    f.name = names[k];
    f.offset = 4 * k;
    f.datatype = sensor_msgs::PointField::FLOAT32;
    f.count = 1;
    msg.fields.push_back(f);
  }
  msg.height = 1;
  msg.width = mesh.detected() ? kFaceLandmarks : 0;
  msg.is_bigendian = false;
  msg.point_step = 12;
  msg.row_step = msg.point_step * msg.width;
  msg.is_dense = true;
  msg.data.resize(static_cast<size_t>(msg.row_step));
  if (mesh.detected()) std::memcpy(msg.data.data(), mesh.xyz.data(), msg.data.size());
  return msg;
}

FaceMesh FromRosFaceCloud(const sensor_msgs::PointCloud2& msg, const MsgContext& ctx) {
  FaceMesh m;
  m.stamp = FromRosTime(msg.header.stamp);
  const std::string where = Where(ctx, m.stamp);
  const size_t n = static_cast<size_t>(msg.width) * msg.height;
  if (n == 0) return m;  // no face in this frame
  if (n != static_cast<size_t>(kFaceLandmarks)) {
    throw InputError(ctx.file, where + " width * height", std::to_string(n),
                     "a face mesh has " + std::to_string(kFaceLandmarks) + " points (or 0 for no face)");
  }
  int offsets[3] = {-1, -1, -1};
  for (const auto& f : msg.fields) {
    int k = f.name == "x" ? 0 : f.name == "y" ? 1 : f.name == "z" ? 2 : -1;
    if (k < 0) continue;
    if (f.datatype != sensor_msgs::PointField::FLOAT32) {
      throw InputError(ctx.file, where + " fields." + f.name + ".datatype", std::to_string(f.datatype),
                       "landmark coordinates must be FLOAT32 (7)");
    }
    offsets[k] = static_cast<int>(f.offset);
  }
  for (int k = 0; k < 3; ++k) {
    if (offsets[k] < 0 || static_cast<uint32_t>(offsets[k]) + 4 > msg.point_step) {
      throw InputError(ctx.file, where + " fields", std::string(1, "xyz"[k]), "missing or outside point_step");
    }
  }
  if (msg.is_bigendian) throw InputError(ctx.file, where + " is_bigendian", "1", "big-endian clouds are not supported");
  if (msg.row_step < msg.point_step * msg.width || msg.data.size() < static_cast<size_t>(msg.row_step) * msg.height) {
    throw InputError(
        ctx.file, where + " data size", std::to_string(msg.data.size()),
        "shorter than row_step * height = " + std::to_string(static_cast<size_t>(msg.row_step) * msg.height));
  }
  m.xyz.resize(n * 3);
  for (size_t i = 0; i < n; ++i) {
    const size_t row = i / msg.width, col = i % msg.width;
    const uint8_t* p = msg.data.data() + row * msg.row_step + col * msg.point_step;
    for (int k = 0; k < 3; ++k) {
      float v;
      std::memcpy(&v, p + offsets[k], 4);
      if (!std::isfinite(v)) {
        throw InputError(ctx.file, where + " point " + std::to_string(i) + "." + "xyz"[k], Num(v),
                         "not a finite number");
      }
      m.xyz[i * 3 + k] = v;
    }
  }
  return m;
}

std::string CueToJson(const CueEvent& cue) {
  nlohmann::ordered_json j;
  j["event"] = "cue";
  j["participant"] = cue.participant;
  j["set"] = cue.set;
  j["trial"] = cue.trial;
  j["target"] = std::string(RegionToString(cue.target));
  j["target_index"] = RegionIndex(cue.target);
  j["countdown_start"] = FormatSecondsExact(cue.countdown_start);
  j["cue_time"] = FormatSecondsExact(cue.cue_time);
  return j.dump();
}

CueEvent CueFromJson(const std::string& text, TimeNs stamp, const MsgContext& ctx) {
  const std::string where = Where(ctx, stamp);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(ctx.file, where + " data", text.substr(0, 80), std::string("not a JSON cue event: ") + e.what());
  }
  CueEvent c;
  c.stamp = stamp;
  auto need = [&](const char* key) -> const nlohmann::json& {
    if (!j.is_object() || !j.contains(key))
      throw InputError(ctx.file, where + " " + key, "", "missing in the cue event");
    return j[key];
  };
  auto integer = [&](const char* key) {
    const auto& v = need(key);
    if (!v.is_number_integer()) throw InputError(ctx.file, where + " " + key, v.dump(), "must be an integer");
    return v.get<int>();
  };
  auto time = [&](const char* key) {
    const auto& v = need(key);
    TimeNs t = 0;
    if (v.is_string() && ParseSecondsExact(v.get<std::string>(), &t)) return t;
    if (v.is_number()) return SecondsToNs(v.get<double>());
    throw InputError(ctx.file, where + " " + key, v.dump(), "must be seconds (a number or a decimal string)");
  };
  c.participant = integer("participant");
  c.set = integer("set");
  c.trial = integer("trial");
  const auto& target = need("target");
  auto region = target.is_string() ? RegionFromString(target.get<std::string>()) : std::nullopt;
  if (!region)
    throw InputError(ctx.file, where + " target", target.dump(), "not a region name (TL TC TR CL C CR BL BC BR)");
  c.target = *region;
  c.countdown_start = time("countdown_start");
  c.cue_time = time("cue_time");
  return c;
}

ColourImage FromRosColourImage(const sensor_msgs::Image& msg, const MsgContext& ctx) {
  const std::string& file = ctx.file;
  const std::string& topic = ctx.topic;
  const std::string& e = msg.encoding;
  const int channels = e == "rgb8" || e == "bgr8" ? 3 : e == "rgba8" || e == "bgra8" ? 4 : e == "mono8" ? 1 : 0;
  if (channels == 0) {
    throw InputError(file, topic + " encoding", e, "a colour image must be rgb8, bgr8, rgba8, bgra8 or mono8");
  }
  const size_t row = static_cast<size_t>(msg.width) * channels;
  if (msg.width == 0 || msg.height == 0 || msg.step < row ||
      msg.data.size() < static_cast<size_t>(msg.step) * msg.height) {
    throw InputError(file, topic + " data", std::to_string(msg.data.size()) + " bytes",
                     "does not hold a " + std::to_string(msg.width) + " x " + std::to_string(msg.height) + " " + e +
                         " image (step " + std::to_string(msg.step) + ")");
  }
  ColourImage c;
  c.stamp = static_cast<TimeNs>(msg.header.stamp.toNSec());
  c.width = static_cast<int>(msg.width);
  c.height = static_cast<int>(msg.height);
  c.rgb.resize(static_cast<size_t>(c.width) * c.height * 3);
  const bool bgr = e[0] == 'b';
  for (uint32_t y = 0; y < msg.height; ++y) {
    const uint8_t* src = &msg.data[static_cast<size_t>(y) * msg.step];
    uint8_t* dst = &c.rgb[static_cast<size_t>(y) * msg.width * 3];
    for (uint32_t x = 0; x < msg.width; ++x, src += channels, dst += 3) {
      if (channels == 1) {
        dst[0] = dst[1] = dst[2] = src[0];
      } else {
        dst[0] = bgr ? src[2] : src[0];
        dst[1] = src[1];
        dst[2] = bgr ? src[0] : src[2];
      }
    }
  }
  return c;
}

CompressedColour FromRosCompressedImage(const sensor_msgs::CompressedImage& msg) {
  CompressedColour c;
  c.stamp = static_cast<TimeNs>(msg.header.stamp.toNSec());
  c.frame_id = msg.header.frame_id;
  c.format = msg.format;
  c.data = msg.data;
  return c;
}

sensor_msgs::CompressedImage ToRosCompressedImage(const CompressedColour& c) {
  sensor_msgs::CompressedImage msg;
  msg.header.stamp.fromNSec(static_cast<uint64_t>(c.stamp));
  msg.header.frame_id = c.frame_id;
  msg.format = c.format;
  msg.data = c.data;
  return msg;
}

}  // namespace reachcast
