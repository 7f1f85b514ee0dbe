#include "reachcast/dataset/import.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "reachcast/core/error.h"
#include "reachcast/io/csv.h"
#include "reachcast/io/files.h"
#include "reachcast/io/png.h"

namespace fs = std::filesystem;

namespace reachcast::dataset {
namespace {

// True when s is well-formed UTF-8 (no overlong forms, no surrogates, at most U+10FFFF).
bool ValidUtf8(const std::string& s) {
  const auto* p = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned c = p[i];
    size_t len = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
    if (len == 0 || i + len > n) return false;
    uint32_t cp = len == 1 ? c : len == 2 ? (c & 0x1F) : len == 3 ? (c & 0x0F) : (c & 0x07);
    for (size_t k = 1; k < len; ++k) {
      if ((p[i + k] >> 6) != 0x2) return false;
      cp = (cp << 6) | (p[i + k] & 0x3F);
    }
    if ((len == 2 && cp < 0x80) || (len == 3 && cp < 0x800) || (len == 4 && cp < 0x10000) || cp > 0x10FFFF ||
        (cp >= 0xD800 && cp <= 0xDFFF)) {
      return false;
    }
    i += len;
  }
  return true;
}

// The first bytes of a name, in hex, for an error message.
std::string Hex(const std::string& s) {
  std::string out;
  char b[4];
  for (size_t i = 0; i < s.size() && i < 16; ++i) {
    std::snprintf(b, sizeof(b), "%02x", static_cast<unsigned char>(s[i]));
    out += b;
  }
  return out + (s.size() > 16 ? "..." : "");
}


TimeNs Seconds(const std::string& text, const std::string& file, const std::string& field) {
  TimeNs t = 0;
  if (!ParseSecondsExact(text, &t)) throw InputError(file, field, text, "not a decimal number of seconds");
  return t;
}

double Number(const std::string& text, const std::string& file, const std::string& field) {
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used != text.size() || !std::isfinite(v)) throw std::invalid_argument(text);
    return v;
  } catch (const std::exception&) {
    throw InputError(file, field, text, "not a finite number");
  }
}

// A table of timestamped rows: header names the columns after the first.
struct Table {
  std::vector<std::string> columns;
  std::vector<TimeNs> t;
  std::vector<std::vector<double>> rows;  // empty row = no detection (landmarks)
};

Table ReadTable(const std::string& path, bool allow_empty_rows) {
  CsvReader csv(path);
  Table tb;
  tb.columns = csv.header();
  if (tb.columns.size() < 2) throw InputError(path, "header", csv.header_line(), "needs timestamp and at least one column");
  tb.columns.erase(tb.columns.begin());
  std::vector<std::string> f;
  while (csv.Next(&f)) {
    const std::string& line = csv.text();
    const std::string where = "line " + std::to_string(csv.line());
    tb.t.push_back(Seconds(f[0], path, where + " timestamp"));
    std::vector<double> row;
    const bool empty = f.size() == 1 || std::all_of(f.begin() + 1, f.end(), [](const std::string& x) { return x.empty(); });
    if (!(empty && allow_empty_rows)) {
      if (f.size() != tb.columns.size() + 1) {
        throw InputError(path, where, line.substr(0, 60),
                         "has " + std::to_string(f.size()) + " fields, the header " + std::to_string(tb.columns.size() + 1));
      }
      for (size_t k = 1; k < f.size(); ++k) row.push_back(Number(f[k], path, where + " column " + tb.columns[k - 1]));
    }
    if (!tb.t.empty() && tb.t.size() > 1 && tb.t.back() < tb.t[tb.t.size() - 2]) {
      throw InputError(path, where + " timestamp", f[0], "timestamps must not decrease");
    }
    tb.rows.push_back(std::move(row));
  }
  return tb;
}

}  // namespace

std::string ImportSummary::BriefReport() const {
  std::ostringstream s;
  s << motions << " motions, " << classes.size() << " classes (";
  for (size_t i = 0; i < classes.size(); ++i) s << (i ? " " : "") << classes[i];
  s << "), " << imu_channels << " IMU channels, " << landmarks << " landmarks, depth " << (depth ? "yes" : "no");
  return s.str();
}

ImportSummary ImportDataset(const ImportOptions& o, const std::string& out) {
  std::string err;
  if (!o.features.IsValid(&err)) throw InvalidSetting("import", err);
  if (o.features.window_fraction > 0) {
    throw InputError("import", "--window", "", "plain-file imports take a window in seconds");
  }
  const fs::path from(o.from);
  const std::string labels = (from / "labels.csv").string();
  if (!fs::exists(labels)) throw InputError(labels, "file", "missing", "no labels.csv in the import folder");
  CsvReader csv(labels);
  const std::string line = csv.header_line();
  const auto& header = csv.header();
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  for (const char* c : {"motion_id", "participant", "class", "onset"}) {
    if (!col.count(c)) throw InputError(labels, "header", line, std::string("missing column '") + c + "'");
  }
  struct Row {
    std::string id, cls;
    int participant;
    TimeNs onset, end;
  };
  std::vector<Row> rows;
  std::vector<std::string> f;
  while (csv.Next(&f)) {
    const std::string where = "line " + std::to_string(csv.line());
    if (f.size() != header.size()) throw InputError(labels, where, csv.text(), "field count differs from the header");
    Row r;
    r.id = f[col["motion_id"]];
    r.cls = f[col["class"]];
    // Names go into the dataset's JSON manifest, which holds UTF-8 only.
    if (!ValidUtf8(r.id)) throw InputError(labels, where + " motion_id", Hex(r.id), "not valid UTF-8");
    if (!ValidUtf8(r.cls)) throw InputError(labels, where + " class", Hex(r.cls), "not valid UTF-8");
    if (r.id.empty() || r.id.find('/') != std::string::npos) throw InputError(labels, where + " motion_id", r.id, "not a file name");
    const double participant = Number(f[col["participant"]], labels, where + " participant");
    if (participant != std::floor(participant) || participant < 0 || participant > 1e6) {
      throw InputError(labels, where + " participant", f[col["participant"]],
                       "a participant number is a whole number 0..1000000");
    }
    r.participant = static_cast<int>(participant);
    r.onset = Seconds(f[col["onset"]], labels, where + " onset");
    r.end = col.count("end") ? Seconds(f[col["end"]], labels, where + " end") : 0;
    rows.push_back(r);
  }
  if (rows.empty()) throw InputError(labels, "rows", "0", "no motions");

  // Classes: classes.txt, else order of first appearance.
  std::vector<std::string> classes;
  if (std::ifstream cf((from / "classes.txt").string()); cf) {
    std::string name;
    while (std::getline(cf, name)) {
      if (!name.empty() && name.back() == '\r') name.pop_back();
      if (!ValidUtf8(name)) {
        throw InputError((from / "classes.txt").string(), "class " + std::to_string(classes.size() + 1), Hex(name),
                         "not valid UTF-8");
      }
      if (!name.empty()) classes.push_back(name);
    }
  }
  const bool listed = !classes.empty();
  for (const Row& r : rows) {
    if (std::find(classes.begin(), classes.end(), r.cls) != classes.end()) continue;
    if (listed) throw InputError(labels, "class", r.cls, "not in classes.txt");
    classes.push_back(r.cls);
  }

  ImportSummary summary;
  summary.classes = classes;
  const features::FeatureOptions& fo = o.features;
  const TimeNs window = SecondsToNs(fo.window_s);
  // Shapes from the first motion's files.
  const Table first_imu = ReadTable((from / "imu" / (rows[0].id + ".csv")).string(), false);
  summary.imu_channels = static_cast<int>(first_imu.columns.size());
  const bool has_landmarks = fs::exists(from / "landmarks");
  if (has_landmarks) {
    const Table lm = ReadTable((from / "landmarks" / (rows[0].id + ".csv")).string(), true);
    if (lm.columns.size() % 3) {
      throw InputError((from / "landmarks" / (rows[0].id + ".csv")).string(), "header", std::to_string(lm.columns.size()),
                       "landmark columns come in x, y, z triples");
    }
    summary.landmarks = static_cast<int>(lm.columns.size() / 3);
  }
  summary.depth = fs::exists(from / "depth");

  DatasetInfo info;
  info.classes = classes;
  info.imu_channels = summary.imu_channels;
  info.imu_size = summary.imu_channels + 1;
  info.face_size = summary.landmarks * 3 + 1;
  info.depth_width = fo.depth_width;
  info.depth_height = fo.depth_height;
  info.depth_size = fo.DepthFeatureSize();
  info.camera_hz = fo.camera_hz;
  info.imu_hz = fo.imu_hz;
  info.window = std::to_string(fo.window_s) + " s";
  info.split_seed = o.split_seed;
  info.created_by = "reachcast import from " + o.from;
  std::vector<MotionEntry> entries;
  for (const Row& r : rows) {
    MotionEntry e;
    e.id = r.id;
    e.participant = r.participant;
    e.label = static_cast<int>(std::find(classes.begin(), classes.end(), r.cls) - classes.begin());
    entries.push_back(e);
  }
  AssignPaperSplit(&entries, static_cast<int>(classes.size()), o.split_seed);
  DatasetWriter writer(out, info);
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& r = rows[i];
    MotionEntry e = entries[i];
    e.source = o.from;
    e.onset = e.annotated_onset = r.onset;
    e.end = r.end;
    e.duration_s = r.end > r.onset ? ToSeconds(r.end - r.onset) : 0.0;
    e.window_s = fo.window_s;
    std::vector<float> imu, face, depth;
    const std::string imu_path = (from / "imu" / (r.id + ".csv")).string();
    const Table t = ReadTable(imu_path, false);
    if (static_cast<int>(t.columns.size()) != summary.imu_channels) {
      throw InputError(imu_path, "header", std::to_string(t.columns.size()),
                       "channel count differs from the first motion's (" + std::to_string(summary.imu_channels) + ")");
    }
    for (size_t k = 0; k < t.t.size(); ++k) {
      if (t.t[k] < r.onset || t.t[k] >= r.onset + window) continue;
      for (double v : t.rows[k]) imu.push_back(static_cast<float>(v));
      imu.push_back(static_cast<float>(ToSeconds(t.t[k] - r.onset)));
      ++e.imu.rows;
    }
    e.imu.present = true;
    if (has_landmarks) {
      const std::string lp = (from / "landmarks" / (r.id + ".csv")).string();
      const Table lm = ReadTable(lp, true);
      if (static_cast<int>(lm.columns.size()) != summary.landmarks * 3) {
        throw InputError(lp, "header", std::to_string(lm.columns.size()), "landmark count differs from the first motion's");
      }
      for (size_t k = 0; k < lm.t.size(); ++k) {
        if (lm.t[k] < r.onset || lm.t[k] >= r.onset + window) continue;
        if (lm.rows[k].empty()) {
          face.insert(face.end(), static_cast<size_t>(summary.landmarks) * 3, 0.0f);
          ++e.face.missing;
        } else {
          for (double v : lm.rows[k]) face.push_back(static_cast<float>(v));
        }
        face.push_back(static_cast<float>(ToSeconds(lm.t[k] - r.onset)));
        ++e.face.rows;
      }
      e.face.present = true;
    }
    if (summary.depth) {
      const fs::path dir = from / "depth" / r.id;
      std::vector<std::pair<TimeNs, fs::path>> frames;
      if (fs::exists(dir)) {
        for (const auto& f : fs::directory_iterator(dir)) {
          if (f.path().extension() != ".png") continue;
          frames.emplace_back(Seconds(f.path().stem().string(), f.path().string(), "file name"), f.path());
        }
      }
      std::sort(frames.begin(), frames.end());
      features::CropBox crop;
      bool have_crop = false;
      for (const auto& [ts, p] : frames) {
        if (ts < r.onset || ts >= r.onset + window) continue;
        const PngImage img = DecodePng(ReadWholeFile(p.string()), p.string());
        if (img.channels != 1 || img.bit_depth != 16) {
          throw InputError(p.string(), "encoding",
                           std::to_string(img.channels) + " channel(s) of " + std::to_string(img.bit_depth) + " bits",
                           "depth frames must be single-channel 16-bit PNGs in millimetres");
        }
        DepthFrame f;
        f.stamp = ts;
        f.width = img.width;
        f.height = img.height;
        f.depth_mm.resize(static_cast<size_t>(img.width) * img.height);
        std::memcpy(f.depth_mm.data(), img.pixels.data(), img.pixels.size());
        if (!have_crop) {
          crop = features::FindUserCrop(f, fo);
          have_crop = true;
        }
        const size_t at = depth.size();
        depth.resize(at + static_cast<size_t>(info.depth_size));
        features::DepthFeature(f, crop, r.onset, fo, depth.data() + at);
        ++e.depth.rows;
      }
      e.depth.present = true;
      e.crop[0] = crop.x;
      e.crop[1] = crop.y;
      e.crop[2] = crop.width;
      e.crop[3] = crop.height;
    }
    writer.Add(e, face, imu, depth);
    ++summary.motions;
  }
  writer.Finish();
  return summary;
}

}  // namespace reachcast::dataset
