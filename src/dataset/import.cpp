// The plain-file import (import.h): other labs' segmented motions (any classes, IMU channels,
// landmarks and depth PNGs) into the same dataset the extraction writes.
#include "reachcast/dataset/import.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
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
  if (tb.columns.size() < 2)
    throw InputError(path, "header", csv.header_line(), "needs timestamp and at least one column");
  tb.columns.erase(tb.columns.begin());
  std::vector<std::string> f;
  while (csv.Next(&f)) {
    const std::string& line = csv.text();
    const std::string where = "line " + std::to_string(csv.line());
    tb.t.push_back(Seconds(f[0], path, where + " timestamp"));
    std::vector<double> row;
    const bool empty =
        f.size() == 1 || std::all_of(f.begin() + 1, f.end(), [](const std::string& x) { return x.empty(); });
    if (!(empty && allow_empty_rows)) {
      if (f.size() != tb.columns.size() + 1) {
        throw InputError(
            path, where, line.substr(0, 60),
            "has " + std::to_string(f.size()) + " fields, the header " + std::to_string(tb.columns.size() + 1));
      }
      for (size_t k = 1; k < f.size(); ++k) row.push_back(Number(f[k], path, where + " column " + tb.columns[k - 1]));
    }
    if (tb.t.size() > 1 && tb.t.back() < tb.t[tb.t.size() - 2]) {
      throw InputError(path, where + " timestamp", f[0], "timestamps must not decrease");
    }
    tb.rows.push_back(std::move(row));
  }
  return tb;
}

// One row of labels.csv.
struct LabelRow {
  std::string id, cls, participant;
  TimeNs onset = 0, end = 0;
  bool has_end = false;
};

std::vector<LabelRow> ReadLabels(const std::string& labels) {
  if (!fs::exists(labels)) throw InputError(labels, "file", "missing", "no labels.csv in the import folder");
  CsvReader csv(labels);
  const std::string line = csv.header_line();
  const auto& header = csv.header();
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < header.size(); ++i) col[header[i]] = i;
  for (const char* c : {"motion_id", "participant", "class", "onset"}) {
    if (!col.count(c)) throw InputError(labels, "header", line, std::string("missing column '") + c + "'");
  }
  std::vector<LabelRow> rows;
  std::map<std::string, int> seen;
  std::vector<std::string> f;
  while (csv.Next(&f)) {
    const std::string where = "line " + std::to_string(csv.line());
    if (f.size() != header.size()) throw InputError(labels, where, csv.text(), "field count differs from the header");
    LabelRow r;
    r.id = f[col["motion_id"]];
    r.cls = f[col["class"]];
    r.participant = f[col["participant"]];
    // Names go into the dataset's JSON manifest, which holds UTF-8 only.
    if (!ValidUtf8(r.id)) throw InputError(labels, where + " motion_id", Hex(r.id), "not valid UTF-8");
    if (!ValidUtf8(r.cls)) throw InputError(labels, where + " class", Hex(r.cls), "not valid UTF-8");
    if (!ValidUtf8(r.participant))
      throw InputError(labels, where + " participant", Hex(r.participant), "not valid UTF-8");
    if (r.id.empty() || r.id.find('/') != std::string::npos || r.id == "." || r.id == "..") {
      throw InputError(labels, where + " motion_id", r.id, "not a file name");
    }
    if (r.participant.empty()) throw InputError(labels, where + " participant", "", "empty participant id");
    if (seen.count(r.id)) {
      throw InputError(labels, where + " motion_id", r.id, "also on line " + std::to_string(seen[r.id]));
    }
    seen[r.id] = csv.line();
    r.onset = Seconds(f[col["onset"]], labels, where + " onset");
    if (col.count("end") && !f[col["end"]].empty()) {
      r.end = Seconds(f[col["end"]], labels, where + " end");
      r.has_end = true;
      if (r.end <= r.onset)
        throw InputError(labels, where + " end", f[col["end"]], "the end must come after the onset");
    }
    rows.push_back(r);
  }
  if (rows.empty()) throw InputError(labels, "rows", "0", "no motions");
  return rows;
}

// Classes: classes.txt, else order of first appearance.
std::vector<std::string> ReadClasses(const fs::path& from, const std::vector<LabelRow>& rows,
                                     const std::string& labels) {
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
  for (const LabelRow& r : rows) {
    if (std::find(classes.begin(), classes.end(), r.cls) != classes.end()) continue;
    if (listed) throw InputError(labels, "class", r.cls, "not in classes.txt");
    classes.push_back(r.cls);
  }
  return classes;
}

// Participant numbers for grouping: the ids themselves when every one is a whole number,
// else 1, 2, ... in order of first appearance (the text is kept as the participant's name).
std::vector<int> ParticipantNumbers(const std::vector<LabelRow>& rows) {
  auto whole = [](const std::string& s, long* v) {
    if (s.empty() || s.size() > 7 || !std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      return false;
    }
    *v = std::stol(s);
    return true;
  };
  std::vector<int> out;
  long v = 0;
  bool numeric = std::all_of(rows.begin(), rows.end(), [&](const LabelRow& r) { return whole(r.participant, &v); });
  std::map<std::string, int> index;
  for (const LabelRow& r : rows) {
    if (numeric) {
      whole(r.participant, &v);
      out.push_back(static_cast<int>(v));
    } else {
      auto it = index.find(r.participant);
      if (it == index.end()) it = index.emplace(r.participant, static_cast<int>(index.size()) + 1).first;
      out.push_back(it->second);
    }
  }
  return out;
}

// A modality's rate from the spacing of its stamps inside the windows, over all motions:
// the mean spacing of the intervals within half to one and a half times the median one
// (robust to dropped frames, unbiased by alternating jitter).
struct RateMeter {
  std::vector<double> intervals;
  void Add(const std::vector<TimeNs>& stamps) {
    for (size_t k = 1; k < stamps.size(); ++k) {
      if (stamps[k] > stamps[k - 1]) intervals.push_back(ToSeconds(stamps[k] - stamps[k - 1]));
    }
  }
  // 0 when no interval was seen.
  double Hz() const {
    if (intervals.empty()) return 0.0;
    std::vector<double> v = intervals;
    auto mid = v.begin() + static_cast<long>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    const double median = *mid;
    double sum = 0;
    size_t n = 0;
    for (double x : v) {
      if (x >= 0.5 * median && x <= 1.5 * median) {
        sum += x;
        ++n;
      }
    }
    return n && sum > 0 ? n / sum : 0.0;
  }
};

// Which modalities the folder holds, and their shapes (from the first motion's files).
struct Layout {
  bool imu = false, landmarks = false, depth = false;
  int imu_channels = 0, points = 0;
};

std::string MotionFile(const fs::path& from, const char* modality, const LabelRow& r) {
  const fs::path p = std::string(modality) == "depth" ? from / "depth" / r.id : from / modality / (r.id + ".csv");
  if (!fs::exists(p)) {
    throw InputError(p.string(), "file", "missing",
                     "motion '" + r.id + "' has no " + modality + " " +
                         (std::string(modality) == "depth" ? "folder" : "file") +
                         " (every motion needs one for each modality folder present)");
  }
  return p.string();
}

Layout FindLayout(const fs::path& from, const LabelRow& first) {
  Layout l;
  l.imu = fs::is_directory(from / "imu");
  l.landmarks = fs::is_directory(from / "landmarks");
  l.depth = fs::is_directory(from / "depth");
  if (!l.imu && !l.landmarks && !l.depth) {
    throw InputError(from.string(), "modalities", "none", "no imu/, landmarks/ or depth/ folder: nothing to import");
  }
  if (l.imu) l.imu_channels = static_cast<int>(ReadTable(MotionFile(from, "imu", first), false).columns.size());
  if (l.landmarks) {
    const std::string path = MotionFile(from, "landmarks", first);
    const Table lm = ReadTable(path, true);
    if (lm.columns.size() % 3) {
      throw InputError(path, "header", std::to_string(lm.columns.size()), "landmark columns come in x, y, z triples");
    }
    l.points = static_cast<int>(lm.columns.size() / 3);
  }
  return l;
}

// A motion's window [onset, onset + window) in stamps.
struct Window {
  TimeNs begin = 0, end = 0;
  bool Holds(TimeNs t) const { return t >= begin && t < end; }
};

void ImportImu(const std::string& path, const Layout& l, const Window& w, RateMeter* rate, MotionEntry* e,
               std::vector<float>* imu) {
  const Table t = ReadTable(path, false);
  if (static_cast<int>(t.columns.size()) != l.imu_channels) {
    throw InputError(path, "header", std::to_string(t.columns.size()),
                     "channel count differs from the first motion's (" + std::to_string(l.imu_channels) + ")");
  }
  std::vector<TimeNs> stamps;
  for (size_t k = 0; k < t.t.size(); ++k) {
    if (!w.Holds(t.t[k])) continue;
    for (double v : t.rows[k]) imu->push_back(static_cast<float>(v));
    imu->push_back(static_cast<float>(ToSeconds(t.t[k] - w.begin)));
    stamps.push_back(t.t[k]);
    ++e->imu.rows;
  }
  rate->Add(stamps);
  e->imu.present = true;
}

// Landmarks: a row without values is a frame without a detection (zeros, counted as
// missing); a point at exactly (0, 0, 0) in a detected frame is one the tracker missed
// (OpenPose's convention): it takes the point's last position in the window, or its next
// one when none came before (counted as filled), and stays zero when the window never has it.
void ImportLandmarks(const std::string& path, const Layout& l, const Window& w, RateMeter* rate, MotionEntry* e,
                     std::vector<float>* face) {
  const Table lm = ReadTable(path, true);
  if (static_cast<int>(lm.columns.size()) != l.points * 3) {
    throw InputError(path, "header", std::to_string(lm.columns.size()),
                     "landmark count differs from the first motion's");
  }
  const size_t width = static_cast<size_t>(l.points) * 3;
  std::vector<TimeNs> stamps;
  std::vector<bool> detected;
  const size_t first = face->size();
  for (size_t k = 0; k < lm.t.size(); ++k) {
    if (!w.Holds(lm.t[k])) continue;
    if (lm.rows[k].empty()) {
      face->insert(face->end(), width, 0.0f);
      ++e->face.missing;
    } else {
      for (double v : lm.rows[k]) face->push_back(static_cast<float>(v));
    }
    detected.push_back(!lm.rows[k].empty());
    face->push_back(static_cast<float>(ToSeconds(lm.t[k] - w.begin)));
    stamps.push_back(lm.t[k]);
    ++e->face.rows;
  }
  const size_t row = width + 1;
  auto at = [&](size_t r, size_t p) { return face->data() + first + r * row + p * 3; };
  auto missed = [](const float* v) { return v[0] == 0.0f && v[1] == 0.0f && v[2] == 0.0f; };
  for (size_t p = 0; p < static_cast<size_t>(l.points); ++p) {
    const float* last = nullptr;
    std::vector<size_t> waiting;  // missed before the point was first seen
    for (size_t r = 0; r < detected.size(); ++r) {
      if (!detected[r]) continue;
      float* v = at(r, p);
      if (!missed(v)) {
        for (size_t q : waiting) std::copy(v, v + 3, at(q, p));
        e->face.filled += static_cast<int>(waiting.size());
        waiting.clear();
        last = v;
      } else if (last) {
        std::copy(last, last + 3, v);
        ++e->face.filled;
      } else {
        waiting.push_back(r);
      }
    }
  }
  rate->Add(stamps);
  e->face.present = true;
}

void ImportDepth(const fs::path& dir, const features::FeatureOptions& fo, int depth_size, const Window& w,
                 RateMeter* rate, MotionEntry* e, std::vector<float>* depth) {
  std::vector<std::pair<TimeNs, fs::path>> frames;
  for (const auto& f : fs::directory_iterator(dir)) {
    if (f.path().extension() != ".png") continue;
    frames.emplace_back(Seconds(f.path().stem().string(), f.path().string(), "file name"), f.path());
  }
  std::sort(frames.begin(), frames.end());
  features::CropBox crop;
  bool have_crop = false;
  std::vector<TimeNs> stamps;
  for (const auto& [ts, p] : frames) {
    if (!w.Holds(ts)) continue;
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
    const size_t at = depth->size();
    depth->resize(at + static_cast<size_t>(depth_size));
    features::DepthFeature(f, crop, w.begin, fo, depth->data() + at);
    stamps.push_back(ts);
    ++e->depth.rows;
  }
  if (rate) rate->Add(stamps);
  e->depth.present = true;
  e->crop[0] = crop.x;
  e->crop[1] = crop.y;
  e->crop[2] = crop.width;
  e->crop[3] = crop.height;
}

// A modality present for the motion must hold at least one row in its window.
void RequireRows(const StreamRef& s, const char* modality, const std::string& id, const std::string& path) {
  if (s.present && s.rows == 0) {
    throw InputError(path, "window", "0 rows",
                     "motion '" + id + "' has no " + modality + " samples between its onset and the window's end");
  }
}

}  // namespace

std::string ImportSummary::BriefReport() const {
  std::ostringstream s;
  s << motions << " motions of " << participants << " participants, " << classes.size() << " classes (";
  for (size_t i = 0; i < classes.size(); ++i) s << (i ? " " : "") << classes[i];
  s << "), ";
  s << (imu_channels ? std::to_string(imu_channels) + " IMU channels at " + std::to_string(std::lround(imu_hz)) + " Hz"
                     : std::string("no IMU"));
  s << ", " << (landmarks ? std::to_string(landmarks) + " landmarks" : std::string("no landmarks"));
  s << ", depth " << (depth ? "yes" : "no");
  if (landmarks || depth) s << ", camera " << std::lround(camera_hz) << " Hz";
  if (filled_points) s << ", " << filled_points << " missed points filled";
  return s.str();
}

namespace {

// A window as a share of the motion needs each motion's end.
void RequireEnds(const std::vector<LabelRow>& rows, const features::FeatureOptions& fo, const std::string& labels) {
  if (fo.window_fraction <= 0) return;
  for (const LabelRow& r : rows) {
    if (!r.has_end) {
      throw InputError(labels, "motion " + r.id + " end", "",
                       "a window as a share of the motion needs each motion's end");
    }
  }
}

DatasetInfo ImportedInfo(const ImportOptions& o, const Layout& layout, const std::vector<std::string>& classes) {
  const features::FeatureOptions& fo = o.features;
  DatasetInfo info;
  info.classes = classes;
  info.imu_channels = layout.imu_channels;
  info.imu_size = layout.imu_channels + 1;
  info.face_size = layout.points * 3 + 1;
  info.depth_width = fo.depth_width;
  info.depth_height = fo.depth_height;
  info.depth_size = fo.DepthFeatureSize();
  if (layout.depth) info.depth_crop = features::DepthCropRule(fo);
  info.window = {fo.window_fraction > 0 ? 0.0 : fo.window_s, fo.window_fraction > 0 ? fo.window_fraction : 0.0};
  info.split_seed = o.split_seed;
  info.created_by = "reachcast import from " + o.from;
  return info;
}

// One entry per labelled motion (id, participant, class), split as the paper splits.
std::vector<MotionEntry> SplitEntries(const std::vector<LabelRow>& rows, const std::vector<int>& participants,
                                      const std::vector<std::string>& classes, uint64_t split_seed) {
  std::vector<MotionEntry> entries;
  for (size_t i = 0; i < rows.size(); ++i) {
    MotionEntry e;
    e.id = rows[i].id;
    e.participant = participants[i];
    e.participant_name = rows[i].participant;
    e.label = static_cast<int>(std::find(classes.begin(), classes.end(), rows[i].cls) - classes.begin());
    entries.push_back(e);
  }
  AssignPaperSplit(&entries, static_cast<int>(classes.size()), split_seed);
  return entries;
}

struct ImportRates {
  RateMeter camera, imu;
};

// One motion's files, cut to its window, into the dataset.
void ImportMotion(const ImportOptions& o, const Layout& layout, const DatasetInfo& info, const LabelRow& r,
                  MotionEntry e, ImportRates* rates, DatasetWriter* writer, ImportSummary* summary) {
  const fs::path from(o.from);
  e.source = o.from;
  e.onset = e.annotated_onset = r.onset;
  e.end = r.end;
  e.duration_s = r.has_end ? ToSeconds(r.end - r.onset) : 0.0;
  e.window_s = features::WindowSeconds(o.features, e.duration_s);
  const Window w{r.onset, r.onset + SecondsToNs(e.window_s)};
  std::vector<float> imu, face, depth;
  if (layout.imu) {
    const std::string path = MotionFile(from, "imu", r);
    ImportImu(path, layout, w, &rates->imu, &e, &imu);
    RequireRows(e.imu, "IMU", r.id, path);
  }
  if (layout.landmarks) {
    const std::string path = MotionFile(from, "landmarks", r);
    ImportLandmarks(path, layout, w, &rates->camera, &e, &face);
    RequireRows(e.face, "landmark", r.id, path);
  }
  if (layout.depth) {
    const std::string path = MotionFile(from, "depth", r);
    ImportDepth(path, o.features, info.depth_size, w, layout.landmarks ? nullptr : &rates->camera, &e, &depth);
    RequireRows(e.depth, "depth", r.id, path);
  }
  summary->filled_points += static_cast<size_t>(e.face.filled);
  writer->Add(e, face, imu, depth);
  ++summary->motions;
}

}  // namespace

ImportSummary ImportDataset(const ImportOptions& o, const std::string& out) {
  SettingProblem err;
  if (!o.features.IsValid(&err)) throw InvalidSetting("import", err);
  const fs::path from(o.from);
  const std::string labels = (from / "labels.csv").string();
  const std::vector<LabelRow> rows = ReadLabels(labels);
  const std::vector<std::string> classes = ReadClasses(from, rows, labels);
  const std::vector<int> participants = ParticipantNumbers(rows);
  RequireEnds(rows, o.features, labels);
  const Layout layout = FindLayout(from, rows[0]);

  ImportSummary summary;
  summary.classes = classes;
  summary.imu_channels = layout.imu_channels;
  summary.landmarks = layout.points;
  summary.depth = layout.depth;
  summary.participants = std::set<int>(participants.begin(), participants.end()).size();
  const DatasetInfo info = ImportedInfo(o, layout, classes);
  const std::vector<MotionEntry> entries = SplitEntries(rows, participants, classes, o.split_seed);
  DatasetWriter writer(out, info);
  ImportRates rates;
  for (size_t i = 0; i < rows.size(); ++i)
    ImportMotion(o, layout, info, rows[i], entries[i], &rates, &writer, &summary);
  // Rates measured from the stamps (the median spacing), not assumed: they turn seconds
  // into rows wherever a later stage observes part of a window.
  summary.camera_hz = rates.camera.Hz() > 0 ? rates.camera.Hz() : o.features.camera_hz;
  summary.imu_hz = rates.imu.Hz() > 0 ? rates.imu.Hz() : o.features.imu_hz;
  writer.SetRates(summary.camera_hz, summary.imu_hz);
  writer.Finish();
  return summary;
}

}  // namespace reachcast::dataset
