// The dataset cache (dataset.h): the flat float32 files and their manifests written once,
// loaded and checked, and the enums a manifest spells as text (modality, split, onset source, window).
#include "reachcast/dataset/dataset.h"

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "reachcast/core/enum_names.h"
#include "reachcast/core/error.h"
#include "reachcast/core/samples.h"
#include "reachcast/core/json_text.h"
#include "reachcast/core/rng.h"
#include "reachcast/io/files.h"

namespace fs = std::filesystem;

namespace reachcast::dataset {
namespace {

struct Moments {
  std::vector<double> sum, sq;
  std::vector<uint64_t> n;
  explicit Moments(size_t k = 0) : sum(k, 0.0), sq(k, 0.0), n(k, 0) {}
  void Add(size_t k, double v) {
    sum[k] += v;
    sq[k] += v * v;
    ++n[k];
  }
  double Mean(size_t k) const { return n[k] ? sum[k] / n[k] : 0.0; }
  double Sd(size_t k) const {
    if (n[k] < 2) return 1.0;
    const double m = Mean(k);
    const double v = std::max(0.0, sq[k] / n[k] - m * m);
    return v > 0 ? std::sqrt(v) : 1.0;
  }
};

nlohmann::ordered_json StreamJson(const StreamRef& s) {
  nlohmann::ordered_json j = {
      {"present", s.present}, {"offset", s.offset}, {"rows", s.rows}, {"missing", s.missing}, {"gaps", s.gaps}};
  if (s.filled) j["filled"] = s.filled;
  return j;
}

StreamRef StreamFromJson(const nlohmann::json& j, const std::string& file, const std::string& field) {
  StreamRef s;
  try {
    s.present = j.at("present").get<bool>();
    s.offset = j.at("offset").get<uint64_t>();
    s.rows = j.at("rows").get<int>();
    s.missing = j.value("missing", 0);
    s.gaps = j.value("gaps", 0);
    s.filled = j.value("filled", 0);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file, field, j.dump(), std::string("malformed stream reference: ") + e.what());
  }
  return s;
}

}  // namespace

struct DatasetWriter::Impl {
  std::string dir;                       // the dataset's folder, once finished
  std::unique_ptr<AtomicDirectory> out;  // built under DIR.partial until then
  DatasetInfo info;
  std::ofstream files[3];
  uint64_t offsets[3] = {0, 0, 0};
  Moments imu, face, depth;
  int train_motions = 0;
};

DatasetWriter::DatasetWriter(const std::string& dir, DatasetInfo info) : impl_(std::make_unique<Impl>()) {
  // An earlier dataset of the same name is replaced whole, and only once this one is finished.
  impl_->out = std::make_unique<AtomicDirectory>(
      dir, [](const std::string& p) { return fs::exists(fs::path(p) / "dataset.json"); });
  impl_->dir = dir;
  impl_->info = std::move(info);
  impl_->info.dir = dir;
  impl_->info.motions.clear();
  for (int k = 0; k < 3; ++k) {
    const std::string path = *impl_->out / (std::string(ModalityName(kModalities[k])) + ".f32");
    errno = 0;
    impl_->files[k].open(path, std::ios::binary | std::ios::trunc);
    if (!impl_->files[k]) {
      throw InputError(path, "create", errno ? std::strerror(errno) : "failed", "cannot create the dataset file");
    }
  }
  impl_->imu = Moments(static_cast<size_t>(impl_->info.imu_channels));
  impl_->face = Moments(3);
  impl_->depth = Moments(1);
}

DatasetWriter::~DatasetWriter() = default;

void DatasetWriter::Add(MotionEntry m, const std::vector<float>& face, const std::vector<float>& imu,
                        const std::vector<float>& depth) {
  Impl& d = *impl_;
  const std::vector<float>* rows[3] = {&face, &imu, &depth};
  StreamRef* refs[3] = {&m.face, &m.imu, &m.depth};
  const int sizes[3] = {d.info.face_size, d.info.imu_size, d.info.depth_size};
  for (int k = 0; k < 3; ++k) {
    if (!refs[k]->present) continue;
    RC_CHECK(rows[k]->size() == static_cast<size_t>(refs[k]->rows) * sizes[k], "rows do not match the stream ref");
    refs[k]->offset = d.offsets[k];
    errno = 0;
    d.files[k].write(reinterpret_cast<const char*>(rows[k]->data()), static_cast<std::streamsize>(rows[k]->size() * 4));
    if (!d.files[k]) {
      throw InputError(*d.out / (std::string(ModalityName(kModalities[k])) + ".f32"), "write",
                       errno ? std::strerror(errno) : "failed",
                       "cannot write the dataset (disk full?); nothing was left behind");
    }
    d.offsets[k] += rows[k]->size();
  }
  if (m.split == Split::kTrain) {
    ++d.train_motions;
    const int c = d.info.imu_channels;
    for (int r = 0; m.imu.present && r < m.imu.rows; ++r) {
      const float* row = imu.data() + static_cast<size_t>(r) * d.info.imu_size;
      if (std::all_of(row, row + c, [](float v) { return v == 0.0f; })) continue;  // a gap row
      for (int k = 0; k < c; ++k) d.imu.Add(static_cast<size_t>(k), row[k]);
    }
    for (int r = 0; m.face.present && r < m.face.rows; ++r) {
      const float* row = face.data() + static_cast<size_t>(r) * d.info.face_size;
      const int coords = d.info.face_size - 1;
      if (std::all_of(row, row + coords, [](float v) { return v == 0.0f; })) continue;  // no face
      for (int k = 0; k < coords; ++k) d.face.Add(static_cast<size_t>(k % 3), row[k]);
    }
    for (int r = 0; m.depth.present && r < m.depth.rows; ++r) {
      const float* row = depth.data() + static_cast<size_t>(r) * d.info.depth_size;
      for (int k = 0; k < d.info.depth_size - 1; ++k) {
        if (row[k] > 0.0f) d.depth.Add(0, row[k]);
      }
    }
  }
  d.info.motions.push_back(std::move(m));
}

void DatasetWriter::SetRates(double camera_hz, double imu_hz) {
  RC_CHECK(camera_hz > 0 && imu_hz > 0, "stream rates must be positive");
  impl_->info.camera_hz = camera_hz;
  impl_->info.imu_hz = imu_hz;
}

DatasetInfo DatasetWriter::Finish() {
  Impl& d = *impl_;
  for (int k = 0; k < 3; ++k) {
    errno = 0;
    d.files[k].close();
    if (!d.files[k]) {
      throw InputError(*d.out / (std::string(ModalityName(kModalities[k])) + ".f32"), "close",
                       errno ? std::strerror(errno) : "failed",
                       "cannot write the dataset (disk full?); nothing was left behind");
    }
  }
  Normalization& n = d.info.normalization;
  n = Normalization{};
  for (int k = 0; k < d.info.imu_channels; ++k) {
    n.imu_mean.push_back(d.imu.Mean(static_cast<size_t>(k)));
    n.imu_sd.push_back(d.imu.Sd(static_cast<size_t>(k)));
  }
  for (size_t k = 0; k < 3; ++k) {
    n.face_mean.push_back(d.face.Mean(k));
    n.face_sd.push_back(d.face.Sd(k));
  }
  n.depth_mean = d.depth.Mean(0);
  n.depth_sd = d.depth.Sd(0);
  n.motions = d.train_motions;

  nlohmann::ordered_json norm = {{"computed_on", "train split only"},
                                 {"motions", n.motions},
                                 {"imu_mean", n.imu_mean},
                                 {"imu_sd", n.imu_sd},
                                 {"face_mean_xyz", n.face_mean},
                                 {"face_sd_xyz", n.face_sd},
                                 {"depth_mean_m", n.depth_mean},
                                 {"depth_sd_m", n.depth_sd}};
  WriteFileAtomic(*d.out / "normalization.json", JsonText(norm, d.dir + "/normalization.json", 2) + "\n");

  nlohmann::ordered_json j;
  j["format"] = "reachcast-dataset";
  j["format_version"] = 1;
  j["created_by"] = d.info.created_by;
  if (!d.info.study.empty()) j["study"] = d.info.study;
  j["classes"] = d.info.classes;
  j["window"] = d.info.window.Text();
  j["split_seed"] = d.info.split_seed;
  j["feature_sizes"] = {{"face", d.info.face_size}, {"imu", d.info.imu_size}, {"depth", d.info.depth_size}};
  j["imu_channels"] = d.info.imu_channels;
  j["imu_groups"] = d.info.imu_groups;
  j["rates_hz"] = {{"camera", d.info.camera_hz}, {"imu", d.info.imu_hz}};
  j["depth_image"] = {
      {"width", d.info.depth_width}, {"height", d.info.depth_height}, {"units", "metres, 0 = no reading"}};
  if (!d.info.depth_crop.empty()) j["depth_image"]["crop"] = d.info.depth_crop;
  j["files"] = {
      {"face", "face.f32"}, {"imu", "imu.f32"}, {"depth", "depth.f32"}, {"normalization", "normalization.json"}};
  j["row_layout"] =
      "float32 little-endian; each row is the feature vector of one sample, its last value the elapsed "
      "time since onset in seconds";
  j["motions"] = nlohmann::json::array();
  for (const MotionEntry& m : d.info.motions) {
    nlohmann::ordered_json motion = {{"id", m.id},
                                     {"participant", m.participant},
                                     {"set", m.set},
                                     {"trial", m.trial},
                                     {"label", m.label},
                                     {"class", d.info.classes.at(static_cast<size_t>(m.label))},
                                     {"source", m.source},
                                     {"split", std::string(SplitName(m.split))},
                                     {"cue", FormatSecondsExact(m.cue)},
                                     {"onset", FormatSecondsExact(m.onset)},
                                     {"onset_source", std::string(OnsetSourceName(m.onset_source))},
                                     {"annotated_onset", FormatSecondsExact(m.annotated_onset)},
                                     {"end", FormatSecondsExact(m.end)},
                                     {"duration_s", m.duration_s},
                                     {"window_s", m.window_s},
                                     {"window_begin", FormatSecondsExact(m.onset)},
                                     {"window_end", FormatSecondsExact(m.onset + SecondsToNs(m.window_s))},
                                     {"face", StreamJson(m.face)},
                                     {"imu", StreamJson(m.imu)},
                                     {"depth", StreamJson(m.depth)},
                                     {"depth_crop", {m.crop[0], m.crop[1], m.crop[2], m.crop[3]}}};
    // An imported participant named by text ("P7") keeps the name beside its number.
    if (m.ParticipantName() != std::to_string(m.participant)) motion["participant_name"] = m.participant_name;
    j["motions"].push_back(std::move(motion));
  }
  WriteFileAtomic(*d.out / "dataset.json", JsonText(j, d.dir + "/dataset.json", 1) + "\n");
  d.out->Commit();
  return d.info;
}

DatasetInfo LoadDatasetInfo(const std::string& dir) {
  const std::string path = (fs::path(dir) / "dataset.json").string();
  const nlohmann::json j =
      ReadJsonFile(path, "no dataset manifest here (run `reachcast extract` or `reachcast import`)");
  DatasetInfo info;
  info.dir = dir;
  try {
    if (j.at("format").get<std::string>() != "reachcast-dataset")
      throw InputError(path, "format", j["format"].dump(), "not a reachcast dataset");
    info.classes = j.at("classes").get<std::vector<std::string>>();
    info.face_size = j.at("feature_sizes").at("face").get<int>();
    info.imu_size = j.at("feature_sizes").at("imu").get<int>();
    info.depth_size = j.at("feature_sizes").at("depth").get<int>();
    info.imu_channels = j.at("imu_channels").get<int>();
    info.imu_groups = j.value("imu_groups", std::string("accel,gyro,mag,pressure"));
    if (!reachcast::ImuGroupsFromString(info.imu_groups)) {
      throw InputError(path, "imu_groups", info.imu_groups,
                       "expected IMU channel groups, e.g. accel,gyro,mag,pressure");
    }
    info.depth_width = j.at("depth_image").at("width").get<int>();
    info.depth_height = j.at("depth_image").at("height").get<int>();
    info.depth_crop = j.at("depth_image").value("crop", "");
    info.window = DatasetWindow::Parse(j.value("window", ""), path, "window");
    if (j.contains("rates_hz")) {
      info.camera_hz = j["rates_hz"].at("camera").get<double>();
      info.imu_hz = j["rates_hz"].at("imu").get<double>();
      if (!(info.camera_hz > 0) || !(info.imu_hz > 0)) {
        throw InputError(path, "rates_hz", j["rates_hz"].dump(), "rates must be positive");
      }
    }
    info.split_seed = j.value("split_seed", 0ULL);
    info.created_by = j.value("created_by", "");
    info.study = j.value("study", "");
    for (const auto& m : j.at("motions")) {
      MotionEntry e;
      e.id = m.at("id").get<std::string>();
      e.participant = m.at("participant").get<int>();
      e.participant_name = m.value("participant_name", "");
      e.set = m.value("set", 0);
      e.trial = m.value("trial", 0);
      e.label = m.at("label").get<int>();
      if (e.label < 0 || e.label >= static_cast<int>(info.classes.size())) {
        throw InputError(path, "motions[" + e.id + "].label", std::to_string(e.label), "outside the class list");
      }
      e.source = m.value("source", "");
      e.split = ParseSplit(m.value("split", "train"), path, "motions[" + e.id + "].split");
      auto t = [&](const char* key) {
        TimeNs v = 0;
        if (m.contains(key) && !ParseSecondsExact(m[key].get<std::string>(), &v)) {
          throw InputError(path, std::string("motions[") + e.id + "]." + key, m[key].dump(), "not seconds");
        }
        return v;
      };
      e.cue = t("cue");
      e.onset = t("onset");
      e.annotated_onset = t("annotated_onset");
      e.end = t("end");
      e.onset_source =
          ParseOnsetSource(m.value("onset_source", "annotated"), path, "motions[" + e.id + "].onset_source");
      e.duration_s = m.value("duration_s", 0.0);
      e.window_s = m.value("window_s", 0.0);
      e.face = StreamFromJson(m.at("face"), path, "motions[" + e.id + "].face");
      e.imu = StreamFromJson(m.at("imu"), path, "motions[" + e.id + "].imu");
      e.depth = StreamFromJson(m.at("depth"), path, "motions[" + e.id + "].depth");
      if (m.contains("depth_crop")) {
        for (int k = 0; k < 4; ++k) e.crop[k] = m["depth_crop"][k].get<int>();
      }
      info.motions.push_back(e);
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "json", e.what(), "malformed dataset manifest");
  }
  const std::string npath = (fs::path(dir) / "normalization.json").string();
  std::ifstream nin(npath);
  if (!nin) throw InputError(npath, "file", "missing", "the dataset's normalisation statistics are missing");
  try {
    nlohmann::json n;
    nin >> n;
    Normalization& z = info.normalization;
    z.imu_mean = n.at("imu_mean").get<std::vector<double>>();
    z.imu_sd = n.at("imu_sd").get<std::vector<double>>();
    z.face_mean = n.at("face_mean_xyz").get<std::vector<double>>();
    z.face_sd = n.at("face_sd_xyz").get<std::vector<double>>();
    z.depth_mean = n.at("depth_mean_m").get<double>();
    z.depth_sd = n.at("depth_sd_m").get<double>();
    z.motions = n.at("motions").get<int>();
    if (static_cast<int>(z.imu_mean.size()) != info.imu_channels || z.imu_sd.size() != z.imu_mean.size()) {
      throw InputError(npath, "imu_mean", std::to_string(z.imu_mean.size()),
                       "one per IMU channel (" + std::to_string(info.imu_channels) + ")");
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(npath, "json", e.what(), "malformed normalisation statistics");
  }
  return info;
}

RowReader::RowReader(const DatasetInfo& info, Modality modality)
    : modality_(modality),
      size_(info.RowSize(modality)),
      path_((fs::path(info.dir) / (std::string(ModalityName(modality)) + ".f32")).string()),
      in_(path_, std::ios::binary) {
  if (!in_) throw InputError(path_, "file", "missing", "a dataset file is missing");
}

void RowReader::Read(const MotionEntry& m, int rows, float* dst) {
  const StreamRef& s = m.Stream(modality_);
  RC_CHECK(s.present && rows >= 0 && rows <= s.rows,
           "motion " + m.id + ": " + std::to_string(rows) + " rows asked of " + std::to_string(s.rows));
  in_.clear();
  in_.seekg(static_cast<std::streamoff>(s.offset * 4));
  in_.read(reinterpret_cast<char*>(dst), static_cast<std::streamsize>(static_cast<size_t>(rows) * size_ * 4));
  if (!in_) throw InputError(path_, "motion " + m.id, std::to_string(s.offset), "file ends before this motion's rows");
}

std::vector<float> ReadRows(const DatasetInfo& info, const MotionEntry& m, Modality modality) {
  const StreamRef& s = m.Stream(modality);
  std::vector<float> out;
  if (!s.present) return out;
  RowReader reader(info, modality);
  out.resize(static_cast<size_t>(s.rows) * reader.row_size());
  reader.Read(m, s.rows, out.data());
  return out;
}

std::string_view ModalityName(Modality m) { return NameOf(kModalityNames, m); }
Modality ParseModality(const std::string& name, const std::string& file, const std::string& field) {
  return ParseName(kModalityNames, name, file, field);
}
std::string_view SplitName(Split s) { return NameOf(kSplitNames, s); }
Split ParseSplit(const std::string& name, const std::string& file, const std::string& field) {
  return ParseName(kSplitNames, name, file, field);
}
std::string_view OnsetSourceName(OnsetSource s) { return NameOf(kOnsetSourceNames, s); }
OnsetSource ParseOnsetSource(const std::string& name, const std::string& file, const std::string& field) {
  return ParseName(kOnsetSourceNames, name, file, field);
}

std::string DatasetWindow::Text() const {
  if (fraction > 0) return std::to_string(static_cast<int>(std::lround(fraction * 100))) + " % of the motion";
  if (seconds > 0) return std::to_string(seconds) + " s";
  return "";
}

DatasetWindow DatasetWindow::Parse(const std::string& text, const std::string& file, const std::string& field) {
  DatasetWindow w;
  if (text.empty()) return w;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  const std::string rest = end ? std::string(end) : std::string();
  if (v > 0 && std::isfinite(v) && rest == " % of the motion" && v <= 100) {
    w.fraction = v / 100.0;
  } else if (v > 0 && std::isfinite(v) && rest == " s") {
    w.seconds = v;
  } else {
    throw InputError(file, field, text,
                     "expected seconds (\"0.5 s\") or a share of the motion (\"40 % of the motion\")");
  }
  return w;
}

void AssignPaperSplit(std::vector<MotionEntry>* motions, int num_classes, uint64_t seed) {
  const size_t n = motions->size();
  const double fraction = 197.0 / 1538.0;
  // Per class, shuffle its motions and send the first round(size * fraction) to test.
  Rng rng(StreamSeed(seed, Stream::kSplit));
  std::vector<std::vector<size_t>> by_class(static_cast<size_t>(std::max(1, num_classes)));
  for (size_t i = 0; i < n; ++i) by_class.at(static_cast<size_t>((*motions)[i].label)).push_back(i);
  for (auto& idx : by_class) {
    for (size_t i = idx.size(); i > 1; --i) std::swap(idx[i - 1], idx[rng.Below(i)]);
    const size_t test = static_cast<size_t>(std::lround(idx.size() * fraction));
    for (size_t i = 0; i < idx.size(); ++i) (*motions)[idx[i]].split = i < test ? Split::kTest : Split::kTrain;
  }
}

}  // namespace reachcast::dataset
