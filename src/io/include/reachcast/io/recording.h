// Reading and writing recordings: ROS 1 bags (format 2.0, through Debian's rosbag library) and
// ROS 2 rosbag2 recordings in MCAP (mcap.h, messages in CDR). Every function here takes
// either, chosen by what the path holds (DetectRecordingFormat). Messages map to our samples
// in msg_conversion.h; every problem with a recording or a message is an InputError naming
// the file, the topic and stamp, the field and the value.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/samples.h"
#include "reachcast/io/topic_map.h"

namespace reachcast {

// ROS 1 bags: none or LZ4; MCAP also Zstandard.
enum class RecordingCompression { kNone, kLZ4, kZstd };
inline constexpr EnumNames<RecordingCompression, 3> kRecordingCompressionNames{{{RecordingCompression::kLZ4, "lz4"},
                                                                                {RecordingCompression::kZstd, "zstd"},
                                                                                {RecordingCompression::kNone, "none"}}};
std::string RecordingCompressionToString(RecordingCompression c);
std::optional<RecordingCompression> RecordingCompressionFromString(const std::string& s);

// A ROS 1 bag, or a rosbag2 recording in MCAP: a folder with metadata.yaml and NAME_0.mcap
// (what `ros2 bag record -s mcap` writes) or a bare .mcap file.
enum class RecordingFormat { kRos1, kMcap };
inline constexpr EnumNames<RecordingFormat, 2> kRecordingFormatNames{
    {{RecordingFormat::kRos1, "ros1"}, {RecordingFormat::kMcap, "mcap"}}};
std::string RecordingFormatToString(RecordingFormat f);  // ros1 | mcap
std::optional<RecordingFormat> RecordingFormatFromString(const std::string& s);
// What PATH holds, by its content (a ROS 1 bag's "#ROSBAG V2.0" line, MCAP's magic, a
// rosbag2 folder); InputError naming the path when it is none of them.
RecordingFormat DetectRecordingFormat(const std::string& path);
// The file (or folder) name of a recording called stem: stem.bag, or stem for rosbag2.
std::string RecordingFileName(const std::string& stem, RecordingFormat f);
// The MCAP files of a rosbag2 recording (a folder: from its metadata.yaml, else its *.mcap
// files in name order; a file: itself). InputError naming the folder when it has none.
std::vector<std::string> Rosbag2Files(const std::string& path);

// A colour image as 8-bit RGB, row-major.
struct ColourImage {
  TimeNs stamp = 0;  // the message header's stamp
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // width * height * 3
};

// A compressed colour image as recorded (sensor_msgs/CompressedImage), not decoded.
struct CompressedColour {
  TimeNs stamp = 0;
  std::string frame_id, format;  // format: "jpeg", "png", ...
  std::vector<uint8_t> data;
};
// Decodes one (reachcast/io/image_codecs.h's DecodeCompressedColour); file and topic for errors.
using CompressedDecoder =
    std::function<ColourImage(const CompressedColour&, const std::string& file, const std::string& topic)>;

struct RecordingWriterOptions {
  TopicMap topics;
  RecordingFormat format = RecordingFormat::kRos1;
  // LZ4 by default: BZ2 (rosbag's other choice) is far too slow to read back.
  RecordingCompression compression = RecordingCompression::kLZ4;
  uint32_t chunk_threshold_bytes = 768 * 1024;
};

// Writes to PATH.partial and renames to PATH on Close(), so a crash never leaves a bag that
// looks complete. Message stamps are used as bag times (MCAP: log and publish times). With
// format kMcap, PATH is a rosbag2 folder (or a bare file when it ends in .mcap).
class RecordingWriter {
 public:
  RecordingWriter(const std::string& path, const RecordingWriterOptions& options);
  ~RecordingWriter();  // without Close(), removes what it wrote: a recording cut short never looks complete
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;

  void Write(const CameraIntrinsics& info);
  void Write(const DepthFrame& frame);
  void Write(const FaceMesh& mesh);
  void Write(const ImuReading& imu);
  void Write(const MagReading& mag);
  void Write(const PressureReading& p);
  void Write(const CueEvent& cue);
  // A colour image (sensor_msgs/Image) on a topic of its own, in the given encoding (rgb8,
  // bgr8, rgba8 or bgra8: the Azure Kinect driver's colour stream is bgra8).
  void Write(const std::string& topic, const ColourImage& image, const std::string& encoding = "rgb8");
  // A colour image as sensor_msgs/CompressedImage (image_transport's compressed stream;
  // EncodeCompressedColour makes one).
  void Write(const std::string& topic, const CompressedColour& image);
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Which streams to read, and a time range on message stamps (inclusive).
struct RecordingReadOptions {
  TopicMap topics;
  bool depth = true;  // image and camera_info
  bool face = true;
  bool imu = true;  // imu, and mag and pressure where the recording has them (a 6-axis IMU has not)
  bool cues = true;
  TimeNs begin = std::numeric_limits<TimeNs>::min();
  TimeNs end = std::numeric_limits<TimeNs>::max();
  // When not empty: read only these (non-overlapping, inclusive) stamp ranges instead of
  // [begin, end]; chunks outside them are not decompressed.
  std::vector<std::pair<TimeNs, TimeNs>> ranges;
  // Requested streams whose topics are absent are skipped instead of an error; their
  // topic-map keys are appended to *missing when given (mag and pressure always are: they
  // are optional).
  bool tolerate_missing = false;
  std::vector<std::string>* missing = nullptr;
};

// Receives a bag's messages, converted, in bag-time order.
class RecordingVisitor {
 public:
  virtual ~RecordingVisitor() = default;
  virtual void OnDepthInfo(CameraIntrinsics&&) {}
  virtual void OnDepth(DepthFrame&&) {}
  virtual void OnFace(FaceMesh&&) {}
  virtual void OnImu(ImuReading&&) {}
  virtual void OnMag(MagReading&&) {}
  virtual void OnPressure(PressureReading&&) {}
  virtual void OnCue(CueEvent&&) {}
};

// Streams without holding the bag in memory. A requested stream whose topic is absent, or has
// another message type, is an InputError before any message is delivered.
void VisitRecording(const std::string& path, const RecordingReadOptions& options, RecordingVisitor& visitor);

// Reads the requested streams into memory.
Recording ReadRecording(const std::string& path, const RecordingReadOptions& options = {});

// Face meshes computed from a recording's colour stream, added to a copy of it.
struct AddFacesSummary {
  long messages = 0;       // copied from the input
  long colour_frames = 0;  // images on the colour topic
  long faces = 0;          // meshes with a face (the others are written empty: no face)
};
// Copies every message of IN into OUT (LZ4; written to OUT.partial and renamed when whole; OUT
// has IN's format: a rosbag2 recording's messages are copied byte for byte),
// and for each image on colour_topic writes the face mesh `mesh` returns for it on
// topics.face, stamped with the image's stamp, at the image's bag time. The colour topic
// carries sensor_msgs/Image or sensor_msgs/CompressedImage (JPEG or PNG). InputError (naming
// the file, topic and value): IN unreadable, no colour_topic in it, IN already has a
// topics.face stream, an image encoding other than rgb8, bgr8, rgba8, bgra8, mono8, a
// compressed format other than JPEG or PNG, or an image whose data does not match its size.
// A compressed colour topic needs `decode` (an InputError says so without one).
AddFacesSummary AddFaceMeshes(const std::string& in, const std::string& out, const std::string& colour_topic,
                              const TopicMap& topics, const std::function<FaceMesh(const ColourImage&)>& mesh,
                              const CompressedDecoder& decode = {});

struct TopicSummary {
  std::string topic;
  std::string type;
  uint64_t count = 0;
  double median_interval_s = 0;  // between consecutive messages (bag time); 0 with fewer than 2
};
struct RecordingSummary {
  std::string path;
  std::vector<TopicSummary> topics;
  TimeNs begin = 0, end = 0;
  uint64_t file_bytes = 0;
  // One line per topic: name, type, count, rate from the median interval.
  std::string TopicTable() const;
};
RecordingSummary SummarizeRecording(const std::string& path);  // types as the file names them
// What `reachcast check` found reading a whole recording (CheckRecording).
struct RecordingCheck {
  std::string path;
  RecordingFormat format = RecordingFormat::kRos1;
  uint64_t files = 0;      // a rosbag2 folder's MCAP files; 1 for a bag or an .mcap file
  uint64_t records = 0;    // MCAP records, top-level and inside chunks (ROS 1: the bag's records)
  uint64_t chunks = 0;     // MCAP chunks
  uint64_t messages = 0;   // every message read, its payload whole
  uint64_t data_crcs = 0;  // MCAP data sections whose CRC was there and matched
  std::string Report() const;
};
// Reads every record and message of a recording: a ROS 1 bag's records walked with every length
// checked, then every chunk decompressed and every message read out; an MCAP file's (or each of
// a rosbag2 folder's) records one by one with lengths, chunk CRCs and sizes, the data section's
// CRC and the summary's index and counts (McapReader::CheckEveryRecord). InputError naming the
// file and the first bad record (its byte offset) or message.
RecordingCheck CheckRecording(const std::string& path);

// First and last message time of a bag, from its index (cheaper than SummarizeRecording).
std::pair<TimeNs, TimeNs> RecordingTimeRange(const std::string& path);

// Converts a recording between the formats (ROS 1 bag <-> rosbag2 MCAP), message by message:
// the same topics, record times and stamps, and the payloads' bytes (image data, clouds,
// strings); ROS 1's header.seq has no ROS 2 counterpart (written as 0). Types other than the
// study's (sensor_msgs Image, CompressedImage, CameraInfo, Imu, MagneticField,
// FluidPressure, PointCloud2, std_msgs String) are an InputError naming the topic and type,
// or skipped and listed when skip_unknown.
struct ConvertOptions {
  RecordingFormat to = RecordingFormat::kMcap;
  RecordingCompression compression = RecordingCompression::kLZ4;
  bool skip_unknown = false;
};
struct ConvertSummary {
  RecordingFormat from = RecordingFormat::kRos1;
  uint64_t messages = 0;
  std::vector<std::string> skipped;  // "topic (type): N messages"
  uint64_t in_bytes = 0, out_bytes = 0;
  double seconds = 0;  // wall time
};
ConvertSummary ConvertRecording(const std::string& in, const std::string& out, const ConvertOptions& options);

// A study folder (annotations.csv beside its recordings) converted into OUT: every recording
// the annotations name (p01_s1.bag <-> p01_s1), annotations.csv with the new names, and
// study.json copied. Calls done(in name, out name, summary) after each recording.
std::vector<ConvertSummary> ConvertStudy(
    const std::string& in_dir, const std::string& out_dir, const ConvertOptions& options,
    const std::function<void(const std::string&, const std::string&, const ConvertSummary&)>& done = {});

// A recording's messages as ROS 2 puts them on the wire (CDR with its encapsulation header),
// in record-time order within each file: a rosbag2 recording's payloads as stored, a ROS 1
// bag's study types converted (the others are skipped and counted in *skipped as
// "topic (type)"). `play` reads recordings through it. Returning false from f stops the read.
struct SerializedMessage {
  const std::string& topic;
  const std::string& type;  // ROS 2 name: sensor_msgs/msg/Imu
  TimeNs log_time;          // the record time
  const uint8_t* data;
  size_t size;
};
void VisitSerialized(const std::string& path, const std::function<bool(const SerializedMessage&)>& f,
                     std::map<std::string, uint64_t>* skipped = nullptr);

// Writes serialised messages into a rosbag2 recording (a folder, or a file ending .mcap),
// with each study type's schema (ros2msg; an empty schema for other types). Built under
// PATH.partial and moved into place whole on Close(): `record` loses nothing it closed.
// The offered_qos_profiles rosbag2 stores per topic (metadata.yaml and the MCAP channel): a
// YAML list of one profile, reliable or best effort, transient local or volatile.
std::string Rosbag2OfferedQos(bool reliable, bool transient_local);

class SerializedWriter {
 public:
  SerializedWriter(const std::string& path, RecordingCompression compression = RecordingCompression::kLZ4);
  ~SerializedWriter();
  SerializedWriter(const SerializedWriter&) = delete;
  SerializedWriter& operator=(const SerializedWriter&) = delete;
  // InputError naming the topic when it already carries another type. offered_qos: the QoS
  // the topic's writer offers (Rosbag2OfferedQos), recorded with the topic's first message;
  // empty: reliable and volatile.
  void Write(const std::string& topic, const std::string& ros2_type, TimeNs log_time, const uint8_t* data, size_t size,
             const std::string& offered_qos = "");
  uint64_t messages() const;
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Bytes a recording takes on disk (a folder: its files).
uint64_t RecordingBytes(const std::string& path);

}  // namespace reachcast
