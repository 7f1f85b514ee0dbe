// The networks (networks.h): the module made from the tensor table (parameters.h) and the
// definition (reachnet.ts.in), trained, loaded and saved.
#include "reachcast/model/networks.h"

#include <torch/csrc/jit/runtime/graph_executor.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <nlohmann/json.hpp>

#include "reachcast/core/error.h"
#include "module_file.h"
#include "reachcast/model/parameters.h"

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

// A tensor of the table (parameters.h) made as LibTorch's layer makes it (its
// reset_parameters), drawing from torch's generator as that layer does.
torch::Tensor Make(const TensorSpec& s) {
  torch::Tensor t = torch::empty(s.shape);
  switch (s.init) {
    case Init::kUniform: torch::nn::init::uniform_(t, -s.bound, s.bound); break;
    case Init::kKaimingUniform: torch::nn::init::kaiming_uniform_(t, std::sqrt(5)); break;
    case Init::kXavierUniform: torch::nn::init::xavier_uniform_(t); break;
    case Init::kUniformThenZero:
      torch::nn::init::uniform_(t, -s.bound, s.bound);
      torch::nn::init::constant_(t, 0.0);
      break;
    case Init::kValues:
      if (s.values.empty()) {
        t.fill_(s.value);
      } else {
        t = torch::tensor(s.values).view(s.shape);
      }
      break;
  }
  return t;
}

// The table's tensors made in the order of the generator's draws, registered in the table's
// order (the order LibTorch's layers list their named_parameters()).
void MakeTensors(const std::vector<TensorSpec>& specs, torch::jit::Module* m) {
  std::vector<size_t> order(specs.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return specs[a].draw >= 0 && (specs[b].draw < 0 || specs[a].draw < specs[b].draw);
  });
  std::vector<torch::Tensor> made(specs.size());
  for (size_t i : order) made[i] = Make(specs[i]);
  for (size_t i = 0; i < specs.size(); ++i) {
    if (specs[i].buffer) {
      m->register_buffer(specs[i].name, made[i]);
    } else {
      m->register_parameter(specs[i].name, made[i].set_requires_grad(true), false);
    }
  }
}

void SetAttribute(const AttributeSpec& a, torch::jit::Module* m) {
  switch (a.type) {
    case AttributeSpec::Type::kInt: m->register_attribute(a.name, c10::IntType::get(), a.integer); break;
    case AttributeSpec::Type::kFloat: m->register_attribute(a.name, c10::FloatType::get(), a.real); break;
    case AttributeSpec::Type::kInts:
      m->register_attribute(a.name, c10::ListType::ofInts(), c10::List<int64_t>(a.integers));
      break;
  }
}

std::string BufferName(Block b, Role r) { return TensorName({b, Layer::kNone, r}); }

}  // namespace

ReachNetImpl::ReachNetImpl(const ModelConfig& c) : config(c), module_("reachcast.ReachNet") {
  SettingProblem err;
  RC_CHECK(c.IsValid(&err), err.Text());
  torch::NoGradGuard no_grad;
  module_.register_attribute("training", c10::BoolType::get(), true);  // a new module trains, as nn::Module's
  MakeTensors(NetworkTensors(c), &module_);
  for (const AttributeSpec& a : NetworkAttributes(c)) SetAttribute(a, &module_);
  module_.register_attribute("modality_dropout", c10::FloatType::get(), 0.0);
  module_.register_attribute("reachcast_config", c10::StringType::get(), c.ToJson().dump(2));
  module_.register_attribute("reachcast_classes", c10::StringType::get(), std::string("[]"));
  try {
    module_.define(TorchScriptSource(c));
  } catch (const c10::Error& e) {
    RC_CHECK(false, std::string("TorchScript compilation of the network (src/model/reachnet.ts.in) failed: ") +
                        e.what_without_backtrace());
  }
}

std::shared_ptr<ReachNetImpl> ReachNetImpl::Load(const std::string& path) {
  torch::jit::Module m = LoadModuleFile(path, "a saved reachcast network");
  if (!m.hasattr("reachcast_config")) {
    throw InputError(
        path, "reachcast_config", "",
        "a LibTorch archive without the network's configuration: written by a reachcast older than the "
        "network's single definition (src/model/reachnet.ts.in); train again (a run's reachnet.ts.pt still "
        "replays)");
  }
  if (!m.find_method("fuse") || !m.hasattr("modality_dropout")) {
    throw InputError(path, "fuse", "",
                     "a network exported before its single definition (src/model/reachnet.ts.in); train again");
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
  auto set = [&](const std::string& name, const torch::Tensor& v) { module_.attr(name).toTensor().copy_(v); };
  if (!im.empty()) set(BufferName(Block::kImu, Role::kMean), t(im));
  if (!is.empty()) set(BufferName(Block::kImu, Role::kSd), t(is));
  // Landmarks: 3 values repeated for every landmark, or 3 per landmark.
  auto face = [&](const std::string& name, const std::vector<double>& v) {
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
  face(BufferName(Block::kFace, Role::kMean), fm);
  face(BufferName(Block::kFace, Role::kSd), fs);
  set(BufferName(Block::kDepth, Role::kStats), torch::tensor({static_cast<float>(dm), static_cast<float>(ds)}));
}

std::vector<torch::Tensor> ReachNetImpl::parameters() const {
  std::vector<torch::Tensor> out;
  for (const auto& p : module_.parameters()) out.push_back(p);
  return out;
}

long long ReachNetImpl::CountParameters(std::optional<Block> block) const {
  long long n = 0;
  for (const TensorSpec& s : NetworkTensors(config)) {
    if (s.buffer || (block && s.key.block != *block)) continue;
    const std::string legacy = LegacyTensorName(s.key, config);
    const std::string& name = module_.hasattr(s.name) || legacy.empty() ? s.name : legacy;
    if (module_.hasattr(name)) n += module_.attr(name).toTensor().numel();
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
  // The other's tensor of each name, or of its name before the table (a checkpoint written
  // by an earlier version).
  std::map<std::string, std::string> legacy;
  for (const TensorSpec& s : NetworkTensors(config)) legacy[s.name] = LegacyTensorName(s.key, config);
  auto copy = [&](const std::string& name, torch::Tensor dst) {
    const std::string& old = legacy[name];
    const std::string& from = other.module_.hasattr(name) || old.empty() ? name : old;
    if (!other.module_.hasattr(from)) throw InputError(source, name, "", "missing: a network of another configuration");
    const torch::Tensor src = other.module_.attr(from).toTensor();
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

}  // namespace reachcast::model
