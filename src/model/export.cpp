// The deployment artefact (export.h): the network, the trees or their blend written as one
// TorchScript module with the classes, the window and the choice that made it.
#include "reachcast/model/export.h"
#include "reachcast/core/json_text.h"

#include <torch/script.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/core/atomic_file.h"
#include "reachcast/model/parameters.h"
#include "reachcast/core/error.h"
#include "direct.h"
#include "module_file.h"

namespace fs = std::filesystem;

namespace reachcast::model {
void ExportTorchScript(ReachNet& net, const std::vector<std::string>& classes, const std::string& path,
                       const DeployInfo& info) {
  RC_CHECK(info.kind == DeployKind::kNetwork, "ExportTorchScript writes a network; ExportDeployed the others");
  ExportDeployed(&net, nullptr, net->config, classes, info, path);
}

void WriteBatchFiles(const Batch& b, const std::string& dir) {
  nlohmann::json shapes = nlohmann::json::object();
  for (auto [name, t] : {std::pair<std::string, torch::Tensor>{"face", b.face_lengths},
                         {"imu", b.imu_lengths},
                         {"depth", b.depth_lengths}}) {
    if (!t.defined()) continue;
    const auto v = t.to(torch::kLong).contiguous().cpu();
    shapes["lengths"][name] = std::vector<int64_t>(v.data_ptr<int64_t>(), v.data_ptr<int64_t>() + v.numel());
  }
  for (auto [name, t] : {std::pair<std::string, torch::Tensor>{"face", b.face}, {"imu", b.imu}, {"depth", b.depth}}) {
    if (!t.defined()) continue;
    shapes[name] = t.sizes().vec();
    const auto ct = t.to(torch::kFloat).contiguous().cpu();
    WriteFileAtomic((fs::path(dir) / (name + ".f32")).string(), [&](std::ostream& f) {
      f.write(reinterpret_cast<const char*>(ct.data_ptr<float>()), static_cast<std::streamsize>(ct.numel() * 4));
    });
  }
  WriteFileAtomic((fs::path(dir) / "shapes.json").string(), JsonText(shapes, (fs::path(dir) / "shapes.json").string()));
}

ScriptedReachNet::ScriptedReachNet(const std::string& path)
    : ScriptedReachNet(std::make_unique<torch::jit::Module>(LoadModuleFile(path, "a TorchScript module")), path) {}

ScriptedReachNet::ScriptedReachNet(std::unique_ptr<torch::jit::Module> module, const std::string& path)
    : path_(path), module_(std::move(module)) {
  if (!module_->hasattr("reachcast_config") || !module_->hasattr("reachcast_classes")) {
    throw InputError(path, "reachcast_config", "", "a TorchScript module, but not one `reachcast export` wrote");
  }
  config_ = ModelConfig::FromJson(module_->attr("reachcast_config").toStringRef());
  try {
    classes_ = nlohmann::json::parse(module_->attr("reachcast_classes").toStringRef()).get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "reachcast_classes", module_->attr("reachcast_classes").toStringRef(), e.what());
  }
  module_->eval();
  for (const std::string& method : StreamingMethods(config_)) {
    if (!module_->find_method(method)) {
      throw InputError(path, method, "",
                       "the artefact predates the streaming methods; export it again (reachcast model export)");
    }
  }
  LoadDirect();
}

std::vector<std::string> ScriptedReachNet::StreamingMethods(const ModelConfig& c) {
  std::vector<std::string> m = {"forward_streamed", "classify"};
  for (Branch b : kAllBranches) {
    if (!c.Modalities().Has(b)) continue;
    if (b != Branch::kDepth) m.push_back(MethodName(b, BranchMethod::kPrepare));
    m.push_back(MethodName(b, BranchMethod::kFwd));
  }
  if (c.face && c.face_relative) m.push_back("face_prepare_from");
  if (c.depth) m.push_back(c.depth_relative ? "depth_frames_relative" : "depth_frames");
  return m;
}

torch::Tensor ScriptedReachNet::Prepare(Branch branch, const torch::Tensor& rows, const torch::Tensor& first) {
  torch::NoGradGuard guard;
  RC_CHECK(branch != Branch::kDepth, "depth rows need no preparation");
  if (branch == Branch::kFace && config_.face_relative) {
    RC_CHECK(first.defined(), "a face_relative model's rows need the window's first row with landmarks");
    return module_->get_method("face_prepare_from")({rows, first}).toTensor();
  }
  return module_->get_method(MethodName(branch, BranchMethod::kPrepare))({rows}).toTensor();
}

torch::Tensor ScriptedReachNet::LogitsStreamed(const Streamed& s) {
  torch::NoGradGuard guard;
  return module_
      ->get_method("forward_streamed")(
          {OrEmpty(s.face_x), OrEmpty(s.face_fwd), OrEmpty(s.imu_x), OrEmpty(s.imu_fwd), OrEmpty(s.depth_h)})
      .toTensor();
}

torch::Tensor ScriptedReachNet::Logits(const Batch& b) {
  torch::NoGradGuard guard;
  return ForwardBatch(*module_, b, path_);
}

}  // namespace reachcast::model
