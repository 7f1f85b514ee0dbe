// The networks (networks.h): the parameters made and initialised for the TorchScript source in
// reachnet.py, their FLOP counts, and loading and saving weights.
#include "reachcast/model/networks.h"

#include <torch/csrc/jit/runtime/graph_executor.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "reachcast/core/error.h"
#include "module_file.h"

namespace fs = std::filesystem;

namespace reachcast::model {

Batch Batch::To(const torch::Device& device) const {
  auto to = [&](const torch::Tensor& t) { return t.defined() ? t.to(device) : t; };
  Batch b;
  b.face = to(face);
  b.imu = to(imu);
  b.depth = to(depth);
  b.labels = to(labels);
  b.face_lengths = to(face_lengths);
  b.imu_lengths = to(imu_lengths);
  b.depth_lengths = to(depth_lengths);
  return b;
}

torch::Tensor FirstRowWithReading(const torch::Tensor& values) {
  const auto present = values.abs().sum(2) > 0;
  // argmax returns the first of equal maxima: the first row with a reading.
  const auto at = present.to(torch::kInt).argmax(1).view({-1, 1, 1});
  return values.gather(1, at.expand({values.size(0), 1, values.size(2)}));
}

torch::Tensor LandmarksInOwnFrame(const torch::Tensor& xyz) {
  RC_CHECK(xyz.dim() == 3 && xyz.size(2) % 3 == 0, "landmark rows must be [B, T, 3 x landmarks]");
  const auto p = xyz.reshape({xyz.size(0), xyz.size(1), xyz.size(2) / 3, 3});
  const auto d = p - p.mean(2, true);
  const auto r = (d.pow(2).sum(3).mean(2, true) + 1e-18).sqrt().unsqueeze(3);
  return (d / r).reshape(xyz.sizes());
}

torch::Tensor FaceRowsInOwnFrame(const torch::Tensor& rows) {
  const int64_t coords = rows.size(2) - 1;
  torch::Tensor out = rows.clone();
  out.narrow(2, 0, coords).copy_(LandmarksInOwnFrame(rows.narrow(2, 0, coords)));
  return out;
}

torch::Tensor NormalizeLengths(const torch::Tensor& lengths, int64_t rows) {
  if (!lengths.defined()) return lengths;
  RC_CHECK(lengths.dim() == 1 && lengths.numel() > 0, "window lengths must be a [B] tensor");
  const int64_t lo = lengths.min().item<int64_t>(), hi = lengths.max().item<int64_t>();
  RC_CHECK(lo >= 1 && hi <= rows, "window lengths must be in 1.." + std::to_string(rows) + ", got " +
                                      std::to_string(lo) + ".." + std::to_string(hi));
  return lo == rows ? torch::Tensor() : lengths;
}

torch::jit::Module LoadModuleFile(const std::string& path, const std::string& what) {
  if (!fs::exists(path)) throw InputError(path, "file", "missing", "no such file");
  try {
    return torch::jit::load(path, torch::kCPU);
  } catch (const c10::Error& e) {
    throw InputError(path, "module", e.what_without_backtrace(), "not " + what);
  }
}

std::string ModuleBytes(const torch::jit::Module& m, const std::string& target) {
  std::ostringstream mem;
  try {
    m.save(mem);
  } catch (const c10::Error& e) {
    throw InputError(target, "save", e.what_without_backtrace(), "cannot serialise the TorchScript module");
  }
  return mem.str();
}

torch::Tensor ForwardBatch(torch::jit::Module& module, const Batch& b, const std::string& source) {
  const torch::Tensor* data[3] = {&b.face, &b.imu, &b.depth};
  const torch::Tensor* given[3] = {&b.face_lengths, &b.imu_lengths, &b.depth_lengths};
  torch::Tensor lengths[3];
  bool padded = false;
  for (int k = 0; k < 3; ++k) {
    if (!data[k]->defined() || data[k]->numel() == 0) continue;
    lengths[k] = NormalizeLengths(*given[k], data[k]->size(1));
    padded = padded || lengths[k].defined();
  }
  if (!padded) return module.forward({OrEmpty(b.face), OrEmpty(b.imu), OrEmpty(b.depth)}).toTensor();
  if (!module.find_method("forward_lengths")) {
    throw InputError(source, "forward_lengths", "",
                     "the artefact predates windows of different lengths; export it again");
  }
  for (int k = 0; k < 3; ++k) {
    if (!lengths[k].defined() && data[k]->defined() && data[k]->numel() > 0) {
      lengths[k] = torch::full({data[k]->size(0)}, data[k]->size(1),
                               torch::TensorOptions(torch::kLong).device(data[k]->device()));
    }
  }
  return module
      .get_method("forward_lengths")({OrEmpty(b.face), OrEmpty(b.imu), OrEmpty(b.depth), OrEmpty(lengths[0]),
                                      OrEmpty(lengths[1]), OrEmpty(lengths[2])})
      .toTensor();
}

namespace {

// The parameters as LibTorch's layers create and initialise them (their reset_parameters),
// drawing from torch's generator in the order the layers were constructed, and registered
// under the names of the definition (layer path with '_' for '.') in the order the layers'
// named_parameters() list them.
class Initializer {
 public:
  explicit Initializer(torch::jit::Module* m) : m_(m) {}

  // nn::Linear and nn::Conv2d: Kaiming-uniform weights (a = sqrt 5), biases uniform in
  // +-1/sqrt(fan_in).
  std::pair<torch::Tensor, torch::Tensor> LinearLike(std::vector<int64_t> weight_shape) {
    auto w = torch::empty(weight_shape), b = torch::empty({weight_shape[0]});
    torch::nn::init::kaiming_uniform_(w, std::sqrt(5));
    const int64_t fan_in = std::get<0>(torch::nn::init::_calculate_fan_in_and_fan_out(w));
    const auto bound = 1 / std::sqrt(fan_in);
    torch::nn::init::uniform_(b, -bound, bound);
    return {w, b};
  }
  void Linear(const std::string& name, int64_t in, int64_t out) { Register(name, LinearLike({out, in})); }
  void Conv2d(const std::string& name, int64_t in, int64_t out, int64_t kernel) {
    Register(name, LinearLike({out, in, kernel, kernel}));
  }
  // nn::LSTM, one layer: every parameter uniform in +-1/sqrt(hidden), direction by direction.
  void Lstm(const std::string& name, int64_t in, int64_t hidden, bool bidirectional) {
    const double stdv = 1.0 / std::sqrt(static_cast<double>(hidden));
    for (const std::string& sfx : {std::string(), std::string("_reverse")}) {
      if (!sfx.empty() && !bidirectional) break;
      const std::pair<const char*, std::vector<int64_t>> shapes[] = {{"weight_ih_l0", {4 * hidden, in}},
                                                                     {"weight_hh_l0", {4 * hidden, hidden}},
                                                                     {"bias_ih_l0", {4 * hidden}},
                                                                     {"bias_hh_l0", {4 * hidden}}};
      for (const auto& [param, shape] : shapes) {
        auto t = torch::empty(shape);
        t.uniform_(-stdv, stdv);
        Parameter(name + "_" + param + sfx, t);
      }
    }
  }
  // nn::MultiheadAttention: its output projection is a Linear made first (drawn, then its
  // bias zeroed); the input projection Xavier-uniform with a zero bias.
  void Attention(const std::string& name, int64_t embed) {
    auto out = LinearLike({embed, embed});
    auto in_w = torch::empty({3 * embed, embed}), in_b = torch::empty({3 * embed});
    torch::nn::init::xavier_uniform_(in_w);
    torch::nn::init::constant_(in_b, 0.0);
    torch::nn::init::constant_(out.second, 0.0);
    Parameter(name + "_in_proj_weight", in_w);
    Parameter(name + "_in_proj_bias", in_b);
    Register(name + "_out_proj", out);
  }

 private:
  void Register(const std::string& name, const std::pair<torch::Tensor, torch::Tensor>& wb) {
    Parameter(name + "_weight", wb.first);
    Parameter(name + "_bias", wb.second);
  }
  void Parameter(const std::string& name, const torch::Tensor& t) {
    m_->register_parameter(name, t.set_requires_grad(true), false);
  }
  torch::jit::Module* m_;
};

void Attribute(torch::jit::Module* m, const std::string& name, int64_t v) {
  m->register_attribute(name, c10::IntType::get(), v);
}
void Attribute(torch::jit::Module* m, const std::string& name, double v) {
  m->register_attribute(name, c10::FloatType::get(), v);
}
void Attribute(torch::jit::Module* m, const std::string& name, std::vector<int64_t> v) {
  m->register_attribute(name, c10::ListType::ofInts(), c10::List<int64_t>(v));
}

}  // namespace

ReachNetImpl::ReachNetImpl(const ModelConfig& c) : config(c), module_("reachcast.ReachNet") {
  SettingProblem err;
  RC_CHECK(c.IsValid(&err), err.Text());
  torch::NoGradGuard no_grad;
  module_.register_attribute("training", c10::BoolType::get(), true);  // a new module trains, as nn::Module's
  Initializer init(&module_);
  auto sequence = [&](const std::string& name, int in, int hidden, int heads) {
    init.Lstm(name + "_lstm", in, hidden, true);
    init.Attention(name + "_attention", 2 * hidden);
    Attribute(&module_, name + "_heads", static_cast<int64_t>(heads));
    // torch.nn.MultiheadAttention's query scale, 1/sqrt(head size), in double.
    Attribute(&module_, name + "_attention_scale", 1.0 / std::sqrt(static_cast<double>(2 * hidden / heads)));
  };
  if (c.face) sequence("face", c.face_in, c.face_hidden, c.face_heads);
  if (c.imu) sequence("imu", c.imu_in, c.imu_hidden, c.imu_heads);
  if (c.depth) {
    init.Conv2d("depth_conv1", 1, c.conv1_filters, c.conv1_kernel);
    init.Conv2d("depth_conv2", c.conv1_filters, c.conv2_filters, c.conv2_kernel);
    init.Linear("depth_fc", c.DepthFlatten(), c.depth_latent);
    init.Lstm("depth_lstm", c.depth_latent + 1, c.depth_lstm_hidden, false);
    Attribute(&module_, "depth_height", static_cast<int64_t>(c.depth_height));
    Attribute(&module_, "depth_width", static_cast<int64_t>(c.depth_width));
    Attribute(&module_, "depth_input_pool", static_cast<int64_t>(c.depth_input_pool));
    Attribute(&module_, "depth_pool1", std::vector<int64_t>{c.pool1_h, c.pool1_w});
    Attribute(&module_, "depth_pool2", std::vector<int64_t>{c.pool2_h, c.pool2_w});
    Attribute(&module_, "depth_conv_dropout", c.conv_dropout);
  }
  // The classifier as the Sequential it was: Linear, ReLU, Dropout per hidden layer (indices
  // 0, 3, 6, ...), then the output Linear.
  int in = c.FusionWidth();
  for (size_t i = 0; i < c.classifier_hidden.size(); ++i) {
    init.Linear("classifier_" + std::to_string(3 * i), in, c.classifier_hidden[i]);
    Attribute(&module_, "classifier_" + std::to_string(3 * i) + "_dropout", c.classifier_dropout[i]);
    in = c.classifier_hidden[i];
  }
  init.Linear("classifier_" + std::to_string(3 * c.classifier_hidden.size()), in, c.num_classes);
  const int64_t imu_ch = c.imu_in - 1;
  module_.register_buffer("imu_mean", torch::zeros({imu_ch}));
  module_.register_buffer("imu_sd", torch::ones({imu_ch}));
  // Per landmark and coordinate [landmarks, 3] (broadcast over the rows' landmarks; models
  // saved before held [3], per coordinate only, which broadcast the same way).
  const int64_t landmarks = std::max<int64_t>(1, (c.face_in - 1) / 3);
  module_.register_buffer("face_mean", torch::zeros({landmarks, 3}));
  module_.register_buffer("face_sd", torch::ones({landmarks, 3}));
  module_.register_buffer("depth_stats", torch::tensor({0.0f, 1.0f}));
  Attribute(&module_, "modality_dropout", 0.0);
  module_.register_attribute("reachcast_config", c10::StringType::get(), c.ToJson().dump(2));
  module_.register_attribute("reachcast_classes", c10::StringType::get(), std::string("[]"));
  try {
    module_.define(TorchScriptSource(c));
  } catch (const c10::Error& e) {
    RC_CHECK(false, std::string("TorchScript compilation of the network (src/model/reachnet.py) failed: ") +
                        e.what_without_backtrace());
  }
}

std::shared_ptr<ReachNetImpl> ReachNetImpl::Load(const std::string& path) {
  torch::jit::Module m = LoadModuleFile(path, "a saved reachcast network");
  if (!m.hasattr("reachcast_config")) {
    throw InputError(path, "reachcast_config", "",
                     "a LibTorch archive without the network's configuration: written by a reachcast older than the "
                     "network's single definition (src/model/reachnet.py); train again (a run's reachnet.ts.pt still "
                     "replays)");
  }
  if (!m.find_method("fuse") || !m.hasattr("modality_dropout")) {
    throw InputError(path, "fuse", "",
                     "a network exported before its single definition (src/model/reachnet.py); train again");
  }
  ModelConfig c = ModelConfig::FromJson(m.attr("reachcast_config").toStringRef());
  for (const auto& p : m.parameters()) p.set_requires_grad(true);
  return std::shared_ptr<ReachNetImpl>(new ReachNetImpl(std::move(m), std::move(c)));
}

torch::Tensor ReachNetImpl::forward(const Batch& b) {
  // The plain interpreter: the graph executor's optimisations would re-profile and
  // specialise for every new window length, and add nothing to what ATen's operators cost.
  torch::jit::GraphOptimizerEnabledGuard plain(false);
  module_.setattr("modality_dropout", modality_dropout);
  return ForwardBatch(module_, b, "network");
}

void ReachNetImpl::SetNormalization(const std::vector<double>& im, const std::vector<double>& is,
                                    const std::vector<double>& fm, const std::vector<double>& fs, double dm,
                                    double ds) {
  torch::NoGradGuard g;
  auto t = [](const std::vector<double>& v) { return torch::tensor(std::vector<float>(v.begin(), v.end())); };
  auto set = [&](const char* name, const torch::Tensor& v) { module_.attr(name).toTensor().copy_(v); };
  if (!im.empty()) set("imu_mean", t(im));
  if (!is.empty()) set("imu_sd", t(is));
  // Landmarks: 3 values repeated for every landmark, or 3 per landmark.
  auto face = [&](const char* name, const std::vector<double>& v) {
    if (v.empty()) return;
    torch::Tensor dst = module_.attr(name).toTensor();
    if (v.size() == 3) {
      dst.copy_(t(v).view({1, 3}).expand_as(dst));
    } else if (static_cast<int64_t>(v.size()) == dst.numel()) {
      dst.copy_(t(v).view_as(dst));
    } else {
      throw InputError("normalization", name, std::to_string(v.size()) + " values",
                       "expected 3 (x, y, z) or 3 per landmark (" + std::to_string(dst.numel()) + ")");
    }
  };
  face("face_mean", fm);
  face("face_sd", fs);
  set("depth_stats", torch::tensor({static_cast<float>(dm), static_cast<float>(ds)}));
}

std::vector<torch::Tensor> ReachNetImpl::parameters() const {
  std::vector<torch::Tensor> out;
  for (const auto& p : module_.parameters()) out.push_back(p);
  return out;
}

long long ReachNetImpl::CountParameters(const std::string& prefix) const {
  long long n = 0;
  for (const auto& p : module_.named_parameters()) {
    if (p.name.compare(0, prefix.size(), prefix) == 0) n += p.value.numel();
  }
  return n;
}

void ReachNetImpl::train(bool on) { module_.train(on); }
bool ReachNetImpl::is_training() const { return module_.is_training(); }
void ReachNetImpl::to(const torch::Device& device) { module_.to(device); }

torch::Device ReachNetImpl::device() const {
  for (const auto& p : module_.parameters()) return p.device();
  return torch::kCPU;
}

void ReachNetImpl::CopyFrom(const ReachNetImpl& other, const std::string& source) {
  torch::NoGradGuard g;
  auto copy = [&](const std::string& name, torch::Tensor dst) {
    if (!other.module_.hasattr(name)) throw InputError(source, name, "", "missing: a network of another configuration");
    const torch::Tensor src = other.module_.attr(name).toTensor();
    if (!src.sizes().equals(dst.sizes())) {
      throw InputError(source, name, c10::str(src.sizes()),
                       "a network of another configuration (expected " + c10::str(dst.sizes()) + ")");
    }
    dst.copy_(src);
  };
  for (const auto& p : module_.named_parameters()) copy(p.name, p.value);
  for (const auto& b : module_.named_buffers()) copy(b.name, b.value);
}

std::string ReachNetImpl::Serialized() const { return ModuleBytes(module_, "network"); }

namespace {
double LstmMacs(int in, int hidden, int steps, int directions) {
  return static_cast<double>(directions) * steps * 4.0 * hidden * (in + hidden);
}
double AttentionMacs(int e, int t) { return 4.0 * t * e * e + 2.0 * t * t * e; }
}  // namespace

ModelInfo DescribeModel(const ModelConfig& c, int frames, int samples) {
  ModelInfo info;
  ReachNet net(c);
  long long total = net->CountParameters();
  double macs = 0;
  auto add = [&](const std::string& name, const std::string& prefix, long long paper) {
    info.branches.push_back({name, net->CountParameters(prefix), paper});
  };
  const bool paper = c.preset == Preset::kPaper;
  // The streaming predictor's decision when the IMU's last sample closes the window (export.h's
  // LogitsDirect; the face and depth contributions ran when their windows completed, the
  // rows' input projections on arrival): the IMU's reverse recurrence (W_hh h, a step per
  // row), the reverse half of its q/k/v projection, the attention, its time mean through
  // the output projection folded into the classifier's first layer, then the classifier's
  // other layers. (Without an IMU branch a camera frame closes the window, and the camera
  // branches' contributions are the decision's.)
  double decision_macs = 0, decision_params = 0;
  const double l1 = c.classifier_hidden.empty() ? c.num_classes : c.classifier_hidden.front();
  auto sequence = [&](int in, int hidden, int steps, bool at_decision) {
    const double attention = AttentionMacs(2 * hidden, steps);
    macs += LstmMacs(in, hidden, steps, 2) + attention;
    if (!at_decision) return;
    const double h = hidden, e = 2.0 * hidden;
    decision_macs += steps * 4.0 * h * h + steps * 3.0 * e * h + 2.0 * steps * steps * e + l1 * e;
    decision_params += 4.0 * h * h + 4.0 * h + 3.0 * e * h + 3.0 * e + l1 * e + l1;
  };
  if (c.face) {
    add("face", "face_", paper ? 44554241 : 0);
    sequence(c.face_in, c.face_hidden, frames, !c.imu);
  }
  if (c.imu) {
    add("motion", "imu_", paper ? 2139137 : 0);
    sequence(c.imu_in, c.imu_hidden, samples, true);
  }
  if (c.depth) {
    add("depth", "depth_", paper ? 204509720 : 0);
    int h = c.depth_height / c.depth_input_pool, w = c.depth_width / c.depth_input_pool;
    const int h1 = h - c.conv1_kernel + 1, w1 = w - c.conv1_kernel + 1;
    double per_frame = static_cast<double>(h1) * w1 * c.conv1_filters * c.conv1_kernel * c.conv1_kernel;
    const int h2 = h1 / c.pool1_h - c.conv2_kernel + 1, w2 = w1 / c.pool1_w - c.conv2_kernel + 1;
    per_frame += static_cast<double>(h2) * w2 * c.conv2_filters * c.conv1_filters * c.conv2_kernel * c.conv2_kernel;
    per_frame += static_cast<double>(c.DepthFlatten()) * c.depth_latent;
    macs += frames * per_frame + LstmMacs(c.depth_latent + 1, c.depth_lstm_hidden, frames, 1);
    if (!c.imu) {  // a camera frame closes the window: the depth contribution is the decision's
      decision_macs += l1 * c.depth_lstm_hidden;
      decision_params += l1 * c.depth_lstm_hidden;
    }
  }
  add("classifier", "classifier_", 0);
  int in = c.FusionWidth();
  double classifier_macs = 0;
  for (int hdim : c.classifier_hidden) {
    classifier_macs += static_cast<double>(in) * hdim;
    in = hdim;
  }
  classifier_macs += static_cast<double>(in) * c.num_classes;
  macs += classifier_macs;
  // The first layer's share is the branches' (above); the other layers run at the decision.
  decision_macs += classifier_macs - static_cast<double>(c.FusionWidth()) * l1;
  decision_params += static_cast<double>(net->CountParameters("classifier_")) - (c.FusionWidth() + 1.0) * l1;
  info.decision_flops = 2.0 * decision_macs;
  info.decision_weight_bytes = 4.0 * decision_params;
  info.branches.push_back({"total", total, paper && c.face && c.imu && c.depth ? 282930211 : 0});
  info.flops_per_prediction = 2.0 * macs;
  info.weight_bytes = 4.0 * total;
  return info;
}

}  // namespace reachcast::model
