#include "reachcast/io/bag.h"

#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <rosbag/view.h>
#include <ros/exception.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <cctype>
#include <cerrno>
#include <cstring>

#include "reachcast/io/mcap.h"

#include "recording_internal.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"

namespace fs = std::filesystem;

namespace reachcast {

namespace recording {

std::mutex& BagOpenMutex() {
  static std::mutex m;
  return m;
}

namespace {
// rosbag::Bag::close() writes the index; when that write fails (a full disk) it throws with
// the file still open, and ~Bag() would call close() again and throw from a destructor, which
// ends the process. Such a bag is kept here instead, never destroyed (its file descriptor is
// released at exit); the caller reports the failure and removes the partial file.
void Park(std::unique_ptr<rosbag::Bag> bag) {
  static auto* parked = new std::vector<std::unique_ptr<rosbag::Bag>>;
  parked->push_back(std::move(bag));
}
}  // namespace

SafeBag::SafeBag() {
  std::lock_guard<std::mutex> lock(BagOpenMutex());
  bag_ = std::make_unique<rosbag::Bag>();
}
SafeBag::~SafeBag() {
  std::lock_guard<std::mutex> lock(BagOpenMutex());
  if (bag_ && bag_->isOpen()) {
    try {
      bag_->close();
    } catch (...) {
    }
    if (bag_->isOpen()) {
      Park(std::move(bag_));
      return;
    }
  }
  bag_.reset();
}
void SafeBag::Open(const std::string& path, uint32_t mode) {
  std::lock_guard<std::mutex> lock(BagOpenMutex());
  bag_->open(path, mode);
}
void SafeBag::Close() {
  std::lock_guard<std::mutex> lock(BagOpenMutex());
  try {
    bag_->close();
  } catch (...) {
    if (bag_->isOpen()) {
      Park(std::move(bag_));
      bag_ = std::make_unique<rosbag::Bag>();
    }
    throw;
  }
}

void OpenForWriting(SafeBag& bag, const std::string& partial, const std::string& final_path) {
  try {
    bag.Open(partial, rosbag::bagmode::Write);
  } catch (const rosbag::BagException& e) {
    std::error_code ec;
    fs::remove(partial, ec);
    throw InputError(final_path, "create", e.what(), "cannot create the bag");
  }
}

std::vector<Wanted> WantedTopics(const BagReadOptions& o) {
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

std::map<std::string, Stream> ResolveTopics(const std::string& path, const BagReadOptions& options,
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
                       std::string("no such topic in the ") + (ros2 ? "recording" : "bag") +
                           " (topics present: " + (list.empty() ? "none" : list) +
                           "); map the recording's names with a topic map file");
    }
    const std::string expected = ros2 ? cdr::Ros2Name(w.ros1_type) : w.ros1_type;
    if (it->second != expected) {
      throw InputError(path, "topics." + w.key, w.topic, "has type " + it->second + ", expected " + expected);
    }
    by_topic[w.topic] = w.stream;
  }
  return by_topic;
}

std::vector<std::pair<TimeNs, TimeNs>> ReadRanges(const BagReadOptions& o) {
  if (!o.ranges.empty()) return o.ranges;
  return {{o.begin, o.end}};
}

}  // namespace recording

using recording::SafeBag;
using recording::Stream;

std::string BagCompressionToString(BagCompression c) {
  return c == BagCompression::kLZ4 ? "lz4" : c == BagCompression::kZstd ? "zstd" : "none";
}

std::optional<BagCompression> BagCompressionFromString(const std::string& s) {
  if (s == "lz4") return BagCompression::kLZ4;
  if (s == "zstd") return BagCompression::kZstd;
  if (s == "none") return BagCompression::kNone;
  return std::nullopt;
}

std::string RecordingFormatToString(RecordingFormat f) { return f == RecordingFormat::kMcap ? "mcap" : "ros1"; }

std::optional<RecordingFormat> RecordingFormatFromString(const std::string& s) {
  if (s == "ros1") return RecordingFormat::kRos1;
  if (s == "mcap") return RecordingFormat::kMcap;
  return std::nullopt;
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

// ---------------------------------------------------------------- writing

struct BagWriter::Impl {
  std::string path, partial;
  BagWriterOptions options;
  std::unique_ptr<SafeBag> bag;              // ROS 1
  std::unique_ptr<Rosbag2Writer> rosbag2;    // MCAP
  bool open = false;

  template <typename M>
  void Put(const std::string& topic, TimeNs stamp, const M& msg) {
    RC_CHECK(open, "BagWriter used after Close()");
    if (rosbag2) {
      rosbag2->Write(topic, stamp, msg);
      return;
    }
    ros::Time t;
    t.fromNSec(static_cast<uint64_t>(stamp));
    try {
      bag->get().write(topic, t, msg);
    } catch (const rosbag::BagException& e) {
      throw InputError(path, topic, FormatSecondsExact(stamp),
                       std::string("cannot write the bag (disk full or not writable?): ") + e.what());
    }
  }
};

BagWriter::BagWriter(const std::string& path, const BagWriterOptions& options) : impl_(new Impl) {
  std::string err;
  if (!options.topics.IsValid(&err)) throw InvalidSetting(path, err);
  impl_->path = path;
  impl_->partial = PartialPath(path);
  impl_->options = options;
  if (options.format == RecordingFormat::kMcap) {
    impl_->rosbag2 = std::make_unique<Rosbag2Writer>(path, options.compression, options.chunk_threshold_bytes);
    impl_->open = true;
    return;
  }
  if (options.compression == BagCompression::kZstd) {
    throw InputError(path, "compression", "zstd", "ROS 1 bags are compressed with lz4 or none (zstd is for MCAP)");
  }
  impl_->bag = std::make_unique<SafeBag>();
  recording::OpenForWriting(*impl_->bag, impl_->partial, path);
  impl_->bag->get().setCompression(options.compression == BagCompression::kLZ4 ? rosbag::compression::LZ4
                                                                          : rosbag::compression::Uncompressed);
  impl_->bag->get().setChunkThreshold(options.chunk_threshold_bytes);
  impl_->open = true;
}

BagWriter::~BagWriter() {
  // A writer destroyed without Close() (an error or exception on the way) leaves nothing
  // behind: a bag cut short must never look complete.
  if (!impl_ || !impl_->open) return;
  impl_->open = false;
  if (impl_->rosbag2) {
    impl_->rosbag2.reset();  // removes what it wrote
    return;
  }
  try {
    impl_->bag->Close();
  } catch (...) {
  }
  std::error_code ec;
  fs::remove(impl_->partial, ec);
}

void BagWriter::Write(const CameraIntrinsics& info) {
  impl_->Put(impl_->options.topics.depth_info, info.stamp, ToRosCameraInfo(info));
}
void BagWriter::Write(const DepthFrame& frame) {
  impl_->Put(impl_->options.topics.depth, frame.stamp, ToRosImage(frame));
}
void BagWriter::Write(const FaceMesh& mesh) { impl_->Put(impl_->options.topics.face, mesh.stamp, ToRosFaceCloud(mesh)); }
void BagWriter::Write(const ImuReading& imu) { impl_->Put(impl_->options.topics.imu, imu.stamp, ToRosImu(imu)); }
void BagWriter::Write(const MagReading& mag) { impl_->Put(impl_->options.topics.mag, mag.stamp, ToRosMag(mag)); }
void BagWriter::Write(const PressureReading& p) {
  impl_->Put(impl_->options.topics.pressure, p.stamp, ToRosPressure(p));
}
void BagWriter::Write(const CueEvent& cue) {
  std_msgs::String msg;
  msg.data = CueToJson(cue);
  impl_->Put(impl_->options.topics.cue, cue.stamp, msg);
}

void BagWriter::Write(const std::string& topic, const CompressedColour& image) {
  impl_->Put(topic, image.stamp, ToRosCompressedImage(image));
}

void BagWriter::Write(const std::string& topic, const ColourImage& image, const std::string& encoding) {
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

void BagWriter::Close() {
  if (!impl_->open) return;
  impl_->open = false;
  if (impl_->rosbag2) {
    impl_->rosbag2->Close();
    return;
  }
  try {
    impl_->bag->Close();
  } catch (const rosbag::BagException& e) {
    std::error_code ec;
    fs::remove(impl_->partial, ec);
    throw InputError(impl_->path, "close", e.what(), "cannot finish the bag (disk full?); nothing was left behind");
  }
  CommitAtomic(impl_->partial, impl_->path);
}

// ---------------------------------------------------------------- reading

namespace {

// Walks a bag's top-level records (format 2.0: header length, header fields, data length,
// data) and checks every length against the file, and every chunk's uncompressed size
// against what its compression can give, before rosbag sees the file: rosbag allocates from
// these fields as they come (a flipped bit asks it for 4 GiB).
void CheckBagRecords(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "file", std::strerror(errno), "cannot open the bag");
  in.seekg(0, std::ios::end);
  const uint64_t size = static_cast<uint64_t>(in.tellg());
  char magic[13];
  in.seekg(0);
  if (!in.read(magic, 13) || std::memcmp(magic, "#ROSBAG V2.0\n", 13) != 0) return;  // rosbag names it
  auto u32 = [](const char* p) {
    uint32_t v;
    std::memcpy(&v, p, 4);
    return v;
  };
  const auto truncated = [&](uint64_t at, const std::string& what) {
    return InputError(path, "index", "unreadable",
                      "the bag is truncated (a record at byte " + std::to_string(at) + " runs past the end: " + what +
                          ") or corrupt; the file was left untouched: 'rosbag reindex' on a copy recovers the "
                          "messages it holds");
  };
  constexpr uint64_t kMaxChunk = uint64_t{1} << 30;
  uint64_t pos = 13;
  std::string header;
  while (pos < size) {
    char len[4];
    if (size - pos < 4) throw truncated(pos, "header length");
    in.seekg(static_cast<std::streamoff>(pos));
    in.read(len, 4);
    const uint64_t header_len = u32(len);
    if (header_len > size - pos - 4) throw truncated(pos, "header of " + std::to_string(header_len) + " bytes");
    header.resize(header_len);
    in.read(header.data(), static_cast<std::streamsize>(header_len));
    if (size - pos - 4 - header_len < 4) throw truncated(pos, "data length");
    in.read(len, 4);
    const uint64_t data_len = u32(len);
    const uint64_t data_at = pos + 8 + header_len;
    if (data_len > size - data_at) throw truncated(pos, "data of " + std::to_string(data_len) + " bytes");
    // Header fields: length, name=value.
    char op = 0;
    std::string compression;
    uint64_t chunk_size = 0;
    for (size_t f = 0; f + 4 <= header.size();) {
      const uint64_t n = u32(&header[f]);
      if (n > header.size() - f - 4) {
        throw InputError(path, "record at byte " + std::to_string(pos) + " header field", std::to_string(n) + " bytes",
                         "longer than its header: the bag is corrupt");
      }
      const std::string field = header.substr(f + 4, static_cast<size_t>(n));
      const size_t eq = field.find('=');
      if (eq != std::string::npos) {
        const std::string name = field.substr(0, eq), value = field.substr(eq + 1);
        if (name == "op" && value.size() == 1) op = value[0];
        if (name == "compression") compression = value;
        if (name == "size" && value.size() == 4) chunk_size = u32(value.data());
      }
      f += 4 + static_cast<size_t>(n);
    }
    if (op == 0x05) {  // chunk: rosbag allocates `size` to decompress it
      const bool ok = compression == "none"  ? chunk_size == data_len
                      : compression == "lz4" ? chunk_size <= data_len * 255 + 4096
                                             : chunk_size <= kMaxChunk;
      if (!ok || chunk_size > kMaxChunk) {
        throw InputError(path, "chunk at byte " + std::to_string(pos) + " size", std::to_string(chunk_size),
                         "more than its " + std::to_string(data_len) + " bytes of " + compression +
                             " data can hold: the bag is corrupt");
      }
    }
    pos = data_at + data_len;
  }
}

}  // namespace

namespace recording {

void OpenForReading(SafeBag& bag, const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "file", "missing", "no such file");
  if (fs::is_directory(path, ec)) throw InputError(path, "file", "a folder", "is a folder, not a bag file");
  CheckBagRecords(path);
  try {
    bag.Open(path, rosbag::bagmode::Read);
  } catch (const rosbag::BagUnindexedException&) {
    throw InputError(path, "index", "missing",
                     "the bag is truncated or was not closed (no index); the file was left untouched: "
                     "'rosbag reindex' on a copy recovers the messages it holds");
  } catch (const rosbag::BagIOException& e) {
    throw InputError(path, "index", "unreadable",
                     std::string("the bag is truncated (it ends before its index) or unreadable; the file was left "
                                 "untouched: 'rosbag reindex' on a copy recovers the messages it holds (") +
                         e.what() + ")");
  } catch (const rosbag::BagFormatException& e) {
    throw InputError(path, "format", "", std::string("not a ROS bag (format 2.0) or corrupt: ") + e.what());
  } catch (const rosbag::BagException& e) {
    throw InputError(path, "bag", e.what(), "cannot read the bag");
  }
}

}  // namespace recording

using recording::OpenForReading;

void VisitBag(const std::string& path, const BagReadOptions& options, RecordingVisitor& visitor) {
  std::string err;
  if (!options.topics.IsValid(&err)) throw InvalidSetting(path, err);
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) {
    VisitRosbag2(path, options, visitor);
    return;
  }
  SafeBag safe;
  OpenForReading(safe, path);
  rosbag::Bag& bag = safe.get();
  try {
    // Check every requested topic exists with the right type before delivering anything.
    rosbag::View all(bag);
    std::map<std::string, std::string> present;
    for (const rosbag::ConnectionInfo* c : all.getConnections()) present[c->topic] = c->datatype;
    const std::map<std::string, Stream> by_topic = recording::ResolveTopics(path, options, present, false);
    std::vector<std::string> topics;
    for (const auto& [t, stream] : by_topic) topics.push_back(t);
    if (topics.empty()) return;
    auto to_ros = [](TimeNs t, const ros::Time& fallback) {
      if (t <= 0 || t == std::numeric_limits<TimeNs>::max()) return fallback;
      ros::Time r;
      r.fromNSec(static_cast<uint64_t>(t));
      return r;
    };
    rosbag::View view;
    for (const auto& [b, e] : recording::ReadRanges(options)) {
      view.addQuery(bag, rosbag::TopicQuery(topics), to_ros(b, ros::TIME_MIN), to_ros(e, ros::TIME_MAX));
    }
    std::vector<uint8_t> raw;
    for (const rosbag::MessageInstance& m : view) {
      const MsgContext ctx{path, m.getTopic()};
      auto get = [&](auto tag) { return recording::Decode<decltype(tag)>(m, path, &raw); };
      recording::Deliver(by_topic.at(m.getTopic()), ctx, static_cast<TimeNs>(m.getTime().toNSec()), get, visitor);
    }
  } catch (const InputError&) {
    throw;
  } catch (const rosbag::BagException& e) {
    throw InputError(path, "chunk", e.what(), "corrupt bag (a chunk or record could not be read)");
  } catch (const ros::Exception& e) {
    throw InputError(path, "message", e.what(), "corrupt message data");
  } catch (const std::bad_alloc&) {
    throw InputError(path, "record size", "impossible", "corrupt bag: a record claims more memory than there is");
  } catch (const std::exception& e) {
    throw InputError(path, "bag", e.what(), "cannot read the bag");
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

Recording ReadBag(const std::string& path, const BagReadOptions& options) {
  Recording rec;
  rec.source = path;
  Collector c(&rec);
  VisitBag(path, options, c);
  return rec;
}

std::string BagSummary::TopicTable() const {
  std::string out;
  char b[256];
  for (const auto& t : topics) {
    std::snprintf(b, sizeof(b), "  %-24s %-28s %8llu msgs  %7.2f Hz\n", t.topic.c_str(), t.type.c_str(),
                  static_cast<unsigned long long>(t.count), t.median_interval_s > 0 ? 1.0 / t.median_interval_s : 0.0);
    out += b;
  }
  return out;
}

std::pair<TimeNs, TimeNs> BagTimeRange(const std::string& path) {
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) return Rosbag2TimeRange(path);
  SafeBag safe;
  OpenForReading(safe, path);
  try {
    rosbag::View view(safe.get());
    if (view.size() == 0) return {0, 0};
    return {static_cast<TimeNs>(view.getBeginTime().toNSec()), static_cast<TimeNs>(view.getEndTime().toNSec())};
  } catch (const rosbag::BagException& e) {
    throw InputError(path, "index", e.what(), "corrupt bag");
  }
}

BagSummary SummarizeBag(const std::string& path) {
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) return SummarizeRosbag2(path);
  SafeBag safe;
  OpenForReading(safe, path);
  rosbag::Bag& bag = safe.get();
  BagSummary s;
  s.path = path;
  s.file_bytes = fs::file_size(path);
  try {
    rosbag::View view(bag);
    std::map<std::string, BagTopicSummary> topics;
    for (const rosbag::ConnectionInfo* c : view.getConnections()) {
      auto& t = topics[c->topic];
      t.topic = c->topic;
      t.type = c->datatype;
    }
    for (auto& [name, t] : topics) {
      rosbag::View tv(bag, rosbag::TopicQuery(name));
      t.count = tv.size();
      // Intervals from the index alone: no message is deserialised.
      std::vector<double> gaps;
      ros::Time prev;
      bool first = true;
      for (const rosbag::MessageInstance& m : tv) {
        if (!first) gaps.push_back((m.getTime() - prev).toSec());
        prev = m.getTime();
        first = false;
      }
      if (!gaps.empty()) {
        std::nth_element(gaps.begin(), gaps.begin() + gaps.size() / 2, gaps.end());
        t.median_interval_s = gaps[gaps.size() / 2];
      }
      s.topics.push_back(t);
    }
    if (view.size() > 0) {
      s.begin = static_cast<TimeNs>(view.getBeginTime().toNSec());
      s.end = static_cast<TimeNs>(view.getEndTime().toNSec());
    }
  } catch (const rosbag::BagException& e) {
    throw InputError(path, "index", e.what(), "corrupt bag");
  }
  return s;
}

}  // namespace reachcast

namespace reachcast {

AddFacesSummary AddFaceMeshesToBag(const std::string& in, const std::string& out, const std::string& colour_topic,
                                   const TopicMap& topics, const std::function<FaceMesh(const ColourImage&)>& mesh,
                                   const CompressedDecoder& decode) {
  if (DetectRecordingFormat(in) == RecordingFormat::kMcap) {
    return AddFaceMeshesToRosbag2(in, out, colour_topic, topics, mesh, decode);
  }
  SafeBag src;
  OpenForReading(src, in);
  AddFacesSummary s;
  bool has_colour = false, compressed = false;
  {
    rosbag::View all(src.get());
    for (const rosbag::ConnectionInfo* c : all.getConnections()) {
      if (c->topic == topics.face) {
        throw InputError(in, "topic", topics.face, "the bag already has a face mesh stream; refusing to add another");
      }
      if (c->topic == colour_topic) {
        if (c->datatype != "sensor_msgs/Image" && c->datatype != "sensor_msgs/CompressedImage") {
          throw InputError(in, colour_topic, c->datatype,
                           "the colour topic must carry sensor_msgs/Image or sensor_msgs/CompressedImage");
        }
        compressed = c->datatype == "sensor_msgs/CompressedImage";
        if (compressed && !decode) throw InputError(in, colour_topic, c->datatype, "no decoder for compressed images given");
        has_colour = true;
      }
    }
  }
  if (!has_colour) throw InputError(in, "topic", colour_topic, "no such topic in the bag (the colour stream)");
  const std::string partial = PartialPath(out);
  {
    SafeBag dst;
    recording::OpenForWriting(dst, partial, out);
    dst.get().setCompression(rosbag::compression::LZ4);
    // On any failure the partial copy goes (its close may fail too on a full disk).
    auto abandon = [&] {
      try {
        dst.Close();
      } catch (...) {
      }
      std::error_code ec;
      fs::remove(partial, ec);
    };
    auto put = [&](auto&&... args) {
      try {
        dst.get().write(args...);
      } catch (const rosbag::BagException& e) {
        throw InputError(out, "write", e.what(), "cannot write the copy (disk full?); nothing was left behind");
      }
    };
    try {
      rosbag::View view(src.get());
      std::vector<uint8_t> raw;
      for (const rosbag::MessageInstance& m : view) {
        put(m.getTopic(), m.getTime(), m, m.getConnectionHeader());
        ++s.messages;
        if (m.getTopic() != colour_topic) continue;
        ColourImage c;
        if (compressed) {
          c = decode(FromRosCompressedImage(recording::Decode<sensor_msgs::CompressedImage>(m, in, &raw)), in, colour_topic);
        } else {
          c = FromRosColourImage(recording::Decode<sensor_msgs::Image>(m, in, &raw), {in, colour_topic});
        }
        FaceMesh f = mesh(c);
        f.stamp = c.stamp;
        ++s.colour_frames;
        s.faces += f.detected();
        put(topics.face, m.getTime(), ToRosFaceCloud(f));
      }
    } catch (const rosbag::BagException& e) {
      abandon();
      throw InputError(in, "bag", e.what(), "cannot read the bag (truncated or corrupt?)");
    } catch (...) {
      abandon();
      throw;
    }
    try {
      dst.Close();
    } catch (const rosbag::BagException& e) {
      abandon();
      throw InputError(out, "close", e.what(), "cannot finish the copy (disk full?); nothing was left behind");
    }
  }
  src.Close();
  CommitAtomic(partial, out);
  return s;
}

}  // namespace reachcast
