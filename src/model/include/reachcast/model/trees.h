// Gradient-boosted trees (XGBoost's C API) as a model of their own: the classical peer every
// comparison shows beside the networks (`reachcast baseline`), and a model `train` may deploy
// (docs/model.md, "The deployed model"). The trees read a window's features, per modality:
//   - the window flattened: its rows in time order (at most 64, evenly spaced when there are
//     more), every channel of each row including the elapsed time; rows a window does not
//     have are missing values (NaN, which the trees route natively);
//   - landmarks: at most 32 points (evenly spaced in the tracker's order) per row, and the
//     mean of all points per coordinate; with face_per_frame each row's landmarks in their own
//     reference first (LandmarksInOwnFrame), as such a network takes them;
//   - depth: each frame area-averaged to 16 x 12 blocks, and the last frame minus the first;
//   - per channel of the IMU and the landmarks (the chosen points and the mean), over the
//     window's own rows: mean, SD, minimum, maximum and last minus first.
// The rows of each modality are laid out to the count the trees were fitted with (rows),
// so a live window and a dataset's padded batch give the same columns.
#pragma once

#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <functional>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/model/networks.h"

namespace reachcast::model {

// What the features of a window are made of: the modalities, the rows of each (the window's
// slots as the trees were fitted; 0 for an absent modality), the input sizes.
struct TreeFeatureSpec {
  bool face = false, imu = false, depth = false;
  bool face_per_frame = false;
  int face_rows = 0, imu_rows = 0, depth_rows = 0;
  int face_in = 0, imu_in = 0, depth_width = 0, depth_height = 0;
  // The spec of a model configuration's modalities and inputs, with a batch's row counts.
  static TreeFeatureSpec For(const ModelConfig& c, const Batch& b);
  nlohmann::ordered_json ToJson() const;
  static TreeFeatureSpec FromJson(const nlohmann::json& j, const std::string& file);
};

// The feature matrix [N, F] of a set of windows (row-major), and each column's name.
struct FeatureMatrix {
  std::vector<float> values;
  size_t rows = 0, cols = 0;
  std::vector<std::string> names;
  // The rows idx of this matrix, in that order.
  FeatureMatrix Rows(const std::vector<size_t>& idx) const;
};
// The windows' features; each modality's rows padded (missing) or cut to the spec's count.
FeatureMatrix TreeFeatures(const Batch& b, const TreeFeatureSpec& spec);

// What the trees read of a depth frame: its pixels (width x height, as the dataset stores a
// depth row without its elapsed column) area-averaged to kTreeDepthBlocks blocks, into out.
inline constexpr int kTreeDepthBlocks = 16 * 12;
void TreeDepthBlocks(const float* pixels, int width, int height, float* out);

// The trees' features of one live window, kept as its rows arrive (the streaming predictor),
// so that a decision lays the columns and takes the summaries only: each face or IMU row's
// channel values are computed once when it is given (a row given again changed, an
// out-of-order arrival filling a gap, is computed again from there), each depth frame's
// blocks come from the caller, who computes them when the frame arrives (TreeDepthBlocks).
// Features() gives the columns TreeFeatures gives for the window as a batch of one (every
// slot of the window, its gaps as zero rows).
class TreeWindowFeatures {
 public:
  explicit TreeWindowFeatures(const TreeFeatureSpec& spec);
  // The window's face (IMU) rows as laid so far: `count` rows of the spec's width (every slot
  // of the window, the ones still to come laid as Finish lays them, keeps the columns of the
  // rows that came from being made again at the decision).
  void Face(const std::vector<float>& rows, int count);
  void Imu(const std::vector<float>& rows, int count);
  // The window's depth slots, each its frame's blocks (kTreeDepthBlocks values; nullptr: a
  // gap, a zero frame).
  void Depth(const std::vector<const float*>& slots);
  // Each stream's columns made now where its rows changed since they were last made (on a
  // camera frame's arrival: the decision then makes the IMU's alone).
  void Prepare();
  // The window's features, one row, from what was given last.
  const FeatureMatrix& Features();

 private:
  struct Sequence {
    int width = 0, done = 0, given = 0;
    std::vector<float> raw, values;  // done rows: as given, and their channel values
    std::vector<std::pair<std::string, std::vector<int64_t>>> channels;
  };
  // A stream's columns, made again only when its rows changed.
  struct Part {
    std::vector<std::vector<float>> columns{1};
    bool valid = false;
  };
  void Update(Sequence* s, Part* part, const std::vector<float>& rows, int count, bool own_frame);
  TreeFeatureSpec spec_;
  Sequence face_, imu_;
  std::vector<float> depth_;  // slots x kTreeDepthBlocks
  int depth_slots_ = 0;
  Part face_part_, imu_part_, depth_part_;
  FeatureMatrix out_;
};

// XGBoost's parameters (its common defaults for small tabular data; nothing tuned on a test
// split): multi:softprob, hist, inverse-frequency class weights (as the networks' loss).
struct TreeParams {
  int rounds = 200;  // boosting rounds (one tree per class each)
  int max_depth = 4;
  double eta = 0.1;
  double subsample = 0.8, colsample = 0.5;
  // 0: boosting. N > 0: a random forest instead (XGBoost's random-forest mode): one round of N
  // trees per class grown side by side, each on 63 % of the motions with the square root of
  // the features tried at each split, learning rate 1, max_depth as given; rounds, eta,
  // subsample and colsample are then not used.
  int forest = 0;
  uint64_t seed = 1;
  int threads = 2;
  bool IsValid(SettingProblem* error) const;
  nlohmann::ordered_json ToJson() const;
};

// A fitted booster with the spec of its features. Predict is safe from one thread at a time
// per model (XGBoost's prediction is thread-safe, our buffers are not shared).
class TreeModel {
 public:
  TreeModel();
  ~TreeModel();
  TreeModel(TreeModel&&) noexcept;
  TreeModel& operator=(TreeModel&&) noexcept;

  // round_done(k, rounds): after each boosting round (a progress line's; may be empty).
  static TreeModel Fit(const FeatureMatrix& x, const std::vector<int>& labels, int classes, const TreeParams& p,
                       const TreeFeatureSpec& spec, const std::function<void(int, int)>& round_done = {});
  // From the bytes Bytes() wrote (XGBoost's UBJSON model); InputError naming `file` when they
  // are not a booster of `classes` classes.
  static TreeModel FromBytes(const std::string& bytes, const TreeFeatureSpec& spec, int classes,
                             const std::string& file);
  std::string Bytes() const;

  bool defined() const { return booster_ != nullptr; }
  const TreeFeatureSpec& spec() const { return spec_; }
  int classes() const { return classes_; }
  // Class probabilities [N, K]: the booster's trees walked in reachcast (the same sums and
  // softmax as XGBoost's prediction, in microseconds for one window where XGBoost's own call
  // costs a millisecond; test Trees.TheirWalkPredictsAsXGBoostDoes).
  torch::Tensor Predict(const FeatureMatrix& x) const;
  // The probabilities of one window's features (cols values) into out[classes()].
  void PredictOne(const float* x, size_t cols, float* out) const;
  // The walk's trees (the booster's, less those that are one leaf: their values are added as
  // each class's constant) and their nodes.
  size_t TreeCount() const;
  size_t NodeCount() const;
  // XGBoost's own prediction of the same (the reference the walk is tested against).
  torch::Tensor PredictWithXGBoost(const FeatureMatrix& x) const;
  torch::Tensor Predict(const Batch& b) const { return Predict(TreeFeatures(b, spec_)); }

 private:
  void* booster_ = nullptr;  // BoosterHandle
  struct Forest;             // the booster's trees as flat arrays, read from its JSON
  std::shared_ptr<const Forest> forest_;
  void ReadForest();
  TreeFeatureSpec spec_;
  int classes_ = 0;
};

// The XGBoost library's version, "1.7.4".
std::string XGBoostVersionText();

}  // namespace reachcast::model
