// The network's tensor table (parameters.h): what each layer of a configuration holds, named
// once, in LibTorch's registration and draw orders.
#include "reachcast/model/parameters.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "reachcast/core/enum_names.h"

namespace reachcast::model {
namespace {

constexpr EnumNames<Block, 4> kBlockNames = {
    {{Block::kFace, "face"}, {Block::kImu, "imu"}, {Block::kDepth, "depth"}, {Block::kClassifier, "classifier"}}};

constexpr EnumNames<Layer, 7> kLayerNames = {{{Layer::kLstm, "lstm"},
                                              {Layer::kAttention, "attention"},
                                              {Layer::kConv1, "conv1"},
                                              {Layer::kConv2, "conv2"},
                                              {Layer::kFc, "fc"},
                                              {Layer::kOutput, "out"},
                                              {Layer::kNone, ""}}};

constexpr EnumNames<Role, 22> kRoleNames = {{{Role::kWeightIh, "weight_ih_l0"},
                                             {Role::kWeightHh, "weight_hh_l0"},
                                             {Role::kBiasIh, "bias_ih_l0"},
                                             {Role::kBiasHh, "bias_hh_l0"},
                                             {Role::kInProjWeight, "in_proj_weight"},
                                             {Role::kInProjBias, "in_proj_bias"},
                                             {Role::kOutProjWeight, "out_proj_weight"},
                                             {Role::kOutProjBias, "out_proj_bias"},
                                             {Role::kWeight, "weight"},
                                             {Role::kBias, "bias"},
                                             {Role::kMean, "mean"},
                                             {Role::kSd, "sd"},
                                             {Role::kStats, "stats"},
                                             {Role::kHeads, "heads"},
                                             {Role::kScale, "scale"},
                                             {Role::kDropout, "dropout"},
                                             {Role::kHeight, "height"},
                                             {Role::kWidth, "width"},
                                             {Role::kInputPool, "input_pool"},
                                             {Role::kPool1, "pool1"},
                                             {Role::kPool2, "pool2"},
                                             {Role::kConvDropout, "conv_dropout"}}};

std::string Join(std::string_view block, const std::string& layer, const TensorKey& k) {
  std::string name(block);
  if (!layer.empty()) name += "_" + layer;
  name += "_" + std::string(NameOf(kRoleNames, k.role));
  if (k.reverse) name += "_reverse";
  return name;
}

// The tensors of the table in the making, with the generator's draws counted as LibTorch's
// layers make them.
class Table {
 public:
  // nn::LSTM, one layer: every tensor uniform in +-1/sqrt(hidden), direction by direction.
  void Lstm(Block b, int64_t in, int64_t hidden, bool bidirectional) {
    const double stdv = 1.0 / std::sqrt(static_cast<double>(hidden));
    for (bool reverse : {false, true}) {
      if (reverse && !bidirectional) break;
      const std::pair<Role, std::vector<int64_t>> shapes[] = {{Role::kWeightIh, {4 * hidden, in}},
                                                              {Role::kWeightHh, {4 * hidden, hidden}},
                                                              {Role::kBiasIh, {4 * hidden}},
                                                              {Role::kBiasHh, {4 * hidden}}};
      for (const auto& [role, shape] : shapes) Add({b, Layer::kLstm, role, 0, reverse}, shape, Init::kUniform, stdv);
    }
  }
  // nn::MultiheadAttention: its output projection is a Linear made first (weight and bias
  // drawn, the bias then zeroed); the input projection Xavier-uniform, its bias zero. Listed
  // input projection first, as the layer lists them.
  void Attention(Block b, int64_t embed) {
    const int first = draws_;
    draws_ += 3;
    const double bound = 1 / std::sqrt(static_cast<double>(embed));
    Add({b, Layer::kAttention, Role::kInProjWeight}, {3 * embed, embed}, Init::kXavierUniform, 0, first + 2);
    Add({b, Layer::kAttention, Role::kInProjBias}, {3 * embed}, Init::kValues, 0, -1);
    Add({b, Layer::kAttention, Role::kOutProjWeight}, {embed, embed}, Init::kKaimingUniform, 0, first);
    Add({b, Layer::kAttention, Role::kOutProjBias}, {embed}, Init::kUniformThenZero, bound, first + 1);
  }
  // nn::Linear and nn::Conv2d (kernel > 0): Kaiming-uniform weights, biases uniform in
  // +-1/sqrt(fan_in).
  void Linear(TensorKey k, int64_t in, int64_t out, int64_t kernel = 0) {
    std::vector<int64_t> shape = {out, in};
    if (kernel > 0) shape.insert(shape.end(), {kernel, kernel});
    const int64_t fan_in = in * (kernel > 0 ? kernel * kernel : 1);
    k.role = Role::kWeight;
    Add(k, shape, Init::kKaimingUniform, 0);
    k.role = Role::kBias;
    Add(k, {out}, Init::kUniform, 1 / std::sqrt(static_cast<double>(fan_in)));
  }
  void Buffer(Block b, Role role, std::vector<int64_t> shape, std::vector<float> values) {
    TensorSpec& s = Add({b, Layer::kNone, role}, std::move(shape), Init::kValues, 0, -1);
    s.buffer = true;
    if (values.size() == 1) {
      s.value = values.front();
    } else {
      s.values = std::move(values);
    }
  }
  std::vector<TensorSpec> Take() { return std::move(specs_); }

 private:
  // draw -2: the next draw.
  TensorSpec& Add(const TensorKey& k, std::vector<int64_t> shape, Init init, double bound, int draw = -2) {
    TensorSpec s;
    s.key = k;
    s.name = TensorName(k);
    s.shape = std::move(shape);
    s.init = init;
    s.bound = bound;
    s.draw = draw == -2 ? draws_++ : draw;
    specs_.push_back(std::move(s));
    return specs_.back();
  }
  std::vector<TensorSpec> specs_;
  int draws_ = 0;
};

}  // namespace

Block BlockOf(Branch b) {
  switch (b) {
    case Branch::kFace: return Block::kFace;
    case Branch::kImu: return Block::kImu;
    case Branch::kDepth: return Block::kDepth;
  }
  return Block::kClassifier;
}

std::string_view BlockName(Block b) { return NameOf(kBlockNames, b); }

std::string TensorName(const TensorKey& k) {
  const std::string layer =
      k.layer == Layer::kHidden ? std::to_string(k.index) : std::string(NameOf(kLayerNames, k.layer));
  return Join(BlockName(k.block), layer, k);
}

std::string LegacyTensorName(const TensorKey& k, const ModelConfig& c) {
  if (k.block != Block::kClassifier || (k.layer != Layer::kHidden && k.layer != Layer::kOutput)) return "";
  const size_t position = k.layer == Layer::kHidden ? static_cast<size_t>(k.index) : c.classifier_hidden.size();
  return Join(BlockName(k.block), std::to_string(3 * position), k);
}

long long TensorSpec::Count() const {
  return std::accumulate(shape.begin(), shape.end(), 1LL, [](long long n, int64_t d) { return n * d; });
}

std::vector<TensorSpec> NetworkTensors(const ModelConfig& c) {
  Table t;
  auto sequence = [&](Block b, int in, int hidden) {
    t.Lstm(b, in, hidden, true);
    t.Attention(b, 2 * hidden);
  };
  if (c.face) sequence(Block::kFace, c.face_in, c.face_hidden);
  if (c.imu) sequence(Block::kImu, c.imu_in, c.imu_hidden);
  if (c.depth) {
    t.Linear({Block::kDepth, Layer::kConv1}, 1, c.conv1_filters, c.conv1_kernel);
    t.Linear({Block::kDepth, Layer::kConv2}, c.conv1_filters, c.conv2_filters, c.conv2_kernel);
    t.Linear({Block::kDepth, Layer::kFc}, c.DepthFlatten(), c.depth_latent);
    t.Lstm(Block::kDepth, c.depth_latent + 1, c.depth_lstm_hidden, false);
  }
  // The classifier: per hidden layer a Linear (then ReLU and dropout), then the output Linear.
  int in = c.FusionWidth();
  for (size_t i = 0; i < c.classifier_hidden.size(); ++i) {
    t.Linear({Block::kClassifier, Layer::kHidden, Role::kWeight, static_cast<int>(i)}, in, c.classifier_hidden[i]);
    in = c.classifier_hidden[i];
  }
  t.Linear({Block::kClassifier, Layer::kOutput}, in, c.num_classes);
  // The inputs' normalisation, set from the training split (ReachNetImpl::SetNormalization).
  // The landmarks' per landmark and coordinate [landmarks, 3] (broadcast over the rows'
  // landmarks; models saved before held [3], per coordinate only, which broadcast the same).
  const int64_t imu_channels = c.imu_in - 1;
  const int64_t landmarks = std::max<int64_t>(1, (c.face_in - 1) / 3);
  t.Buffer(Block::kImu, Role::kMean, {imu_channels}, {0.0f});
  t.Buffer(Block::kImu, Role::kSd, {imu_channels}, {1.0f});
  t.Buffer(Block::kFace, Role::kMean, {landmarks, 3}, {0.0f});
  t.Buffer(Block::kFace, Role::kSd, {landmarks, 3}, {1.0f});
  t.Buffer(Block::kDepth, Role::kStats, {2}, {0.0f, 1.0f});
  return t.Take();
}

long long ParameterCount(const ModelConfig& c, std::optional<Block> block) {
  long long n = 0;
  for (const TensorSpec& s : NetworkTensors(c)) {
    if (!s.buffer && (!block || s.key.block == *block)) n += s.Count();
  }
  return n;
}

std::vector<AttributeSpec> NetworkAttributes(const ModelConfig& c) {
  std::vector<AttributeSpec> out;
  auto add = [&](TensorKey k, AttributeSpec::Type type, int64_t i, double r, std::vector<int64_t> list = {}) {
    out.push_back({k, TensorName(k), type, i, r, std::move(list)});
  };
  using T = AttributeSpec::Type;
  auto sequence = [&](Block b, int hidden, int heads) {
    add({b, Layer::kNone, Role::kHeads}, T::kInt, heads, 0);
    // torch.nn.MultiheadAttention's query scale, 1/sqrt(head size), in double.
    add({b, Layer::kAttention, Role::kScale}, T::kFloat, 0, 1.0 / std::sqrt(static_cast<double>(2 * hidden / heads)));
  };
  if (c.face) sequence(Block::kFace, c.face_hidden, c.face_heads);
  if (c.imu) sequence(Block::kImu, c.imu_hidden, c.imu_heads);
  if (c.depth) {
    add({Block::kDepth, Layer::kNone, Role::kHeight}, T::kInt, c.depth_height, 0);
    add({Block::kDepth, Layer::kNone, Role::kWidth}, T::kInt, c.depth_width, 0);
    add({Block::kDepth, Layer::kNone, Role::kInputPool}, T::kInt, c.depth_input_pool, 0);
    add({Block::kDepth, Layer::kNone, Role::kPool1}, T::kInts, 0, 0, {c.pool1_h, c.pool1_w});
    add({Block::kDepth, Layer::kNone, Role::kPool2}, T::kInts, 0, 0, {c.pool2_h, c.pool2_w});
    add({Block::kDepth, Layer::kNone, Role::kConvDropout}, T::kFloat, 0, c.conv_dropout);
  }
  for (size_t i = 0; i < c.classifier_dropout.size(); ++i) {
    add({Block::kClassifier, Layer::kHidden, Role::kDropout, static_cast<int>(i)}, T::kFloat, 0,
        c.classifier_dropout[i]);
  }
  return out;
}

std::string MethodName(Branch b, BranchMethod m) {
  return std::string(BranchName(b)) + (m == BranchMethod::kPrepare ? "_prepare" : "_fwd");
}

}  // namespace reachcast::model
