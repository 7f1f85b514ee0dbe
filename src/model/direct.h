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
  struct Sequence {
    int hidden = 0, heads = 0;
    torch::Tensor w_ih_rev, b_rev;  // [4H, in], b_ih + b_hh [4H]
    torch::Tensor w_hh_rev;         // [4H, H]
    torch::Tensor w_qkv_fwd, w_qkv_rev, b_qkv;  // the in-projection's columns by direction: [3E, H] each, [3E]
    torch::Tensor w_out, b_out;                 // [E, E], [E]
  };
  Sequence face, imu;
  std::vector<std::pair<torch::Tensor, torch::Tensor>> classifier;  // (W [out, in], b [out])
  const Sequence& Get(Branch branch) const {
    RC_CHECK(branch != Branch::kDepth, "not a sequence branch: depth");
    return branch == Branch::kFace ? face : imu;
  }
};

}  // namespace reachcast::model
