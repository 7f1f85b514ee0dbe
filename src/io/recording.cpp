// The format-neutral recording API (recording.h): which format a path holds, the streams a
// read asks for and their check against a file's topics, and the dispatch of every operation
// to the format's own reader or writer, ros1_bag.cpp (ROS 1 bags) or rosbag2.cpp (MCAP).
#include "reachcast/io/recording.h"

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include "recording_internal.h"
#include "reachcast/core/error.h"
#include "reachcast/io/mcap.h"

namespace fs = std::filesystem;

namespace reachcast {

namespace recording {

std::vector<Wanted> WantedTopics(const RecordingReadOptions& o) {
  std::vector<Wanted> w;
  if (o.depth) {
    w.push_back({Stream::kDepth, "depth", o.topics.depth, "sensor_msgs/Image"});
    w.push_back({Stream::kDepthInfo, "depth_info", o.topics.depth_info, "sensor_msgs/CameraInfo"});
  }
  if (o.face) w.push_back({Stream::kFace, "face", o.topics.face, "sensor_msgs/PointCloud2"});
  if (o.imu) {
    w.push_back({Stream::kImu, "imu", o.topics.imu, "sensor_msgs/Imu"});
    w.push_back({Stream::kMag, "mag", o.topics.mag, "sensor_msgs/MagneticField", true});
    w.push_back({Stream::kPressure, "pressure", o.topics.pressure, "sensor_msgs/FluidPressure", true});
  }
  if (o.cues) w.push_back({Stream::kCue, "cue", o.topics.cue, "std_msgs/String"});
  return w;
}

std::map<std::string, Stream> ResolveTopics(const std::string& path, const RecordingReadOptions& options,
                                            const std::map<std::string, std::string>& present, bool ros2) {
  std::map<std::string, Stream> by_topic;
  for (const Wanted& w : WantedTopics(options)) {
    auto it = present.find(w.topic);
    if (it == present.end() && (options.tolerate_missing || w.optional)) {
      if (options.missing) options.missing->push_back(w.key);
      continue;
    }
    if (it == present.end()) {
      std::string list;
      for (const auto& [t, ty] : present) list += (list.empty() ? "" : ", ") + t;
      throw InputError(path, "topics." + w.key, w.topic,
                       std::string("no such topic in the ") + (ros2 ? "recording" : "bag") + " (topics present: " +
                           (list.empty() ? "none" : list) + "); map the recording's names with a topic map file");
    }
    const std::string expected = ros2 ? cdr::Ros2Name(w.ros1_type) : w.ros1_type;
    if (it->second != expected) {
      throw InputError(path, "topics." + w.key, w.topic, "has type " + it->second + ", expected " + expected);
    }
    by_topic[w.topic] = w.stream;
  }
  return by_topic;
}

std::vector<std::pair<TimeNs, TimeNs>> ReadRanges(const RecordingReadOptions& o) {
  if (!o.ranges.empty()) return o.ranges;
  return {{o.begin, o.end}};
}

}  // namespace recording

std::string RecordingCompressionToString(RecordingCompression c) {
  return std::string(NameOf(kRecordingCompressionNames, c));
}

std::optional<RecordingCompression> RecordingCompressionFromString(const std::string& s) {
  return FindName(kRecordingCompressionNames, s);
}

std::string RecordingFormatToString(RecordingFormat f) { return std::string(NameOf(kRecordingFormatNames, f)); }

std::optional<RecordingFormat> RecordingFormatFromString(const std::string& s) {
  return FindName(kRecordingFormatNames, s);
}

std::string RecordingFileName(const std::string& stem, RecordingFormat f) {
  return f == RecordingFormat::kMcap ? stem : stem + ".bag";
}

RecordingFormat DetectRecordingFormat(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "file", "missing", "no such file or folder");
  if (fs::is_directory(path, ec)) {
    Rosbag2Files(path);  // InputError when the folder holds no MCAP recording
    return RecordingFormat::kMcap;
  }
  if (HasMcapMagic(path)) return RecordingFormat::kMcap;
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw InputError(path, "", std::strerror(errno), "cannot open the recording");
  char head[13] = {0};
  const size_t n = std::fread(head, 1, sizeof(head), f);
  std::fclose(f);
  if (n == sizeof(head) && std::memcmp(head, "#ROSBAG V2.0\n", 13) == 0) return RecordingFormat::kRos1;
  std::string shown;
  for (size_t i = 0; i < n && i < 8; ++i) shown += std::isprint(static_cast<unsigned char>(head[i])) ? head[i] : '.';
  throw InputError(path, "format", shown,
                   "neither a ROS 1 bag (#ROSBAG V2.0) nor an MCAP file (rosbag2) nor a rosbag2 folder");
}

uint64_t RecordingBytes(const std::string& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) return fs::file_size(path, ec);
  uint64_t total = 0;
  for (const auto& e : fs::recursive_directory_iterator(path, ec)) {
    if (e.is_regular_file(ec)) total += e.file_size(ec);
  }
  return total;
}

struct RecordingWriter::Impl {
  std::string path;
  RecordingWriterOptions options;
  std::unique_ptr<recording::Ros1BagWriter> ros1;
  std::unique_ptr<Rosbag2Writer> rosbag2;
  bool open = false;

  template <typename M>
  void Put(const std::string& topic, TimeNs stamp, const M& msg) {
    RC_CHECK(open, "RecordingWriter used after Close()");
    if (rosbag2) {
      rosbag2->Write(topic, stamp, msg);
    } else {
      ros1->Write(topic, stamp, msg);
    }
  }
};

RecordingWriter::RecordingWriter(const std::string& path, const RecordingWriterOptions& options) : impl_(new Impl) {
  SettingProblem err;
  if (!options.topics.IsValid(&err)) throw InvalidSetting(path, err);
  impl_->path = path;
  impl_->options = options;
  if (options.format == RecordingFormat::kMcap) {
    impl_->rosbag2 = std::make_unique<Rosbag2Writer>(path, options.compression, options.chunk_threshold_bytes);
  } else {
    impl_->ros1 = std::make_unique<recording::Ros1BagWriter>(path, options.compression, options.chunk_threshold_bytes);
  }
  impl_->open = true;
}

// Each format's writer removes what it wrote when it goes unclosed.
RecordingWriter::~RecordingWriter() = default;

void RecordingWriter::Write(const CameraIntrinsics& info) {
  impl_->Put(impl_->options.topics.depth_info, info.stamp, ToRosCameraInfo(info));
}
void RecordingWriter::Write(const DepthFrame& frame) {
  impl_->Put(impl_->options.topics.depth, frame.stamp, ToRosImage(frame));
}
void RecordingWriter::Write(const FaceMesh& mesh) {
  impl_->Put(impl_->options.topics.face, mesh.stamp, ToRosFaceCloud(mesh));
}
void RecordingWriter::Write(const ImuReading& imu) { impl_->Put(impl_->options.topics.imu, imu.stamp, ToRosImu(imu)); }
void RecordingWriter::Write(const MagReading& mag) { impl_->Put(impl_->options.topics.mag, mag.stamp, ToRosMag(mag)); }
void RecordingWriter::Write(const PressureReading& p) {
  impl_->Put(impl_->options.topics.pressure, p.stamp, ToRosPressure(p));
}
void RecordingWriter::Write(const CueEvent& cue) {
  std_msgs::String msg;
  msg.data = CueToJson(cue);
  impl_->Put(impl_->options.topics.cue, cue.stamp, msg);
}

void RecordingWriter::Write(const std::string& topic, const CompressedColour& image) {
  impl_->Put(topic, image.stamp, ToRosCompressedImage(image));
}

void RecordingWriter::Write(const std::string& topic, const ColourImage& image, const std::string& encoding) {
  const size_t n = static_cast<size_t>(image.width) * image.height;
  RC_CHECK(image.rgb.size() == n * 3, "colour image data does not match its size");
  sensor_msgs::Image msg;
  msg.header.stamp.fromNSec(static_cast<uint64_t>(image.stamp));
  msg.header.frame_id = "rgb_camera_link";
  msg.width = static_cast<uint32_t>(image.width);
  msg.height = static_cast<uint32_t>(image.height);
  msg.encoding = encoding;
  const int channels = encoding == "rgba8" || encoding == "bgra8" ? 4 : 3;
  RC_CHECK(encoding == "rgb8" || encoding == "bgr8" || channels == 4, "colour encoding " + encoding);
  const bool bgr = encoding[0] == 'b';
  msg.step = static_cast<uint32_t>(image.width * channels);
  msg.data.resize(n * static_cast<size_t>(channels));
  for (size_t i = 0; i < n; ++i) {
    const uint8_t* p = &image.rgb[3 * i];
    uint8_t* q = &msg.data[static_cast<size_t>(channels) * i];
    q[0] = bgr ? p[2] : p[0];
    q[1] = p[1];
    q[2] = bgr ? p[0] : p[2];
    if (channels == 4) q[3] = 255;
  }
  impl_->Put(topic, image.stamp, msg);
}

void RecordingWriter::Close() {
  if (!impl_->open) return;
  impl_->open = false;
  if (impl_->rosbag2) {
    impl_->rosbag2->Close();
  } else {
    impl_->ros1->Close();
  }
}

void VisitRecording(const std::string& path, const RecordingReadOptions& options, RecordingVisitor& visitor) {
  SettingProblem err;
  if (!options.topics.IsValid(&err)) throw InvalidSetting(path, err);
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) {
    VisitRosbag2Recording(path, options, visitor);
  } else {
    recording::VisitRos1Bag(path, options, visitor);
  }
}

namespace {
struct Collector : RecordingVisitor {
  Recording* r;
  explicit Collector(Recording* rec) : r(rec) {}
  void OnDepthInfo(CameraIntrinsics&& v) override { r->depth_info.push_back(std::move(v)); }
  void OnDepth(DepthFrame&& v) override { r->depth.push_back(std::move(v)); }
  void OnFace(FaceMesh&& v) override { r->face.push_back(std::move(v)); }
  void OnImu(ImuReading&& v) override { r->imu.push_back(v); }
  void OnMag(MagReading&& v) override { r->mag.push_back(v); }
  void OnPressure(PressureReading&& v) override { r->pressure.push_back(v); }
  void OnCue(CueEvent&& v) override { r->cues.push_back(v); }
};
}  // namespace

Recording ReadRecording(const std::string& path, const RecordingReadOptions& options) {
  Recording rec;
  rec.source = path;
  Collector c(&rec);
  VisitRecording(path, options, c);
  return rec;
}

std::string RecordingSummary::TopicTable() const {
  std::string out;
  char b[256];
  for (const auto& t : topics) {
    std::snprintf(b, sizeof(b), "  %-24s %-28s %8llu msgs  %7.2f Hz\n", t.topic.c_str(), t.type.c_str(),
                  static_cast<unsigned long long>(t.count), t.median_interval_s > 0 ? 1.0 / t.median_interval_s : 0.0);
    out += b;
  }
  return out;
}

std::pair<TimeNs, TimeNs> RecordingTimeRange(const std::string& path) {
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) return Rosbag2TimeRange(path);
  return recording::Ros1BagTimeRange(path);
}

RecordingCheck CheckRecording(const std::string& path) {
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) return CheckRosbag2(path);
  return recording::CheckRos1Bag(path);
}

std::string RecordingCheck::Report() const {
  std::ostringstream s;
  if (format == RecordingFormat::kMcap) {
    s << path << ": sound (MCAP): " << files << " file" << (files == 1 ? "" : "s") << ", " << records << " records, "
      << chunks << " chunks decompressed with their CRCs and sizes, " << messages << " messages; the data section's "
      << "CRC checked in " << data_crcs << " of " << files << "; the summary's index and counts match the records";
  } else {
    s << path << ": sound (ROS 1 bag): every record's lengths checked, every chunk decompressed, " << messages
      << " messages read whole";
  }
  return s.str();
}

RecordingSummary SummarizeRecording(const std::string& path) {
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) return SummarizeRosbag2(path);
  return recording::SummarizeRos1Bag(path);
}

AddFacesSummary AddFaceMeshes(const std::string& in, const std::string& out, const std::string& colour_topic,
                              const TopicMap& topics, const std::function<FaceMesh(const ColourImage&)>& mesh,
                              const CompressedDecoder& decode) {
  if (DetectRecordingFormat(in) == RecordingFormat::kMcap) {
    return AddFaceMeshesToRosbag2(in, out, colour_topic, topics, mesh, decode);
  }
  return recording::AddFaceMeshesToRos1Bag(in, out, colour_topic, topics, mesh, decode);
}

}  // namespace reachcast
