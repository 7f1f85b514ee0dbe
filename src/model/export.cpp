#include "reachcast/model/export.h"
#include "reachcast/core/json_text.h"

#include <torch/script.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "direct.h"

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

// The four LSTM parameters of one direction, as torch.lstm takes them.
std::string LstmParams(const std::string& prefix, bool reverse) {
  std::string s = "[";
  const char* names[] = {"weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"};
  for (const char* n : names) {
    if (s.size() > 1) s += ", ";
    s += "self." + prefix + "_lstm_" + n + (reverse ? "_reverse" : "");
  }
  return s + "]";
}

// A sequence branch in the pieces the streaming predictor calls (docs/realtime.md):
//   <name>_fwd(x, h, c) -> (out, h, c): the forward direction of the bidirectional LSTM over
//       prepared rows, resumable from a state, so it can run as the rows arrive;
//   <name>_finish(x, fwd): the reverse direction over the whole window (torch.lstm's own
//       bidirectional layer runs it on the flipped sequence, as here), multi-head self-
//       attention written out (torch.nn.MultiheadAttention's arithmetic without masks) and
//       the mean over time;
//   branch_<name>(x): both, from a zero state.
// The multi-head self-attention over the two directions' outputs fwd and rev ([B, T, H]
// each), written out as torch.nn.MultiheadAttention computes it, into `a` [T, B, 2H]; with
// `masked`, keys where `valid` [B, T] is false are left out.
std::string Attention(const std::string& name, int hidden, int heads, bool masked) {
  const int e = 2 * hidden, hd = e / heads;
  std::ostringstream s;
  s.precision(17);
  s << "    seq = torch.cat([fwd, rev], 2).transpose(0, 1)\n"
    << "    qkv = torch.linear(seq, self." << name << "_attention_in_proj_weight, self." << name
    << "_attention_in_proj_bias)\n"
    << "    q = qkv.narrow(2, 0, " << e << ").contiguous().view([t, b * " << heads << ", " << hd << "]).transpose(0, 1)\n"
    << "    k = qkv.narrow(2, " << e << ", " << e << ").contiguous().view([t, b * " << heads << ", " << hd
    << "]).transpose(0, 1)\n"
    << "    v = qkv.narrow(2, " << 2 * e << ", " << e << ").contiguous().view([t, b * " << heads << ", " << hd
    << "]).transpose(0, 1)\n";
  if (masked) {
    s << "    scores = torch.bmm(q * " << 1.0 / std::sqrt(static_cast<double>(hd)) << ", k.transpose(1, 2))\n"
      << "    keys = valid.logical_not().repeat_interleave(" << heads << ", 0).unsqueeze(1)\n"
      << "    w = torch.softmax(scores.masked_fill(keys, float('-inf')), -1)\n";
  } else {
    s << "    w = torch.softmax(torch.bmm(q * " << 1.0 / std::sqrt(static_cast<double>(hd)) << ", k.transpose(1, 2)), -1)\n";
  }
  s << "    a = torch.bmm(w, v).transpose(0, 1).contiguous().view([t, b, " << e << "])\n"
    << "    a = torch.linear(a, self." << name << "_attention_out_proj_weight, self." << name
    << "_attention_out_proj_bias)\n";
  return s.str();
}

std::string SequenceMethods(const std::string& name, int hidden, int heads) {
  std::ostringstream s;
  s << "def " << name << "_fwd(self, x, h, c):\n"
    << "    out = torch.lstm(x, [h, c], " << LstmParams(name, false) << ", True, 1, 0.0, False, False, True)\n"
    << "    return out[0], out[1], out[2]\n\n"
    << "def " << name << "_finish(self, x, fwd):\n"
    << "    b = x.size(0)\n"
    << "    t = x.size(1)\n"
    << "    h0 = x.new_zeros([1, b, " << hidden << "])\n"
    << "    rev = torch.lstm(x.flip([1]), [h0, h0], " << LstmParams(name, true)
    << ", True, 1, 0.0, False, False, True)[0].flip([1])\n"
    << Attention(name, hidden, heads, false) << "    return a.mean(0)\n\n"
    << "def branch_" << name << "(self, x):\n"
    << "    h0 = x.new_zeros([1, x.size(0), " << hidden << "])\n"
    << "    f = self." << name << "_fwd(x, h0, h0)\n"
    << "    return self." << name << "_finish(x, f[0])\n\n"
    // Windows padded at the end, each `lengths` rows long (networks.cpp's masked path): the
    // reverse direction runs on each window reversed within its length, the padding is
    // masked as keys and left out of the time mean.
    << "def branch_" << name << "_masked(self, x, lengths):\n"
    << "    b = x.size(0)\n"
    << "    t = x.size(1)\n"
    << "    steps = torch.arange(t).unsqueeze(0)\n"
    << "    n = lengths.unsqueeze(1)\n"
    << "    valid = steps < n\n"
    << "    gi = torch.where(valid, n - 1 - steps, steps.expand_as(valid)).unsqueeze(2)\n"
    << "    h0 = x.new_zeros([1, b, " << hidden << "])\n"
    << "    fwd = torch.lstm(x, [h0, h0], " << LstmParams(name, false) << ", True, 1, 0.0, False, False, True)[0]\n"
    << "    xr = x.gather(1, gi.expand([b, t, x.size(2)]))\n"
    << "    rev = torch.lstm(xr, [h0, h0], " << LstmParams(name, true)
    << ", True, 1, 0.0, False, False, True)[0].gather(1, gi.expand([b, t, " << hidden << "]))\n"
    << Attention(name, hidden, heads, true) << "    m = valid.transpose(0, 1).unsqueeze(2).type_as(a)\n"
    << "    return (a * m).sum(0) / lengths.unsqueeze(1).type_as(a)\n";
  return s.str();
}

// The depth branch in pieces: depth_frames(pixels) [N, H*W] metres -> [N, latent]
// (normalisation, the CNN and the fully connected layer: one frame's work), depth_fwd(x, h, c)
// -> (out, h, c), the LSTM over rows [latent, elapsed] resumable from a state (both run as
// each frame arrives), and depth_finish(latents [B, T, latent], elapsed [B, T, 1]) -> the
// LSTM's last hidden state, from a zero state.
std::string DepthMethods(const ModelConfig& c) {
  std::ostringstream s;
  s << "def depth_frames(self, pixels):\n"
    << "    dn = (pixels - self.depth_stats[0]) / self.depth_stats[1] * (pixels > 0).type_as(pixels)\n"
    << "    return self.depth_cnn(dn)\n\n"
    // The change from the window's first frame (ModelConfig::depth_relative): first is that
    // frame's pixels, [1, H*W] or one per row.
    << "def depth_frames_relative(self, pixels, first):\n"
    << "    both = (pixels > 0).type_as(pixels) * (first > 0).type_as(pixels)\n"
    << "    return self.depth_cnn((pixels - first) / self.depth_stats[1] * both)\n\n"
    << "def depth_cnn(self, dn):\n"
    << "    x = dn.reshape([dn.size(0), 1, " << c.depth_height << ", " << c.depth_width << "])\n";
  if (c.depth_input_pool > 1) {
    s << "    x = torch.avg_pool2d(x, [" << c.depth_input_pool << ", " << c.depth_input_pool << "])\n";
  }
  s << "    x = torch.max_pool2d(torch.relu(torch.conv2d(x, self.depth_conv1_weight, self.depth_conv1_bias)), [" << c.pool1_h
    << ", " << c.pool1_w << "])\n"
    << "    x = torch.max_pool2d(torch.relu(torch.conv2d(x, self.depth_conv2_weight, self.depth_conv2_bias)), [" << c.pool2_h
    << ", " << c.pool2_w << "])\n"
    << "    return torch.relu(torch.linear(x.flatten(1), self.depth_fc_weight, self.depth_fc_bias))\n\n"
    << "def depth_fwd(self, x, h, c):\n"
    << "    out = torch.lstm(x, [h, c], " << LstmParams("depth", false) << ", True, 1, 0.0, False, False, True)\n"
    << "    return out[0], out[1], out[2]\n\n"
    << "def depth_finish(self, latents, elapsed):\n"
    << "    h0 = latents.new_zeros([1, latents.size(0), " << c.depth_lstm_hidden << "])\n"
    << "    return self.depth_fwd(torch.cat([latents, elapsed], 2), h0, h0)[1].squeeze(0)\n\n"
    << "def depth_finish_masked(self, latents, elapsed, lengths):\n"
    << "    h0 = latents.new_zeros([1, latents.size(0), " << c.depth_lstm_hidden << "])\n"
    << "    out = self.depth_fwd(torch.cat([latents, elapsed], 2), h0, h0)[0]\n"
    << "    last = (lengths - 1).view([-1, 1, 1]).expand([out.size(0), 1, out.size(2)])\n"
    << "    return out.gather(1, last).squeeze(1)\n";
  return s.str();
}

// Every frame's latent vector of a batch of depth rows `depth` [B, T, H*W + 1], as
// `latents` [B * T, latent] (from each frame's change against the window's first frame for
// a depth_relative model).
std::string DepthLatents(const ModelConfig& c) {
  const std::string hw = std::to_string(c.depth_width * c.depth_height);
  std::string s = "    b = depth.size(0)\n"
                  "    t = depth.size(1)\n"
                  "    pixels = depth.narrow(2, 0, " + hw + ")\n";
  if (c.depth_relative) {
    return s + "    latents = self.depth_frames_relative(pixels.reshape([b * t, " + hw +
           "]), pixels.narrow(1, 0, 1).expand([b, t, " + hw + "]).reshape([b * t, " + hw + "]))\n";
  }
  return s + "    latents = self.depth_frames(pixels.reshape([b * t, " + hw + "]))\n";
}

}  // namespace

std::string TorchScriptSource(const ModelConfig& c) {
  std::ostringstream s;
  if (c.face) {
    const int k = c.face_in - 1;
    s << SequenceMethods("face", c.face_hidden, c.face_heads) << "\n"
      << "def face_prepare(self, face):\n";
    if (c.face_relative) {
      // The window's first row with landmarks as the reference (networks.cpp).
      s << "    present = (face.narrow(2, 0, " << k << ").abs().sum(2) > 0).type_as(face)\n"
        << "    i = present.argmax(1).view([-1, 1, 1]).expand([face.size(0), 1, face.size(2)])\n"
        << "    return self.face_prepare_from(face, face.gather(1, i))\n\n"
        // Rows as they arrive, against a reference row `first` [B, 1, face_in] given by the
        // caller (the streaming predictor holds the window's first row with landmarks).
        << "def face_prepare_from(self, face, first):\n"
        << "    xyz = face.narrow(2, 0, " << k << ")\n"
        << "    present = (xyz.abs().sum(2, True) > 0).type_as(xyz)\n"
        << "    d = (xyz - first.narrow(2, 0, " << k << ")).reshape([xyz.size(0), xyz.size(1), " << k / 3 << ", 3])\n"
        << "    n = (d / self.face_sd).reshape([xyz.size(0), xyz.size(1), " << k << "]) * present\n";
    } else {
      s << "    xyz = face.narrow(2, 0, " << k << ")\n"
        << "    present = (xyz.abs().sum(2, True) > 0).type_as(xyz)\n"
        << "    n = ((xyz.reshape([xyz.size(0), xyz.size(1), " << k / 3 << ", 3]) - self.face_mean) / self.face_sd)"
        << ".reshape([xyz.size(0), xyz.size(1), " << k << "]) * present\n";
    }
    s << "    return torch.cat([n, face.narrow(2, " << k << ", 1)], 2)\n\n";
  }
  if (c.imu) {
    const int k = c.imu_in - 1;
    s << SequenceMethods("imu", c.imu_hidden, c.imu_heads) << "\n"
      << "def imu_prepare(self, imu):\n"
      << "    m = (imu.narrow(2, 0, " << k << ") - self.imu_mean) / self.imu_sd\n"
      << "    return torch.cat([m, imu.narrow(2, " << k << ", 1)], 2)\n\n";
  }
  if (c.depth) s << DepthMethods(c) << "\n";
  // The classifier: Linear, ReLU, Dropout (identity at inference) repeated, then Linear.
  s << "def classify(self, x):\n";
  size_t layer = 0;
  for (size_t i = 0; i < c.classifier_hidden.size(); ++i, layer += 3) {
    s << "    x = torch.relu(torch.linear(x, self.classifier_" << layer << "_weight, self.classifier_" << layer
      << "_bias))\n";
  }
  s << "    return torch.linear(x, self.classifier_" << layer << "_weight, self.classifier_" << layer << "_bias)\n\n";

  s << "def forward(self, face, imu, depth):\n"
    << "    parts = []\n";
  if (c.face) s << "    parts.append(self.branch_face(self.face_prepare(face)))\n";
  if (c.imu) s << "    parts.append(self.branch_imu(self.imu_prepare(imu)))\n";
  if (c.depth) {
    const int hw = c.depth_width * c.depth_height;
    s << DepthLatents(c)
      << "    parts.append(self.depth_finish(latents.reshape([b, t, " << c.depth_latent << "]), depth.narrow(2, " << hw
      << ", 1)))\n";
  }
  s << "    return self.classify(torch.cat(parts, 1))\n\n";
  // Windows of different lengths, padded at the end (Batch's lengths, one per window and
  // modality; an absent modality's are ignored).
  s << "def forward_lengths(self, face, imu, depth, face_lengths, imu_lengths, depth_lengths):\n"
    << "    parts = []\n";
  if (c.face) s << "    parts.append(self.branch_face_masked(self.face_prepare(face), face_lengths))\n";
  if (c.imu) s << "    parts.append(self.branch_imu_masked(self.imu_prepare(imu), imu_lengths))\n";
  if (c.depth) {
    const int hw = c.depth_width * c.depth_height;
    s << DepthLatents(c)
      << "    parts.append(self.depth_finish_masked(latents.reshape([b, t, " << c.depth_latent << "]), depth.narrow(2, "
      << hw << ", 1), depth_lengths))\n";
  }
  s << "    return self.classify(torch.cat(parts, 1))\n\n";
  // The streaming predictor's decision: the pieces that need the whole window, from what
  // ran as the inputs arrived (an absent modality's arguments are ignored).
  s << "def forward_streamed(self, face_x, face_fwd, imu_x, imu_fwd, depth_h):\n"
    << "    parts = []\n";
  if (c.face) s << "    parts.append(self.face_finish(face_x, face_fwd))\n";
  if (c.imu) s << "    parts.append(self.imu_finish(imu_x, imu_fwd))\n";
  if (c.depth) s << "    parts.append(depth_h.squeeze(0))\n";
  s << "    return self.classify(torch.cat(parts, 1))\n";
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
  m.register_attribute("reachcast_config", c10::StringType::get(), net->config.ToJson().dump(2));
  m.register_attribute("reachcast_classes", c10::StringType::get(), nlohmann::json(classes).dump());
  try {
    m.define(TorchScriptSource(net->config));
  } catch (const c10::Error& e) {
    RC_CHECK(false, std::string("TorchScript compilation of the exported network failed: ") + e.what_without_backtrace());
  }
  m.eval();
  // Serialised in memory first: LibTorch's zip writer throws from its destructor when the
  // stream it writes to fails (a full disk), which would end the process.
  std::ostringstream mem;
  try {
    m.save(mem);
  } catch (const c10::Error& e) {
    throw InputError(path, "save", e.what_without_backtrace(), "cannot serialise the TorchScript module");
  }
  WriteFileAtomic(path, mem.str());
}

void WriteBatchFiles(const Batch& b, const std::string& dir) {
  nlohmann::json shapes = nlohmann::json::object();
  for (auto [name, t] : {std::pair<std::string, torch::Tensor>{"face", b.face_lengths}, {"imu", b.imu_lengths},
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

ScriptedReachNet::ScriptedReachNet(const std::string& path) : path_(path) {
  if (!fs::exists(path)) throw InputError(path, "file", "missing", "no such file");
  try {
    module_ = std::make_unique<torch::jit::Module>(torch::jit::load(path));
  } catch (const c10::Error& e) {
    throw InputError(path, "module", e.what_without_backtrace(), "not a TorchScript module");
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
  for (const std::string& method : StreamingMethods(config_)) {
    if (!module_->find_method(method)) {
      throw InputError(path, method, "",
                       "the artefact predates the streaming methods; export it again (reachcast model export)");
    }
  }
  LoadDirect();
}

namespace {
torch::Tensor OrEmpty(const torch::Tensor& t) { return t.defined() ? t : torch::empty({0}); }
}  // namespace

std::vector<std::string> ScriptedReachNet::StreamingMethods(const ModelConfig& c) {
  std::vector<std::string> m = {"forward_streamed", "classify"};
  for (Branch b : kAllBranches) {
    if (!c.Modalities().Has(b)) continue;
    const std::string name(BranchName(b));
    if (b != Branch::kDepth) m.push_back(name + "_prepare");
    m.push_back(name + "_fwd");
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
  return module_->get_method(std::string(BranchName(branch)) + "_prepare")({rows}).toTensor();
}

torch::Tensor ScriptedReachNet::LogitsStreamed(const Streamed& s) {
  torch::NoGradGuard guard;
  return module_
      ->get_method("forward_streamed")({OrEmpty(s.face_x), OrEmpty(s.face_fwd), OrEmpty(s.imu_x), OrEmpty(s.imu_fwd),
                                        OrEmpty(s.depth_h)})
      .toTensor();
}

torch::Tensor ScriptedReachNet::Logits(const Batch& b) {
  torch::NoGradGuard guard;
  const torch::Tensor* data[3] = {&b.face, &b.imu, &b.depth};
  const torch::Tensor* given[3] = {&b.face_lengths, &b.imu_lengths, &b.depth_lengths};
  torch::Tensor lengths[3];
  bool padded = false;
  for (int k = 0; k < 3; ++k) {
    if (!data[k]->defined() || data[k]->numel() == 0) continue;
    lengths[k] = NormalizeLengths(*given[k], data[k]->size(1));
    padded = padded || lengths[k].defined();
  }
  if (!padded) return module_->forward({OrEmpty(b.face), OrEmpty(b.imu), OrEmpty(b.depth)}).toTensor();
  if (!module_->find_method("forward_lengths")) {
    throw InputError(path_, "forward_lengths", "", "the artefact predates windows of different lengths; export it again");
  }
  for (int k = 0; k < 3; ++k) {
    if (!lengths[k].defined() && data[k]->defined() && data[k]->numel() > 0) {
      lengths[k] = torch::full({data[k]->size(0)}, data[k]->size(1), torch::kLong);
    }
  }
  return module_
      ->get_method("forward_lengths")({OrEmpty(b.face), OrEmpty(b.imu), OrEmpty(b.depth), OrEmpty(lengths[0]),
                                       OrEmpty(lengths[1]), OrEmpty(lengths[2])})
      .toTensor();
}

}  // namespace reachcast::model
