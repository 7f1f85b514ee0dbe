// The weights of ScriptedReachNet's direct decision (export.h), laid out once at load for
// the products that use them (direct.cpp). Private to the model layer.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/model/export.h"

namespace reachcast::model {

struct ScriptedReachNet::Direct {
  // One direction of an LSTM layer: gates = W_ih x + (b_ih + b_hh) + W_hh h.
  struct Lstm {
    int hidden = 0;
    torch::Tensor w_ih, b;  // [4H, in], b_ih + b_hh [4H]
    torch::Tensor w_hh;     // [4H, H]
  };
  struct Sequence {
    int hidden = 0, heads = 0;
    Lstm fwd, rev;
    torch::Tensor w_qkv_fwd, w_qkv_rev, b_qkv;  // the in-projection's columns by direction: [3E, H] each, [3E]
    // The output projection folded into the classifier's first layer (nothing nonlinear lies
    // between them): W1[:, branch] W_out [L1, E] and W1[:, branch] b_out [L1].
    torch::Tensor w_fused, b_fused;
  };
  Sequence face, imu;
  Lstm depth;
  // The depth CNN (Table 2): convolutions [out, in, k, k] and their biases, the fully
  // connected layer [latent, flatten], the normalisation (mean, sd).
  torch::Tensor conv1_w, conv1_b, conv2_w, conv2_b, fc_w, fc_b;
  float depth_mean = 0, depth_sd = 1;
  torch::Tensor w_depth;                                            // W1[:, depth] [L1, depth hidden]
  std::vector<std::pair<torch::Tensor, torch::Tensor>> classifier;  // (W [out, in], b [out])
  const Sequence& Get(Branch branch) const {
    RC_CHECK(branch != Branch::kDepth, "not a sequence branch: depth");
    return branch == Branch::kFace ? face : imu;
  }
  const Lstm& Forward(Branch branch) const { return branch == Branch::kDepth ? depth : Get(branch).fwd; }
};

}  // namespace reachcast::model
