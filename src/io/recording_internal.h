// What the two recording formats (ROS 1 bags in ros1_bag.cpp, rosbag2 MCAP in rosbag2.cpp)
// share, and each format's side of recording.h, which recording.cpp dispatches to: the
// streams a read asks for, the check of their topics against a file, the conversion of one
// message into a sample, rosbag's thread-safe opening. io's private header.
#pragma once

#include <rosbag/bag.h>
#include <rosbag/exceptions.h>
#include <rosbag/message_instance.h>
#include <ros/serialization.h>

#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "cdr.h"
#include "reachcast/core/error.h"
#include "reachcast/core/time.h"
#include "reachcast/io/msg_conversion.h"
#include "reachcast/io/recording.h"

namespace reachcast {
namespace recording {

// rosbag::Bag::open and close load and unload the encryptor plugin through class_loader,
// which is not thread-safe: bags opened from several threads at once fail with "no factory
// exists for rosbag::NoEncryptor". SafeBag serialises construction, open, close and
// destruction under one mutex (reading and writing messages stay parallel).
std::mutex& BagOpenMutex();
class SafeBag {
 public:
  SafeBag();
  ~SafeBag();
  SafeBag(const SafeBag&) = delete;
  SafeBag& operator=(const SafeBag&) = delete;
  void Open(const std::string& path, uint32_t mode);
  void Close();
  rosbag::Bag& get() { return *bag_; }

 private:
  std::unique_ptr<rosbag::Bag> bag_;
};

// Opens PATH.partial for writing a bag that will become `final_path`; on failure the partial
// file goes and an InputError names the final path.
void OpenForWriting(SafeBag& bag, const std::string& partial, const std::string& final_path);

// Opens a ROS 1 bag for reading, after checking its records' lengths against the file; the
// InputErrors of a missing, truncated, unindexed or corrupt bag.
void OpenForReading(SafeBag& bag, const std::string& path);

// A bag message as the ROS 1 struct M, decoded by the bounded reader (cdr.h, ROS 1 mode)
// rather than roscpp's, which sizes a vector from a corrupt length before checking it.
// scratch holds the payload's bytes between calls.
template <typename M>
M Decode(const rosbag::MessageInstance& m, const std::string& path, std::vector<uint8_t>* scratch) {
  scratch->resize(m.size());
  ros::serialization::OStream out(scratch->data(), static_cast<uint32_t>(scratch->size()));
  m.write(out);
  return cdr::DecodeRos1<M>(scratch->data(), scratch->size(), path,
                            m.getTopic() + " @ " + FormatSecondsExact(static_cast<TimeNs>(m.getTime().toNSec())));
}

enum class Stream { kDepth, kDepthInfo, kFace, kImu, kMag, kPressure, kCue };

struct Wanted {
  Stream stream;
  std::string key;  // topic map key, for messages
  std::string topic;
  std::string ros1_type;
  bool optional = false;  // a 6-axis IMU has no field or pressure topic: absent is no error
};
std::vector<Wanted> WantedTopics(const RecordingReadOptions& o);

// Checks every requested topic against the file's topics (topic -> type as the file names
// it: ROS 1 names, or ROS 2 names when ros2) and returns the streams to read by topic. The
// InputErrors of a missing topic or a wrong type; missing topics are recorded and skipped
// when the options tolerate them.
std::map<std::string, Stream> ResolveTopics(const std::string& path, const RecordingReadOptions& options,
                                            const std::map<std::string, std::string>& present, bool ros2);

// Converts one message of stream s and hands it to the visitor. get(M{}) returns the message
// as the ROS 1 struct M (deserialised from whichever wire format); bag_time is its record time.
template <typename Get>
void Deliver(Stream s, const MsgContext& ctx, TimeNs bag_time, Get&& get, RecordingVisitor& visitor) {
  switch (s) {
    case Stream::kDepth: visitor.OnDepth(FromRosImage(get(sensor_msgs::Image{}), ctx)); break;
    case Stream::kDepthInfo: visitor.OnDepthInfo(FromRosCameraInfo(get(sensor_msgs::CameraInfo{}), ctx)); break;
    case Stream::kFace: visitor.OnFace(FromRosFaceCloud(get(sensor_msgs::PointCloud2{}), ctx)); break;
    case Stream::kImu: visitor.OnImu(FromRosImu(get(sensor_msgs::Imu{}), ctx)); break;
    case Stream::kMag: visitor.OnMag(FromRosMag(get(sensor_msgs::MagneticField{}), ctx)); break;
    case Stream::kPressure: visitor.OnPressure(FromRosPressure(get(sensor_msgs::FluidPressure{}), ctx)); break;
    case Stream::kCue: visitor.OnCue(CueFromJson(get(std_msgs::String{}).data, bag_time, ctx)); break;
  }
}

// The stamp ranges of a read (the options' ranges, or [begin, end]).
std::vector<std::pair<TimeNs, TimeNs>> ReadRanges(const RecordingReadOptions& o);

}  // namespace recording

namespace recording {

// The ROS 1 side of recording.h's functions (ros1_bag.cpp).
void VisitRos1Bag(const std::string& path, const RecordingReadOptions& options, RecordingVisitor& visitor);
RecordingSummary SummarizeRos1Bag(const std::string& path);
RecordingCheck CheckRos1Bag(const std::string& path);
std::pair<TimeNs, TimeNs> Ros1BagTimeRange(const std::string& path);
AddFacesSummary AddFaceMeshesToRos1Bag(const std::string& in, const std::string& out, const std::string& colour_topic,
                                       const TopicMap& topics, const std::function<FaceMesh(const ColourImage&)>& mesh,
                                       const CompressedDecoder& decode);

// Writes a ROS 1 bag under PATH.partial, moved into place whole on Close(); an unclosed
// writer removes what it wrote.
class Ros1BagWriter {
 public:
  Ros1BagWriter(const std::string& path, RecordingCompression compression, uint64_t chunk_threshold);
  ~Ros1BagWriter();
  Ros1BagWriter(const Ros1BagWriter&) = delete;
  Ros1BagWriter& operator=(const Ros1BagWriter&) = delete;

  template <typename M>
  void Write(const std::string& topic, TimeNs stamp, const M& msg) {
    ros::Time t;
    t.fromNSec(static_cast<uint64_t>(stamp));
    try {
      bag_.get().write(topic, t, msg);
    } catch (const rosbag::BagException& e) {
      throw InputError(path_, topic, FormatSecondsExact(stamp),
                       std::string("cannot write the bag (disk full or not writable?): ") + e.what());
    }
  }
  void Close();

 private:
  std::string path_, partial_;
  SafeBag bag_;
  bool open_ = false;
};

}  // namespace recording

// The rosbag2 (MCAP) side of recording.h's functions (rosbag2.cpp).
void VisitRosbag2Recording(const std::string& path, const RecordingReadOptions& options, RecordingVisitor& visitor);
RecordingSummary SummarizeRosbag2(const std::string& path);
RecordingCheck CheckRosbag2(const std::string& path);
std::pair<TimeNs, TimeNs> Rosbag2TimeRange(const std::string& path);
AddFacesSummary AddFaceMeshesToRosbag2(const std::string& in, const std::string& out, const std::string& colour_topic,
                                       const TopicMap& topics, const std::function<FaceMesh(const ColourImage&)>& mesh,
                                       const CompressedDecoder& decode);

// Writes a rosbag2 recording: a folder PATH with PATH's name + "_0.mcap" and metadata.yaml,
// or, when PATH ends in ".mcap", that one file. Built under PATH.partial and moved into
// place whole on Close(); an unclosed writer removes what it wrote.
class Rosbag2Writer {
 public:
  Rosbag2Writer(const std::string& path, RecordingCompression compression, uint64_t chunk_bytes);
  ~Rosbag2Writer();
  Rosbag2Writer(const Rosbag2Writer&) = delete;
  Rosbag2Writer& operator=(const Rosbag2Writer&) = delete;

  template <typename M>
  void Write(const std::string& topic, TimeNs log_time, const M& msg);
  // A serialised message on a topic of the given type and schema (ros2msg).
  void WriteRaw(const std::string& topic, const std::string& type, const std::string& schema, TimeNs log_time,
                TimeNs publish_time, const uint8_t* data, size_t size,
                const std::map<std::string, std::string>& channel_metadata = {});
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

template <typename M>
void Rosbag2Writer::Write(const std::string& topic, TimeNs log_time, const M& msg) {
  const std::vector<uint8_t> b = cdr::Encode(msg);
  WriteRaw(topic, cdr::Type<M>::kRos2, cdr::Type<M>::Schema(), log_time, log_time, b.data(), b.size());
}

}  // namespace reachcast
