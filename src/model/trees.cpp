// Gradient-boosted trees (trees.h): the window's features and XGBoost's booster behind one
// class, so that the baseline, the trainer's candidates, the artefact and the streaming
// predictor compute the same columns and predict the same way.
#include "reachcast/model/trees.h"

#include <xgboost/c_api.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "reachcast/core/error.h"

namespace reachcast::model {

namespace {

constexpr int kMaxRows = 64, kMaxPoints = 32, kBlocksW = 16, kBlocksH = 12;
const float kMissing = std::numeric_limits<float>::quiet_NaN();

// Evenly spaced picks of k out of n (all of them when n <= k).
std::vector<int64_t> Spread(int64_t n, int64_t k) {
  std::vector<int64_t> v;
  if (n <= k) {
    for (int64_t i = 0; i < n; ++i) v.push_back(i);
    return v;
  }
  for (int64_t i = 0; i < k; ++i) v.push_back(i * (n - 1) / (k - 1));
  return v;
}

// Columns appended per window: one builder per modality.
struct Columns {
  std::vector<std::vector<float>>* rows;
  std::vector<std::string>* names;
  bool first;  // the first window names the columns
  size_t window;
  void Add(const std::string& name, float v) {
    (*rows)[window].push_back(v);
    if (first) names->push_back(name);
  }
};

// mean, SD, minimum, maximum, last minus first of one channel over a window's own rows.
void Summaries(const std::string& name, const std::vector<float>& x, Columns* c) {
  double sum = 0, sq = 0;
  float lo = x.empty() ? kMissing : x[0], hi = lo;
  for (float v : x) {
    sum += v;
    sq += static_cast<double>(v) * v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  const double n = static_cast<double>(x.size());
  const double mean = n > 0 ? sum / n : 0.0;
  c->Add(name + ".mean", n > 0 ? static_cast<float>(mean) : kMissing);
  c->Add(name + ".sd", n > 1 ? static_cast<float>(std::sqrt(std::max(0.0, sq / n - mean * mean))) : kMissing);
  c->Add(name + ".min", lo);
  c->Add(name + ".max", hi);
  c->Add(name + ".last_minus_first", n > 0 ? x.back() - x.front() : kMissing);
}

// A modality's rows as the trees were fitted: cut or padded to `rows`, with each window's
// length (at most `rows`).
struct Laid {
  torch::Tensor data;
  std::vector<int64_t> lengths;
};
Laid Lay(const torch::Tensor& data, const torch::Tensor& lengths, int64_t rows) {
  const int64_t n = data.size(0), t = data.size(1);
  Laid l;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t len = lengths.defined() ? lengths[i].item<int64_t>() : t;
    l.lengths.push_back(std::min(len, rows));
  }
  if (t >= rows) {
    l.data = data.narrow(1, 0, rows).contiguous();
  } else {
    l.data = torch::constant_pad_nd(data, {0, 0, 0, rows - t}).contiguous();
  }
  return l;
}

// A sequence modality whose row is `channels` values (picked as `pick` lists) plus elapsed.
void SequenceColumns(const std::string& modality, const Laid& x,
                     const std::vector<std::pair<std::string, std::vector<int64_t>>>& channels, Columns* c) {
  const int64_t n = x.data.size(0), t = x.data.size(1), w = x.data.size(2);
  const float* p = x.data.data_ptr<float>();
  const std::vector<int64_t> steps = Spread(t, kMaxRows);
  for (int64_t i = 0; i < n; ++i) {
    c->window = static_cast<size_t>(i);
    c->first = i == 0;
    const int64_t len = x.lengths[static_cast<size_t>(i)];
    std::vector<std::vector<float>> series(channels.size());
    for (int64_t r = 0; r < len; ++r) {
      const float* row = p + (i * t + r) * w;
      for (size_t k = 0; k < channels.size(); ++k) {
        double v = 0;
        for (int64_t col : channels[k].second) v += row[col];
        series[k].push_back(static_cast<float>(v / static_cast<double>(channels[k].second.size())));
      }
    }
    for (int64_t r : steps) {
      for (size_t k = 0; k < channels.size(); ++k) {
        c->Add(modality + ".row" + std::to_string(r) + "." + channels[k].first,
               r < len ? series[k][static_cast<size_t>(r)] : kMissing);
      }
    }
    for (size_t k = 0; k < channels.size(); ++k) Summaries(modality + "." + channels[k].first, series[k], c);
  }
}

void DepthColumns(const Laid& x, const TreeFeatureSpec& spec, Columns* c) {
  const int64_t n = x.data.size(0), t = x.data.size(1), hw = static_cast<int64_t>(spec.depth_width) * spec.depth_height;
  // Area averages of each frame over the blocks (invalid zeros average in, as the features do).
  const auto images = x.data.narrow(2, 0, hw).reshape({n * t, 1, spec.depth_height, spec.depth_width});
  const auto blocks =
      torch::adaptive_avg_pool2d(images, {kBlocksH, kBlocksW}).reshape({n, t, kBlocksH * kBlocksW}).contiguous();
  const float* b = blocks.data_ptr<float>();
  const std::vector<int64_t> steps = Spread(t, kMaxRows);
  const int64_t k = kBlocksH * kBlocksW;
  for (int64_t i = 0; i < n; ++i) {
    c->window = static_cast<size_t>(i);
    c->first = i == 0;
    const int64_t len = std::max<int64_t>(1, x.lengths[static_cast<size_t>(i)]);
    for (int64_t r : steps) {
      for (int64_t q = 0; q < k; ++q) {
        c->Add("depth.row" + std::to_string(r) + ".block" + std::to_string(q),
               r < len ? b[(i * t + r) * k + q] : kMissing);
      }
    }
    for (int64_t q = 0; q < k; ++q) {
      c->Add("depth.last_minus_first.block" + std::to_string(q), b[(i * t + len - 1) * k + q] - b[(i * t) * k + q]);
    }
  }
}

void Check(int rc, const std::string& what) {
  if (rc != 0) throw std::runtime_error("XGBoost " + what + ": " + XGBGetLastError());
}

// A DMatrix owned for its scope.
struct Matrix {
  DMatrixHandle h = nullptr;
  explicit Matrix(const FeatureMatrix& f) {
    Check(XGDMatrixCreateFromMat(f.values.data(), f.rows, f.cols, kMissing, &h), "DMatrix");
  }
  ~Matrix() { XGDMatrixFree(h); }
  Matrix(const Matrix&) = delete;
  Matrix& operator=(const Matrix&) = delete;
};

}  // namespace

TreeFeatureSpec TreeFeatureSpec::For(const ModelConfig& c, const Batch& b) {
  TreeFeatureSpec s;
  s.face = c.face;
  s.imu = c.imu;
  s.depth = c.depth;
  s.face_per_frame = c.face && c.face_per_frame;
  s.face_rows = c.face && b.face.defined() ? static_cast<int>(b.face.size(1)) : 0;
  s.imu_rows = c.imu && b.imu.defined() ? static_cast<int>(b.imu.size(1)) : 0;
  s.depth_rows = c.depth && b.depth.defined() ? static_cast<int>(b.depth.size(1)) : 0;
  s.face_in = c.face_in;
  s.imu_in = c.imu_in;
  s.depth_width = c.depth_width;
  s.depth_height = c.depth_height;
  return s;
}

nlohmann::ordered_json TreeFeatureSpec::ToJson() const {
  return {{"face", face},
          {"imu", imu},
          {"depth", depth},
          {"face_per_frame", face_per_frame},
          {"face_rows", face_rows},
          {"imu_rows", imu_rows},
          {"depth_rows", depth_rows},
          {"face_in", face_in},
          {"imu_in", imu_in},
          {"depth_width", depth_width},
          {"depth_height", depth_height}};
}

TreeFeatureSpec TreeFeatureSpec::FromJson(const nlohmann::json& j, const std::string& file) {
  TreeFeatureSpec s;
  try {
    s.face = j.at("face").get<bool>();
    s.imu = j.at("imu").get<bool>();
    s.depth = j.at("depth").get<bool>();
    s.face_per_frame = j.at("face_per_frame").get<bool>();
    s.face_rows = j.at("face_rows").get<int>();
    s.imu_rows = j.at("imu_rows").get<int>();
    s.depth_rows = j.at("depth_rows").get<int>();
    s.face_in = j.at("face_in").get<int>();
    s.imu_in = j.at("imu_in").get<int>();
    s.depth_width = j.at("depth_width").get<int>();
    s.depth_height = j.at("depth_height").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file, "trees.features", e.what(), "not the trees' feature description");
  }
  const std::pair<const char*, int> rows[] = {{"face_rows", s.face ? s.face_rows : 1},
                                              {"imu_rows", s.imu ? s.imu_rows : 1},
                                              {"depth_rows", s.depth ? s.depth_rows : 1}};
  for (const auto& [name, v] : rows) {
    if (v < 1 || v > 100000)
      throw InputError(file, std::string("trees.features.") + name, std::to_string(v), "must be 1..100000");
  }
  if (!s.face && !s.imu && !s.depth) throw InputError(file, "trees.features", "", "no modality");
  return s;
}

FeatureMatrix FeatureMatrix::Rows(const std::vector<size_t>& idx) const {
  FeatureMatrix m;
  m.rows = idx.size();
  m.cols = cols;
  m.names = names;
  m.values.reserve(idx.size() * cols);
  for (size_t i : idx) {
    RC_CHECK(i < rows, "feature row out of range");
    m.values.insert(m.values.end(), values.begin() + static_cast<long>(i * cols),
                    values.begin() + static_cast<long>((i + 1) * cols));
  }
  return m;
}

FeatureMatrix TreeFeatures(const Batch& b, const TreeFeatureSpec& spec) {
  const torch::Tensor& any = spec.face ? b.face : spec.imu ? b.imu : b.depth;
  RC_CHECK(any.defined(), "the trees' features need the window's rows");
  const size_t n = static_cast<size_t>(any.size(0));
  std::vector<std::vector<float>> rows(n);
  FeatureMatrix m;
  Columns c{&rows, &m.names, true, 0};
  if (spec.face) {
    RC_CHECK(b.face.defined() && b.face.size(2) == spec.face_in, "face rows of the trees' width");
    const int64_t coords = b.face.size(2) - 1, points = coords / 3;
    std::vector<std::pair<std::string, std::vector<int64_t>>> ch;
    for (int64_t p : Spread(points, kMaxPoints)) {
      for (int64_t a = 0; a < 3; ++a) ch.push_back({"p" + std::to_string(p) + "xyz" [a], { 3 * p + a }});
    }
    for (int64_t a = 0; a < 3; ++a) {
      std::vector<int64_t> all;
      for (int64_t p = 0; p < points; ++p) all.push_back(3 * p + a);
      ch.push_back({std::string("mean_") + "xyz"[a], all});
    }
    ch.push_back({"elapsed", {coords}});
    const torch::Tensor face = spec.face_per_frame ? FaceRowsInOwnFrame(b.face) : b.face;
    SequenceColumns("face", Lay(face.to(torch::kFloat), b.face_lengths, spec.face_rows), ch, &c);
  }
  if (spec.imu) {
    RC_CHECK(b.imu.defined() && b.imu.size(2) == spec.imu_in, "IMU rows of the trees' width");
    const int64_t channels = b.imu.size(2) - 1;
    std::vector<std::pair<std::string, std::vector<int64_t>>> ch;
    for (int64_t k = 0; k < channels; ++k) ch.push_back({"ch" + std::to_string(k), {k}});
    ch.push_back({"elapsed", {channels}});
    SequenceColumns("imu", Lay(b.imu.to(torch::kFloat), b.imu_lengths, spec.imu_rows), ch, &c);
  }
  if (spec.depth) {
    RC_CHECK(b.depth.defined() && b.depth.size(2) == int64_t{spec.depth_width} * spec.depth_height + 1,
             "depth rows of the trees' size");
    DepthColumns(Lay(b.depth.to(torch::kFloat), b.depth_lengths, spec.depth_rows), spec, &c);
  }
  m.rows = n;
  m.cols = m.names.size();
  m.values.reserve(n * m.cols);
  for (const auto& r : rows) {
    RC_CHECK(r.size() == m.cols, "tree features: every window must have the same columns");
    m.values.insert(m.values.end(), r.begin(), r.end());
  }
  return m;
}

bool TreeParams::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (threads < 1) return fail("threads", threads, "at least 1");
  if (rounds < 1 || rounds > 10000) return fail("rounds", rounds, "1..10000");
  if (max_depth < 1 || max_depth > 16) return fail("max_depth", max_depth, "1..16");
  if (!(eta > 0 && eta <= 1)) return fail("eta", eta, "must be in (0, 1]");
  if (!(subsample > 0 && subsample <= 1)) return fail("subsample", subsample, "must be in (0, 1]");
  if (!(colsample > 0 && colsample <= 1)) return fail("colsample", colsample, "must be in (0, 1]");
  return true;
}

nlohmann::ordered_json TreeParams::ToJson() const {
  return {{"rounds", rounds},
          {"max_depth", max_depth},
          {"eta", eta},
          {"subsample", subsample},
          {"colsample_bytree", colsample},
          {"seed", seed},
          {"class_weights", "inverse frequency, mean 1"}};
}

TreeModel::TreeModel() = default;
TreeModel::~TreeModel() {
  if (booster_) XGBoosterFree(booster_);
}
TreeModel::TreeModel(TreeModel&& o) noexcept : booster_(o.booster_), spec_(o.spec_), classes_(o.classes_) {
  o.booster_ = nullptr;
}
TreeModel& TreeModel::operator=(TreeModel&& o) noexcept {
  if (this != &o) {
    if (booster_) XGBoosterFree(booster_);
    booster_ = o.booster_;
    spec_ = o.spec_;
    classes_ = o.classes_;
    o.booster_ = nullptr;
  }
  return *this;
}

TreeModel TreeModel::Fit(const FeatureMatrix& x, const std::vector<int>& labels, int classes, const TreeParams& p,
                         const TreeFeatureSpec& spec, const std::function<void(int, int)>& round_done) {
  RC_CHECK(labels.size() == x.rows && x.rows > 0, "one label per feature row");
  // Class weights: inverse frequency, mean 1 (as the networks' loss weights).
  std::vector<double> count(static_cast<size_t>(classes), 0.0);
  for (int l : labels) count[static_cast<size_t>(l)] += 1;
  double inv_sum = 0;
  for (double& c : count) inv_sum += 1.0 / std::max(1.0, c);
  std::vector<float> weights, y;
  for (int l : labels) {
    weights.push_back(static_cast<float>(classes / inv_sum / std::max(1.0, count[static_cast<size_t>(l)])));
    y.push_back(static_cast<float>(l));
  }
  Matrix train(x);
  Check(XGDMatrixSetFloatInfo(train.h, "label", y.data(), y.size()), "labels");
  Check(XGDMatrixSetFloatInfo(train.h, "weight", weights.data(), weights.size()), "weights");
  TreeModel m;
  m.spec_ = spec;
  m.classes_ = classes;
  Check(XGBoosterCreate(&train.h, 1, &m.booster_), "booster");
  auto set = [&](const char* k, const std::string& v) { Check(XGBoosterSetParam(m.booster_, k, v.c_str()), k); };
  set("objective", "multi:softprob");
  set("num_class", std::to_string(classes));
  set("tree_method", "hist");
  set("max_depth", std::to_string(p.max_depth));
  set("eta", std::to_string(p.eta));
  set("subsample", std::to_string(p.subsample));
  set("colsample_bytree", std::to_string(p.colsample));
  set("seed", std::to_string(p.seed));
  set("nthread", std::to_string(p.threads));
  set("verbosity", "0");
  for (int i = 0; i < p.rounds; ++i) {
    Check(XGBoosterUpdateOneIter(m.booster_, i, train.h), "training");
    if (round_done) round_done(i + 1, p.rounds);
  }
  return m;
}

TreeModel TreeModel::FromBytes(const std::string& bytes, const TreeFeatureSpec& spec, int classes,
                               const std::string& file) {
  TreeModel m;
  m.spec_ = spec;
  m.classes_ = classes;
  Check(XGBoosterCreate(nullptr, 0, &m.booster_), "booster");
  if (XGBoosterLoadModelFromBuffer(m.booster_, bytes.data(), bytes.size()) != 0) {
    throw InputError(file, "trees", std::to_string(bytes.size()) + " bytes",
                     std::string("not an XGBoost model: ") + XGBGetLastError());
  }
  // The booster's own number of classes, against the artefact's.
  const char* text = nullptr;
  bst_ulong len = 0;
  Check(XGBoosterSaveJsonConfig(m.booster_, &len, &text), "configuration");
  try {
    const auto cfg = nlohmann::json::parse(std::string(text, len));
    const int k = std::stoi(cfg.at("learner").at("learner_model_param").at("num_class").get<std::string>());
    if (k != classes) {
      throw InputError(file, "trees.num_class", std::to_string(k),
                       "the artefact has " + std::to_string(classes) + " classes");
    }
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file, "trees", e.what(), "an XGBoost model without its number of classes");
  }
  Check(XGBoosterSetParam(m.booster_, "nthread", "1"), "nthread");
  return m;
}

std::string TreeModel::Bytes() const {
  RC_CHECK(booster_, "no booster");
  bst_ulong len = 0;
  const char* out = nullptr;
  Check(XGBoosterSaveModelToBuffer(booster_, R"({"format": "ubj"})", &len, &out), "saving the model");
  return std::string(out, len);
}

torch::Tensor TreeModel::Predict(const FeatureMatrix& x) const {
  RC_CHECK(booster_, "no booster");
  Matrix m(x);
  bst_ulong len = 0;
  const float* out = nullptr;
  Check(XGBoosterPredict(booster_, m.h, 0, 0, 0, &len, &out), "prediction");
  RC_CHECK(len == x.rows * static_cast<size_t>(classes_), "XGBoost returned " + std::to_string(len) + " probabilities");
  return torch::from_blob(const_cast<float*>(out), {static_cast<int64_t>(x.rows), classes_}, torch::kFloat).clone();
}

std::string XGBoostVersionText() {
  int major = 0, minor = 0, patch = 0;
  XGBoostVersion(&major, &minor, &patch);
  return std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(patch);
}

}  // namespace reachcast::model
