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
  // name(): the column's name, made only for the first window.
  template <typename Name>
  void Add(const Name& name, float v) {
    (*rows)[window].push_back(v);
    if (first && names != nullptr) names->push_back(name());
  }
};

// mean, SD, minimum, maximum, last minus first of one channel over a window's own rows.
// base(): the channel's name, made only for the first window.
// x: the channel's values, `rows` of them `stride` apart.
template <typename Base>
void Summaries(const Base& base, const float* x, int64_t rows, size_t stride, Columns* c) {
  double sum = 0, sq = 0;
  float lo = rows == 0 ? kMissing : x[0], hi = lo;
  for (int64_t r = 0; r < rows; ++r) {
    const float v = x[static_cast<size_t>(r) * stride];
    sum += v;
    sq += static_cast<double>(v) * v;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  const double n = static_cast<double>(rows);
  const double mean = n > 0 ? sum / n : 0.0;
  c->Add([&] { return base() + ".mean"; }, n > 0 ? static_cast<float>(mean) : kMissing);
  c->Add([&] { return base() + ".sd"; },
         n > 1 ? static_cast<float>(std::sqrt(std::max(0.0, sq / n - mean * mean))) : kMissing);
  c->Add([&] { return base() + ".min"; }, lo);
  c->Add([&] { return base() + ".max"; }, hi);
  c->Add([&] { return base() + ".last_minus_first"; },
         n > 0 ? x[static_cast<size_t>(rows - 1) * stride] - x[0] : kMissing);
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

// The channels of a sequence modality: each a name and the row's columns it averages.
using Channels = std::vector<std::pair<std::string, std::vector<int64_t>>>;

Channels FaceChannels(int64_t width) {
  const int64_t coords = width - 1, points = coords / 3;
  Channels ch;
  for (int64_t p : Spread(points, kMaxPoints)) {
    for (int64_t a = 0; a < 3; ++a) ch.push_back({"p" + std::to_string(p) + "xyz" [a], { 3 * p + a }});
  }
  for (int64_t a = 0; a < 3; ++a) {
    std::vector<int64_t> all;
    for (int64_t p = 0; p < points; ++p) all.push_back(3 * p + a);
    ch.push_back({std::string("mean_") + "xyz"[a], all});
  }
  ch.push_back({"elapsed", {coords}});
  return ch;
}

Channels ImuChannels(int64_t width) {
  Channels ch;
  for (int64_t k = 0; k + 1 < width; ++k) ch.push_back({"ch" + std::to_string(k), {k}});
  ch.push_back({"elapsed", {width - 1}});
  return ch;
}

// One row's channel values (each the mean of its columns), into out[channels].
void RowValues(const float* row, const Channels& ch, float* out) {
  for (size_t k = 0; k < ch.size(); ++k) {
    double v = 0;
    for (int64_t col : ch[k].second) v += row[col];
    out[k] = static_cast<float>(v / static_cast<double>(ch[k].second.size()));
  }
}

// A window's columns of a sequence modality from its rows' channel values (`len` rows of
// ch.size() values, row-major) laid to `t` rows: the picked rows, then each channel's
// summaries.
void SequenceWindowColumns(const std::string& modality, const Channels& ch, const float* values, int64_t len, int64_t t,
                           Columns* c) {
  const size_t k = ch.size();
  for (int64_t r : Spread(t, kMaxRows)) {
    for (size_t q = 0; q < k; ++q) {
      c->Add([&] { return modality + ".row" + std::to_string(r) + "." + ch[q].first; },
             r < len ? values[static_cast<size_t>(r) * k + q] : kMissing);
    }
  }
  for (size_t q = 0; q < k; ++q) Summaries([&] { return modality + "." + ch[q].first; }, values + q, len, k, c);
}

// A sequence modality's columns for every window of a batch.
void SequenceColumns(const std::string& modality, const Laid& x, const Channels& ch, Columns* c) {
  const int64_t n = x.data.size(0), t = x.data.size(1), w = x.data.size(2);
  const float* p = x.data.data_ptr<float>();
  std::vector<float> values;
  for (int64_t i = 0; i < n; ++i) {
    c->window = static_cast<size_t>(i);
    c->first = i == 0;
    const int64_t len = x.lengths[static_cast<size_t>(i)];
    values.resize(static_cast<size_t>(len) * ch.size());
    for (int64_t r = 0; r < len; ++r) RowValues(p + (i * t + r) * w, ch, values.data() + r * ch.size());
    SequenceWindowColumns(modality, ch, values.data(), len, t, c);
  }
}

// A window's depth columns from its frames' block averages (`len` frames of kBlocks values)
// laid to `t` rows.
constexpr int64_t kBlocks = kBlocksH * kBlocksW;
void DepthWindowColumns(const float* b, int64_t len, int64_t t, Columns* c) {
  len = std::max<int64_t>(1, len);
  for (int64_t r : Spread(t, kMaxRows)) {
    for (int64_t q = 0; q < kBlocks; ++q) {
      c->Add([&] { return "depth.row" + std::to_string(r) + ".block" + std::to_string(q); },
             r < len ? b[r * kBlocks + q] : kMissing);
    }
  }
  for (int64_t q = 0; q < kBlocks; ++q) {
    c->Add([&] { return "depth.last_minus_first.block" + std::to_string(q); }, b[(len - 1) * kBlocks + q] - b[q]);
  }
}

// Area averages of frames [n, hw] over the blocks (invalid zeros average in, as the features do).
torch::Tensor Blocks(const torch::Tensor& frames, int width, int height) {
  return torch::adaptive_avg_pool2d(frames.reshape({-1, 1, height, width}), {kBlocksH, kBlocksW})
      .reshape({-1, kBlocks})
      .contiguous();
}

void DepthColumns(const Laid& x, const TreeFeatureSpec& spec, Columns* c) {
  const int64_t n = x.data.size(0), t = x.data.size(1), hw = static_cast<int64_t>(spec.depth_width) * spec.depth_height;
  const auto blocks = Blocks(x.data.narrow(2, 0, hw).reshape({n * t, hw}), spec.depth_width, spec.depth_height);
  const float* b = blocks.data_ptr<float>();
  for (int64_t i = 0; i < n; ++i) {
    c->window = static_cast<size_t>(i);
    c->first = i == 0;
    // Rows past the window's own (padding) are never read: len is at most the data's rows.
    DepthWindowColumns(b + i * t * kBlocks, x.lengths[static_cast<size_t>(i)], t, c);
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
    const torch::Tensor face = spec.face_per_frame ? FaceRowsInOwnFrame(b.face) : b.face;
    SequenceColumns("face", Lay(face.to(torch::kFloat), b.face_lengths, spec.face_rows), FaceChannels(spec.face_in),
                    &c);
  }
  if (spec.imu) {
    RC_CHECK(b.imu.defined() && b.imu.size(2) == spec.imu_in, "IMU rows of the trees' width");
    SequenceColumns("imu", Lay(b.imu.to(torch::kFloat), b.imu_lengths, spec.imu_rows), ImuChannels(spec.imu_in), &c);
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

void TreeDepthBlocks(const float* pixels, int width, int height, float* out) {
  const torch::Tensor frame =
      torch::from_blob(const_cast<float*>(pixels), {1, static_cast<int64_t>(width) * height}, torch::kFloat);
  const torch::Tensor b = Blocks(frame, width, height);
  std::copy(b.data_ptr<float>(), b.data_ptr<float>() + kBlocks, out);
}

TreeWindowFeatures::TreeWindowFeatures(const TreeFeatureSpec& spec) : spec_(spec) {
  static_assert(kTreeDepthBlocks == kBlocks, "one block count");
  face_.width = spec.face_in;
  imu_.width = spec.imu_in;
  if (spec.face) face_.channels = FaceChannels(spec.face_in);
  if (spec.imu) imu_.channels = ImuChannels(spec.imu_in);
  out_.rows = 1;
}

void TreeWindowFeatures::Update(Sequence* s, Part* part, const std::vector<float>& rows, int count, bool own_frame) {
  const size_t w = static_cast<size_t>(s->width), k = s->channels.size();
  RC_CHECK(count >= 0 && rows.size() >= static_cast<size_t>(count) * w, "the window's rows, of the trees' width");
  // Rows given before that are the same keep their values; from the first that changed on,
  // computed again.
  int same = 0;
  const int limit = std::min(s->done, count);
  while (same < limit &&
         std::equal(rows.begin() + same * w, rows.begin() + (same + 1) * w, s->raw.begin() + same * w)) {
    ++same;
  }
  if (same == s->done && count == s->given) return;  // nothing changed
  part->valid = false;
  s->given = count;
  s->done = same;
  if (count <= same) return;
  s->raw.resize(static_cast<size_t>(count) * w);
  std::copy(rows.begin() + same * w, rows.begin() + count * w, s->raw.begin() + same * w);
  s->values.resize(static_cast<size_t>(count) * k);
  const float* from = rows.data() + same * w;
  torch::Tensor own;
  if (own_frame) {
    own = FaceRowsInOwnFrame(torch::from_blob(const_cast<float*>(from), {1, count - same, s->width}, torch::kFloat))
              .contiguous();
    from = own.data_ptr<float>();
  }
  for (int r = same; r < count; ++r) {
    RowValues(from + (r - same) * w, s->channels, s->values.data() + static_cast<size_t>(r) * k);
  }
  s->done = count;
}

void TreeWindowFeatures::Face(const std::vector<float>& rows, int count) {
  if (spec_.face) Update(&face_, &face_part_, rows, count, spec_.face_per_frame);
}

void TreeWindowFeatures::Imu(const std::vector<float>& rows, int count) {
  if (spec_.imu) Update(&imu_, &imu_part_, rows, count, false);
}

void TreeWindowFeatures::Depth(const std::vector<const float*>& slots) {
  if (!spec_.depth) return;
  bool same = static_cast<int>(slots.size()) == depth_slots_;
  for (size_t i = 0; same && i < slots.size(); ++i) {
    const auto at = depth_.begin() + static_cast<long>(i * kBlocks);
    same = slots[i] == nullptr ? std::all_of(at, at + kBlocks, [](float v) { return v == 0.0f; })
                               : std::equal(slots[i], slots[i] + kBlocks, at);
  }
  if (same) return;
  depth_part_.valid = false;
  depth_slots_ = static_cast<int>(slots.size());
  depth_.assign(slots.size() * kBlocks, 0.0f);
  for (size_t i = 0; i < slots.size(); ++i) {
    if (slots[i] != nullptr) std::copy(slots[i], slots[i] + kBlocks, depth_.begin() + static_cast<long>(i * kBlocks));
  }
}

void TreeWindowFeatures::Prepare() {
  // As TreeFeatures lays a batch of one: each modality's rows up to the spec's count.
  auto sequence = [](const char* name, const Sequence& s, int rows, Part* part) {
    if (part->valid) return;
    RC_CHECK(s.done == s.given, "every row given");
    std::vector<float>& cols = part->columns[0];
    cols.clear();
    Columns c{&part->columns, nullptr, false, 0};
    SequenceWindowColumns(name, s.channels, s.values.data(), std::min(s.given, rows), rows, &c);
    part->valid = true;
  };
  if (spec_.face) sequence("face", face_, spec_.face_rows, &face_part_);
  if (spec_.imu) sequence("imu", imu_, spec_.imu_rows, &imu_part_);
  if (spec_.depth && !depth_part_.valid && depth_slots_ > 0) {
    depth_part_.columns[0].clear();
    Columns c{&depth_part_.columns, nullptr, false, 0};
    DepthWindowColumns(depth_.data(), std::min(depth_slots_, spec_.depth_rows), spec_.depth_rows, &c);
    depth_part_.valid = true;
  }
}

const FeatureMatrix& TreeWindowFeatures::Features() {
  Prepare();
  RC_CHECK(!spec_.depth || depth_part_.valid, "the window's depth slots");
  out_.values.clear();
  for (const Part* part : {&face_part_, &imu_part_, &depth_part_}) {
    if (part->valid) out_.values.insert(out_.values.end(), part->columns[0].begin(), part->columns[0].end());
  }
  out_.cols = out_.values.size();
  return out_;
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
  if (forest < 0 || forest > 10000) return fail("forest", forest, "0 (boosting) or 1..10000 trees");
  return true;
}

nlohmann::ordered_json TreeParams::ToJson() const {
  return {{"rounds", rounds},
          {"max_depth", max_depth},
          {"eta", eta},
          {"subsample", subsample},
          {"colsample_bytree", colsample},
          {"forest", forest},
          {"seed", seed},
          {"class_weights", "inverse frequency, mean 1"}};
}

TreeModel::TreeModel() = default;
TreeModel::~TreeModel() {
  if (booster_) XGBoosterFree(booster_);
}
TreeModel::TreeModel(TreeModel&& o) noexcept
    : booster_(o.booster_), forest_(std::move(o.forest_)), spec_(o.spec_), classes_(o.classes_) {
  o.booster_ = nullptr;
}
TreeModel& TreeModel::operator=(TreeModel&& o) noexcept {
  if (this != &o) {
    if (booster_) XGBoosterFree(booster_);
    booster_ = o.booster_;
    forest_ = std::move(o.forest_);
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
  int rounds = p.rounds;
  if (p.forest > 0) {
    // XGBoost's random forest: one round of parallel trees, each on a subsample of the motions
    // with sqrt(features) tried per split, the full step.
    rounds = 1;
    set("num_parallel_tree", std::to_string(p.forest));
    set("eta", "1");
    set("subsample", "0.632");
    set("colsample_bynode", std::to_string(std::sqrt(static_cast<double>(x.cols)) / static_cast<double>(x.cols)));
  } else {
    set("eta", std::to_string(p.eta));
    set("subsample", std::to_string(p.subsample));
    set("colsample_bytree", std::to_string(p.colsample));
  }
  set("seed", std::to_string(p.seed));
  set("nthread", std::to_string(p.threads));
  set("verbosity", "0");
  for (int i = 0; i < rounds; ++i) {
    Check(XGBoosterUpdateOneIter(m.booster_, i, train.h), "training");
    if (round_done) round_done(i + 1, rounds);
  }
  m.ReadForest();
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
  m.ReadForest();
  return m;
}

std::string TreeModel::Bytes() const {
  RC_CHECK(booster_, "no booster");
  bst_ulong len = 0;
  const char* out = nullptr;
  Check(XGBoosterSaveModelToBuffer(booster_, R"({"format": "ubj"})", &len, &out), "saving the model");
  return std::string(out, len);
}

// The booster's trees as flat arrays, each tree's nodes laid so that a node's children are
// next to each other (right = left + 1): per node its feature (kLeaf at a leaf) with the
// missing value's direction in the top bit, its threshold (its value at a leaf) and its
// left child. A tree of one leaf is not walked: its value joins its class's constant.
struct TreeModel::Forest {
  static constexpr uint32_t kLeaf = 0x7fffffffu, kDefaultLeft = 0x80000000u;
  struct Node {
    uint32_t feature;
    float value;
    int32_t left;
  };
  std::vector<Node> nodes;
  std::vector<int32_t> roots, tree_class;
  std::vector<float> constant;  // per class: the base score and the one-leaf trees' values
  size_t features = 0, booster_trees = 0;
};

void TreeModel::ReadForest() {
  bst_ulong len = 0;
  const char* out = nullptr;
  Check(XGBoosterSaveModelToBuffer(booster_, R"({"format": "json"})", &len, &out), "saving the model as JSON");
  auto f = std::make_shared<Forest>();
  try {
    const auto j = nlohmann::json::parse(out, out + len);
    const auto& learner = j.at("learner");
    const auto& param = learner.at("learner_model_param");
    f->constant.assign(static_cast<size_t>(classes_), std::stof(param.at("base_score").get<std::string>()));
    f->features = std::stoul(param.at("num_feature").get<std::string>());
    const auto& model = learner.at("gradient_booster").at("model");
    const auto& info = model.at("tree_info");
    const auto& trees = model.at("trees");
    RC_CHECK(info.size() == trees.size(), "a class per tree");
    f->booster_trees = trees.size();
    for (size_t t = 0; t < trees.size(); ++t) {
      const auto& tr = trees[t];
      const std::vector<int32_t> left = tr.at("left_children").get<std::vector<int32_t>>();
      const std::vector<int32_t> right = tr.at("right_children").get<std::vector<int32_t>>();
      const std::vector<int64_t> feature = tr.at("split_indices").get<std::vector<int64_t>>();
      const std::vector<float> cond = tr.at("split_conditions").get<std::vector<float>>();
      const auto& dl = tr.at("default_left");
      const int cls = info[t].get<int>();
      RC_CHECK(cls >= 0 && cls < classes_, "a tree of a class the booster does not have");
      RC_CHECK(!left.empty() && right.size() == left.size() && feature.size() == left.size() &&
                   cond.size() == left.size() && dl.size() == left.size(),
               "a tree's arrays of one length");
      if (left[0] < 0) {
        f->constant[static_cast<size_t>(cls)] += cond[0];
        continue;
      }
      // Breadth first from the root, each node's children placed side by side.
      const int32_t base = static_cast<int32_t>(f->nodes.size());
      f->roots.push_back(base);
      f->tree_class.push_back(cls);
      std::vector<int32_t> order = {0};
      f->nodes.push_back({});
      for (size_t q = 0; q < order.size(); ++q) {
        const int32_t k = order[q];
        RC_CHECK(k >= 0 && static_cast<size_t>(k) < left.size(), "a tree's child out of range");
        Forest::Node& n = f->nodes[static_cast<size_t>(base) + q];
        n.value = cond[static_cast<size_t>(k)];
        if (left[static_cast<size_t>(k)] < 0) {
          n.feature = Forest::kLeaf;
          n.left = -1;
          continue;
        }
        const int64_t fi = feature[static_cast<size_t>(k)];
        RC_CHECK(fi >= 0 && static_cast<size_t>(fi) < f->features, "a split on a feature out of range");
        const auto& d = dl[static_cast<size_t>(k)];
        const bool to_left = d.is_boolean() ? d.get<bool>() : d.get<int>() != 0;
        n.feature = static_cast<uint32_t>(fi) | (to_left ? Forest::kDefaultLeft : 0u);
        n.left = base + static_cast<int32_t>(order.size());
        order.push_back(left[static_cast<size_t>(k)]);
        order.push_back(right[static_cast<size_t>(k)]);
        f->nodes.push_back({});
        f->nodes.push_back({});
        RC_CHECK(order.size() <= left.size(), "a tree's nodes reached twice");
      }
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(std::string("XGBoost model JSON: ") + e.what());
  }
  forest_ = std::move(f);
}

size_t TreeModel::TreeCount() const { return forest_ ? forest_->roots.size() : 0; }
size_t TreeModel::NodeCount() const { return forest_ ? forest_->nodes.size() : 0; }

void TreeModel::PredictOne(const float* x, size_t cols, float* out) const {
  RC_CHECK(forest_, "no booster");
  const Forest& f = *forest_;
  RC_CHECK(cols == f.features,
           "the trees were fitted on " + std::to_string(f.features) + " features, given " + std::to_string(cols));
  // As XGBoost's CPU predictor: each class's margin, its trees' leaves added in order
  // (float; the one-leaf trees' values first, in the constant), then the softmax (the sum
  // in double).
  std::copy(f.constant.begin(), f.constant.end(), out);
  const Forest::Node* nodes = f.nodes.data();
  for (size_t t = 0; t < f.roots.size(); ++t) {
    const Forest::Node* n = nodes + f.roots[t];
    while (n->feature != Forest::kLeaf) {
      const float v = x[n->feature & Forest::kLeaf];
      const bool left = std::isnan(v) ? (n->feature & Forest::kDefaultLeft) != 0 : v < n->value;
      n = nodes + n->left + (left ? 0 : 1);
    }
    out[f.tree_class[t]] += n->value;
  }
  float top = out[0];
  for (int k = 1; k < classes_; ++k) top = std::max(top, out[k]);
  double sum = 0;
  for (int k = 0; k < classes_; ++k) {
    out[k] = std::exp(out[k] - top);
    sum += out[k];
  }
  for (int k = 0; k < classes_; ++k) out[k] /= static_cast<float>(sum);
}

torch::Tensor TreeModel::Predict(const FeatureMatrix& x) const {
  RC_CHECK(forest_, "no booster");
  torch::Tensor p = torch::empty({static_cast<int64_t>(x.rows), classes_}, torch::kFloat);
  float* out = p.data_ptr<float>();
  for (size_t i = 0; i < x.rows; ++i) PredictOne(x.values.data() + i * x.cols, x.cols, out + i * classes_);
  return p;
}

torch::Tensor TreeModel::PredictWithXGBoost(const FeatureMatrix& x) const {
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
