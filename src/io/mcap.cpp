// The MCAP container (mcap.h), read and written to its specification: chunks, indexes, summary
// and CRCs, with every record's length checked against the file.
#include "reachcast/io/mcap.h"

#include <fcntl.h>
#include <lz4frame.h>
#include <sys/stat.h>
#include <unistd.h>
#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <queue>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"

namespace reachcast {

namespace {

constexpr uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};

enum Op : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

const char* OpName(uint8_t op) {
  switch (op) {
    case kHeader: return "header";
    case kFooter: return "footer";
    case kSchema: return "schema";
    case kChannel: return "channel";
    case kMessage: return "message";
    case kChunk: return "chunk";
    case kMessageIndex: return "message index";
    case kChunkIndex: return "chunk index";
    case kAttachment: return "attachment";
    case kMetadata: return "metadata";
    case kDataEnd: return "data end";
    case kAttachmentIndex: return "attachment index";
    case kMetadataIndex: return "metadata index";
    case kStatistics: return "statistics";
    case kSummaryOffset: return "summary offset";
    default: return "unknown";
  }
}

// A decompressed chunk may not claim more than this (the format's writers close chunks at
// about 1 MiB; a single depth frame is under 1 MiB): a corrupt size must not allocate 16 EiB.
constexpr uint64_t kMaxChunkBytes = uint64_t{1} << 31;
constexpr size_t kFooterRecordBytes = 1 + 8 + 8 + 8 + 4;

uint32_t Crc32(uint32_t crc, const uint8_t* p, size_t n) {
  while (n > 0) {
    const uInt step = static_cast<uInt>(std::min<size_t>(n, 1u << 30));
    crc = static_cast<uint32_t>(crc32(crc, p, step));
    p += step;
    n -= step;
  }
  return crc;
}

std::string Hex(uint64_t v) {
  char b[32];
  std::snprintf(b, sizeof(b), "0x%llx", static_cast<unsigned long long>(v));
  return b;
}

// Where a record is, for error messages.
struct RecordPlace {
  const std::string* file;
  std::string record;  // "chunk record at byte 1234"
};

std::string RecordAt(uint8_t op, uint64_t offset) {
  return std::string(OpName(op)) + " record (opcode " + Hex(op) + ") at byte " + std::to_string(offset);
}

// Little-endian fields of one record's content, each read checked against what is left.
class Cursor {
 public:
  Cursor(const uint8_t* p, size_t n, RecordPlace where) : p_(p), end_(p + n), where_(std::move(where)) {}

  size_t remaining() const { return static_cast<size_t>(end_ - p_); }
  const uint8_t* position() const { return p_; }

  [[noreturn]] void Fail(const std::string& field, const std::string& value, const std::string& problem) const {
    throw InputError(*where_.file, where_.record + " " + field, value, problem);
  }
  void Need(uint64_t n, const char* field) const {
    if (n > remaining()) {
      Fail(field, std::to_string(n) + " bytes",
           "runs past the end of its record (" + std::to_string(remaining()) + " bytes left): truncated or corrupt");
    }
  }
  template <typename T>
  T Get(const char* field) {
    Need(sizeof(T), field);
    T v = 0;
    for (size_t i = 0; i < sizeof(T); ++i) v |= static_cast<T>(static_cast<T>(p_[i]) << (8 * i));
    p_ += sizeof(T);
    return v;
  }
  uint8_t U8(const char* f) { return Get<uint8_t>(f); }
  uint16_t U16(const char* f) { return Get<uint16_t>(f); }
  uint32_t U32(const char* f) { return Get<uint32_t>(f); }
  uint64_t U64(const char* f) { return Get<uint64_t>(f); }
  const uint8_t* Bytes(uint64_t n, const char* field) {
    Need(n, field);
    const uint8_t* q = p_;
    p_ += n;
    return q;
  }
  std::string Str(const char* field) {
    const uint32_t n = U32(field);
    const uint8_t* q = Bytes(n, field);
    return std::string(reinterpret_cast<const char*>(q), n);
  }
  // Map<string, string> or Map<uint16, uint64>: a uint32 byte length, then the entries.
  Cursor Sub(const char* field) {
    const uint32_t n = U32(field);
    const uint8_t* q = Bytes(n, field);
    return Cursor(q, n, RecordPlace{where_.file, where_.record + " " + field});
  }
  const RecordPlace& where() const { return where_; }

 private:
  const uint8_t* p_;
  const uint8_t* end_;
  RecordPlace where_;
};

std::map<std::string, std::string> StringMap(Cursor c) {
  std::map<std::string, std::string> m;
  while (c.remaining() > 0) {
    std::string k = c.Str("key");
    m[k] = c.Str("value");
  }
  return m;
}

std::map<uint16_t, uint64_t> U16U64Map(Cursor c) {
  std::map<uint16_t, uint64_t> m;
  while (c.remaining() > 0) {
    const uint16_t k = c.U16("key");
    m[k] = c.U64("value");
  }
  return m;
}

// Counts one message into the statistics (times: the first message sets both ends).
void CountMessage(McapStatistics* s, uint16_t channel, uint64_t log_time) {
  const bool first = s->message_count == 0;
  s->message_start_time = first ? log_time : std::min(s->message_start_time, log_time);
  s->message_end_time = first ? log_time : std::max(s->message_end_time, log_time);
  ++s->message_count;
  ++s->channel_message_counts[channel];
}

// ---------------------------------------------------------------- writing helpers

class Bytes {
 public:
  std::vector<uint8_t> b;
  template <typename T>
  void Put(T v) {
    for (size_t i = 0; i < sizeof(T); ++i) b.push_back(static_cast<uint8_t>(static_cast<uint64_t>(v) >> (8 * i)));
  }
  void Str(const std::string& s) {
    Put<uint32_t>(static_cast<uint32_t>(s.size()));
    b.insert(b.end(), s.begin(), s.end());
  }
  void Raw(const uint8_t* p, size_t n) { b.insert(b.end(), p, p + n); }
  void Map(const std::map<std::string, std::string>& m) {
    Bytes inner;
    for (const auto& [k, v] : m) {
      inner.Str(k);
      inner.Str(v);
    }
    Put<uint32_t>(static_cast<uint32_t>(inner.b.size()));
    Raw(inner.b.data(), inner.b.size());
  }
  void Map(const std::map<uint16_t, uint64_t>& m) {
    Put<uint32_t>(static_cast<uint32_t>(m.size() * 10));
    for (const auto& [k, v] : m) {
      Put<uint16_t>(k);
      Put<uint64_t>(v);
    }
  }
};

void AppendRecord(std::vector<uint8_t>* out, uint8_t op, const std::vector<uint8_t>& content) {
  Bytes h;
  h.Put<uint8_t>(op);
  h.Put<uint64_t>(content.size());
  out->insert(out->end(), h.b.begin(), h.b.end());
  out->insert(out->end(), content.begin(), content.end());
}

std::vector<uint8_t> SchemaContent(const McapSchema& s) {
  Bytes c;
  c.Put<uint16_t>(s.id);
  c.Str(s.name);
  c.Str(s.encoding);
  c.Put<uint32_t>(static_cast<uint32_t>(s.data.size()));
  c.Raw(reinterpret_cast<const uint8_t*>(s.data.data()), s.data.size());
  return c.b;
}

std::vector<uint8_t> ChannelContent(const McapChannel& ch) {
  Bytes c;
  c.Put<uint16_t>(ch.id);
  c.Put<uint16_t>(ch.schema_id);
  c.Str(ch.topic);
  c.Str(ch.message_encoding);
  c.Map(ch.metadata);
  return c.b;
}

McapSchema ParseSchema(Cursor c) {
  McapSchema s;
  s.id = c.U16("id");
  s.name = c.Str("name");
  s.encoding = c.Str("encoding");
  const uint32_t n = c.U32("data");
  s.data.assign(reinterpret_cast<const char*>(c.Bytes(n, "data")), n);
  return s;
}

McapChannel ParseChannel(Cursor c) {
  McapChannel ch;
  ch.id = c.U16("id");
  ch.schema_id = c.U16("schema_id");
  ch.topic = c.Str("topic");
  ch.message_encoding = c.Str("message_encoding");
  ch.metadata = StringMap(c.Sub("metadata"));
  return ch;
}

std::vector<uint8_t> Compress(McapCompression c, const std::vector<uint8_t>& in, const std::string& path) {
  std::vector<uint8_t> out;
  if (c == McapCompression::kLZ4) {
    LZ4F_preferences_t prefs;
    std::memset(&prefs, 0, sizeof(prefs));
    prefs.frameInfo.contentSize = in.size();
    out.resize(LZ4F_compressFrameBound(in.size(), &prefs));
    const size_t n = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), &prefs);
    if (LZ4F_isError(n)) throw InputError(path, "chunk compression", "lz4", LZ4F_getErrorName(n));
    out.resize(n);
  } else if (c == McapCompression::kZstd) {
    out.resize(ZSTD_compressBound(in.size()));
    const size_t n = ZSTD_compress(out.data(), out.size(), in.data(), in.size(), 1);
    if (ZSTD_isError(n)) throw InputError(path, "chunk compression", "zstd", ZSTD_getErrorName(n));
    out.resize(n);
  } else {
    out = in;
  }
  return out;
}

}  // namespace

std::string McapCompressionName(McapCompression c) {
  switch (c) {
    case McapCompression::kLZ4: return "lz4";
    case McapCompression::kZstd: return "zstd";
    case McapCompression::kNone: break;
  }
  return "";
}

std::optional<McapCompression> McapCompressionFromString(const std::string& s) {
  if (s == "none" || s.empty()) return McapCompression::kNone;
  if (s == "lz4") return McapCompression::kLZ4;
  if (s == "zstd") return McapCompression::kZstd;
  return std::nullopt;
}

bool HasMcapMagic(const std::string& path) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  uint8_t b[8];
  const bool ok = std::fread(b, 1, 8, f) == 8 && std::memcmp(b, kMagic, 8) == 0;
  std::fclose(f);
  return ok;
}

// ---------------------------------------------------------------- writer

struct McapWriter::Impl {
  std::string path, partial;
  McapWriterOptions options;
  FILE* file = nullptr;
  uint64_t pos = 0;
  uint32_t data_crc = 0;
  std::vector<McapSchema> schemas;
  std::vector<McapChannel> channels;
  std::vector<uint32_t> sequences;
  McapStatistics stats;
  // The open chunk.
  std::vector<uint8_t> chunk;
  uint64_t chunk_start = 0, chunk_end = 0;
  bool chunk_has_message = false;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_index;  // channel -> (time, offset)
  std::vector<std::vector<uint8_t>> chunk_indexes;                             // content of chunk index records
  bool open = false;

  [[noreturn]] void WriteFailed(const char* what) {
    const int err = errno;
    throw InputError(path, what, std::strerror(err),
                     "cannot write the MCAP file (disk full or not writable?); nothing was left behind");
  }

  // Writes bytes to the file; the CRC of the data section covers everything up to data end.
  void Emit(const std::vector<uint8_t>& b, bool data_section) {
    if (b.empty()) return;
    if (std::fwrite(b.data(), 1, b.size(), file) != b.size()) WriteFailed("write");
    if (data_section) data_crc = Crc32(data_crc, b.data(), b.size());
    pos += b.size();
  }

  void FlushChunk() {
    if (chunk.empty()) return;
    const uint32_t crc = Crc32(0, chunk.data(), chunk.size());
    const std::vector<uint8_t> compressed = Compress(options.compression, chunk, path);
    Bytes c;
    c.Put<uint64_t>(chunk_has_message ? chunk_start : 0);
    c.Put<uint64_t>(chunk_has_message ? chunk_end : 0);
    c.Put<uint64_t>(chunk.size());
    c.Put<uint32_t>(crc);
    c.Str(McapCompressionName(options.compression));
    c.Put<uint64_t>(compressed.size());
    c.Raw(compressed.data(), compressed.size());
    std::vector<uint8_t> rec;
    AppendRecord(&rec, kChunk, c.b);
    const uint64_t chunk_offset = pos;
    Emit(rec, true);
    const uint64_t chunk_length = rec.size();
    std::map<uint16_t, uint64_t> index_offsets;
    const uint64_t index_start = pos;
    for (const auto& [channel, entries] : chunk_index) {
      Bytes m;
      m.Put<uint16_t>(channel);
      m.Put<uint32_t>(static_cast<uint32_t>(entries.size() * 16));
      for (const auto& [t, off] : entries) {
        m.Put<uint64_t>(t);
        m.Put<uint64_t>(off);
      }
      std::vector<uint8_t> r;
      AppendRecord(&r, kMessageIndex, m.b);
      index_offsets[channel] = pos;
      Emit(r, true);
    }
    Bytes ci;
    ci.Put<uint64_t>(chunk_has_message ? chunk_start : 0);
    ci.Put<uint64_t>(chunk_has_message ? chunk_end : 0);
    ci.Put<uint64_t>(chunk_offset);
    ci.Put<uint64_t>(chunk_length);
    ci.Map(index_offsets);
    ci.Put<uint64_t>(pos - index_start);
    ci.Str(McapCompressionName(options.compression));
    ci.Put<uint64_t>(compressed.size());
    ci.Put<uint64_t>(chunk.size());
    chunk_indexes.push_back(std::move(ci.b));
    ++stats.chunk_count;
    chunk.clear();
    chunk_index.clear();
    chunk_has_message = false;
  }

  void Finish() {
    FlushChunk();
    // Data end, with the CRC of everything before it.
    Bytes de;
    de.Put<uint32_t>(data_crc);
    std::vector<uint8_t> rec;
    AppendRecord(&rec, kDataEnd, de.b);
    Emit(rec, false);
    // Summary: one group per record kind, each listed in the summary offsets.
    const uint64_t summary_start = pos;
    std::vector<uint8_t> summary;
    Bytes offsets;
    auto group = [&](uint8_t op, const std::vector<std::vector<uint8_t>>& contents) {
      if (contents.empty()) return;
      const uint64_t start = summary_start + summary.size();
      for (const auto& c : contents) AppendRecord(&summary, op, c);
      offsets.Put<uint8_t>(op);
      offsets.Put<uint64_t>(start);
      offsets.Put<uint64_t>(summary_start + summary.size() - start);
    };
    std::vector<std::vector<uint8_t>> s, ch;
    for (const auto& x : schemas) s.push_back(SchemaContent(x));
    for (const auto& x : channels) ch.push_back(ChannelContent(x));
    group(kSchema, s);
    group(kChannel, ch);
    Bytes st;
    st.Put<uint64_t>(stats.message_count);
    st.Put<uint16_t>(stats.schema_count);
    st.Put<uint32_t>(stats.channel_count);
    st.Put<uint32_t>(stats.attachment_count);
    st.Put<uint32_t>(stats.metadata_count);
    st.Put<uint32_t>(stats.chunk_count);
    st.Put<uint64_t>(stats.message_start_time);
    st.Put<uint64_t>(stats.message_end_time);
    st.Map(stats.channel_message_counts);
    group(kStatistics, {st.b});
    group(kChunkIndex, chunk_indexes);
    std::vector<uint8_t> offset_records;
    for (size_t i = 0; i < offsets.b.size(); i += 17) {
      AppendRecord(&offset_records, kSummaryOffset,
                   std::vector<uint8_t>(offsets.b.begin() + static_cast<long>(i),
                                        offsets.b.begin() + static_cast<long>(i) + 17));
    }
    const uint64_t summary_offset_start = summary_start + summary.size();
    Bytes footer;
    footer.Put<uint8_t>(kFooter);
    footer.Put<uint64_t>(20);
    footer.Put<uint64_t>(summary_start);
    footer.Put<uint64_t>(summary_offset_start);
    uint32_t crc = Crc32(0, summary.data(), summary.size());
    crc = Crc32(crc, offset_records.data(), offset_records.size());
    crc = Crc32(crc, footer.b.data(), footer.b.size());
    footer.Put<uint32_t>(crc);
    Emit(summary, false);
    Emit(offset_records, false);
    Emit(footer.b, false);
    Emit(std::vector<uint8_t>(kMagic, kMagic + 8), false);
  }
};

McapWriter::McapWriter(const std::string& path, const McapWriterOptions& options) : impl_(new Impl) {
  impl_->path = path;
  impl_->partial = PartialPath(path);
  impl_->options = options;
  impl_->file = std::fopen(impl_->partial.c_str(), "wb");
  if (!impl_->file) {
    throw InputError(path, "", std::strerror(errno), "cannot create the MCAP file (" + impl_->partial + ")");
  }
  impl_->open = true;
  try {
    Bytes h;
    h.Str(options.profile);
    h.Str(options.library);
    std::vector<uint8_t> b(kMagic, kMagic + 8);
    AppendRecord(&b, kHeader, h.b);
    impl_->Emit(b, true);
  } catch (...) {
    std::fclose(impl_->file);
    std::remove(impl_->partial.c_str());
    impl_->open = false;
    throw;
  }
}

McapWriter::~McapWriter() {
  if (impl_ && impl_->open) {
    std::fclose(impl_->file);
    std::remove(impl_->partial.c_str());
  }
}

uint16_t McapWriter::AddSchema(const std::string& name, const std::string& encoding, const std::string& data) {
  RC_CHECK(impl_->open, "McapWriter used after Close()");
  RC_CHECK(impl_->schemas.size() < 65534, "too many schemas");
  McapSchema s{static_cast<uint16_t>(impl_->schemas.size() + 1), name, encoding, data};
  AppendRecord(&impl_->chunk, kSchema, SchemaContent(s));
  impl_->schemas.push_back(s);
  impl_->stats.schema_count = static_cast<uint16_t>(impl_->schemas.size());
  return s.id;
}

uint16_t McapWriter::AddChannel(uint16_t schema_id, const std::string& topic, const std::string& message_encoding,
                                const std::map<std::string, std::string>& metadata) {
  RC_CHECK(impl_->open, "McapWriter used after Close()");
  RC_CHECK(schema_id <= impl_->schemas.size(), "unknown schema id");
  RC_CHECK(impl_->channels.size() < 65535, "too many channels");
  McapChannel ch{static_cast<uint16_t>(impl_->channels.size()), schema_id, topic, message_encoding, metadata};
  AppendRecord(&impl_->chunk, kChannel, ChannelContent(ch));
  impl_->channels.push_back(ch);
  impl_->sequences.push_back(0);
  impl_->stats.channel_count = static_cast<uint32_t>(impl_->channels.size());
  return ch.id;
}

void McapWriter::Write(uint16_t channel_id, uint64_t log_time, uint64_t publish_time, const uint8_t* data,
                       size_t size) {
  Impl& w = *impl_;
  RC_CHECK(w.open, "McapWriter used after Close()");
  RC_CHECK(channel_id < w.channels.size(), "unknown channel id");
  Bytes h;
  h.Put<uint8_t>(kMessage);
  h.Put<uint64_t>(2 + 4 + 8 + 8 + size);
  h.Put<uint16_t>(channel_id);
  h.Put<uint32_t>(w.sequences[channel_id]++);
  h.Put<uint64_t>(log_time);
  h.Put<uint64_t>(publish_time);
  w.chunk_index[channel_id].emplace_back(log_time, w.chunk.size());
  w.chunk.insert(w.chunk.end(), h.b.begin(), h.b.end());
  w.chunk.insert(w.chunk.end(), data, data + size);
  if (!w.chunk_has_message) {
    w.chunk_start = w.chunk_end = log_time;
    w.chunk_has_message = true;
  }
  w.chunk_start = std::min(w.chunk_start, log_time);
  w.chunk_end = std::max(w.chunk_end, log_time);
  CountMessage(&w.stats, channel_id, log_time);
  if (w.chunk.size() >= w.options.chunk_size) w.FlushChunk();
}

void McapWriter::Close() {
  Impl& w = *impl_;
  if (!w.open) return;
  try {
    w.Finish();
    if (std::fflush(w.file) != 0) w.WriteFailed("flush");
  } catch (...) {
    std::fclose(w.file);
    std::remove(w.partial.c_str());
    w.open = false;
    throw;
  }
  w.open = false;
  if (std::fclose(w.file) != 0) {
    std::remove(w.partial.c_str());
    throw InputError(w.path, "close", std::strerror(errno), "cannot write the MCAP file (disk full?)");
  }
  CommitAtomic(w.partial, w.path);
}

const McapStatistics& McapWriter::statistics() const { return impl_->stats; }

// ---------------------------------------------------------------- reader

namespace {

struct ChunkInfo {
  uint64_t start = 0, end = 0;      // message log times
  uint64_t offset = 0, length = 0;  // the chunk record (or a loose message record), whole
  std::map<uint16_t, uint64_t> index_offsets;
  uint64_t index_length = 0;
  bool loose = false;  // a message record outside any chunk
  uint16_t loose_channel = 0;
};

class File {
 public:
  explicit File(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw InputError(path, "", std::strerror(errno), "cannot open the MCAP file");
    struct stat st;
    if (::fstat(fd_, &st) != 0) throw InputError(path, "", std::strerror(errno), "cannot stat the MCAP file");
    size_ = static_cast<uint64_t>(st.st_size);
  }
  ~File() {
    if (fd_ >= 0) ::close(fd_);
  }
  File(const File&) = delete;
  File& operator=(const File&) = delete;
  uint64_t size() const { return size_; }
  // Reads [offset, offset + n); InputError naming what when it lies outside the file.
  std::vector<uint8_t> Read(uint64_t offset, uint64_t n, const std::string& what) const {
    if (offset > size_ || n > size_ - offset) {
      throw InputError(path_, what, "bytes " + std::to_string(offset) + " + " + std::to_string(n),
                       "lies outside the file (" + std::to_string(size_) + " bytes): truncated or corrupt");
    }
    std::vector<uint8_t> b(static_cast<size_t>(n));
    size_t done = 0;
    while (done < b.size()) {
      const ssize_t r = ::pread(fd_, b.data() + done, b.size() - done, static_cast<off_t>(offset + done));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0)
        throw InputError(path_, what, r < 0 ? std::strerror(errno) : "end of file", "cannot read the MCAP file");
      done += static_cast<size_t>(r);
    }
    return b;
  }

 private:
  std::string path_;
  int fd_ = -1;
  uint64_t size_ = 0;
};

}  // namespace

struct McapReader::Impl {
  std::string path;
  std::unique_ptr<File> file;
  std::string profile, library;
  std::map<uint16_t, McapSchema> schemas;
  std::map<uint16_t, McapChannel> channels;
  McapStatistics stats;
  bool have_stats = false;
  std::vector<ChunkInfo> chunks;  // sorted by start time

  RecordPlace At(uint8_t op, uint64_t offset) const { return RecordPlace{&path, RecordAt(op, offset)}; }

  // Keeps a schema or channel record (wherever it stands: summary, data section, chunk).
  void Register(uint8_t op, Cursor& c) {
    if (op == kSchema) {
      McapSchema s = ParseSchema(c);
      schemas[s.id] = std::move(s);
    } else if (op == kChannel) {
      McapChannel ch = ParseChannel(c);
      channels[ch.id] = std::move(ch);
    }
  }

  // Reads the record header at offset: opcode and content length, checked against limit.
  std::pair<uint8_t, uint64_t> RecordHeader(const uint8_t* p, size_t avail, uint64_t offset, uint64_t limit) const {
    if (avail < 9) {
      throw InputError(path, "record at byte " + std::to_string(offset), std::to_string(avail) + " bytes",
                       "too short for a record header (9 bytes): truncated or corrupt");
    }
    Cursor c(p, 9, RecordPlace{&path, "record at byte " + std::to_string(offset)});
    const uint8_t op = c.U8("opcode");
    const uint64_t len = c.U64("length");
    if (len > limit - offset - 9 || offset + 9 > limit) {
      throw InputError(path, RecordAt(op, offset) + " length", std::to_string(len),
                       "runs past the end of its section (byte " + std::to_string(limit) + "): truncated or corrupt");
    }
    return {op, len};
  }

  void Open() {
    file = std::make_unique<File>(path);
    const uint64_t size = file->size();
    if (size < 8 + 9 + kFooterRecordBytes + 8) {
      throw InputError(path, "size", std::to_string(size) + " bytes",
                       "too short for an MCAP file: truncated, or not MCAP");
    }
    const std::vector<uint8_t> head = file->Read(0, 8, "magic");
    if (std::memcmp(head.data(), kMagic, 8) != 0) {
      throw InputError(path, "magic", Hex(head[0]) + " " + std::string(head.begin() + 1, head.begin() + 5),
                       "not an MCAP file (version 0)");
    }
    const uint64_t footer_at = size - 8 - kFooterRecordBytes;
    const std::vector<uint8_t> tail = file->Read(footer_at, kFooterRecordBytes + 8, "footer");
    if (std::memcmp(tail.data() + kFooterRecordBytes, kMagic, 8) != 0 || tail[0] != kFooter) {
      throw InputError(path, "footer", "missing",
                       "the MCAP file is truncated or was not closed (no footer and closing magic); the file was left "
                       "untouched: 'mcap recover' on a copy recovers the messages it holds");
    }
    Cursor f(tail.data() + 1, kFooterRecordBytes - 1, At(kFooter, footer_at));
    const uint64_t flen = f.U64("length");
    if (flen != 20) f.Fail("length", std::to_string(flen), "a footer holds 20 bytes");
    const uint64_t summary_start = f.U64("summary_start");
    const uint64_t summary_offset_start = f.U64("summary_offset_start");
    const uint32_t summary_crc = f.U32("summary_crc");
    ReadHeader(footer_at);
    if (summary_start != 0) {
      if (summary_start < 8 || summary_start > footer_at) {
        throw InputError(path, RecordAt(kFooter, footer_at) + " summary_start", std::to_string(summary_start),
                         "outside the file's sections (footer at byte " + std::to_string(footer_at) + ")");
      }
      if (summary_offset_start != 0 && (summary_offset_start < summary_start || summary_offset_start > footer_at)) {
        throw InputError(path, RecordAt(kFooter, footer_at) + " summary_offset_start",
                         std::to_string(summary_offset_start), "outside the summary's bounds");
      }
      const std::vector<uint8_t> summary = file->Read(summary_start, footer_at - summary_start, "summary");
      if (summary_crc != 0) {
        uint32_t crc = Crc32(0, summary.data(), summary.size());
        crc = Crc32(crc, tail.data(), 1 + 8 + 8 + 8);
        if (crc != summary_crc) {
          throw InputError(path, RecordAt(kFooter, footer_at) + " summary_crc", Hex(summary_crc),
                           "does not match the summary's CRC-32 " + Hex(crc) + ": the summary is corrupt");
        }
      }
      const uint64_t end = summary_offset_start != 0 ? summary_offset_start : footer_at;
      ParseSummary(summary.data(), end - summary_start, summary_start);
    }
    if (chunks.empty() || schemas.empty() || channels.empty()) ScanDataSection(footer_at);
    std::stable_sort(chunks.begin(), chunks.end(),
                     [](const ChunkInfo& a, const ChunkInfo& b) { return a.start < b.start; });
    for (const auto& [id, ch] : channels) {
      if (ch.schema_id != 0 && !schemas.count(ch.schema_id)) {
        throw InputError(path, "channel " + std::to_string(id) + " (" + ch.topic + ") schema_id",
                         std::to_string(ch.schema_id), "no schema with this id in the file");
      }
    }
    if (!have_stats) CountFromIndexes();
  }

  void ReadHeader(uint64_t footer_at) {
    const std::vector<uint8_t> h = file->Read(8, 9, "header");
    auto [op, len] = RecordHeader(h.data(), h.size(), 8, footer_at);
    if (op != kHeader)
      throw InputError(path, "record at byte 8 opcode", Hex(op), "the first record must be a header (0x01)");
    const std::vector<uint8_t> body = file->Read(17, len, RecordAt(kHeader, 8));
    Cursor c(body.data(), body.size(), At(kHeader, 8));
    profile = c.Str("profile");
    library = c.Str("library");
  }

  void ParseStatistics(Cursor c) {
    stats.message_count = c.U64("message_count");
    stats.schema_count = c.U16("schema_count");
    stats.channel_count = c.U32("channel_count");
    stats.attachment_count = c.U32("attachment_count");
    stats.metadata_count = c.U32("metadata_count");
    stats.chunk_count = c.U32("chunk_count");
    stats.message_start_time = c.U64("message_start_time");
    stats.message_end_time = c.U64("message_end_time");
    stats.channel_message_counts = U16U64Map(c.Sub("channel_message_counts"));
    have_stats = true;
  }

  ChunkInfo ParseChunkIndex(Cursor c, uint64_t data_limit) {
    ChunkInfo ci;
    ci.start = c.U64("message_start_time");
    ci.end = c.U64("message_end_time");
    ci.offset = c.U64("chunk_start_offset");
    ci.length = c.U64("chunk_length");
    ci.index_offsets = U16U64Map(c.Sub("message_index_offsets"));
    ci.index_length = c.U64("message_index_length");
    c.Str("compression");
    c.U64("compressed_size");
    const uint64_t uncompressed = c.U64("uncompressed_size");
    if (ci.offset < 8 || ci.offset > data_limit || ci.length > data_limit - ci.offset || ci.length < 9) {
      c.Fail("chunk_start_offset", std::to_string(ci.offset) + " + " + std::to_string(ci.length),
             "the chunk lies outside the data section");
    }
    if (uncompressed > kMaxChunkBytes) c.Fail("uncompressed_size", std::to_string(uncompressed), "larger than 2 GiB");
    if (ci.end < ci.start) c.Fail("message_end_time", std::to_string(ci.end), "before message_start_time");
    for (const auto& [ch, off] : ci.index_offsets) {
      if (off > data_limit) c.Fail("message_index_offsets", std::to_string(off), "outside the data section");
    }
    return ci;
  }

  void ParseSummary(const uint8_t* p, uint64_t n, uint64_t base) {
    uint64_t off = 0;
    while (off < n) {
      auto [op, len] = RecordHeader(p + off, static_cast<size_t>(n - off), base + off, base + n);
      Cursor c(p + off + 9, static_cast<size_t>(len), At(op, base + off));
      switch (op) {
        case kSchema:
        case kChannel: Register(op, c); break;
        case kStatistics: ParseStatistics(c); break;
        case kChunkIndex: chunks.push_back(ParseChunkIndex(c, base)); break;
        default: break;  // attachment and metadata indexes, summary offsets: not needed here
      }
      off += 9 + len;
    }
  }

  // One pass over the data section: schemas and channels (also those inside chunks), chunk
  // positions and times, messages outside chunks.
  void ScanDataSection(uint64_t footer_at) {
    chunks.clear();
    const std::vector<uint8_t> h = file->Read(8, 9, "header");
    uint64_t off = 8 + 9 + RecordHeader(h.data(), h.size(), 8, footer_at).second;
    while (off < footer_at) {
      const std::vector<uint8_t> rh = file->Read(off, 9, "record at byte " + std::to_string(off));
      auto [op, len] = RecordHeader(rh.data(), rh.size(), off, footer_at);
      if (op == kDataEnd || op == kFooter) break;
      if (op == kSchema || op == kChannel || op == kChunk || op == kMessage) {
        if (op == kMessage && len < 22) {
          throw InputError(path, RecordAt(op, off) + " length", std::to_string(len), "shorter than a message header");
        }
        const std::vector<uint8_t> body = file->Read(off + 9, op == kMessage ? 22 : len, RecordAt(op, off));
        Cursor c(body.data(), body.size(), At(op, off));
        if (op == kSchema || op == kChannel) {
          Register(op, c);
        } else if (op == kMessage) {
          ChunkInfo ci;
          ci.loose = true;
          ci.loose_channel = c.U16("channel_id");
          c.U32("sequence");
          ci.start = ci.end = c.U64("log_time");
          ci.offset = off;
          ci.length = 9 + len;
          chunks.push_back(ci);
        } else {
          ChunkInfo ci;
          ci.start = c.U64("message_start_time");
          ci.end = c.U64("message_end_time");
          ci.offset = off;
          ci.length = 9 + len;
          // Schemas and channels may live inside chunks only.
          ForEachChunkRecord(ci, [&](uint8_t rop, Cursor& rc, uint64_t) { Register(rop, rc); });
          chunks.push_back(ci);
        }
      }
      off += 9 + len;
    }
  }

  // Decompresses a chunk (or reads a loose message) and calls fn(opcode, content, offset in
  // the uncompressed records) for each record in it.
  void ForEachChunkRecord(const ChunkInfo& ci, const std::function<void(uint8_t, Cursor&, uint64_t)>& fn) const {
    const std::vector<uint8_t> rec = file->Read(ci.offset, ci.length, "chunk at byte " + std::to_string(ci.offset));
    auto [op, len] = RecordHeader(rec.data(), rec.size(), ci.offset, ci.offset + ci.length);
    if (ci.loose) {
      Cursor c(rec.data() + 9, static_cast<size_t>(len), At(op, ci.offset));
      fn(op, c, 0);
      return;
    }
    if (op != kChunk) {
      throw InputError(path, "chunk index chunk_start_offset", std::to_string(ci.offset),
                       std::string("points at a ") + OpName(op) + " record, not a chunk");
    }
    Cursor c(rec.data() + 9, static_cast<size_t>(len), At(kChunk, ci.offset));
    c.U64("message_start_time");
    c.U64("message_end_time");
    const uint64_t size = c.U64("uncompressed_size");
    const uint32_t crc = c.U32("uncompressed_crc");
    const std::string compression = c.Str("compression");
    const uint64_t compressed_size = c.U64("records");
    const uint8_t* compressed = c.Bytes(compressed_size, "records");
    if (size > kMaxChunkBytes) c.Fail("uncompressed_size", std::to_string(size), "larger than 2 GiB: corrupt");
    std::vector<uint8_t> owned;
    const uint8_t* data = compressed;
    if (compression.empty()) {
      if (compressed_size != size) {
        c.Fail("uncompressed_size", std::to_string(size),
               "differs from the uncompressed records' size " + std::to_string(compressed_size));
      }
    } else if (compression == "lz4") {
      owned.resize(static_cast<size_t>(size));
      LZ4F_dctx* dctx = nullptr;
      LZ4F_createDecompressionContext(&dctx, LZ4F_VERSION);
      size_t out_done = 0, in_done = 0;
      size_t ret = 1;
      while (ret != 0 && in_done < compressed_size) {
        size_t out_n = owned.size() - out_done, in_n = static_cast<size_t>(compressed_size) - in_done;
        ret = LZ4F_decompress(dctx, owned.data() + out_done, &out_n, compressed + in_done, &in_n, nullptr);
        if (LZ4F_isError(ret)) break;
        out_done += out_n;
        in_done += in_n;
        if (out_n == 0 && in_n == 0) break;
      }
      LZ4F_freeDecompressionContext(dctx);
      if (LZ4F_isError(ret)) c.Fail("records", "lz4", std::string("cannot decompress: ") + LZ4F_getErrorName(ret));
      if (ret != 0 || out_done != size) {
        c.Fail("records", "lz4",
               "the LZ4 frame is incomplete or does not hold uncompressed_size = " + std::to_string(size) +
                   " bytes (got " + std::to_string(out_done) + ")");
      }
      data = owned.data();
    } else if (compression == "zstd") {
      const unsigned long long content = ZSTD_getFrameContentSize(compressed, static_cast<size_t>(compressed_size));
      if (content == ZSTD_CONTENTSIZE_ERROR) c.Fail("records", "zstd", "not a Zstandard frame");
      if (content != ZSTD_CONTENTSIZE_UNKNOWN && content != size) {
        c.Fail("uncompressed_size", std::to_string(size),
               "differs from the frame's content size " + std::to_string(content));
      }
      owned.resize(static_cast<size_t>(size));
      const size_t n = ZSTD_decompress(owned.data(), owned.size(), compressed, static_cast<size_t>(compressed_size));
      if (ZSTD_isError(n)) c.Fail("records", "zstd", std::string("cannot decompress: ") + ZSTD_getErrorName(n));
      if (n != size)
        c.Fail("uncompressed_size", std::to_string(size), "the frame holds " + std::to_string(n) + " bytes");
      data = owned.data();
    } else {
      c.Fail("compression", compression, "unknown chunk compression (expected \"\", lz4 or zstd)");
    }
    if (crc != 0) {
      const uint32_t have = Crc32(0, data, static_cast<size_t>(size));
      if (have != crc)
        c.Fail("uncompressed_crc", Hex(crc), "does not match the records' CRC-32 " + Hex(have) + ": corrupt");
    }
    uint64_t off = 0;
    while (off < size) {
      const std::string where =
          "chunk at byte " + std::to_string(ci.offset) + ", record at byte " + std::to_string(off);
      if (size - off < 9) {
        throw InputError(path, where, std::to_string(size - off) + " bytes", "too short for a record header");
      }
      Cursor h(data + off, 9, RecordPlace{&path, where});
      const uint8_t rop = h.U8("opcode");
      const uint64_t rlen = h.U64("length");
      if (rlen > size - off - 9) {
        throw InputError(path, where + " length", std::to_string(rlen), "runs past the end of the chunk: corrupt");
      }
      Cursor rc(data + off + 9, static_cast<size_t>(rlen),
                RecordPlace{&path, "chunk at byte " + std::to_string(ci.offset) + ", " + RecordAt(rop, off)});
      fn(rop, rc, off);
      off += 9 + rlen;
    }
  }

  void CountFromIndexes() {
    stats = McapStatistics();
    stats.schema_count = static_cast<uint16_t>(schemas.size());
    stats.channel_count = static_cast<uint32_t>(channels.size());
    for (const ChunkInfo& ci : chunks) {
      if (!ci.loose) ++stats.chunk_count;
      ForEachChunkRecord(ci, [&](uint8_t op, Cursor& c, uint64_t) {
        if (op != kMessage) return;
        const uint16_t ch = c.U16("channel_id");
        c.U32("sequence");
        CountMessage(&stats, ch, c.U64("log_time"));
      });
    }
  }
};

McapReader::McapReader(const std::string& path) : impl_(new Impl) {
  impl_->path = path;
  impl_->Open();
}
McapReader::~McapReader() = default;

const std::string& McapReader::path() const { return impl_->path; }
const std::string& McapReader::profile() const { return impl_->profile; }
const std::string& McapReader::library() const { return impl_->library; }
const std::map<uint16_t, McapSchema>& McapReader::schemas() const { return impl_->schemas; }
const std::map<uint16_t, McapChannel>& McapReader::channels() const { return impl_->channels; }
const McapStatistics& McapReader::statistics() const { return impl_->stats; }
uint64_t McapReader::file_bytes() const { return impl_->file->size(); }

namespace {
bool InRanges(uint64_t t, const std::vector<std::pair<uint64_t, uint64_t>>& ranges) {
  if (ranges.empty()) return true;
  for (const auto& [b, e] : ranges) {
    if (t >= b && t <= e) return true;
  }
  return false;
}
bool Overlaps(uint64_t s, uint64_t e, const std::vector<std::pair<uint64_t, uint64_t>>& ranges) {
  if (ranges.empty()) return true;
  for (const auto& [b, x] : ranges) {
    if (s <= x && e >= b) return true;
  }
  return false;
}

struct Pending {
  uint64_t log_time;
  uint64_t order;  // chunk rank, then position: file order between equal times
  McapMessageView view;
  std::shared_ptr<std::vector<uint8_t>> keep;
};
struct Later {
  bool operator()(const Pending& a, const Pending& b) const {
    return a.log_time != b.log_time ? a.log_time > b.log_time : a.order > b.order;
  }
};
}  // namespace

void McapReader::ReadMessages(const std::set<uint16_t>& channels,
                              const std::vector<std::pair<uint64_t, uint64_t>>& ranges,
                              const std::function<void(const McapMessageView&)>& fn) const {
  const Impl& r = *impl_;
  std::priority_queue<Pending, std::vector<Pending>, Later> heap;
  auto wanted_chunk = [&](const ChunkInfo& ci) {
    if (!Overlaps(ci.start, ci.end, ranges)) return false;
    if (channels.empty()) return true;
    if (ci.loose) return channels.count(ci.loose_channel) > 0;
    if (ci.index_offsets.empty()) return true;  // no message index: look inside
    for (uint16_t ch : channels) {
      if (ci.index_offsets.count(ch)) return true;
    }
    return false;
  };
  uint64_t rank = 0;
  for (size_t i = 0; i < r.chunks.size(); ++i) {
    const ChunkInfo& ci = r.chunks[i];
    if (!wanted_chunk(ci)) continue;
    while (!heap.empty() && heap.top().log_time < ci.start) {
      fn(heap.top().view);
      heap.pop();
    }
    ++rank;
    // Copy each wanted message out of the decompressed chunk: the chunk is released here, the
    // messages live until emitted.
    r.ForEachChunkRecord(ci, [&](uint8_t op, Cursor& c, uint64_t off) {
      if (op != kMessage) return;
      McapMessageView v;
      v.channel_id = c.U16("channel_id");
      v.sequence = c.U32("sequence");
      v.log_time = c.U64("log_time");
      v.publish_time = c.U64("publish_time");
      if (!channels.empty() && !channels.count(v.channel_id)) return;
      if (!InRanges(v.log_time, ranges)) return;
      if (!r.channels.count(v.channel_id)) {
        c.Fail("channel_id", std::to_string(v.channel_id), "no channel with this id in the file");
      }
      auto keep = std::make_shared<std::vector<uint8_t>>(c.position(), c.position() + c.remaining());
      v.data = keep->data();
      v.size = keep->size();
      heap.push(Pending{v.log_time, (rank << 32) | (off & 0xffffffffu), v, std::move(keep)});
    });
  }
  while (!heap.empty()) {
    fn(heap.top().view);
    heap.pop();
  }
}

McapReader::Check McapReader::CheckEveryRecord() const {
  const Impl& r = *impl_;
  Check out;
  const uint64_t footer_at = r.file->size() - 8 - kFooterRecordBytes;
  uint32_t crc = Crc32(0, kMagic, 8);
  std::map<uint64_t, uint64_t> chunk_length;  // by offset
  std::map<uint16_t, uint64_t> per_channel;
  auto message = [&](Cursor& c) {
    const uint16_t ch = c.U16("channel_id");
    if (!r.channels.count(ch)) c.Fail("channel_id", std::to_string(ch), "no channel with this id in the file");
    ++per_channel[ch];
    ++out.messages;
  };
  bool data_end = false;
  uint64_t off = 8;
  while (off < footer_at) {
    const std::vector<uint8_t> head = r.file->Read(off, 9, "record at byte " + std::to_string(off));
    const auto [op, len] = r.RecordHeader(head.data(), head.size(), off, footer_at);
    const std::vector<uint8_t> body = r.file->Read(off + 9, len, RecordAt(op, off));
    Cursor c(body.data(), body.size(), r.At(op, off));
    if (op == kDataEnd) {
      const uint32_t want = c.U32("data_section_crc");
      if (want != 0 && want != crc) {
        c.Fail("data_section_crc", Hex(want),
               "does not match the CRC-32 " + Hex(crc) + " of bytes 0 .. " + std::to_string(off) +
                   ": the data section is corrupt");
      }
      out.data_crc = want != 0;
      data_end = true;
      ++out.records;
      break;
    }
    crc = Crc32(crc, head.data(), head.size());
    crc = Crc32(crc, body.data(), body.size());
    ++out.records;
    if (op == kChunk) {
      ChunkInfo ci;
      ci.offset = off;
      ci.length = 9 + len;
      r.ForEachChunkRecord(ci, [&](uint8_t rop, Cursor& rc, uint64_t) {
        ++out.records;
        if (rop == kMessage) message(rc);
      });
      chunk_length[off] = 9 + len;
      ++out.chunks;
    } else if (op == kMessage) {
      message(c);
    }
    off += 9 + len;
  }
  if (!data_end) {
    throw InputError(r.path, "record at byte " + std::to_string(off), "no data end",
                     "the data section runs into the footer without its data end record: corrupt");
  }
  // The summary's index and counts against the records.
  for (const ChunkInfo& ci : r.chunks) {
    if (ci.loose) continue;
    const auto it = chunk_length.find(ci.offset);
    if (it == chunk_length.end() || it->second != ci.length) {
      throw InputError(r.path, "chunk index chunk_start_offset", std::to_string(ci.offset),
                       "no chunk of " + std::to_string(ci.length) +
                           " bytes starts there in the data section: the summary's index is corrupt");
    }
  }
  if (r.have_stats && r.stats.message_count != out.messages) {
    throw InputError(r.path, "statistics message_count", std::to_string(r.stats.message_count),
                     "the data section holds " + std::to_string(out.messages) + " messages");
  }
  for (const auto& [ch, n] : r.stats.channel_message_counts) {
    const auto it = per_channel.find(ch);
    const uint64_t have = it == per_channel.end() ? 0 : it->second;
    if (r.have_stats && have != n) {
      throw InputError(r.path, "statistics channel_message_counts[" + std::to_string(ch) + "]", std::to_string(n),
                       "the data section holds " + std::to_string(have) + " messages of this channel");
    }
  }
  return out;
}

std::vector<uint64_t> McapReader::LogTimes(uint16_t channel) const {
  const Impl& r = *impl_;
  std::vector<uint64_t> times;
  bool indexed = !r.chunks.empty();
  for (const ChunkInfo& ci : r.chunks) indexed = indexed && !ci.loose && !ci.index_offsets.empty();
  if (!indexed) {
    ReadMessages({channel}, {}, [&](const McapMessageView& m) { times.push_back(m.log_time); });
    return times;
  }
  for (const ChunkInfo& ci : r.chunks) {
    auto it = ci.index_offsets.find(channel);
    if (it == ci.index_offsets.end()) continue;
    const std::vector<uint8_t> head =
        r.file->Read(it->second, 9, "message index at byte " + std::to_string(it->second));
    auto [op, len] = r.RecordHeader(head.data(), head.size(), it->second, r.file->size());
    if (op != kMessageIndex) {
      throw InputError(r.path, "chunk index message_index_offsets", std::to_string(it->second),
                       std::string("points at a ") + OpName(op) + " record, not a message index");
    }
    const std::vector<uint8_t> body = r.file->Read(it->second + 9, len, RecordAt(op, it->second));
    Cursor c(body.data(), body.size(), r.At(op, it->second));
    c.U16("channel_id");
    Cursor entries = c.Sub("records");
    while (entries.remaining() > 0) {
      times.push_back(entries.U64("log_time"));
      entries.U64("offset");
    }
  }
  std::stable_sort(times.begin(), times.end());
  return times;
}

}  // namespace reachcast
