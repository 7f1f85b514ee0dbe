// ROS 1 bags (format 2.0) through Debian's rosbag: opening them safely from several threads,
// checking a file's records before rosbag allocates from them, reading the streams a recording
// holds, summarising, writing, and adding face meshes. recording.cpp dispatches here by format.
#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <rosbag/view.h>
#include <ros/exception.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>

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

Ros1BagWriter::Ros1BagWriter(const std::string& path, RecordingCompression compression, uint64_t chunk_threshold)
    : path_(path), partial_(PartialPath(path)) {
  if (compression == RecordingCompression::kZstd) {
    throw InputError(path, "compression", "zstd", "ROS 1 bags are compressed with lz4 or none (zstd is for MCAP)");
  }
  OpenForWriting(bag_, partial_, path);
  bag_.get().setCompression(compression == RecordingCompression::kLZ4 ? rosbag::compression::LZ4
                                                                      : rosbag::compression::Uncompressed);
  bag_.get().setChunkThreshold(static_cast<uint32_t>(chunk_threshold));
  open_ = true;
}

Ros1BagWriter::~Ros1BagWriter() {
  // A writer destroyed without Close() (an error or exception on the way) leaves nothing
  // behind: a bag cut short must never look complete.
  if (!open_) return;
  try {
    bag_.Close();
  } catch (...) {
  }
  std::error_code ec;
  fs::remove(partial_, ec);
}

void Ros1BagWriter::Close() {
  if (!open_) return;
  open_ = false;
  try {
    bag_.Close();
  } catch (const rosbag::BagException& e) {
    std::error_code ec;
    fs::remove(partial_, ec);
    throw InputError(path_, "close", e.what(), "cannot finish the bag (disk full?); nothing was left behind");
  }
  CommitAtomic(partial_, path_);
}

void VisitRos1Bag(const std::string& path, const RecordingReadOptions& options, RecordingVisitor& visitor) {
  SafeBag safe;
  OpenForReading(safe, path);
  rosbag::Bag& bag = safe.get();
  try {
    // Check every requested topic exists with the right type before delivering anything.
    rosbag::View all(bag);
    std::map<std::string, std::string> present;
    for (const rosbag::ConnectionInfo* c : all.getConnections()) present[c->topic] = c->datatype;
    const std::map<std::string, Stream> by_topic = ResolveTopics(path, options, present, false);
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
    for (const auto& [b, e] : ReadRanges(options)) {
      view.addQuery(bag, rosbag::TopicQuery(topics), to_ros(b, ros::TIME_MIN), to_ros(e, ros::TIME_MAX));
    }
    std::vector<uint8_t> raw;
    for (const rosbag::MessageInstance& m : view) {
      const MsgContext ctx{path, m.getTopic()};
      auto get = [&](auto tag) { return Decode<decltype(tag)>(m, path, &raw); };
      Deliver(by_topic.at(m.getTopic()), ctx, static_cast<TimeNs>(m.getTime().toNSec()), get, visitor);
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

RecordingCheck CheckRos1Bag(const std::string& path) {
  RecordingCheck out;
  out.path = path;
  out.format = RecordingFormat::kRos1;
  out.files = 1;
  SafeBag safe;
  OpenForReading(safe, path);  // every top-level record's lengths walked first (CheckBagRecords)
  std::string topic = "(none yet)";
  TimeNs at = 0;
  try {
    rosbag::View all(safe.get());
    std::vector<uint8_t> raw;
    for (const rosbag::MessageInstance& m : all) {
      topic = m.getTopic();
      at = static_cast<TimeNs>(m.getTime().toNSec());
      raw.resize(m.size());
      ros::serialization::OStream s(raw.data(), static_cast<uint32_t>(raw.size()));
      m.write(s);  // the chunk decompressed, the message's bytes read whole
      ++out.messages;
    }
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw InputError(path, "message after " + topic + " @ " + FormatSecondsExact(at), e.what(),
                     "corrupt bag: this message's chunk or record cannot be read");
  }
  return out;
}

std::pair<TimeNs, TimeNs> Ros1BagTimeRange(const std::string& path) {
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

RecordingSummary SummarizeRos1Bag(const std::string& path) {
  SafeBag safe;
  OpenForReading(safe, path);
  rosbag::Bag& bag = safe.get();
  RecordingSummary s;
  s.path = path;
  s.file_bytes = fs::file_size(path);
  try {
    rosbag::View view(bag);
    std::map<std::string, TopicSummary> topics;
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

AddFacesSummary AddFaceMeshesToRos1Bag(const std::string& in, const std::string& out, const std::string& colour_topic,
                                       const TopicMap& topics, const std::function<FaceMesh(const ColourImage&)>& mesh,
                                       const CompressedDecoder& decode) {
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
        if (compressed && !decode)
          throw InputError(in, colour_topic, c->datatype, "no decoder for compressed images given");
        has_colour = true;
      }
    }
  }
  if (!has_colour) throw InputError(in, "topic", colour_topic, "no such topic in the bag (the colour stream)");
  const std::string partial = PartialPath(out);
  {
    SafeBag dst;
    OpenForWriting(dst, partial, out);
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
          c = decode(FromRosCompressedImage(Decode<sensor_msgs::CompressedImage>(m, in, &raw)), in, colour_topic);
        } else {
          c = FromRosColourImage(Decode<sensor_msgs::Image>(m, in, &raw), {in, colour_topic});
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

}  // namespace recording
}  // namespace reachcast
