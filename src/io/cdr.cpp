// ROS 2's CDR serialisation (cdr.h) of the study's messages, and the bounded ROS 1 decoder that
// checks every length before it allocates.
#include "cdr.h"

#include <array>
#include <cstring>
#include <type_traits>

#include "reachcast/core/error.h"

namespace reachcast {
namespace cdr {

namespace {

const std::string kSep = "\n" + std::string(80, '=') + "\n";

// ROS 2 definitions (Humble and later; the fields are the same in every release since Foxy).
const char* kTimeMsg = "int32 sec\nuint32 nanosec\n";
const char* kHeaderMsg = "builtin_interfaces/Time stamp\nstring frame_id\n";
const char* kVector3Msg = "float64 x\nfloat64 y\nfloat64 z\n";
const char* kQuaternionMsg = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";

std::string Dep(const char* name, const char* text) { return kSep + "MSG: " + name + "\n" + text; }
std::string HeaderDeps() { return Dep("std_msgs/Header", kHeaderMsg) + Dep("builtin_interfaces/Time", kTimeMsg); }

// Writes CDR fields; the same Fields() functions drive the reader and the writer.
class Writer {
 public:
  Writer() : b_{0x00, 0x01, 0x00, 0x00} {}
  bool ros1() const { return false; }
  std::vector<uint8_t> Take() { return std::move(b_); }
  template <typename T>
  void Prim(const T& v, const char*) {
    while ((b_.size() - 4) % sizeof(T) != 0) b_.push_back(0);
    uint8_t raw[sizeof(T)];
    std::memcpy(raw, &v, sizeof(T));
    b_.insert(b_.end(), raw, raw + sizeof(T));
  }
  void Str(const std::string& s, const char* f) {
    Prim<uint32_t>(static_cast<uint32_t>(s.size() + 1), f);
    b_.insert(b_.end(), s.begin(), s.end());
    b_.push_back(0);
  }
  template <typename V>
  void Seq(const V& v, const char* f) {  // sequence of primitives
    Prim<uint32_t>(static_cast<uint32_t>(v.size()), f);
    for (const auto& x : v) Prim(x, f);
  }
  void Blob(const std::vector<uint8_t>& v, const char* f) {
    Prim<uint32_t>(static_cast<uint32_t>(v.size()), f);
    b_.insert(b_.end(), v.begin(), v.end());
  }
  template <typename A>
  void Arr(const A& a, const char* f) {
    for (const auto& x : a) Prim(x, f);
  }
  template <typename V, typename F>
  void Structs(const V& v, const char* f, F&& each) {
    Prim<uint32_t>(static_cast<uint32_t>(v.size()), f);
    for (const auto& x : v) each(*this, const_cast<typename V::value_type&>(x));
  }

 private:
  std::vector<uint8_t> b_;
};

// Reads CDR, or (ros1) ROS 1's serialisation: the same fields, little-endian, unaligned, no
// encapsulation header, strings without their NUL, and header.seq before the stamp.
class Reader {
 public:
  Reader(const uint8_t* p, size_t n, const std::string& file, const std::string& where, bool ros1 = false)
      : p_(p), n_(n), file_(file), where_(where), ros1_(ros1) {
    if (ros1) return;
    if (n < 4) Fail("encapsulation", std::to_string(n) + " bytes", "too short for a CDR payload");
    if (p[0] != 0 || (p[1] != 0 && p[1] != 1)) {
      char b[16];
      std::snprintf(b, sizeof(b), "0x%02x%02x", p[0], p[1]);
      Fail("encapsulation", b, "not plain CDR (0x0000 big-endian or 0x0001 little-endian)");
    }
    swap_ = p[1] == 0;
    pos_ = 4;
  }
  [[noreturn]] void Fail(const std::string& field, const std::string& value, const std::string& problem) const {
    throw InputError(file_, where_ + " " + field, value, problem);
  }
  void Need(uint64_t k, const char* f) const {
    if (k > n_ - pos_) {
      Fail(f, std::to_string(k) + " bytes at byte " + std::to_string(pos_),
           "past the end of the CDR payload (" + std::to_string(n_) + " bytes): truncated or not this message type");
    }
  }
  bool ros1() const { return ros1_; }
  template <typename T>
  void Prim(T& v, const char* f) {
    while (!ros1_ && (pos_ - 4) % sizeof(T) != 0 && pos_ < n_) ++pos_;
    Need(sizeof(T), f);
    uint8_t raw[sizeof(T)];
    std::memcpy(raw, p_ + pos_, sizeof(T));
    if (swap_) {
      for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(raw[i], raw[sizeof(T) - 1 - i]);
    }
    std::memcpy(&v, raw, sizeof(T));
    pos_ += sizeof(T);
  }
  uint32_t Count(const char* f, size_t element_bytes) {
    uint32_t n = 0;
    Prim(n, f);
    // Each element takes at least element_bytes: a count the payload cannot hold is refused
    // before anything is allocated.
    if (static_cast<uint64_t>(n) * element_bytes > n_ - pos_) {
      Fail(f, std::to_string(n) + " elements",
           "more than the payload's remaining " + std::to_string(n_ - pos_) + " bytes hold");
    }
    return n;
  }
  void Str(std::string& s, const char* f) {
    const uint32_t n = Count(f, 1);
    const char* q = reinterpret_cast<const char*>(p_ + pos_);
    pos_ += n;
    s.assign(q, !ros1_ && n > 0 && q[n - 1] == '\0' ? n - 1 : n);
  }
  template <typename V>
  void Seq(V& v, const char* f) {
    const uint32_t n = Count(f, sizeof(typename V::value_type));
    v.resize(n);
    for (auto& x : v) Prim(x, f);
  }
  void Blob(std::vector<uint8_t>& v, const char* f) {
    const uint32_t n = Count(f, 1);
    v.assign(p_ + pos_, p_ + pos_ + n);
    pos_ += n;
  }
  template <typename A>
  void Arr(A& a, const char* f) {
    for (auto& x : a) Prim(x, f);
  }
  template <typename V, typename F>
  void Structs(V& v, const char* f, F&& each) {
    const uint32_t n = Count(f, 4);
    v.resize(n);
    for (auto& x : v) each(*this, x);
  }

 private:
  const uint8_t* p_;
  size_t n_;
  size_t pos_ = 0;
  bool swap_ = false;
  const std::string& file_;
  const std::string& where_;
  bool ros1_ = false;
};

template <typename IO>
void TimeFields(IO& io, ros::Time& t) {
  int32_t sec = static_cast<int32_t>(t.sec);
  uint32_t nsec = t.nsec;
  io.Prim(sec, "header.stamp.sec");
  io.Prim(nsec, "header.stamp.nanosec");
  t.sec = static_cast<uint32_t>(sec);
  t.nsec = nsec;
}

template <typename IO>
void HeaderFields(IO& io, std_msgs::Header& h) {
  if constexpr (std::is_same_v<IO, Reader>) {
    if (io.ros1()) io.Prim(h.seq, "header.seq");
  }
  TimeFields(io, h.stamp);
  io.Str(h.frame_id, "header.frame_id");
}

template <typename IO>
void Vec3(IO& io, geometry_msgs::Vector3& v, const char* f) {
  io.Prim(v.x, f);
  io.Prim(v.y, f);
  io.Prim(v.z, f);
}

template <typename IO>
void Fields(IO& io, sensor_msgs::Image& m) {
  HeaderFields(io, m.header);
  io.Prim(m.height, "height");
  io.Prim(m.width, "width");
  io.Str(m.encoding, "encoding");
  io.Prim(m.is_bigendian, "is_bigendian");
  io.Prim(m.step, "step");
  io.Blob(m.data, "data");
}

template <typename IO>
void Fields(IO& io, sensor_msgs::CompressedImage& m) {
  HeaderFields(io, m.header);
  io.Str(m.format, "format");
  io.Blob(m.data, "data");
}

template <typename IO>
void Fields(IO& io, sensor_msgs::CameraInfo& m) {
  HeaderFields(io, m.header);
  io.Prim(m.height, "height");
  io.Prim(m.width, "width");
  io.Str(m.distortion_model, "distortion_model");
  io.Seq(m.D, "d");
  io.Arr(m.K, "k");
  io.Arr(m.R, "r");
  io.Arr(m.P, "p");
  io.Prim(m.binning_x, "binning_x");
  io.Prim(m.binning_y, "binning_y");
  io.Prim(m.roi.x_offset, "roi.x_offset");
  io.Prim(m.roi.y_offset, "roi.y_offset");
  io.Prim(m.roi.height, "roi.height");
  io.Prim(m.roi.width, "roi.width");
  io.Prim(m.roi.do_rectify, "roi.do_rectify");
}

template <typename IO>
void Fields(IO& io, sensor_msgs::Imu& m) {
  HeaderFields(io, m.header);
  io.Prim(m.orientation.x, "orientation.x");
  io.Prim(m.orientation.y, "orientation.y");
  io.Prim(m.orientation.z, "orientation.z");
  io.Prim(m.orientation.w, "orientation.w");
  io.Arr(m.orientation_covariance, "orientation_covariance");
  Vec3(io, m.angular_velocity, "angular_velocity");
  io.Arr(m.angular_velocity_covariance, "angular_velocity_covariance");
  Vec3(io, m.linear_acceleration, "linear_acceleration");
  io.Arr(m.linear_acceleration_covariance, "linear_acceleration_covariance");
}

template <typename IO>
void Fields(IO& io, sensor_msgs::MagneticField& m) {
  HeaderFields(io, m.header);
  Vec3(io, m.magnetic_field, "magnetic_field");
  io.Arr(m.magnetic_field_covariance, "magnetic_field_covariance");
}

template <typename IO>
void Fields(IO& io, sensor_msgs::FluidPressure& m) {
  HeaderFields(io, m.header);
  io.Prim(m.fluid_pressure, "fluid_pressure");
  io.Prim(m.variance, "variance");
}

template <typename IO>
void Fields(IO& io, sensor_msgs::PointCloud2& m) {
  HeaderFields(io, m.header);
  io.Prim(m.height, "height");
  io.Prim(m.width, "width");
  io.Structs(m.fields, "fields", [](IO& s, sensor_msgs::PointField& f) {
    s.Str(f.name, "fields.name");
    s.Prim(f.offset, "fields.offset");
    s.Prim(f.datatype, "fields.datatype");
    s.Prim(f.count, "fields.count");
  });
  io.Prim(m.is_bigendian, "is_bigendian");
  io.Prim(m.point_step, "point_step");
  io.Prim(m.row_step, "row_step");
  io.Blob(m.data, "data");
  io.Prim(m.is_dense, "is_dense");
}

template <typename IO>
void Fields(IO& io, std_msgs::String& m) {
  io.Str(m.data, "data");
}

template <typename IO>
void Fields(IO& io, std_msgs::Float32MultiArray& m) {
  io.Structs(m.layout.dim, "layout.dim", [](IO& s, std_msgs::MultiArrayDimension& d) {
    s.Str(d.label, "layout.dim.label");
    s.Prim(d.size, "layout.dim.size");
    s.Prim(d.stride, "layout.dim.stride");
  });
  io.Prim(m.layout.data_offset, "layout.data_offset");
  io.Seq(m.data, "data");
}

template <typename IO, typename P>
void Point(IO& io, P& p, const char* f) {
  io.Prim(p.x, f);
  io.Prim(p.y, f);
  io.Prim(p.z, f);
}

template <typename IO>
void Colour(IO& io, std_msgs::ColorRGBA& c, const char* f) {
  io.Prim(c.r, f);
  io.Prim(c.g, f);
  io.Prim(c.b, f);
  io.Prim(c.a, f);
}

template <typename IO>
void Fields(IO& io, visualization_msgs::Marker& m) {
  HeaderFields(io, m.header);
  io.Str(m.ns, "markers.ns");
  io.Prim(m.id, "markers.id");
  io.Prim(m.type, "markers.type");
  io.Prim(m.action, "markers.action");
  Point(io, m.pose.position, "markers.pose.position");
  io.Prim(m.pose.orientation.x, "markers.pose.orientation");
  io.Prim(m.pose.orientation.y, "markers.pose.orientation");
  io.Prim(m.pose.orientation.z, "markers.pose.orientation");
  io.Prim(m.pose.orientation.w, "markers.pose.orientation");
  Point(io, m.scale, "markers.scale");
  Colour(io, m.color, "markers.color");
  io.Prim(m.lifetime.sec, "markers.lifetime.sec");
  uint32_t nsec = static_cast<uint32_t>(m.lifetime.nsec);
  io.Prim(nsec, "markers.lifetime.nanosec");
  m.lifetime.nsec = static_cast<int32_t>(nsec);
  io.Prim(m.frame_locked, "markers.frame_locked");
  io.Structs(m.points, "markers.points", [](IO& s, geometry_msgs::Point& p) { Point(s, p, "markers.points"); });
  io.Structs(m.colors, "markers.colors", [](IO& s, std_msgs::ColorRGBA& c) { Colour(s, c, "markers.colors"); });
  if (!io.ros1()) {  // ROS 2 only: a texture and a mesh file, which the node leaves empty
    std::string texture_resource;
    io.Str(texture_resource, "markers.texture_resource");
    sensor_msgs::CompressedImage texture;
    Fields(io, texture);
    std::vector<std::array<float, 2>> uv;
    io.Structs(uv, "markers.uv_coordinates",
               [](IO& s, std::array<float, 2>& c) { s.Arr(c, "markers.uv_coordinates"); });
  }
  io.Str(m.text, "markers.text");
  io.Str(m.mesh_resource, "markers.mesh_resource");
  if (!io.ros1()) {
    std::string filename;
    std::vector<uint8_t> data;
    io.Str(filename, "markers.mesh_file.filename");
    io.Blob(data, "markers.mesh_file.data");
  }
  io.Prim(m.mesh_use_embedded_materials, "markers.mesh_use_embedded_materials");
}

template <typename IO>
void Fields(IO& io, visualization_msgs::MarkerArray& m) {
  io.Structs(m.markers, "markers", [](IO& s, visualization_msgs::Marker& k) { Fields(s, k); });
}

template <typename IO>
void Fields(IO& io, diagnostic_msgs::DiagnosticArray& m) {
  HeaderFields(io, m.header);
  io.Structs(m.status, "status", [](IO& s, diagnostic_msgs::DiagnosticStatus& d) {
    s.Prim(d.level, "status.level");
    s.Str(d.name, "status.name");
    s.Str(d.message, "status.message");
    s.Str(d.hardware_id, "status.hardware_id");
    s.Structs(d.values, "status.values", [](IO& t, diagnostic_msgs::KeyValue& kv) {
      t.Str(kv.key, "status.values.key");
      t.Str(kv.value, "status.values.value");
    });
  });
}

template <typename IO>
void Fields(IO& io, rosgraph_msgs::Clock& m) {
  int32_t sec = static_cast<int32_t>(m.clock.sec);
  uint32_t nsec = m.clock.nsec;
  io.Prim(sec, "clock.sec");
  io.Prim(nsec, "clock.nanosec");
  m.clock.sec = static_cast<uint32_t>(sec);
  m.clock.nsec = nsec;
}

template <typename IO>
void Stamp(IO& io, Ros2Time& t) {
  io.Prim(t.sec, "stamp.sec");
  io.Prim(t.nanosec, "stamp.nanosec");
}

template <typename IO>
void Strings(IO& io, std::vector<std::string>& v, const char* f) {
  io.Structs(v, f, [f](IO& s, std::string& x) { s.Str(x, f); });
}

template <typename IO>
void Fields(IO& io, Log& m) {
  Stamp(io, m.stamp);
  io.Prim(m.level, "level");
  io.Str(m.name, "name");
  io.Str(m.msg, "msg");
  io.Str(m.file, "file");
  io.Str(m.function, "function");
  io.Prim(m.line, "line");
}

template <typename IO>
void ValueFields(IO& io, ParameterValue& v) {
  io.Prim(v.type, "parameter.value.type");
  io.Prim(v.bool_value, "parameter.value.bool_value");
  io.Prim(v.integer_value, "parameter.value.integer_value");
  io.Prim(v.double_value, "parameter.value.double_value");
  io.Str(v.string_value, "parameter.value.string_value");
  io.Blob(v.byte_array_value, "parameter.value.byte_array_value");
  io.Blob(v.bool_array_value, "parameter.value.bool_array_value");
  io.Seq(v.integer_array_value, "parameter.value.integer_array_value");
  io.Seq(v.double_array_value, "parameter.value.double_array_value");
  Strings(io, v.string_array_value, "parameter.value.string_array_value");
}

template <typename IO>
void Fields(IO& io, Parameter& p) {
  io.Str(p.name, "parameter.name");
  ValueFields(io, p.value);
}

template <typename IO>
void Fields(IO& io, ParameterNames& m) {
  Strings(io, m.names, "names");
}

template <typename IO>
void Fields(IO& io, ParameterValues& m) {
  io.Structs(m.values, "values", [](IO& s, ParameterValue& v) { ValueFields(s, v); });
}

template <typename IO>
void Fields(IO& io, ParameterTypes& m) {
  io.Blob(m.types, "types");
}

template <typename IO>
void Fields(IO& io, ParameterList& m) {
  io.Structs(m.parameters, "parameters", [](IO& s, Parameter& p) { Fields(s, p); });
}

template <typename IO>
void ResultFields(IO& io, SetParametersResult& r) {
  io.Prim(r.successful, "result.successful");
  io.Str(r.reason, "result.reason");
}

template <typename IO>
void Fields(IO& io, SetParametersResults& m) {
  io.Structs(m.results, "results", [](IO& s, SetParametersResult& r) { ResultFields(s, r); });
}

template <typename IO>
void Fields(IO& io, SetParametersResult& m) {  // SetParametersAtomically response
  ResultFields(io, m);
}

template <typename IO>
void Fields(IO& io, ListParametersRequest& m) {
  Strings(io, m.prefixes, "prefixes");
  io.Prim(m.depth, "depth");
}

template <typename IO>
void Fields(IO& io, ListParametersResult& m) {
  Strings(io, m.names, "result.names");
  Strings(io, m.prefixes, "result.prefixes");
}

template <typename IO>
void Fields(IO& io, ParameterDescriptors& m) {
  io.Structs(m.descriptors, "descriptors", [](IO& s, ParameterDescriptor& d) {
    s.Str(d.name, "descriptor.name");
    s.Prim(d.type, "descriptor.type");
    s.Str(d.description, "descriptor.description");
    s.Str(d.additional_constraints, "descriptor.additional_constraints");
    s.Prim(d.read_only, "descriptor.read_only");
    s.Prim(d.dynamic_typing, "descriptor.dynamic_typing");
    s.Structs(d.floating_point_range, "descriptor.floating_point_range", [](IO& t, FloatingPointRange& r) {
      t.Prim(r.from_value, "from_value");
      t.Prim(r.to_value, "to_value");
      t.Prim(r.step, "step");
    });
    s.Structs(d.integer_range, "descriptor.integer_range", [](IO& t, IntegerRange& r) {
      t.Prim(r.from_value, "from_value");
      t.Prim(r.to_value, "to_value");
      t.Prim(r.step, "step");
    });
  });
}

template <typename IO>
void Fields(IO& io, ParameterEvent& m) {
  Stamp(io, m.stamp);
  io.Str(m.node, "node");
  for (auto* list : {&m.new_parameters, &m.changed_parameters, &m.deleted_parameters}) {
    io.Structs(*list, "parameters", [](IO& s, Parameter& p) { Fields(s, p); });
  }
}

}  // namespace

#define REACHCAST_CDR_SCHEMA(M, text)    \
  const std::string& Type<M>::Schema() { \
    static const std::string s = text;   \
    return s;                            \
  }

REACHCAST_CDR_SCHEMA(sensor_msgs::Image,
                     std::string("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
                                 "uint8 is_bigendian\nuint32 step\nuint8[] data\n") +
                         HeaderDeps())
REACHCAST_CDR_SCHEMA(sensor_msgs::CompressedImage,
                     std::string("std_msgs/Header header\nstring format\nuint8[] data\n") + HeaderDeps())
REACHCAST_CDR_SCHEMA(sensor_msgs::CameraInfo,
                     std::string("std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
                                 "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
                                 "uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n") +
                         HeaderDeps() +
                         Dep("sensor_msgs/RegionOfInterest",
                             "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"))
REACHCAST_CDR_SCHEMA(sensor_msgs::Imu,
                     std::string("std_msgs/Header header\ngeometry_msgs/Quaternion orientation\n"
                                 "float64[9] orientation_covariance\ngeometry_msgs/Vector3 angular_velocity\n"
                                 "float64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n"
                                 "float64[9] linear_acceleration_covariance\n") +
                         HeaderDeps() + Dep("geometry_msgs/Quaternion", kQuaternionMsg) +
                         Dep("geometry_msgs/Vector3", kVector3Msg))
REACHCAST_CDR_SCHEMA(sensor_msgs::MagneticField,
                     std::string("std_msgs/Header header\ngeometry_msgs/Vector3 magnetic_field\n"
                                 "float64[9] magnetic_field_covariance\n") +
                         HeaderDeps() + Dep("geometry_msgs/Vector3", kVector3Msg))
REACHCAST_CDR_SCHEMA(sensor_msgs::FluidPressure,
                     std::string("std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n") + HeaderDeps())
REACHCAST_CDR_SCHEMA(
    sensor_msgs::PointCloud2,
    std::string("std_msgs/Header header\nuint32 height\nuint32 width\nsensor_msgs/PointField[] fields\n"
                "bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\nbool is_dense\n") +
        HeaderDeps() +
        Dep("sensor_msgs/PointField",
            "uint8 INT8 = 1\nuint8 UINT8 = 2\nuint8 INT16 = 3\nuint8 UINT16 = 4\nuint8 INT32 = 5\n"
            "uint8 UINT32 = 6\nuint8 FLOAT32 = 7\nuint8 FLOAT64 = 8\n"
            "string name\nuint32 offset\nuint8 datatype\nuint32 count\n"))
REACHCAST_CDR_SCHEMA(std_msgs::String, std::string("string data\n"))
REACHCAST_CDR_SCHEMA(std_msgs::Float32MultiArray,
                     std::string("std_msgs/MultiArrayLayout layout\nfloat32[] data\n") +
                         Dep("std_msgs/MultiArrayLayout", "std_msgs/MultiArrayDimension[] dim\nuint32 data_offset\n") +
                         Dep("std_msgs/MultiArrayDimension", "string label\nuint32 size\nuint32 stride\n"))
REACHCAST_CDR_SCHEMA(
    visualization_msgs::MarkerArray,
    std::string("visualization_msgs/Marker[] markers\n") +
        Dep("visualization_msgs/Marker",
            "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
            "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
            "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
            "int32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
            "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
            "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
            "builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n"
            "std_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\n"
            "visualization_msgs/UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n"
            "visualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials\n") +
        HeaderDeps() +
        Dep("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n") +
        Dep("geometry_msgs/Point", kVector3Msg) + Dep("geometry_msgs/Quaternion", kQuaternionMsg) +
        Dep("geometry_msgs/Vector3", kVector3Msg) +
        Dep("std_msgs/ColorRGBA", "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n") +
        Dep("builtin_interfaces/Duration", kTimeMsg) +
        Dep("sensor_msgs/CompressedImage", "std_msgs/Header header\nstring format\nuint8[] data\n") +
        Dep("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v\n") +
        Dep("visualization_msgs/MeshFile", "string filename\nuint8[] data\n"))
REACHCAST_CDR_SCHEMA(diagnostic_msgs::DiagnosticArray,
                     std::string("std_msgs/Header header\ndiagnostic_msgs/DiagnosticStatus[] status\n") + HeaderDeps() +
                         Dep("diagnostic_msgs/DiagnosticStatus",
                             "byte OK=0\nbyte WARN=1\nbyte ERROR=2\nbyte STALE=3\nbyte level\nstring name\n"
                             "string message\nstring hardware_id\ndiagnostic_msgs/KeyValue[] values\n") +
                         Dep("diagnostic_msgs/KeyValue", "string key\nstring value\n"))
REACHCAST_CDR_SCHEMA(rosgraph_msgs::Clock,
                     std::string("builtin_interfaces/Time clock\n") + Dep("builtin_interfaces/Time", kTimeMsg))
REACHCAST_CDR_SCHEMA(Log, std::string("byte DEBUG=10\nbyte INFO=20\nbyte WARN=30\nbyte ERROR=40\nbyte FATAL=50\n"
                                      "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\n"
                                      "string file\nstring function\nuint32 line\n") +
                              Dep("builtin_interfaces/Time", kTimeMsg))
REACHCAST_CDR_SCHEMA(
    ParameterEvent,
    std::string("builtin_interfaces/Time stamp\nstring node\nParameter[] new_parameters\n"
                "Parameter[] changed_parameters\nParameter[] deleted_parameters\n") +
        Dep("builtin_interfaces/Time", kTimeMsg) +
        Dep("rcl_interfaces/Parameter", "string name\nParameterValue value\n") +
        Dep("rcl_interfaces/ParameterValue",
            "uint8 type\nbool bool_value\nint64 integer_value\nfloat64 double_value\nstring string_value\n"
            "byte[] byte_array_value\nbool[] bool_array_value\nint64[] integer_array_value\n"
            "float64[] double_array_value\nstring[] string_array_value\n"))
#undef REACHCAST_CDR_SCHEMA

std::string Ros2Name(const std::string& ros1) {
  std::string out;
  WithType(ros1, [&](auto m) { out = Type<decltype(m)>::kRos2; });
  return out;
}

std::string Ros1Name(const std::string& ros2) {
  std::string out;
  WithType(ros2, [&](auto m) { out = Type<decltype(m)>::kRos1; });
  return out;
}

template <typename M>
std::vector<uint8_t> Encode(const M& msg) {
  Writer w;
  Fields(w, const_cast<M&>(msg));
  return w.Take();
}

template <typename M>
M Decode(const uint8_t* data, size_t size, const std::string& file, const std::string& where) {
  Reader r(data, size, file, where);
  M m;
  Fields(r, m);
  return m;
}

template <typename M>
M DecodeRos1(const uint8_t* data, size_t size, const std::string& file, const std::string& where) {
  Reader r(data, size, file, where, true);
  M m;
  Fields(r, m);
  return m;
}

#define REACHCAST_CDR_INSTANTIATE(M)                                                    \
  template std::vector<uint8_t> Encode<M>(const M&);                                    \
  template M Decode<M>(const uint8_t*, size_t, const std::string&, const std::string&); \
  template M DecodeRos1<M>(const uint8_t*, size_t, const std::string&, const std::string&);
REACHCAST_CDR_INSTANTIATE(sensor_msgs::Image)
REACHCAST_CDR_INSTANTIATE(sensor_msgs::CompressedImage)
REACHCAST_CDR_INSTANTIATE(sensor_msgs::CameraInfo)
REACHCAST_CDR_INSTANTIATE(sensor_msgs::Imu)
REACHCAST_CDR_INSTANTIATE(sensor_msgs::MagneticField)
REACHCAST_CDR_INSTANTIATE(sensor_msgs::FluidPressure)
REACHCAST_CDR_INSTANTIATE(sensor_msgs::PointCloud2)
REACHCAST_CDR_INSTANTIATE(std_msgs::String)
REACHCAST_CDR_INSTANTIATE(std_msgs::Float32MultiArray)
REACHCAST_CDR_INSTANTIATE(visualization_msgs::MarkerArray)
REACHCAST_CDR_INSTANTIATE(diagnostic_msgs::DiagnosticArray)
REACHCAST_CDR_INSTANTIATE(rosgraph_msgs::Clock)
REACHCAST_CDR_INSTANTIATE(Log)
REACHCAST_CDR_INSTANTIATE(ParameterEvent)
REACHCAST_CDR_INSTANTIATE(ParameterNames)
REACHCAST_CDR_INSTANTIATE(ParameterValues)
REACHCAST_CDR_INSTANTIATE(ParameterTypes)
REACHCAST_CDR_INSTANTIATE(ParameterList)
REACHCAST_CDR_INSTANTIATE(SetParametersResults)
REACHCAST_CDR_INSTANTIATE(SetParametersResult)
REACHCAST_CDR_INSTANTIATE(ListParametersRequest)
REACHCAST_CDR_INSTANTIATE(ListParametersResult)
REACHCAST_CDR_INSTANTIATE(ParameterDescriptors)
#undef REACHCAST_CDR_INSTANTIATE

}  // namespace cdr
}  // namespace reachcast
