// The windows as tensors (trainer.h): a dataset's motions loaded into one TensorSet, its
// prefixes and selections, the seeded stratified folds and the network's probabilities, apart
// from the training loop so that what a network sees is read in one place.
#include <algorithm>
#include <cmath>

#include "reachcast/core/error.h"
#include "reachcast/core/rng.h"
#include "reachcast/train/trainer.h"

namespace reachcast::train {

Observation ObserveSeconds(double seconds, double camera_hz, double imu_hz) {
  Observation o;
  o.camera_rows = std::max(1, static_cast<int>(std::floor(seconds * camera_hz + 1e-9)));
  o.imu_rows = std::max(1, static_cast<int>(std::floor(seconds * imu_hz + 1e-9)));
  return o;
}

Observation ObserveSeconds(const dataset::DatasetInfo& info, double seconds) {
  return ObserveSeconds(seconds, info.camera_hz, info.imu_hz);
}

int64_t TensorSet::camera_rows() const {
  if (data.face.defined()) return data.face.size(1);
  return data.depth.defined() ? data.depth.size(1) : 0;
}

int64_t TensorSet::imu_rows() const { return data.imu.defined() ? data.imu.size(1) : 0; }

TensorSet TensorSet::Prefix(Observation o) const {
  TensorSet s = *this;
  auto cut = [](torch::Tensor& t, torch::Tensor& lengths, int rows) {
    if (!t.defined() || rows <= 0) return;
    RC_CHECK(rows <= t.size(1),
             "prefix of " + std::to_string(rows) + " rows from windows of " + std::to_string(t.size(1)));
    t = t.narrow(1, 0, rows);
    if (lengths.defined()) lengths = model::NormalizeLengths(lengths.clamp_max(rows), rows);
  };
  cut(s.data.face, s.data.face_lengths, o.camera_rows);
  cut(s.data.depth, s.data.depth_lengths, o.camera_rows);
  cut(s.data.imu, s.data.imu_lengths, o.imu_rows);
  return s;
}

TensorSet TensorSet::Select(const std::vector<int64_t>& rows) const {
  TensorSet s;
  const auto idx = torch::tensor(rows, torch::kLong);
  auto pick = [&](const torch::Tensor& t) { return t.defined() ? t.index_select(0, idx) : t; };
  s.data.face = pick(data.face);
  s.data.imu = pick(data.imu);
  s.data.depth = pick(data.depth);
  s.data.labels = pick(data.labels);
  // The selected windows are cut to the longest of them, and lengths that say nothing dropped.
  auto lengths = [&](torch::Tensor& t, const torch::Tensor& all, torch::Tensor* out) {
    if (!all.defined() || !t.defined() || rows.empty()) return;
    *out = all.index_select(0, idx);
    const int64_t longest = out->max().item<int64_t>();
    if (longest < t.size(1)) t = t.narrow(1, 0, longest);
    *out = model::NormalizeLengths(*out, t.size(1));
  };
  lengths(s.data.face, data.face_lengths, &s.data.face_lengths);
  lengths(s.data.imu, data.imu_lengths, &s.data.imu_lengths);
  lengths(s.data.depth, data.depth_lengths, &s.data.depth_lengths);
  for (int64_t r : rows) s.motions.push_back(motions[static_cast<size_t>(r)]);
  return s;
}

TensorSet LoadTensors(const dataset::DatasetInfo& info, const std::vector<size_t>& motions, const model::ModelConfig& c,
                      Observation limit) {
  TensorSet s;
  s.motions = motions;
  std::vector<int64_t> labels;
  // Windows of different lengths are padded with zero rows to the longest one (cut to the
  // observation asked for) and their lengths kept.
  auto load = [&](dataset::Modality modality, torch::Tensor* lengths) {
    const int size = info.RowSize(modality);
    const std::string name(dataset::ModalityName(modality));
    const int keep = modality == dataset::Modality::kImu ? limit.imu_rows : limit.camera_rows;
    std::vector<int64_t> rows;
    int longest = 0;
    for (size_t i : motions) {
      const dataset::MotionEntry& m = info.motions[i];
      const dataset::StreamRef& ref = m.Stream(modality);
      if (!ref.present) {
        throw InputError(info.dir + "/dataset.json", "motions[" + m.id + "]." + name, "missing",
                         "the model needs this modality; train with --modalities without it");
      }
      if (ref.rows < 1) {
        throw InputError(info.dir + "/dataset.json", "motions[" + m.id + "]." + name + ".rows", "0", "an empty window");
      }
      rows.push_back(keep > 0 ? std::min(ref.rows, keep) : ref.rows);
      longest = std::max(longest, ref.rows);
    }
    if (keep > longest) {
      throw InputError(info.dir + "/dataset.json", name + " rows", std::to_string(longest),
                       "the longest window holds fewer rows than the " + std::to_string(keep) +
                           " asked for (extract a longer --window)");
    }
    const int64_t width = *std::max_element(rows.begin(), rows.end());
    // Each window read straight into its slot of the tensor and only its padding zeroed: one
    // pass over the rows (a vector per window, a padded copy and a clone were five, about
    // 1 GB of depth per fit on the demo's dataset).
    torch::Tensor t = torch::empty({static_cast<int64_t>(motions.size()), width, size}, torch::kFloat);
    float* base = t.data_ptr<float>();
    const size_t slot = static_cast<size_t>(width) * static_cast<size_t>(size);
    dataset::RowReader reader(info, modality);
    for (size_t j = 0; j < motions.size(); ++j) {
      float* dst = base + j * slot;
      reader.Read(info.motions[motions[j]], static_cast<int>(rows[j]), dst);
      std::fill(dst + rows[j] * size, dst + slot, 0.0f);
    }
    *lengths = model::NormalizeLengths(torch::tensor(rows, torch::kLong), width);
    return t;
  };
  if (c.face) s.data.face = load(dataset::Modality::kFace, &s.data.face_lengths);
  if (c.imu) s.data.imu = load(dataset::Modality::kImu, &s.data.imu_lengths);
  if (c.depth) s.data.depth = load(dataset::Modality::kDepth, &s.data.depth_lengths);
  for (size_t i : motions) labels.push_back(info.motions[i].label);
  s.data.labels = torch::tensor(labels, torch::kLong);
  return s;
}

std::vector<int> StratifiedFolds(const std::vector<int>& labels, int k, uint64_t seed) {
  Rng rng(StreamSeed(seed, Stream::kFolds));
  std::map<int, std::vector<size_t>> by;
  for (size_t i = 0; i < labels.size(); ++i) by[labels[i]].push_back(i);
  std::vector<int> fold(labels.size(), 0);
  int next = 0;
  for (auto& [label, idx] : by) {
    for (size_t i = idx.size(); i > 1; --i) std::swap(idx[i - 1], idx[rng.Below(i)]);
    for (size_t i : idx) fold[i] = next++ % k;  // round-robin keeps every fold stratified
  }
  return fold;
}

torch::Tensor PredictProbabilities(model::ReachNet& net, const TensorSet& s, int batch_size) {
  torch::NoGradGuard guard;
  net->eval();
  const torch::Device device = net->device();
  std::vector<torch::Tensor> out;
  for (int64_t b = 0; b < s.size(); b += batch_size) {
    std::vector<int64_t> rows;
    for (int64_t i = b; i < std::min(s.size(), b + batch_size); ++i) rows.push_back(i);
    out.push_back(torch::softmax(net->forward(s.Select(rows).data.To(device)), 1).cpu());
  }
  return out.empty() ? torch::empty({0, net->config.num_classes}) : torch::cat(out, 0);
}

}  // namespace reachcast::train
