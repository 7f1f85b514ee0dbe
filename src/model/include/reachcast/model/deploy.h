// The deployed model: what `train` chose by validation on whole held-out participants
// (docs/model.md, "The deployed model") and what replay, both live nodes, the Python package
// and `evaluate` run. One file, RUN/reachnet.ts.pt, a TorchScript module:
//   - network: the trained ReachNet (export.h), as before;
//   - trees: a small module holding only the description (its forward raises: the trees
//     run in reachcast, not in TorchScript);
//   - blend: the network, with the trees beside it; the probabilities are
//     w p_network + (1 - w) p_trees.
// Every artefact carries, as attributes Python's torch.jit.load reads too:
//   reachcast_config  the model configuration (modalities, inputs; JSON)
//   reachcast_classes the class names (JSON list)
//   reachcast_deploy  what is deployed (DeployInfo: kind, blend weight, the window it was
//                     trained and chosen on, the anytime range, why it was chosen; JSON)
//   reachcast_trees   the booster (XGBoost's UBJSON) as a uint8 tensor, for trees and blend
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "reachcast/model/config.h"
#include "reachcast/model/trees.h"

namespace reachcast::model {

class ScriptedReachNet;

enum class DeployKind { kNetwork, kTrees, kBlend };
std::string_view DeployKindName(DeployKind k);  // "network", "trees", "blend"
std::optional<DeployKind> DeployKindFromName(const std::string& name);

struct DeployInfo {
  DeployKind kind = DeployKind::kNetwork;
  double network_weight = 1.0;  // blend: w in w p_network + (1 - w) p_trees
  // The observation window the model was trained on, seconds after onset (0: not recorded:
  // an artefact exported before windows were).
  double window_s = 0;
  // Anytime models: the prefixes they learnt from, [anytime_min_s, anytime_max_s]; refined
  // decisions are sound within it. 0, 0: a fixed-window model.
  double anytime_min_s = 0, anytime_max_s = 0;
  TreeFeatureSpec trees_features;                            // trees and blend: what the trees' columns are made of
  nlohmann::ordered_json chosen = nlohmann::json::object();  // the candidates' scores, and why
  // A window (s) is the one trained on; or, for an anytime model, within the prefixes it
  // learnt from. False for an artefact that does not record its window.
  bool TrainedOn(double window) const;
  bool Covers(double window) const;
  bool HasNetwork() const { return kind != DeployKind::kTrees; }
  bool HasTrees() const { return kind != DeployKind::kNetwork; }
  nlohmann::ordered_json ToJson() const;
  static DeployInfo FromJson(const nlohmann::json& j, const std::string& file);
};

// Writes the artefact (atomically). `net` for network and blend, `trees` for trees and blend.
void ExportDeployed(ReachNet* net, const TreeModel* trees, const ModelConfig& config,
                    const std::vector<std::string>& classes, const DeployInfo& info, const std::string& path);

// A loaded artefact. InputError naming the file and attribute when it is not one, or when
// what it says it holds is not there.
class DeployedModel {
 public:
  explicit DeployedModel(const std::string& path);
  ~DeployedModel();
  DeployedModel(const DeployedModel&) = delete;
  DeployedModel& operator=(const DeployedModel&) = delete;

  const std::string& path() const { return path_; }
  const DeployInfo& info() const { return info_; }
  // The artefact carries its deployment description (reachcast_deploy); false for one
  // exported before it did (a network, its window unknown).
  bool described() const { return described_; }
  const ModelConfig& config() const { return config_; }
  const std::vector<std::string>& classes() const { return classes_; }
  // The network (network, blend), the trees (trees, blend); null where there is none.
  const std::shared_ptr<ScriptedReachNet>& network() const { return network_; }
  const TreeModel* trees() const { return trees_ ? trees_.get() : nullptr; }

  // The deployed probabilities [B, K] of windows as the dataset stores them.
  torch::Tensor Probabilities(const Batch& b) const;
  // The network's probabilities (undefined without one) combined with the trees' on the same
  // window, as the artefact's kind says.
  torch::Tensor Combine(const torch::Tensor& network_probs, const Batch& window) const;
  // The network's probabilities combined with the trees' probabilities of the same windows
  // (each undefined where the kind has none), as the kind says.
  torch::Tensor Mix(const torch::Tensor& network_probs, const torch::Tensor& trees_probs) const;
  // The same for one window's K probabilities (network null where the kind has none; the
  // same float arithmetic as Mix), into out.
  void MixOne(const float* network_probs, const float* trees_probs, float* out) const;

 private:
  std::string path_;
  DeployInfo info_;
  bool described_ = false;
  ModelConfig config_;
  std::vector<std::string> classes_;
  std::shared_ptr<ScriptedReachNet> network_;
  std::unique_ptr<TreeModel> trees_;
};

// The window a live predictor decides at: `asked` (seconds; 0: not asked) or the artefact's.
// A window other than the artefact's is refused, naming both, unless `on_purpose` (the user
// gave --window or ~window); *off_window then says the decisions are off the trained window.
// An artefact without a window needs one asked for.
double DeployedWindow(const DeployInfo& info, const std::string& file, double asked, bool on_purpose, bool* off_window);

}  // namespace reachcast::model
