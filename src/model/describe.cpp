// DescribeModel (config.h): the network's size from the tensor table's shapes (parameters.h)
// and its arithmetic per decision, counted without making the network.
#include "reachcast/model/config.h"
#include "reachcast/model/parameters.h"

namespace reachcast::model {

namespace {
double LstmMacs(int in, int hidden, int steps, int directions) {
  return static_cast<double>(directions) * steps * 4.0 * hidden * (in + hidden);
}
double AttentionMacs(int e, int t) { return 4.0 * t * e * e + 2.0 * t * t * e; }
}  // namespace

ModelInfo DescribeModel(const ModelConfig& c, int frames, int samples) {
  ModelInfo info;
  const long long total = ParameterCount(c);
  double macs = 0;
  auto add = [&](const std::string& name, Block block, long long paper) {
    info.branches.push_back({name, ParameterCount(c, block), paper});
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
    add("face", Block::kFace, paper ? 44554241 : 0);
    sequence(c.face_in, c.face_hidden, frames, !c.imu);
  }
  if (c.imu) {
    add("motion", Block::kImu, paper ? 2139137 : 0);
    sequence(c.imu_in, c.imu_hidden, samples, true);
  }
  if (c.depth) {
    add("depth", Block::kDepth, paper ? 204509720 : 0);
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
  add("classifier", Block::kClassifier, 0);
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
  decision_params += static_cast<double>(ParameterCount(c, Block::kClassifier)) - (c.FusionWidth() + 1.0) * l1;
  info.decision_flops = 2.0 * decision_macs;
  info.decision_weight_bytes = 4.0 * decision_params;
  info.branches.push_back({"total", total, paper && c.face && c.imu && c.depth ? 282930211 : 0});
  info.flops_per_prediction = 2.0 * macs;
  info.weight_bytes = 4.0 * total;
  return info;
}

}  // namespace reachcast::model
