#include "reachcast/model/export.h"

#include <torch/script.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/core/error.h"

namespace fs = std::filesystem;

namespace reachcast::model {
namespace {

// "face.attention.out_proj.weight" -> "face_attention_out_proj_weight"
std::string Attr(std::string key) {
  for (char& ch : key) {
    if (ch == '.') ch = '_';
  }
  return key;
}

std::string LstmParams(const std::string& prefix, bool bidirectional) {
  std::string s = "[";
  const char* names[] = {"weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"};
  for (int dir = 0; dir < (bidirectional ? 2 : 1); ++dir) {
    for (const char* n : names) {
      if (s.size() > 1) s += ", ";
      s += "self." + prefix + "_lstm_" + n + (dir ? "_reverse" : "");
    }
  }
  return s + "]";
}

// A sequence branch: bidirectional LSTM, multi-head self-attention written out (the
// arithmetic of torch.nn.MultiheadAttention without masks), mean over time.
std::string SequenceMethod(const std::string& name, int hidden, int heads) {
  const int e = 2 * hidden, hd = e / heads;
  std::ostringstream s;
  s.precision(17);
  s << "def branch_" << name << "(self, x):\n"
    << "    b = x.size(0)\n"
    << "    t = x.size(1)\n"
    << "    h0 = x.new_zeros([2, b, " << hidden << "])\n"
    << "    out = torch.lstm(x, [h0, h0], " << LstmParams(name, true) << ", True, 1, 0.0, False, True, True)\n"
    << "    seq = out[0].transpose(0, 1)\n"
    << "    qkv = torch.linear(seq, self." << name << "_attention_in_proj_weight, self." << name
    << "_attention_in_proj_bias)\n"
    << "    q = qkv.narrow(2, 0, " << e << ").contiguous().view([t, b * " << heads << ", " << hd << "]).transpose(0, 1)\n"
    << "    k = qkv.narrow(2, " << e << ", " << e << ").contiguous().view([t, b * " << heads << ", " << hd
    << "]).transpose(0, 1)\n"
    << "    v = qkv.narrow(2, " << 2 * e << ", " << e << ").contiguous().view([t, b * " << heads << ", " << hd
    << "]).transpose(0, 1)\n"
    << "    w = torch.softmax(torch.bmm(q * " << 1.0 / std::sqrt(static_cast<double>(hd)) << ", k.transpose(1, 2)), -1)\n"
    << "    a = torch.bmm(w, v).transpose(0, 1).contiguous().view([t, b, " << e << "])\n"
    << "    a = torch.linear(a, self." << name << "_attention_out_proj_weight, self." << name
    << "_attention_out_proj_bias)\n"
    << "    return a.mean(0)\n";
  return s.str();
}

std::string DepthMethod(const ModelConfig& c) {
  std::ostringstream s;
  const int hw = c.depth_width * c.depth_height;
  s << "def branch_depth(self, rows):\n"
    << "    b = rows.size(0)\n"
    << "    t = rows.size(1)\n"
    << "    x = rows.narrow(2, 0, " << hw << ").reshape([b * t, 1, " << c.depth_height << ", " << c.depth_width << "])\n";
  if (c.depth_input_pool > 1) {
    s << "    x = torch.avg_pool2d(x, [" << c.depth_input_pool << ", " << c.depth_input_pool << "])\n";
  }
  s << "    x = torch.max_pool2d(torch.relu(torch.conv2d(x, self.depth_conv1_weight, self.depth_conv1_bias)), [" << c.pool1_h
    << ", " << c.pool1_w << "])\n"
    << "    x = torch.max_pool2d(torch.relu(torch.conv2d(x, self.depth_conv2_weight, self.depth_conv2_bias)), [" << c.pool2_h
    << ", " << c.pool2_w << "])\n"
    << "    latent = torch.relu(torch.linear(x.flatten(1), self.depth_fc_weight, self.depth_fc_bias)).reshape([b, t, "
    << c.depth_latent << "])\n"
    << "    seq = torch.cat([latent, rows.narrow(2, " << hw << ", 1)], 2)\n"
    << "    h0 = rows.new_zeros([1, b, " << c.depth_lstm_hidden << "])\n"
    << "    out = torch.lstm(seq, [h0, h0], " << LstmParams("depth", false) << ", True, 1, 0.0, False, False, True)\n"
    << "    return out[1].squeeze(0)\n";
  return s.str();
}

}  // namespace

std::string TorchScriptSource(const ModelConfig& c) {
  std::ostringstream s;
  if (c.face) s << SequenceMethod("face", c.face_hidden, c.face_heads) << "\n";
  if (c.imu) s << SequenceMethod("imu", c.imu_hidden, c.imu_heads) << "\n";
  if (c.depth) s << DepthMethod(c) << "\n";
  s << "def forward(self, face, imu, depth):\n"
    << "    parts = []\n";
  if (c.face) {
    const int k = c.face_in - 1;
    s << "    xyz = face.narrow(2, 0, " << k << ")\n"
      << "    present = (xyz.abs().sum(2, True) > 0).type_as(xyz)\n"
      << "    n = ((xyz.reshape([xyz.size(0), xyz.size(1), " << k / 3 << ", 3]) - self.face_mean) / self.face_sd)"
      << ".reshape([xyz.size(0), xyz.size(1), " << k << "]) * present\n"
      << "    parts.append(self.branch_face(torch.cat([n, face.narrow(2, " << k << ", 1)], 2)))\n";
  }
  if (c.imu) {
    const int k = c.imu_in - 1;
    s << "    m = (imu.narrow(2, 0, " << k << ") - self.imu_mean) / self.imu_sd\n"
      << "    parts.append(self.branch_imu(torch.cat([m, imu.narrow(2, " << k << ", 1)], 2)))\n";
  }
  if (c.depth) {
    const int hw = c.depth_width * c.depth_height;
    s << "    d = depth.narrow(2, 0, " << hw << ")\n"
      << "    dn = (d - self.depth_stats[0]) / self.depth_stats[1] * (d > 0).type_as(d)\n"
      << "    parts.append(self.branch_depth(torch.cat([dn, depth.narrow(2, " << hw << ", 1)], 2)))\n";
  }
  s << "    x = torch.cat(parts, 1)\n";
  // The classifier: Linear, ReLU, Dropout (identity at inference) repeated, then Linear.
  size_t layer = 0;
  for (size_t i = 0; i < c.classifier_hidden.size(); ++i, layer += 3) {
    s << "    x = torch.relu(torch.linear(x, self.classifier_" << layer << "_weight, self.classifier_" << layer
      << "_bias))\n";
  }
  s << "    return torch.linear(x, self.classifier_" << layer << "_weight, self.classifier_" << layer << "_bias)\n";
  return s.str();
}

void ExportTorchScript(ReachNet& net, const std::vector<std::string>& classes, const std::string& path) {
  torch::NoGradGuard guard;
  torch::jit::Module m("reachcast.ReachNet");
  for (const auto& p : net->named_parameters()) {
    if (p.value().defined()) m.register_parameter(Attr(p.key()), p.value().detach().cpu().clone(), false);
  }
  for (const auto& b : net->named_buffers()) {
    if (b.value().defined()) m.register_buffer(Attr(b.key()), b.value().detach().cpu().clone());
  }
  m.register_attribute("reachcast_config", c10::StringType::get(), net->config.ToJson());
  m.register_attribute("reachcast_classes", c10::StringType::get(), nlohmann::json(classes).dump());
  try {
    m.define(TorchScriptSource(net->config));
  } catch (const c10::Error& e) {
    RC_CHECK(false, std::string("TorchScript compilation of the exported network failed: ") + e.what_without_backtrace());
  }
  m.eval();
  const std::string tmp = path + ".partial";
  try {
    m.save(tmp);
  } catch (const c10::Error& e) {
    throw InputError(path, "", "", std::string("cannot write the TorchScript module: ") + e.what_without_backtrace());
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  if (ec) throw InputError(path, "", "", "cannot move the module into place: " + ec.message());
}

void WriteBatchFiles(const Batch& b, const std::string& dir) {
  nlohmann::json shapes = nlohmann::json::object();
  for (auto [name, t] : {std::pair<std::string, torch::Tensor>{"face", b.face}, {"imu", b.imu}, {"depth", b.depth}}) {
    if (!t.defined()) continue;
    shapes[name] = t.sizes().vec();
    const auto ct = t.to(torch::kFloat).contiguous().cpu();
    const std::string path = (fs::path(dir) / (name + ".f32")).string();
    std::ofstream f(path, std::ios::binary);
    f.write(reinterpret_cast<const char*>(ct.data_ptr<float>()), static_cast<std::streamsize>(ct.numel() * 4));
    if (!f) throw InputError(path, "", "", "cannot write");
  }
  std::ofstream f((fs::path(dir) / "shapes.json").string());
  f << shapes.dump();
  if (!f) throw InputError((fs::path(dir) / "shapes.json").string(), "", "", "cannot write");
}

ScriptedReachNet::ScriptedReachNet(const std::string& path) {
  if (!fs::exists(path)) throw InputError(path, "", "", "no such file");
  try {
    module_ = std::make_unique<torch::jit::Module>(torch::jit::load(path));
  } catch (const c10::Error& e) {
    throw InputError(path, "", "", std::string("not a TorchScript module: ") + e.what_without_backtrace());
  }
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
}

ScriptedReachNet::~ScriptedReachNet() = default;

torch::Tensor ScriptedReachNet::Logits(const Batch& b) {
  torch::NoGradGuard guard;
  auto arg = [](const torch::Tensor& t) { return t.defined() ? t : torch::empty({0}); };
  return module_->forward({arg(b.face), arg(b.imu), arg(b.depth)}).toTensor();
}

}  // namespace reachcast::model
