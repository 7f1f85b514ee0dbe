// MCAP files (the container of ROS 2's rosbag2 since Iron), read and written to the format's
// specification, version 0: magic, header, data section (schemas, channels, chunks with
// message indexes), data end, summary (schemas, channels, statistics, chunk indexes), summary
// offsets, footer, magic. Chunks are compressed with LZ4 frames (liblz4), Zstandard (libzstd)
// or not at all; every CRC the format defines is written and checked (zlib's CRC-32).
//
// The layer below the recordings: it knows records and bytes, not messages. Every problem
// with a file is an InputError naming the file, the record (opcode and byte offset), the
// field and its value; nothing is allocated before a size has been checked against the file.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "reachcast/core/time.h"

namespace reachcast {

enum class McapCompression { kNone, kLZ4, kZstd };
// "", "lz4", "zstd": the names the format uses in chunk records.
std::string McapCompressionName(McapCompression c);
std::optional<McapCompression> McapCompressionFromString(const std::string& s);  // none|lz4|zstd

// True when the file starts with MCAP's magic bytes.
bool HasMcapMagic(const std::string& path);

struct McapSchema {
  uint16_t id = 0;
  std::string name;      // e.g. sensor_msgs/msg/Image
  std::string encoding;  // e.g. ros2msg
  std::string data;      // the definition text
};

struct McapChannel {
  uint16_t id = 0;
  uint16_t schema_id = 0;
  std::string topic;
  std::string message_encoding;  // e.g. cdr
  std::map<std::string, std::string> metadata;
};

struct McapMessageView {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time = 0;
  uint64_t publish_time = 0;
  const uint8_t* data = nullptr;
  size_t size = 0;
};

struct McapStatistics {
  uint64_t message_count = 0;
  uint16_t schema_count = 0;
  uint32_t channel_count = 0;
  uint32_t attachment_count = 0;
  uint32_t metadata_count = 0;
  uint32_t chunk_count = 0;
  uint64_t message_start_time = 0;
  uint64_t message_end_time = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;
};

struct McapWriterOptions {
  std::string profile = "ros2";
  std::string library = "reachcast";
  McapCompression compression = McapCompression::kZstd;
  // A chunk is closed once its uncompressed records reach this size (MCAP's usual 768 KiB).
  uint64_t chunk_size = 768 * 1024;
};

// Writes PATH.partial and renames it to PATH on Close(), so a crash never leaves a file that
// looks complete (a reader finds no footer in the partial file). Not thread-safe.
class McapWriter {
 public:
  McapWriter(const std::string& path, const McapWriterOptions& options);
  ~McapWriter();  // an unclosed writer removes its partial file
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  uint16_t AddSchema(const std::string& name, const std::string& encoding, const std::string& data);
  uint16_t AddChannel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                      const std::map<std::string, std::string>& metadata);
  void Write(uint16_t channel_id, uint64_t log_time, uint64_t publish_time, const uint8_t* data, size_t size);
  // Finishes the file (last chunk, data end, summary, footer) and moves it into place.
  void Close();
  const McapStatistics& statistics() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Reads a finished MCAP file: the footer and summary on open, chunks on demand. A file with a
// summary but no chunk index (or none at all) is indexed by one pass over its data section.
class McapReader {
 public:
  explicit McapReader(const std::string& path);
  ~McapReader();
  McapReader(const McapReader&) = delete;
  McapReader& operator=(const McapReader&) = delete;

  const std::string& path() const;
  const std::string& profile() const;
  const std::string& library() const;
  const std::map<uint16_t, McapSchema>& schemas() const;
  const std::map<uint16_t, McapChannel>& channels() const;
  // From the Statistics record when the file has one, else counted from the indexes.
  const McapStatistics& statistics() const;
  uint64_t file_bytes() const;

  // Calls fn for every message on the given channels (every channel when empty) whose log
  // time lies in one of the inclusive ranges (any time when empty), in log-time order (file
  // order between equal times). Only chunks that can hold such messages are decompressed.
  // The view's data lives until fn returns.
  void ReadMessages(const std::set<uint16_t>& channels, const std::vector<std::pair<uint64_t, uint64_t>>& ranges,
                    const std::function<void(const McapMessageView&)>& fn) const;
  // Log times of one channel's messages in log-time order, from the message indexes when
  // the file has them (no chunk is decompressed then).
  std::vector<uint64_t> LogTimes(uint16_t channel) const;

  // Reads the whole file, record by record (reachcast check): every record's length against
  // its section, every chunk decompressed against its size and CRC, every message's channel,
  // the data section against its CRC (where the data end record carries one), and the summary's
  // chunk index and statistics against what the data section holds. InputError naming the
  // first bad record by its byte offset.
  struct Check {
    uint64_t records = 0;  // top-level and inside chunks
    uint64_t chunks = 0;
    uint64_t messages = 0;
    bool data_crc = false;  // the data section's CRC was there and matched
  };
  Check CheckEveryRecord() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace reachcast
