// The network's tensors and attributes in one typed table, in the manner of llama.cpp's and
// whisper.cpp's enum-to-name tensor tables: every parameter, buffer and attribute the
// definition (src/model/reachnet.ts.in) reads, each with the block and layer it belongs to,
// its role, its shape and how it starts. networks.cpp makes the module from NetworkTensors()
// and NetworkAttributes(), direct.cpp loads the streaming predictor's weights through
// TensorName(), DescribeModel counts from the shapes, and the tests compare LibTorch's own
// layers and the compiled definition with it: no other code assembles a tensor's name.
// No LibTorch here (cheap to include).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "reachcast/model/config.h"

namespace reachcast::model {

// The parts of the network a tensor belongs to: the three branches and the fusion classifier.
enum class Block { kFace, kImu, kDepth, kClassifier };
Block BlockOf(Branch b);
std::string_view BlockName(Block b);  // "face", "imu", "depth", "classifier": the names' first word

enum class Layer {
  kNone,       // the block's own tensors and attributes (normalisation, sizes)
  kLstm,       // the branch's LSTM (the sequence branches': bidirectional)
  kAttention,  // multi-head self-attention over the LSTM's two directions
  kConv1,      // the depth CNN's first convolution (docs/study.md §7, Table 2)
  kConv2,      // its second
  kFc,         // its fully connected layer to the frame's latent vector
  kHidden,     // a hidden layer of the classifier (TensorKey::index 0, 1, ...)
  kOutput,     // the classifier's output layer
};

enum class Role {
  // an LSTM direction's (TensorKey::reverse: the other direction)
  kWeightIh,
  kWeightHh,
  kBiasIh,
  kBiasHh,
  // the attention's projections
  kInProjWeight,
  kInProjBias,
  kOutProjWeight,
  kOutProjBias,
  // linear and convolution layers'
  kWeight,
  kBias,
  // buffers: the inputs' normalisation
  kMean,
  kSd,
  kStats,
  // attributes
  kHeads,
  kScale,
  kDropout,
  kHeight,
  kWidth,
  kInputPool,
  kPool1,
  kPool2,
  kConvDropout,
};

struct TensorKey {
  Block block = Block::kClassifier;
  Layer layer = Layer::kNone;
  Role role = Role::kWeight;
  int index = 0;         // Layer::kHidden: which hidden layer
  bool reverse = false;  // an LSTM's reverse direction
};

// The name in the module: block, layer, role, as "face_lstm_weight_ih_l0_reverse",
// "face_attention_scale", "depth_conv1_weight", "classifier_1_weight", "classifier_out_bias",
// "classifier_0_dropout", "imu_mean", "face_heads".
std::string TensorName(const TensorKey& k);
// The name artefacts written before this table gave the tensor, where it differs (else ""):
// the classifier's layers were numbered as the nn::Sequential they had been (hidden layer i
// at 3i, the output layer at 3 x hidden layers). Loading reads either.
std::string LegacyTensorName(const TensorKey& k, const ModelConfig& c);

// How a tensor starts: LibTorch's layers' own initialisation (their reset_parameters).
enum class Init {
  kUniform,          // uniform in +-bound: nn::LSTM (1/sqrt(hidden)); Linear and Conv2d biases (1/sqrt(fan_in))
  kKaimingUniform,   // nn::init::kaiming_uniform_, a = sqrt 5: Linear and Conv2d weights
  kXavierUniform,    // nn::init::xavier_uniform_: the attention's input projection
  kUniformThenZero,  // drawn as kUniform, then zeroed: the attention's output bias (its Linear draws it first)
  kValues,           // TensorSpec::values repeated (buffers; a parameter starting at zero)
};

struct TensorSpec {
  TensorKey key;
  std::string name;  // TensorName(key)
  std::vector<int64_t> shape;
  bool buffer = false;  // the normalisation: saved with the network, not trained
  Init init = Init::kValues;
  double bound = 0;  // kUniform, kUniformThenZero
  // Its place among the draws from torch's generator (the order LibTorch constructs the
  // layers and each layer draws); -1: it draws nothing.
  int draw = -1;
  float value = 0;            // kValues with no `values`: every element
  std::vector<float> values;  // kValues: the elements (depth_stats' mean and SD)
  long long Count() const;
};

// Every tensor of the network for `c`, in the order the module registers them: per layer in
// the order LibTorch's layer lists its named_parameters, the buffers last.
std::vector<TensorSpec> NetworkTensors(const ModelConfig& c);
// The parameters (buffers not counted) of one block, or of all, from the shapes.
long long ParameterCount(const ModelConfig& c, std::optional<Block> block = std::nullopt);

// A module attribute the definition reads (sizes, heads, dropouts), with its value.
struct AttributeSpec {
  enum class Type { kInt, kFloat, kInts };
  TensorKey key;
  std::string name;  // TensorName(key)
  Type type = Type::kInt;
  int64_t integer = 0;
  double real = 0;
  std::vector<int64_t> integers;
};
std::vector<AttributeSpec> NetworkAttributes(const ModelConfig& c);

// The per-branch methods the streaming predictor calls: "face_prepare", "imu_fwd".
enum class BranchMethod { kPrepare, kFwd };
std::string MethodName(Branch b, BranchMethod m);

}  // namespace reachcast::model
