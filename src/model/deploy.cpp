// The deployed model's artefact (deploy.h): one TorchScript file that holds a network, trees or
// a blend of both with what was deployed and why, written and read in one place so that
// `train`, `model export`, replay, the nodes and the Python package agree on it.
#include "reachcast/model/deploy.h"

#include <torch/script.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "module_file.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/model/export.h"

namespace reachcast::model {

namespace {

constexpr const char* kDeployAttr = "reachcast_deploy";
constexpr const char* kTreesAttr = "reachcast_trees";

// The trees' artefact needs a module to be a TorchScript file: one holding only attributes,
// whose forward says where the trees run.
torch::jit::Module TreesCarrier() {
  torch::jit::Module m("__torch__.reachcast.Trees");
  m.define(R"(
def forward(self, face: Tensor, imu: Tensor, depth: Tensor) -> Tensor:
    assert False, "this reachcast artefact holds gradient-boosted trees (its reachcast_trees attribute, XGBoost UBJSON): run it with reachcast evaluate, replay or node"
    return face
)");
  return m;
}

void SetString(torch::jit::Module* m, const std::string& name, const std::string& value) {
  if (m->hasattr(name)) {
    m->setattr(name, value);
  } else {
    m->register_attribute(name, c10::StringType::get(), value);
  }
}

std::string Seconds(double s) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.3f s", s);
  return b;
}

}  // namespace

std::string_view DeployKindName(DeployKind k) {
  switch (k) {
    case DeployKind::kTrees: return "trees";
    case DeployKind::kBlend: return "blend";
    case DeployKind::kNetwork: break;
  }
  return "network";
}

std::optional<DeployKind> DeployKindFromName(const std::string& name) {
  for (DeployKind k : {DeployKind::kNetwork, DeployKind::kTrees, DeployKind::kBlend}) {
    if (DeployKindName(k) == name) return k;
  }
  return std::nullopt;
}

nlohmann::ordered_json DeployInfo::ToJson() const {
  nlohmann::ordered_json j;
  j["kind"] = std::string(DeployKindName(kind));
  if (kind == DeployKind::kBlend) j["network_weight"] = network_weight;
  j["window_s"] = window_s;
  if (anytime_max_s > 0) j["anytime_s"] = {anytime_min_s, anytime_max_s};
  if (HasTrees()) j["trees_features"] = trees_features.ToJson();
  j["chosen"] = chosen;
  return j;
}

DeployInfo DeployInfo::FromJson(const nlohmann::json& j, const std::string& file) {
  DeployInfo d;
  try {
    const std::string kind = j.at("kind").get<std::string>();
    const auto k = DeployKindFromName(kind);
    if (!k) throw InputError(file, "reachcast_deploy.kind", kind, "expected network, trees or blend");
    d.kind = *k;
    d.network_weight = d.kind == DeployKind::kBlend ? j.at("network_weight").get<double>() : 1.0;
    d.window_s = j.at("window_s").get<double>();
    if (j.contains("anytime_s")) {
      d.anytime_min_s = j.at("anytime_s").at(0).get<double>();
      d.anytime_max_s = j.at("anytime_s").at(1).get<double>();
    }
    if (d.HasTrees()) d.trees_features = TreeFeatureSpec::FromJson(j.at("trees_features"), file);
    if (j.contains("chosen")) d.chosen = j.at("chosen");
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file, kDeployAttr, e.what(), "not a deployment description");
  }
  if (!(d.network_weight > 0 && d.network_weight <= 1)) {
    throw InputError(file, "reachcast_deploy.network_weight", std::to_string(d.network_weight), "must be in (0, 1]");
  }
  if (!(d.window_s >= 0 && d.window_s < 3600) || !(d.anytime_min_s >= 0 && d.anytime_max_s >= d.anytime_min_s)) {
    throw InputError(file, "reachcast_deploy.window_s", std::to_string(d.window_s), "not a window in seconds");
  }
  return d;
}

bool DeployInfo::TrainedOn(double window) const { return window_s > 0 && std::fabs(window - window_s) < 1e-6; }

bool DeployInfo::Covers(double window) const {
  return TrainedOn(window) ||
         (window_s > 0 && anytime_max_s > 0 && window >= anytime_min_s - 1e-6 && window <= anytime_max_s + 1e-6);
}

void ExportDeployed(ReachNet* net, const TreeModel* trees, const ModelConfig& config,
                    const std::vector<std::string>& classes, const DeployInfo& info, const std::string& path) {
  torch::NoGradGuard guard;
  RC_CHECK(!info.HasNetwork() || net, "a network or blend artefact needs the network");
  RC_CHECK(!info.HasTrees() || (trees && trees->defined()), "a trees or blend artefact needs the trees");
  torch::jit::Module m;
  if (info.HasNetwork()) {
    // The network's own module, copied (with a type of its own, so that the trained network is
    // left as it is), on the CPU, without gradients, in inference mode.
    m = (*net)->module().clone();
    m.to(torch::kCPU);
    for (const auto& p : m.parameters()) p.set_requires_grad(false);
    m.setattr("modality_dropout", 0.0);
  } else {
    m = TreesCarrier();
    SetString(&m, "reachcast_config", config.ToJson().dump());
  }
  SetString(&m, "reachcast_classes", nlohmann::json(classes).dump());
  SetString(&m, kDeployAttr, info.ToJson().dump());
  if (info.HasTrees()) {
    const std::string bytes = trees->Bytes();
    torch::Tensor t = torch::empty({static_cast<int64_t>(bytes.size())}, torch::kUInt8);
    std::memcpy(t.data_ptr<uint8_t>(), bytes.data(), bytes.size());
    if (m.hasattr(kTreesAttr)) {
      m.setattr(kTreesAttr, t);
    } else {
      m.register_attribute(kTreesAttr, c10::TensorType::get(), t);
    }
  }
  m.eval();
  WriteFileAtomic(path, ModuleBytes(m, path));
}

DeployedModel::DeployedModel(const std::string& path) : path_(path) {
  auto module = std::make_unique<torch::jit::Module>(LoadModuleFile(path, "a TorchScript module"));
  if (!module->hasattr("reachcast_config") || !module->hasattr("reachcast_classes")) {
    throw InputError(path, "reachcast_config", "", "a TorchScript module, but not one `reachcast export` wrote");
  }
  described_ = module->hasattr(kDeployAttr);
  if (described_) {
    const std::string text = module->attr(kDeployAttr).toStringRef();
    try {
      info_ = DeployInfo::FromJson(nlohmann::json::parse(text), path);
    } catch (const nlohmann::json::exception& e) {
      throw InputError(path, kDeployAttr, text.substr(0, 80), e.what());
    }
  }  // else: an artefact from before the deployment description, a network of unknown window
  config_ = ModelConfig::FromJson(module->attr("reachcast_config").toStringRef());
  try {
    classes_ = nlohmann::json::parse(module->attr("reachcast_classes").toStringRef()).get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "reachcast_classes", module->attr("reachcast_classes").toStringRef(), e.what());
  }
  if (info_.HasTrees()) {
    if (!module->hasattr(kTreesAttr) || !module->attr(kTreesAttr).isTensor()) {
      throw InputError(
          path, kTreesAttr, "missing",
          "the artefact says it holds trees (" + std::string(DeployKindName(info_.kind)) + ") but has none");
    }
    const torch::Tensor t = module->attr(kTreesAttr).toTensor().contiguous();
    const std::string bytes(reinterpret_cast<const char*>(t.data_ptr<uint8_t>()), static_cast<size_t>(t.numel()));
    trees_ = std::make_unique<TreeModel>(
        TreeModel::FromBytes(bytes, info_.trees_features, static_cast<int>(classes_.size()), path));
  }
  if (info_.HasNetwork()) network_ = std::make_shared<ScriptedReachNet>(std::move(module), path);
}

DeployedModel::~DeployedModel() = default;

torch::Tensor DeployedModel::Combine(const torch::Tensor& network_probs, const Batch& window) const {
  return Mix(network_probs, trees_ ? trees_->Predict(window) : torch::Tensor());
}

torch::Tensor DeployedModel::Mix(const torch::Tensor& network_probs, const torch::Tensor& trees_probs) const {
  switch (info_.kind) {
    case DeployKind::kNetwork: return network_probs;
    case DeployKind::kTrees: return trees_probs;
    case DeployKind::kBlend: break;
  }
  RC_CHECK(network_probs.sizes() == trees_probs.sizes() && network_probs.dim() == 2, "two [B, K] probabilities");
  const torch::Tensor a = network_probs.to(torch::kFloat).contiguous(), b = trees_probs.to(torch::kFloat).contiguous();
  torch::Tensor out = torch::empty_like(a);
  const int64_t k = a.size(1);
  for (int64_t i = 0; i < a.size(0); ++i) {
    MixOne(a.data_ptr<float>() + i * k, b.data_ptr<float>() + i * k, out.data_ptr<float>() + i * k);
  }
  return out;
}

void DeployedModel::MixOne(const float* network_probs, const float* trees_probs, float* out) const {
  const size_t k = classes_.size();
  switch (info_.kind) {
    case DeployKind::kNetwork: std::copy(network_probs, network_probs + k, out); return;
    case DeployKind::kTrees: std::copy(trees_probs, trees_probs + k, out); return;
    case DeployKind::kBlend: break;
  }
  // w p_network + (1 - w) p_trees, each product and the sum rounded to float.
  const float w = static_cast<float>(info_.network_weight), v = static_cast<float>(1.0 - info_.network_weight);
  for (size_t i = 0; i < k; ++i) {
    const float a = network_probs[i] * w, b = trees_probs[i] * v;
    out[i] = a + b;
  }
}

torch::Tensor DeployedModel::Probabilities(const Batch& b) const {
  torch::Tensor net;
  if (network_) net = torch::softmax(network_->Logits(b), 1);
  return Combine(net, b);
}

double DeployedWindow(const DeployInfo& info, const std::string& file, double asked, bool on_purpose,
                      bool* off_window) {
  *off_window = false;
  if (asked <= 0) {
    if (info.window_s > 0) return info.window_s;
    throw InputError(file, "reachcast_deploy.window_s", "not recorded",
                     "the artefact does not say which window it was trained on: export it again (reachcast model "
                     "export --run RUN), or give the window to decide at (--window)");
  }
  if (info.TrainedOn(asked)) return asked;
  if (!on_purpose) {
    throw InputError(file, "window", Seconds(asked),
                     info.window_s > 0 ? "the model was trained on windows of " + Seconds(info.window_s) +
                                             ": decide at its window, or give --window on purpose (its decisions "
                                             "are then marked off the trained window)"
                                       : "the artefact does not record its window");
  }
  *off_window = true;
  return asked;
}

}  // namespace reachcast::model
