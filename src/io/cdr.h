// ROS 2's CDR serialisation (XCDR1, as rmw_fastrtps writes it into rosbag2 files) of the
// study's message types, on the ROS 1 message structs that io already converts to samples:
// one in-memory form of each message, two wire formats. io's private header, shared with ros.
//
// The rules: a 4-byte encapsulation header (0x00 0x01 = little-endian CDR, 0x00 0x00 =
// big-endian; options 0x00 0x00), then the fields in definition order, each primitive aligned
// to its own size counted from the end of the header; strings as a uint32 length that counts a
// terminating NUL, the bytes and the NUL; sequences as a uint32 count and the elements; fixed
// arrays without a count. builtin_interfaces/Time is int32 sec + uint32 nanosec (ROS 1's
// header.seq has no counterpart and reads back as 0).
#pragma once

#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/MagneticField.h>
#include <sensor_msgs/PointCloud2.h>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <rosgraph_msgs/Clock.h>
#include <std_msgs/Float32MultiArray.h>
#include <std_msgs/String.h>
#include <visualization_msgs/MarkerArray.h>

#include <cstdint>
#include <string>
#include <vector>

namespace reachcast {
namespace cdr {

// ROS 2 types with no ROS 1 struct of the same fields: a node's log (/rosout) and its
// parameter events (/parameter_events), from ros2/rcl_interfaces' .msg files.
struct Ros2Time {
  int32_t sec = 0;
  uint32_t nanosec = 0;
};
struct ParameterValue {
  // rcl_interfaces/msg/ParameterType: 0 not set, 1 bool, 2 integer, 3 double, 4 string,
  // 5 byte array, 6 bool array, 7 integer array, 8 double array, 9 string array.
  uint8_t type = 0;
  bool bool_value = false;
  int64_t integer_value = 0;
  double double_value = 0;
  std::string string_value;
  std::vector<uint8_t> byte_array_value;
  std::vector<uint8_t> bool_array_value;  // bool[]: one byte each
  std::vector<int64_t> integer_array_value;
  std::vector<double> double_array_value;
  std::vector<std::string> string_array_value;
};
struct Parameter {
  std::string name;
  ParameterValue value;
};
struct ParameterEvent {
  Ros2Time stamp;
  std::string node;  // the node's full name
  std::vector<Parameter> new_parameters, changed_parameters, deleted_parameters;
};
// rcl_interfaces' parameter services (srv/GetParameters, GetParameterTypes, SetParameters,
// SetParametersAtomically, ListParameters, DescribeParameters): their requests and responses,
// named by what they hold (several services share a shape).
struct FloatingPointRange {
  double from_value = 0, to_value = 0, step = 0;
};
struct IntegerRange {
  int64_t from_value = 0, to_value = 0;
  uint64_t step = 0;
};
struct ParameterDescriptor {
  std::string name;
  uint8_t type = 0;
  std::string description, additional_constraints;
  bool read_only = false, dynamic_typing = false;
  std::vector<FloatingPointRange> floating_point_range;
  std::vector<IntegerRange> integer_range;
};
struct SetParametersResult {
  bool successful = false;
  std::string reason;
};
struct ParameterNames {  // GetParameters, GetParameterTypes and DescribeParameters requests
  std::vector<std::string> names;
};
struct ParameterValues {  // GetParameters response
  std::vector<ParameterValue> values;
};
struct ParameterTypes {  // GetParameterTypes response
  std::vector<uint8_t> types;
};
struct ParameterList {  // SetParameters and SetParametersAtomically requests
  std::vector<Parameter> parameters;
};
struct SetParametersResults {  // SetParameters response
  std::vector<SetParametersResult> results;
};
struct ListParametersRequest {
  std::vector<std::string> prefixes;
  uint64_t depth = 0;  // 0: recursive
};
struct ListParametersResult {  // ListParameters response
  std::vector<std::string> names, prefixes;
};
struct ParameterDescriptors {  // DescribeParameters response
  std::vector<ParameterDescriptor> descriptors;
};
struct Log {
  // rcl_interfaces/msg/Log's levels
  static constexpr uint8_t kDebug = 10, kInfo = 20, kWarn = 30, kError = 40, kFatal = 50;
  Ros2Time stamp;
  uint8_t level = kInfo;
  std::string name;  // the logger's: the node's name
  std::string msg, file, function;
  uint32_t line = 0;
};

// The names ROS 2 gives a type ("sensor_msgs/msg/Image") and its schema as rosbag2 stores it
// (encoding ros2msg: the definition, then each dependency after a line of 80 '=' and
// "MSG: package/Type").
template <typename M>
struct Type;

#define REACHCAST_CDR_TYPE(M, ros1, ros2)      \
  template <>                                  \
  struct Type<M> {                             \
    static constexpr const char* kRos1 = ros1; \
    static constexpr const char* kRos2 = ros2; \
    static const std::string& Schema();        \
  };
REACHCAST_CDR_TYPE(sensor_msgs::Image, "sensor_msgs/Image", "sensor_msgs/msg/Image")
REACHCAST_CDR_TYPE(sensor_msgs::CompressedImage, "sensor_msgs/CompressedImage", "sensor_msgs/msg/CompressedImage")
REACHCAST_CDR_TYPE(sensor_msgs::CameraInfo, "sensor_msgs/CameraInfo", "sensor_msgs/msg/CameraInfo")
REACHCAST_CDR_TYPE(sensor_msgs::Imu, "sensor_msgs/Imu", "sensor_msgs/msg/Imu")
REACHCAST_CDR_TYPE(sensor_msgs::MagneticField, "sensor_msgs/MagneticField", "sensor_msgs/msg/MagneticField")
REACHCAST_CDR_TYPE(sensor_msgs::FluidPressure, "sensor_msgs/FluidPressure", "sensor_msgs/msg/FluidPressure")
REACHCAST_CDR_TYPE(sensor_msgs::PointCloud2, "sensor_msgs/PointCloud2", "sensor_msgs/msg/PointCloud2")
REACHCAST_CDR_TYPE(std_msgs::String, "std_msgs/String", "std_msgs/msg/String")
// The live node's outputs. A ROS 2 Marker has fields ROS 1's lacks (texture_resource, texture,
// uv_coordinates, mesh_file): written empty, and skipped when read into the ROS 1 struct.
REACHCAST_CDR_TYPE(std_msgs::Float32MultiArray, "std_msgs/Float32MultiArray", "std_msgs/msg/Float32MultiArray")
REACHCAST_CDR_TYPE(visualization_msgs::MarkerArray, "visualization_msgs/MarkerArray",
                   "visualization_msgs/msg/MarkerArray")
REACHCAST_CDR_TYPE(diagnostic_msgs::DiagnosticArray, "diagnostic_msgs/DiagnosticArray",
                   "diagnostic_msgs/msg/DiagnosticArray")
// `play --clock`'s simulated time (the same fields on both: a builtin time).
REACHCAST_CDR_TYPE(rosgraph_msgs::Clock, "rosgraph_msgs/Clock", "rosgraph_msgs/msg/Clock")
// ROS 2 only (not in WithType: no ROS 1 type converts to them).
REACHCAST_CDR_TYPE(Log, "", "rcl_interfaces/msg/Log")
REACHCAST_CDR_TYPE(ParameterEvent, "", "rcl_interfaces/msg/ParameterEvent")
#undef REACHCAST_CDR_TYPE

// Calls f(M{}) for the study type named (ROS 1 or ROS 2 name); false when it is not one.
template <typename F>
bool WithType(const std::string& name, F&& f) {
  auto is = [&](auto tag) {
    using M = decltype(tag);
    return name == Type<M>::kRos1 || name == Type<M>::kRos2;
  };
#define REACHCAST_CDR_TRY(M) \
  if (is(M{})) {             \
    f(M{});                  \
    return true;             \
  }
  REACHCAST_CDR_TRY(sensor_msgs::Image)
  REACHCAST_CDR_TRY(sensor_msgs::CompressedImage)
  REACHCAST_CDR_TRY(sensor_msgs::CameraInfo)
  REACHCAST_CDR_TRY(sensor_msgs::Imu)
  REACHCAST_CDR_TRY(sensor_msgs::MagneticField)
  REACHCAST_CDR_TRY(sensor_msgs::FluidPressure)
  REACHCAST_CDR_TRY(sensor_msgs::PointCloud2)
  REACHCAST_CDR_TRY(std_msgs::String)
  REACHCAST_CDR_TRY(std_msgs::Float32MultiArray)
  REACHCAST_CDR_TRY(visualization_msgs::MarkerArray)
  REACHCAST_CDR_TRY(diagnostic_msgs::DiagnosticArray)
  REACHCAST_CDR_TRY(rosgraph_msgs::Clock)
#undef REACHCAST_CDR_TRY
  return false;
}

// The ROS 2 name of a ROS 1 type name or the reverse; empty when it is not a study type.
std::string Ros2Name(const std::string& ros1);
std::string Ros1Name(const std::string& ros2);

// Little-endian CDR with its encapsulation header.
template <typename M>
std::vector<uint8_t> Encode(const M& msg);

// Decodes a CDR payload (either byte order). InputError naming file, where (topic and time)
// and the field when the bytes do not hold the message (truncated, a length past the end, an
// unknown encapsulation). Trailing padding is allowed.
template <typename M>
M Decode(const uint8_t* data, size_t size, const std::string& file, const std::string& where);

// ROS 1's serialisation of the same types (a bag's message data), read with the same checks:
// every length against what the payload holds before anything is allocated (roscpp's own
// deserialiser sizes a vector from its length field before it checks it).
template <typename M>
M DecodeRos1(const uint8_t* data, size_t size, const std::string& file, const std::string& where);

}  // namespace cdr
}  // namespace reachcast
