// ROS 2 recordings: rosbag2's MCAP storage (a folder with metadata.yaml and NAME_0.mcap, or a
// bare .mcap file), messages in CDR (cdr.h), and the conversion to and from ROS 1 bags.
#include <rosbag/exceptions.h>
#include <rosbag/view.h>
#include <ros/exception.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/files.h"
#include "reachcast/io/mcap.h"
#include "recording_internal.h"

namespace fs = std::filesystem;

namespace reachcast {

std::string Rosbag2OfferedQos(bool reliable, bool transient_local) {
  // rmw's enums: reliability 1 reliable, 2 best effort; durability 1 transient local, 2
  // volatile; history 3 unknown (the writer's depth is not announced).
  return std::string("- history: 3\n  depth: 0\n  reliability: ") + (reliable ? "1" : "2") +
         "\n  durability: " + (transient_local ? "1" : "2") +
         "\n  deadline:\n    sec: 9223372036\n"
         "    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n"
         "  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: "
         "false";
}

namespace {

// The QoS rosbag2 records for a sensor topic when the publisher's is unknown (reliable,
// volatile, infinite deadline and lifespan), as the YAML list it stores per topic.
const std::string kOfferedQos = Rosbag2OfferedQos(true, false);

McapCompression ToMcap(RecordingCompression c) {
  switch (c) {
    case RecordingCompression::kLZ4: return McapCompression::kLZ4;
    case RecordingCompression::kZstd: return McapCompression::kZstd;
    case RecordingCompression::kNone: break;
  }
  return McapCompression::kNone;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// Natural order of rosbag2's split files: NAME_2.mcap before NAME_10.mcap.
bool SplitOrder(const std::string& a, const std::string& b) {
  auto index = [](const std::string& s) {
    const std::string stem = fs::path(s).stem().string();
    const size_t u = stem.rfind('_');
    if (u == std::string::npos) return -1L;
    try {
      return std::stol(stem.substr(u + 1));
    } catch (...) {
      return -1L;
    }
  };
  const long ia = index(a), ib = index(b);
  return ia != ib ? ia < ib : a < b;
}

uint64_t ToLogTime(TimeNs t) { return t <= 0 ? 0 : static_cast<uint64_t>(t); }

}  // namespace

std::vector<std::string> Rosbag2Files(const std::string& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec)) return {path};
  const fs::path dir(path);
  std::vector<std::string> files;
  const fs::path meta = dir / "metadata.yaml";
  if (fs::exists(meta, ec)) {
    YAML::Node root;
    try {
      root = YAML::LoadFile(meta.string());
    } catch (const YAML::Exception& e) {
      throw InputError(meta.string(), "yaml", e.what(), "not valid YAML");
    }
    const YAML::Node info = root["rosbag2_bagfile_information"];
    if (!info || !info.IsMap()) {
      throw InputError(meta.string(), "rosbag2_bagfile_information", "missing", "not a rosbag2 metadata file");
    }
    const std::string storage = info["storage_identifier"] ? info["storage_identifier"].as<std::string>("") : "";
    if (storage != "mcap") {
      throw InputError(meta.string(), "storage_identifier", storage,
                       "only rosbag2's mcap storage is read (convert an sqlite3 recording with `ros2 bag convert`)");
    }
    if (info["compression_format"] && !info["compression_format"].as<std::string>("").empty()) {
      throw InputError(meta.string(), "compression_format", info["compression_format"].as<std::string>(""),
                       "rosbag2's file-level compression is not read; MCAP's own chunk compression is");
    }
    const YAML::Node rel = info["relative_file_paths"];
    if (!rel || !rel.IsSequence() || rel.size() == 0) {
      throw InputError(meta.string(), "relative_file_paths", "missing", "lists no files");
    }
    for (const YAML::Node& n : rel) {
      const std::string name = n.as<std::string>("");
      // Older rosbag2 releases wrote the paths with the folder's name in front.
      fs::path p = dir / name;
      if (!fs::exists(p, ec) && fs::exists(dir.parent_path() / name, ec)) p = dir.parent_path() / name;
      if (!fs::exists(p, ec)) p = dir / fs::path(name).filename();
      if (!fs::exists(p, ec)) {
        throw InputError(meta.string(), "relative_file_paths", name, "no such file beside metadata.yaml");
      }
      files.push_back(p.string());
    }
    return files;
  }
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.is_regular_file(ec) && e.path().extension() == ".mcap") files.push_back(e.path().string());
  }
  if (files.empty()) {
    throw InputError(path, "folder", "no metadata.yaml, no .mcap", "not a rosbag2 recording");
  }
  std::sort(files.begin(), files.end(), SplitOrder);
  return files;
}

// ---------------------------------------------------------------- writing

struct Rosbag2Writer::Impl {
  std::string path;                         // the recording: a folder, or a file ending in .mcap
  std::string mcap;                         // the MCAP file being written (its own .partial until closed)
  std::unique_ptr<AtomicDirectory> folder;  // PATH.partial/ until closed, for a folder
  std::unique_ptr<McapWriter> writer;
  struct Topic {
    uint16_t channel;
    std::string type;
    uint64_t count = 0;
    std::string offered_qos;  // the YAML list metadata.yaml and the channel carry
  };
  std::map<std::string, Topic> topics;
  std::map<std::string, uint16_t> schemas;  // by type name
  uint64_t messages = 0, first = 0, last = 0;
  bool open = false;

  void Abandon() {
    writer.reset();  // removes its partial file
    folder.reset();  // removes the staging folder
    open = false;
  }

  std::string MetadataYaml() const {
    YAML::Emitter y;
    const uint64_t duration = messages > 0 ? last - first : 0;
    auto nanos = [&](const char* key, uint64_t v) {
      y << YAML::Key << key << YAML::Value << YAML::BeginMap;
      y << YAML::Key << (std::string(key) == "duration" ? "nanoseconds" : "nanoseconds_since_epoch") << YAML::Value
        << v;
      y << YAML::EndMap;
    };
    const std::string file = fs::path(mcap).filename().string();  // relative to the folder
    y << YAML::BeginMap << YAML::Key << "rosbag2_bagfile_information" << YAML::Value << YAML::BeginMap;
    y << YAML::Key << "version" << YAML::Value << 5;
    y << YAML::Key << "storage_identifier" << YAML::Value << "mcap";
    nanos("duration", duration);
    nanos("starting_time", first);
    y << YAML::Key << "message_count" << YAML::Value << messages;
    y << YAML::Key << "topics_with_message_count" << YAML::Value << YAML::BeginSeq;
    for (const auto& [name, t] : topics) {
      y << YAML::BeginMap << YAML::Key << "topic_metadata" << YAML::Value << YAML::BeginMap;
      y << YAML::Key << "name" << YAML::Value << name;
      y << YAML::Key << "type" << YAML::Value << t.type;
      y << YAML::Key << "serialization_format" << YAML::Value << "cdr";
      y << YAML::Key << "offered_qos_profiles" << YAML::Value << YAML::DoubleQuoted << t.offered_qos;
      y << YAML::EndMap;
      y << YAML::Key << "message_count" << YAML::Value << t.count << YAML::EndMap;
    }
    y << YAML::EndSeq;
    y << YAML::Key << "compression_format" << YAML::Value << YAML::DoubleQuoted << "";
    y << YAML::Key << "compression_mode" << YAML::Value << YAML::DoubleQuoted << "";
    y << YAML::Key << "relative_file_paths" << YAML::Value << YAML::BeginSeq << file << YAML::EndSeq;
    y << YAML::Key << "files" << YAML::Value << YAML::BeginSeq << YAML::BeginMap;
    y << YAML::Key << "path" << YAML::Value << file;
    nanos("starting_time", first);
    nanos("duration", duration);
    y << YAML::Key << "message_count" << YAML::Value << messages;
    y << YAML::EndMap << YAML::EndSeq;
    y << YAML::EndMap << YAML::EndMap;
    return std::string(y.c_str()) + "\n";
  }
};

Rosbag2Writer::Rosbag2Writer(const std::string& path, RecordingCompression compression, uint64_t chunk_bytes)
    : impl_(new Impl) {
  Impl& w = *impl_;
  w.path = path;
  if (!EndsWith(path, ".mcap")) {
    // An earlier recording of the same name is replaced whole once this one is finished.
    w.folder = std::make_unique<AtomicDirectory>(path, [](const std::string& p) {
      std::error_code ec;
      if (fs::exists(fs::path(p) / "metadata.yaml", ec)) return true;
      for (const auto& e : fs::directory_iterator(p, ec)) {
        if (e.path().extension() != ".mcap") return false;
      }
      return true;
    });
    w.mcap = *w.folder / (fs::path(path).filename().string() + "_0.mcap");
  } else {
    w.mcap = path;
  }
  McapWriterOptions o;
  o.profile = "ros2";
  o.library = "reachcast rosbag2 writer";
  o.compression = ToMcap(compression);
  o.chunk_size = chunk_bytes;
  w.writer = std::make_unique<McapWriter>(w.mcap, o);  // on failure the folder's destructor cleans up
  w.open = true;
}

Rosbag2Writer::~Rosbag2Writer() {
  if (impl_ && impl_->open) impl_->Abandon();
}

void Rosbag2Writer::WriteRaw(const std::string& topic, const std::string& type, const std::string& schema,
                             TimeNs log_time, TimeNs publish_time, const uint8_t* data, size_t size,
                             const std::map<std::string, std::string>& channel_metadata) {
  Impl& w = *impl_;
  RC_CHECK(w.open, "Rosbag2Writer used after Close()");
  try {
    auto it = w.topics.find(topic);
    if (it == w.topics.end()) {
      auto s = w.schemas.find(type);
      if (s == w.schemas.end()) s = w.schemas.emplace(type, w.writer->AddSchema(type, "ros2msg", schema)).first;
      std::map<std::string, std::string> meta = channel_metadata;
      if (!meta.count("offered_qos_profiles")) meta["offered_qos_profiles"] = kOfferedQos;
      it = w.topics
               .emplace(topic, Impl::Topic{w.writer->AddChannel(s->second, topic, "cdr", meta), type, 0,
                                           meta["offered_qos_profiles"]})
               .first;
    } else if (it->second.type != type) {
      throw InputError(w.path, topic, type, "the topic already carries " + it->second.type);
    }
    const uint64_t t = ToLogTime(log_time);
    w.writer->Write(it->second.channel, t, ToLogTime(publish_time), data, size);
    ++it->second.count;
    w.first = w.messages == 0 ? t : std::min(w.first, t);
    w.last = w.messages == 0 ? t : std::max(w.last, t);
    ++w.messages;
  } catch (...) {
    w.Abandon();
    throw;
  }
}

void Rosbag2Writer::Close() {
  Impl& w = *impl_;
  if (!w.open) return;
  try {
    w.writer->Close();
    w.writer.reset();
    if (w.folder) {
      WriteFileAtomic(*w.folder / "metadata.yaml", w.MetadataYaml());
      w.folder->Commit();
    }
    w.open = false;
  } catch (...) {
    w.Abandon();
    throw;
  }
}

// ---------------------------------------------------------------- reading

namespace {

struct Files {
  std::vector<std::unique_ptr<McapReader>> readers;
};

Files OpenAll(const std::string& path) {
  Files f;
  for (const std::string& file : Rosbag2Files(path)) {
    f.readers.push_back(std::make_unique<McapReader>(file));
  }
  return f;
}

// topic -> schema name (the ROS 2 type), over every file; a topic with two types or a
// channel not in CDR is an InputError.
std::map<std::string, std::string> TopicTypes(const Files& files) {
  std::map<std::string, std::string> present;
  for (const auto& r : files.readers) {
    for (const auto& [id, ch] : r->channels()) {
      auto s = r->schemas().find(ch.schema_id);
      const std::string type = s == r->schemas().end() ? "" : s->second.name;
      auto [it, fresh] = present.emplace(ch.topic, type);
      if (!fresh && it->second != type) {
        throw InputError(r->path(), "channel " + std::to_string(id) + " (" + ch.topic + ")", type,
                         "the topic also carries " + it->second);
      }
    }
  }
  return present;
}

}  // namespace

void VisitRosbag2Recording(const std::string& path, const RecordingReadOptions& options, RecordingVisitor& visitor) {
  const Files files = OpenAll(path);
  const std::map<std::string, recording::Stream> by_topic =
      recording::ResolveTopics(path, options, TopicTypes(files), true);
  if (by_topic.empty()) return;
  std::vector<std::pair<uint64_t, uint64_t>> ranges;
  for (const auto& [b, e] : recording::ReadRanges(options)) {
    if (e < 0 || e < b) continue;
    ranges.emplace_back(ToLogTime(b), static_cast<uint64_t>(e));
  }
  if (ranges.empty()) return;
  for (const auto& r : files.readers) {
    std::set<uint16_t> channels;
    std::map<uint16_t, recording::Stream> stream_of;
    for (const auto& [id, ch] : r->channels()) {
      auto it = by_topic.find(ch.topic);
      if (it == by_topic.end()) continue;
      if (ch.message_encoding != "cdr") {
        throw InputError(r->path(), "channel " + std::to_string(id) + " (" + ch.topic + ") message_encoding",
                         ch.message_encoding, "ROS 2 messages are read in cdr");
      }
      channels.insert(id);
      stream_of[id] = it->second;
    }
    if (channels.empty()) continue;
    r->ReadMessages(channels, ranges, [&](const McapMessageView& m) {
      const McapChannel& ch = r->channels().at(m.channel_id);
      const MsgContext ctx{r->path(), ch.topic};
      const TimeNs t = static_cast<TimeNs>(std::min<uint64_t>(m.log_time, std::numeric_limits<TimeNs>::max()));
      auto get = [&](auto tag) {
        return cdr::Decode<decltype(tag)>(m.data, m.size, r->path(), ch.topic + " @ " + FormatSecondsExact(t));
      };
      recording::Deliver(stream_of.at(m.channel_id), ctx, t, get, visitor);
    });
  }
}

RecordingCheck CheckRosbag2(const std::string& path) {
  RecordingCheck out;
  out.path = path;
  out.format = RecordingFormat::kMcap;
  for (const std::string& file : Rosbag2Files(path)) {  // metadata.yaml read, every file named there
    const McapReader r(file);
    const McapReader::Check c = r.CheckEveryRecord();
    ++out.files;
    out.records += c.records;
    out.chunks += c.chunks;
    out.messages += c.messages;
    out.data_crcs += c.data_crc;
  }
  return out;
}

RecordingSummary SummarizeRosbag2(const std::string& path) {
  const Files files = OpenAll(path);
  RecordingSummary s;
  s.path = path;
  s.file_bytes = RecordingBytes(path);
  std::map<std::string, std::vector<uint64_t>> times;
  std::map<std::string, TopicSummary> topics;
  bool any = false;
  for (const auto& r : files.readers) {
    for (const auto& [id, ch] : r->channels()) {
      TopicSummary& t = topics[ch.topic];
      t.topic = ch.topic;
      auto sc = r->schemas().find(ch.schema_id);
      t.type = sc == r->schemas().end() ? "" : sc->second.name;
      std::vector<uint64_t> lt = r->LogTimes(id);
      t.count += lt.size();
      auto& all = times[ch.topic];
      all.insert(all.end(), lt.begin(), lt.end());
    }
    const McapStatistics& st = r->statistics();
    if (st.message_count > 0) {
      const TimeNs b = static_cast<TimeNs>(st.message_start_time), e = static_cast<TimeNs>(st.message_end_time);
      s.begin = any ? std::min(s.begin, b) : b;
      s.end = any ? std::max(s.end, e) : e;
      any = true;
    }
  }
  for (auto& [name, t] : topics) {
    std::vector<uint64_t>& lt = times[name];
    std::sort(lt.begin(), lt.end());
    std::vector<double> gaps;
    for (size_t i = 1; i < lt.size(); ++i) gaps.push_back(static_cast<double>(lt[i] - lt[i - 1]) * 1e-9);
    if (!gaps.empty()) {
      std::nth_element(gaps.begin(), gaps.begin() + static_cast<long>(gaps.size() / 2), gaps.end());
      t.median_interval_s = gaps[gaps.size() / 2];
    }
    s.topics.push_back(t);
  }
  return s;
}

std::pair<TimeNs, TimeNs> Rosbag2TimeRange(const std::string& path) {
  const Files files = OpenAll(path);
  bool any = false;
  TimeNs b = 0, e = 0;
  for (const auto& r : files.readers) {
    const McapStatistics& st = r->statistics();
    if (st.message_count == 0) continue;
    b = any ? std::min(b, static_cast<TimeNs>(st.message_start_time)) : static_cast<TimeNs>(st.message_start_time);
    e = any ? std::max(e, static_cast<TimeNs>(st.message_end_time)) : static_cast<TimeNs>(st.message_end_time);
    any = true;
  }
  return {b, e};
}

AddFacesSummary AddFaceMeshesToRosbag2(const std::string& in, const std::string& out, const std::string& colour_topic,
                                       const TopicMap& topics, const std::function<FaceMesh(const ColourImage&)>& mesh,
                                       const CompressedDecoder& decode) {
  if (EndsWith(out, ".bag")) {
    throw InputError(out, "output", out,
                     "the input is a rosbag2 recording, and so is the copy: name a folder or a .mcap file "
                     "(reachcast convert turns it into a ROS 1 bag afterwards)");
  }
  const Files files = OpenAll(in);
  const std::map<std::string, std::string> present = TopicTypes(files);
  if (present.count(topics.face)) {
    throw InputError(in, "topic", topics.face, "the recording already has a face mesh stream; refusing to add another");
  }
  auto colour = present.find(colour_topic);
  if (colour == present.end())
    throw InputError(in, "topic", colour_topic, "no such topic in the recording (the colour stream)");
  const bool compressed = colour->second == cdr::Type<sensor_msgs::CompressedImage>::kRos2;
  if (colour->second != cdr::Type<sensor_msgs::Image>::kRos2 && !compressed) {
    throw InputError(in, colour_topic, colour->second,
                     "the colour topic must carry sensor_msgs/msg/Image or sensor_msgs/msg/CompressedImage");
  }
  if (compressed && !decode)
    throw InputError(in, colour_topic, colour->second, "no decoder for compressed images given");
  AddFacesSummary s;
  Rosbag2Writer w(out, RecordingCompression::kLZ4, RecordingWriterOptions{}.chunk_threshold_bytes);
  for (const auto& r : files.readers) {
    r->ReadMessages({}, {}, [&](const McapMessageView& m) {
      const McapChannel& ch = r->channels().at(m.channel_id);
      const McapSchema& sc = r->schemas().at(ch.schema_id);
      w.WriteRaw(ch.topic, sc.name, sc.data, static_cast<TimeNs>(m.log_time), static_cast<TimeNs>(m.publish_time),
                 m.data, m.size, ch.metadata);
      ++s.messages;
      if (ch.topic != colour_topic) return;
      const std::string where = ch.topic + " @ " + FormatSecondsExact(static_cast<TimeNs>(m.log_time));
      const ColourImage c =
          compressed
              ? decode(
                    FromRosCompressedImage(cdr::Decode<sensor_msgs::CompressedImage>(m.data, m.size, r->path(), where)),
                    r->path(), colour_topic)
              : FromRosColourImage(cdr::Decode<sensor_msgs::Image>(m.data, m.size, r->path(), where),
                                   {r->path(), colour_topic});
      FaceMesh f = mesh(c);
      f.stamp = c.stamp;
      ++s.colour_frames;
      s.faces += f.detected();
      w.Write(topics.face, static_cast<TimeNs>(m.log_time), ToRosFaceCloud(f));
    });
  }
  w.Close();
  return s;
}

// ---------------------------------------------------------------- serialised messages

void VisitSerialized(const std::string& path, const std::function<bool(const SerializedMessage&)>& f,
                     std::map<std::string, uint64_t>* skipped) {
  if (DetectRecordingFormat(path) == RecordingFormat::kMcap) {
    const Files files = OpenAll(path);
    bool go = true;
    for (const auto& r : files.readers) {
      if (!go) break;
      r->ReadMessages({}, {}, [&](const McapMessageView& m) {
        if (!go) return;
        const McapChannel& ch = r->channels().at(m.channel_id);
        auto sc = r->schemas().find(ch.schema_id);
        const std::string type = sc == r->schemas().end() ? "" : sc->second.name;
        if (ch.message_encoding != "cdr") {
          if (skipped) ++(*skipped)[ch.topic + " (" + type + " in " + ch.message_encoding + ")"];
          return;
        }
        go = f(SerializedMessage{ch.topic, type, static_cast<TimeNs>(m.log_time), m.data, m.size});
      });
    }
    return;
  }
  recording::SafeBag bag;
  recording::OpenForReading(bag, path);
  try {
    rosbag::View view(bag.get());
    std::vector<uint8_t> raw;
    for (const rosbag::MessageInstance& m : view) {
      const TimeNs t = static_cast<TimeNs>(m.getTime().toNSec());
      bool go = true;
      const bool known = cdr::WithType(m.getDataType(), [&](auto tag) {
        using M = decltype(tag);
        const std::vector<uint8_t> b = cdr::Encode(recording::Decode<M>(m, path, &raw));
        const std::string type = cdr::Type<M>::kRos2;
        go = f(SerializedMessage{m.getTopic(), type, t, b.data(), b.size()});
      });
      if (!known && skipped) ++(*skipped)[m.getTopic() + " (" + m.getDataType() + ")"];
      if (!go) break;
    }
  } catch (const rosbag::BagException& e) {
    throw InputError(path, "bag", e.what(), "cannot read the bag (truncated or corrupt?)");
  } catch (const ros::Exception& e) {
    throw InputError(path, "message", e.what(), "corrupt message data");
  }
}

struct SerializedWriter::Impl {
  Rosbag2Writer w;
  uint64_t messages = 0;
  Impl(const std::string& path, RecordingCompression c) : w(path, c, RecordingWriterOptions{}.chunk_threshold_bytes) {}
};

SerializedWriter::SerializedWriter(const std::string& path, RecordingCompression compression)
    : impl_(std::make_unique<Impl>(path, compression)) {}
SerializedWriter::~SerializedWriter() = default;

void SerializedWriter::Write(const std::string& topic, const std::string& ros2_type, TimeNs log_time,
                             const uint8_t* data, size_t size, const std::string& offered_qos) {
  std::string schema;
  cdr::WithType(ros2_type, [&](auto tag) { schema = cdr::Type<decltype(tag)>::Schema(); });
  std::map<std::string, std::string> meta;
  if (!offered_qos.empty()) meta["offered_qos_profiles"] = offered_qos;
  impl_->w.WriteRaw(topic, ros2_type, schema, log_time, log_time, data, size, meta);
  ++impl_->messages;
}

uint64_t SerializedWriter::messages() const { return impl_->messages; }
void SerializedWriter::Close() { impl_->w.Close(); }

// ---------------------------------------------------------------- conversion

ConvertSummary ConvertRecording(const std::string& in, const std::string& out, const ConvertOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  ConvertSummary s;
  s.from = DetectRecordingFormat(in);
  s.in_bytes = RecordingBytes(in);
  std::error_code ec;
  if (fs::equivalent(in, out, ec)) throw InputError(out, "output", in, "the output is the input; choose another path");
  std::map<std::string, uint64_t> skipped;  // "topic (type)"
  auto unknown = [&](const std::string& file, const std::string& topic, const std::string& type) {
    if (!options.skip_unknown) {
      throw InputError(file, topic, type,
                       "not one of the study's message types, so it cannot be converted; --skip-unknown leaves such "
                       "topics out");
    }
    ++skipped[topic + " (" + type + ")"];
  };
  if (s.from == RecordingFormat::kRos1 && options.to == RecordingFormat::kMcap) {
    recording::SafeBag bag;
    recording::OpenForReading(bag, in);
    Rosbag2Writer w(out, options.compression, RecordingWriterOptions{}.chunk_threshold_bytes);
    try {
      rosbag::View view(bag.get());
      std::vector<uint8_t> raw;
      for (const rosbag::MessageInstance& m : view) {
        const TimeNs t = static_cast<TimeNs>(m.getTime().toNSec());
        const bool known = cdr::WithType(m.getDataType(), [&](auto tag) {
          w.Write(m.getTopic(), t, recording::Decode<decltype(tag)>(m, in, &raw));
        });
        if (!known) unknown(in, m.getTopic(), m.getDataType());
        s.messages += known;
      }
    } catch (const rosbag::BagException& e) {
      throw InputError(in, "bag", e.what(), "cannot read the bag (truncated or corrupt?)");
    } catch (const ros::Exception& e) {
      throw InputError(in, "message", e.what(), "corrupt message data");
    }
    w.Close();
  } else if (s.from == RecordingFormat::kMcap && options.to == RecordingFormat::kRos1) {
    if (options.compression == RecordingCompression::kZstd) {
      throw InputError(out, "compression", "zstd", "ROS 1 bags are compressed with lz4 or none");
    }
    const Files files = OpenAll(in);
    const std::string partial = PartialPath(out);
    {
      recording::SafeBag bag;
      recording::OpenForWriting(bag, partial, out);
      bag.get().setCompression(options.compression == RecordingCompression::kLZ4 ? rosbag::compression::LZ4
                                                                                 : rosbag::compression::Uncompressed);
      try {
        for (const auto& r : files.readers) {
          r->ReadMessages({}, {}, [&](const McapMessageView& m) {
            const McapChannel& ch = r->channels().at(m.channel_id);
            auto sc = r->schemas().find(ch.schema_id);
            const std::string type = sc == r->schemas().end() ? "" : sc->second.name;
            ros::Time t;
            t.fromNSec(m.log_time);
            const std::string where = ch.topic + " @ " + FormatSecondsExact(static_cast<TimeNs>(m.log_time));
            const bool known = ch.message_encoding == "cdr" && cdr::WithType(type, [&](auto tag) {
                                 using M = decltype(tag);
                                 bag.get().write(ch.topic, t, cdr::Decode<M>(m.data, m.size, r->path(), where));
                               });
            if (!known) unknown(r->path(), ch.topic, type + " in " + ch.message_encoding);
            s.messages += known;
          });
        }
        bag.Close();
      } catch (const rosbag::BagException& e) {
        fs::remove(partial, ec);
        throw InputError(out, "write", e.what(), "cannot write the bag (disk full?); nothing was left behind");
      } catch (...) {
        fs::remove(partial, ec);
        throw;
      }
    }
    CommitAtomic(partial, out);
  } else {
    throw InputError(in, "format", RecordingFormatToString(s.from),
                     "is already the format asked for (" + RecordingFormatToString(options.to) + ")");
  }
  for (const auto& [k, n] : skipped) s.skipped.push_back(k + ": " + std::to_string(n) + " messages");
  s.out_bytes = RecordingBytes(out);
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

std::vector<ConvertSummary> ConvertStudy(
    const std::string& in_dir, const std::string& out_dir, const ConvertOptions& options,
    const std::function<void(const std::string&, const std::string&, const ConvertSummary&)>& done) {
  std::vector<Annotation> rows = ReadAnnotations((fs::path(in_dir) / "annotations.csv").string());
  // The converted study is one output, moved into place whole.
  AtomicDirectory stage(out_dir, [](const std::string& p) { return fs::exists(fs::path(p) / "annotations.csv"); });
  std::error_code ec;
  std::map<std::string, std::string> renamed;
  std::vector<ConvertSummary> out;
  for (Annotation& a : rows) {
    auto it = renamed.find(a.bag);
    if (it == renamed.end()) {
      const fs::path p(a.bag);
      const std::string stem =
          p.extension() == ".bag" || p.extension() == ".mcap" ? p.stem().string() : p.filename().string();
      const std::string name = RecordingFileName(stem, options.to);
      out.push_back(ConvertRecording(SessionRecordingPath(in_dir, a.bag), stage / name, options));
      if (done) done(a.bag, name, out.back());
      it = renamed.emplace(a.bag, name).first;
    }
    a.bag = it->second;
  }
  WriteAnnotations(stage / "annotations.csv", rows);
  const fs::path study = fs::path(in_dir) / "study.json";
  if (fs::exists(study, ec)) {
    fs::copy_file(study, stage / "study.json", fs::copy_options::overwrite_existing, ec);
    if (ec) throw InputError(stage / "study.json", "copy", ec.message(), "cannot copy study.json");
  }
  stage.Commit();
  return out;
}

}  // namespace reachcast
