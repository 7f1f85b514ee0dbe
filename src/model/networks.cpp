#include "reachcast/model/networks.h"

#include "reachcast/core/error.h"

namespace reachcast::model {

namespace nn = torch::nn;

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

torch::Device ModuleDevice(torch::nn::Module& m) {
  const auto p = m.parameters();
  return p.empty() ? torch::Device(torch::kCPU) : p.front().device();
}

long long CountParameters(nn::Module& m) {
  long long n = 0;
  for (const auto& p : m.parameters()) n += p.numel();
  return n;
}

SequenceBranchImpl::SequenceBranchImpl(int input, int hidden, int heads) {
  lstm = register_module("lstm", nn::LSTM(nn::LSTMOptions(input, hidden).batch_first(true).bidirectional(true)));
  attention = register_module("attention", nn::MultiheadAttention(nn::MultiheadAttentionOptions(2 * hidden, heads)));
}

torch::Tensor FirstRowWithReading(const torch::Tensor& values) {
  const auto present = values.abs().sum(2) > 0;
  // argmax returns the first of equal maxima: the first row with a reading.
  const auto at = present.to(torch::kInt).argmax(1).view({-1, 1, 1});
  return values.gather(1, at.expand({values.size(0), 1, values.size(2)}));
}

torch::Tensor NormalizeLengths(const torch::Tensor& lengths, int64_t rows) {
  if (!lengths.defined()) return lengths;
  RC_CHECK(lengths.dim() == 1 && lengths.numel() > 0, "window lengths must be a [B] tensor");
  const int64_t lo = lengths.min().item<int64_t>(), hi = lengths.max().item<int64_t>();
  RC_CHECK(lo >= 1 && hi <= rows, "window lengths must be in 1.." + std::to_string(rows) + ", got " +
                                      std::to_string(lo) + ".." + std::to_string(hi));
  return lo == rows ? torch::Tensor() : lengths;
}

namespace {

// Index [B, T] that reverses each window's first `length` rows in place and leaves its
// padding where it is (its own inverse), and the mask of the valid rows.
std::pair<torch::Tensor, torch::Tensor> ReverseWithin(const torch::Tensor& lengths, int64_t t) {
  const auto steps = torch::arange(t, lengths.options()).unsqueeze(0);  // [1, T]
  const auto len = lengths.unsqueeze(1);                                 // [B, 1]
  const auto valid = steps < len;                                        // [B, T]
  return {torch::where(valid, len - 1 - steps, steps.expand_as(valid)), valid};
}

torch::Tensor GatherRows(const torch::Tensor& x, const torch::Tensor& index) {
  return x.gather(1, index.unsqueeze(2).expand({x.size(0), x.size(1), x.size(2)}));
}

// One direction of a one-layer LSTM (torch.lstm on that direction's four parameters).
torch::Tensor LstmDirection(torch::nn::LSTM& lstm, const torch::Tensor& x, bool reverse, bool train) {
  const auto p = lstm->named_parameters(false);
  const std::string sfx = reverse ? "_reverse" : "";
  const int64_t hidden = lstm->options.hidden_size();
  const auto h0 = torch::zeros({1, x.size(0), hidden}, x.options());
  return std::get<0>(torch::lstm(x, {h0, h0},
                                 {p["weight_ih_l0" + sfx], p["weight_hh_l0" + sfx], p["bias_ih_l0" + sfx],
                                  p["bias_hh_l0" + sfx]},
                                 true, 1, 0.0, train, false, true));
}

}  // namespace

torch::Tensor SequenceBranchImpl::forward(const torch::Tensor& x, const torch::Tensor& lengths) {
  if (!lengths.defined()) {
    auto h = std::get<0>(lstm->forward(x));  // [B, T, 2H]
    auto t = h.transpose(0, 1);              // [T, B, 2H]: MultiheadAttention is sequence-first
    auto a = std::get<0>(attention->forward(t, t, t));
    return a.mean(0);  // [B, 2H]: mean over time
  }
  // Padded windows: the forward direction's outputs at a window's rows do not depend on
  // what follows them; the reverse direction runs on each window reversed within its length
  // (so it starts at the window's last row) and is put back in order; the attention masks
  // the padding as keys, and the mean is over each window's own rows.
  const auto [rev_index, valid] = ReverseWithin(lengths, x.size(1));
  const auto fwd = LstmDirection(lstm, x, false, is_training());
  const auto rev = GatherRows(LstmDirection(lstm, GatherRows(x, rev_index), true, is_training()), rev_index);
  const auto t = torch::cat({fwd, rev}, 2).transpose(0, 1);  // [T, B, 2H]
  const auto a = std::get<0>(attention->forward(t, t, t, valid.logical_not()));
  const auto w = valid.transpose(0, 1).unsqueeze(2).to(a.dtype());  // [T, B, 1]
  return (a * w).sum(0) / lengths.unsqueeze(1).to(a.dtype());
}

DepthBranchImpl::DepthBranchImpl(const ModelConfig& cfg) : c(cfg) {
  conv1 = register_module("conv1", nn::Conv2d(nn::Conv2dOptions(1, c.conv1_filters, c.conv1_kernel).stride(1)));
  pool1 = register_module("pool1", nn::MaxPool2d(nn::MaxPool2dOptions({c.pool1_h, c.pool1_w})));
  conv2 = register_module("conv2", nn::Conv2d(nn::Conv2dOptions(c.conv1_filters, c.conv2_filters, c.conv2_kernel).stride(1)));
  pool2 = register_module("pool2", nn::MaxPool2d(nn::MaxPool2dOptions({c.pool2_h, c.pool2_w})));
  drop = register_module("drop", nn::Dropout(c.conv_dropout));
  fc = register_module("fc", nn::Linear(c.DepthFlatten(), c.depth_latent));
  lstm = register_module("lstm", nn::LSTM(nn::LSTMOptions(c.depth_latent + 1, c.depth_lstm_hidden).batch_first(true)));
}

torch::Tensor DepthBranchImpl::Frame(const torch::Tensor& images) {
  auto x = images;
  if (c.depth_input_pool > 1) x = torch::avg_pool2d(x, c.depth_input_pool);
  x = drop(pool1(torch::relu(conv1(x))));
  x = drop(pool2(torch::relu(conv2(x))));
  return torch::relu(fc(x.flatten(1)));
}

torch::Tensor DepthBranchImpl::forward(const torch::Tensor& rows, const torch::Tensor& lengths) {
  const int64_t b = rows.size(0), t = rows.size(1), hw = static_cast<int64_t>(c.depth_width) * c.depth_height;
  auto images = rows.narrow(2, 0, hw).reshape({b * t, 1, c.depth_height, c.depth_width});
  auto elapsed = rows.narrow(2, hw, 1);  // [B, T, 1]
  auto latent = Frame(images).reshape({b, t, c.depth_latent});
  auto seq = torch::cat({latent, elapsed}, 2);
  auto out = lstm->forward(seq);
  if (!lengths.defined()) return std::get<0>(std::get<1>(out)).squeeze(0);  // last hidden state [B, hidden]
  // Padded windows: the output after each window's own last row.
  const auto& all = std::get<0>(out);  // [B, T, hidden]
  const auto last = (lengths - 1).view({b, 1, 1}).expand({b, 1, all.size(2)});
  return all.gather(1, last).squeeze(1);
}

ReachNetImpl::ReachNetImpl(const ModelConfig& c) : config(c) {
  std::string err;
  RC_CHECK(c.IsValid(&err), err);
  if (c.face) face = register_module("face", SequenceBranch(c.face_in, c.face_hidden, c.face_heads));
  if (c.imu) imu = register_module("imu", SequenceBranch(c.imu_in, c.imu_hidden, c.imu_heads));
  if (c.depth) depth = register_module("depth", DepthBranch(c));
  nn::Sequential head;
  int in = c.FusionWidth();
  for (size_t i = 0; i < c.classifier_hidden.size(); ++i) {
    head->push_back(nn::Linear(in, c.classifier_hidden[i]));
    head->push_back(nn::Functional(torch::relu));
    head->push_back(nn::Dropout(c.classifier_dropout[i]));
    in = c.classifier_hidden[i];
  }
  head->push_back(nn::Linear(in, c.num_classes));
  classifier = register_module("classifier", head);
  const int imu_ch = c.imu_in - 1;
  imu_mean = register_buffer("imu_mean", torch::zeros({imu_ch}));
  imu_sd = register_buffer("imu_sd", torch::ones({imu_ch}));
  face_mean = register_buffer("face_mean", torch::zeros({3}));
  face_sd = register_buffer("face_sd", torch::ones({3}));
  depth_stats = register_buffer("depth_stats", torch::tensor({0.0f, 1.0f}));
}

void ReachNetImpl::SetNormalization(const std::vector<double>& im, const std::vector<double>& is,
                                    const std::vector<double>& fm, const std::vector<double>& fs, double dm, double ds) {
  torch::NoGradGuard g;
  auto t = [](const std::vector<double>& v) { return torch::tensor(std::vector<float>(v.begin(), v.end())); };
  if (!im.empty()) imu_mean.copy_(t(im));
  if (!is.empty()) imu_sd.copy_(t(is));
  if (!fm.empty()) face_mean.copy_(t(fm));
  if (!fs.empty()) face_sd.copy_(t(fs));
  depth_stats.copy_(torch::tensor({static_cast<float>(dm), static_cast<float>(ds)}));
}

torch::Tensor ReachNetImpl::forward(const Batch& b) {
  std::vector<torch::Tensor> parts;
  if (config.face) {
    // Standardise detected landmarks per coordinate; frames without a face stay zero.
    const int64_t coords = config.face_in - 1;
    auto xyz = b.face.narrow(2, 0, coords);
    auto present = (xyz.abs().sum(2, true) > 0).to(xyz.dtype());
    auto shape = xyz.sizes().vec();
    torch::Tensor n;
    if (config.face_relative) {
      // Displacement from the window's first row with landmarks.
      n = ((xyz - FirstRowWithReading(xyz)).reshape({shape[0], shape[1], coords / 3, 3}) / face_sd).reshape(shape) * present;
    } else {
      n = ((xyz.reshape({shape[0], shape[1], coords / 3, 3}) - face_mean) / face_sd).reshape(shape) * present;
    }
    parts.push_back(face(torch::cat({n, b.face.narrow(2, coords, 1)}, 2), NormalizeLengths(b.face_lengths, b.face.size(1))));
  }
  if (config.imu) {
    const int64_t ch = config.imu_in - 1;
    auto x = (b.imu.narrow(2, 0, ch) - imu_mean) / imu_sd;
    parts.push_back(imu(torch::cat({x, b.imu.narrow(2, ch, 1)}, 2), NormalizeLengths(b.imu_lengths, b.imu.size(1))));
  }
  if (config.depth) {
    const int64_t hw = static_cast<int64_t>(config.depth_width) * config.depth_height;
    auto d = b.depth.narrow(2, 0, hw);
    auto valid = (d > 0).to(d.dtype());
    auto x = (d - depth_stats[0]) / depth_stats[1] * valid;
    if (config.depth_relative) {
      // The change from the window's first frame, where both frames have a reading.
      x = (x - x.narrow(1, 0, 1)) * valid * valid.narrow(1, 0, 1);
    }
    parts.push_back(
        depth(torch::cat({x, b.depth.narrow(2, hw, 1)}, 2), NormalizeLengths(b.depth_lengths, b.depth.size(1))));
  }
  if (is_training() && modality_dropout > 0 && parts.size() > 1) {
    const int64_t b = parts[0].size(0), n = static_cast<int64_t>(parts.size());
    // Drawn on the CPU's generator whatever the device, so that a run draws the same on each.
    auto keep = torch::rand({b, n}) >= modality_dropout;
    // A sample that lost every branch keeps one, drawn uniformly.
    const auto none = keep.sum(1) == 0;
    const auto pick = torch::randint(n, {b}, torch::kLong);
    keep = keep.logical_or(torch::one_hot(pick, n).to(torch::kBool).logical_and(none.unsqueeze(1)))
               .to(parts[0].device());
    for (int64_t k = 0; k < n; ++k) {
      parts[static_cast<size_t>(k)] = parts[static_cast<size_t>(k)] * keep.select(1, k).unsqueeze(1).to(parts[0].dtype());
    }
  }
  return classifier->forward(torch::cat(parts, 1));
}

namespace {
double LstmMacs(int in, int hidden, int steps, int directions) {
  return static_cast<double>(directions) * steps * 4.0 * hidden * (in + hidden);
}
double AttentionMacs(int e, int t) { return 4.0 * t * e * e + 2.0 * t * t * e; }
}  // namespace

ModelInfo DescribeModel(const ModelConfig& c, int frames, int samples) {
  ModelInfo info;
  ReachNet net(c);
  long long total = CountParameters(*net);
  double macs = 0;
  auto add = [&](const std::string& name, nn::Module* m, long long paper) {
    info.branches.push_back({name, m ? CountParameters(*m) : 0, paper});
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
    add("face", net->face.ptr().get(), paper ? 44554241 : 0);
    sequence(c.face_in, c.face_hidden, frames, !c.imu);
  }
  if (c.imu) {
    add("motion", net->imu.ptr().get(), paper ? 2139137 : 0);
    sequence(c.imu_in, c.imu_hidden, samples, true);
  }
  if (c.depth) {
    add("depth", net->depth.ptr().get(), paper ? 204509720 : 0);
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
  add("classifier", net->classifier.ptr().get(), 0);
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
  decision_params += static_cast<double>(CountParameters(*net->classifier)) - (c.FusionWidth() + 1.0) * l1;
  info.decision_flops = 2.0 * decision_macs;
  info.decision_weight_bytes = 4.0 * decision_params;
  info.branches.push_back({"total", total, paper && c.face && c.imu && c.depth ? 282930211 : 0});
  info.flops_per_prediction = 2.0 * macs;
  info.weight_bytes = 4.0 * total;
  return info;
}

}  // namespace reachcast::model
