// The deployed model's candidates and the choice among them (candidates.h): a file of its own
// because the choice is the one place that decides what a user deploys, and it must judge on
// people the candidates were not fitted on, as leave one participant out does.
#include "candidates.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>

#include "reachcast/core/error.h"

namespace reachcast::train {

const torch::Tensor& CandidateProbs::TreesOf(int stream) const {
  if (stream < 0) return trees;
  RC_CHECK(static_cast<size_t>(stream) < stream_trees.size(), "no trees of that stream");
  return stream_trees[static_cast<size_t>(stream)];
}

torch::Tensor Blend(const CandidateProbs& p, double network_weight, int stream) {
  return (p.network * network_weight + p.TreesOf(stream) * (1.0 - network_weight)).contiguous();
}

namespace {
// The motions' positions (rows of `motions`) grouped by participant, in order of first appearance.
std::vector<std::vector<int64_t>> RowsByParticipant(const dataset::DatasetInfo& info,
                                                    const std::vector<size_t>& motions) {
  std::vector<int> people;
  std::vector<std::vector<int64_t>> rows;
  for (size_t i = 0; i < motions.size(); ++i) {
    const int who = info.motions[motions[i]].participant;
    const auto it = std::find(people.begin(), people.end(), who);
    if (it == people.end()) {
      people.push_back(who);
      rows.push_back({static_cast<int64_t>(i)});
    } else {
      rows[static_cast<size_t>(it - people.begin())].push_back(static_cast<int64_t>(i));
    }
  }
  return rows;
}

Metrics OfRows(const dataset::DatasetInfo& info, const std::vector<size_t>& motions, const torch::Tensor& probs,
               const std::vector<int64_t>& rows) {
  std::vector<size_t> m;
  for (int64_t r : rows) m.push_back(motions[static_cast<size_t>(r)]);
  return EvaluateProbabilities(info, m, probs.index_select(0, torch::tensor(rows, torch::kLong)));
}
}  // namespace

Metrics ScoreValidation(const dataset::DatasetInfo& info, const std::vector<size_t>& motions,
                        const torch::Tensor& probs, ValidationScoring scoring) {
  Metrics pooled = EvaluateProbabilities(info, motions, probs);
  if (scoring == ValidationScoring::kPooled || motions.empty()) return pooled;
  double top1 = 0, f1 = 0;
  const auto groups = RowsByParticipant(info, motions);
  for (const auto& rows : groups) {
    const Metrics m = OfRows(info, motions, probs, rows);
    top1 += m.top1;
    f1 += m.macro_f1;
  }
  pooled.top1 = top1 / static_cast<double>(groups.size());
  pooled.macro_f1 = f1 / static_cast<double>(groups.size());
  return pooled;
}

namespace {

// a better than b on validation: macro-F1, then top-1.
bool Better(const Metrics& a, const Metrics& b) {
  if (a.macro_f1 != b.macro_f1) return a.macro_f1 > b.macro_f1 + 1e-12;
  return a.top1 > b.top1 + 1e-12;
}

nlohmann::ordered_json Scores(const Metrics& m) {
  if (m.n == 0) return nullptr;
  return {{"top1", m.top1}, {"macro_f1", m.macro_f1}};
}

std::string Text(const Metrics& m) {
  char b[64];
  std::snprintf(b, sizeof(b), "%.3f / %.3f", m.top1, m.macro_f1);
  return b;
}

}  // namespace

nlohmann::ordered_json Choice::ToJson() const {
  nlohmann::ordered_json j;
  j["deployed"] = std::string(model::DeployKindName(kind));
  if (kind == model::DeployKind::kBlend) j["network_weight"] = network_weight;
  j["forced"] = forced;
  j["validation"] = validation;
  j["scored"] = scoring == ValidationScoring::kPerParticipant ? "per participant" : "pooled";
  j["validation_scores"] = {
      {"network", Scores(val_network)}, {"trees", Scores(val_trees)}, {"blend", Scores(val_blend)}};
  if (!val_trees_streams.empty()) {
    j["trees_streams"] = trees_stream < 0 ? std::string("all") : val_trees_streams[size_t(trees_stream) + 1].first;
    nlohmann::ordered_json by = nlohmann::ordered_json::object();
    for (const auto& [name, m] : val_trees_streams) by[name] = Scores(m);
    j["trees_streams_validation"] = by;
    if (!std::isnan(streams_gain)) j["trees_streams_gain"] = {{"mean", streams_gain}, {"se", streams_gain_se}};
  }
  if (!std::isnan(network_gain)) {
    j["gain_over_trees"] = {{"blend", {{"mean", blend_gain}, {"se", blend_gain_se}}},
                            {"network", {{"mean", network_gain}, {"se", network_gain_se}}}};
  }
  j["reason"] = reason;
  return j;
}

namespace {
// The mean and standard error of candidate's macro-F1 minus the reference's (the trees'), over
// units of the validation motions: the folds (their sizes in order), or the participants.
std::pair<double, double> GainOverTrees(const dataset::DatasetInfo& info, const std::vector<size_t>& motions,
                                        const torch::Tensor& candidate, const torch::Tensor& trees,
                                        const std::vector<std::vector<int64_t>>& units) {
  std::vector<double> d;
  for (const auto& rows : units) {
    d.push_back(OfRows(info, motions, candidate, rows).macro_f1 - OfRows(info, motions, trees, rows).macro_f1);
  }
  const MeanSd s = Summarize(d);
  return {s.mean, d.size() > 1 ? s.sd / std::sqrt(static_cast<double>(d.size())) : 0.0};
}

std::vector<std::vector<int64_t>> FoldRows(const std::vector<size_t>& fold_sizes) {
  std::vector<std::vector<int64_t>> units;
  int64_t at = 0;
  for (size_t n : fold_sizes) {
    units.emplace_back();
    for (size_t k = 0; k < n; ++k) units.back().push_back(at++);
  }
  return units;
}
}  // namespace

Choice ChooseCandidate(const dataset::DatasetInfo& info, const std::vector<size_t>& motions, const CandidateProbs& val,
                       ModelChoice forced, const std::string& validation, const std::vector<size_t>& fold_sizes,
                       ValidationScoring scoring) {
  Choice c;
  c.validation = validation;
  c.scoring = scoring;
  c.forced = forced != ModelChoice::kAuto;
  auto score = [&](const torch::Tensor& p) { return ScoreValidation(info, motions, p, scoring); };
  if (val.network.defined()) c.val_network = score(val.network);
  if (val.trees.defined()) c.val_trees = score(val.trees);
  size_t total = 0;
  for (size_t n : fold_sizes) total += n;
  // The units a gain is averaged over: the validation participants (scored per participant),
  // else (or with one participant) the folds.
  std::vector<std::vector<int64_t>> units;
  if (scoring == ValidationScoring::kPerParticipant) units = RowsByParticipant(info, motions);
  const bool per_person = units.size() > 1;
  if (!per_person && total == motions.size()) units = FoldRows(fold_sizes);
  const bool by_units = units.size() > 1;
  // A candidate replaces a reference only when better by more than a standard error per unit
  // (with one unit: when better at all).
  auto clearly_better = [&](const torch::Tensor& probs, const torch::Tensor& reference, double* gain, double* se) {
    if (!by_units) return true;
    std::tie(*gain, *se) = GainOverTrees(info, motions, probs, reference, units);
    return *gain > *se;
  };
  if (val.trees.defined() && !val.stream_trees.empty() && forced != ModelChoice::kTrees) {
    // The trees' streams. The reference is the one stream whose trees alone score highest (the
    // fusion's best branch: fewer sensors, fewer features); every stream's trees replace it
    // only when clearly better, as any candidate replaces the trees.
    RC_CHECK(val.stream_names.size() == val.stream_trees.size(), "a name per stream's trees");
    const Metrics all = c.val_trees;
    c.val_trees_streams.emplace_back("all", all);
    size_t best = 0;
    Metrics one;  // the best stream's
    for (size_t k = 0; k < val.stream_trees.size(); ++k) {
      const Metrics m = score(val.stream_trees[k]);
      c.val_trees_streams.emplace_back(val.stream_names[k], m);
      if (k == 0 || Better(m, one)) best = k, one = m;
    }
    const bool all_ok = clearly_better(val.trees, val.stream_trees[best], &c.streams_gain, &c.streams_gain_se);
    if (!(all_ok && Better(all, one))) c.val_trees = one, c.trees_stream = static_cast<int>(best);
  }
  const torch::Tensor& trees = val.TreesOf(c.trees_stream);
  if (val.network.defined() && val.trees.defined()) {
    // The blend's weight: the best of 0.1 .. 0.9 on validation (the nearest to 0.5 on a tie).
    for (int k = 1; k <= 9; ++k) {
      const double w = 0.1 * k;
      const Metrics m = score(Blend(val, w, c.trees_stream));
      const bool nearer = std::fabs(w - 0.5) < std::fabs(c.network_weight - 0.5);
      if (c.val_blend.n == 0 || Better(m, c.val_blend) || (!Better(c.val_blend, m) && nearer)) {
        c.val_blend = m;
        c.network_weight = w;
      }
    }
  }
  switch (forced) {
    case ModelChoice::kNetwork:
      c.kind = model::DeployKind::kNetwork;
      c.reason = "--model network";
      return c;
    case ModelChoice::kTrees:
      c.kind = model::DeployKind::kTrees;
      c.reason = "--model trees";
      return c;
    case ModelChoice::kBlend:
      RC_CHECK(c.val_blend.n > 0, "a forced blend needs both candidates' validation");
      c.kind = model::DeployKind::kBlend;
      c.reason = "--model blend (weight from validation)";
      return c;
    case ModelChoice::kAuto: break;
  }
  RC_CHECK(c.val_trees.n > 0 && c.val_network.n > 0, "the choice needs both candidates' validation");
  const bool blend_ok =
      clearly_better(Blend(val, c.network_weight, c.trees_stream), trees, &c.blend_gain, &c.blend_gain_se);
  const bool network_ok = clearly_better(val.network, trees, &c.network_gain, &c.network_gain_se);
  c.kind = model::DeployKind::kTrees;
  const Metrics* best = &c.val_trees;
  if (blend_ok && Better(c.val_blend, *best)) {
    c.kind = model::DeployKind::kBlend;
    best = &c.val_blend;
  }
  if (network_ok && Better(c.val_network, *best)) {
    c.kind = model::DeployKind::kNetwork;
    best = &c.val_network;
  }
  char w[32];
  std::snprintf(w, sizeof(w), "%.1f", c.network_weight);
  const std::string scored = scoring == ValidationScoring::kPerParticipant ? ", per participant" : "";
  const std::string trees_name = c.trees_stream < 0
                                     ? "trees"
                                     : "trees of " + val.stream_names[static_cast<size_t>(c.trees_stream)] +
                                           " alone (all streams " + Text(c.val_trees_streams.front().second) + ")";
  c.reason = "highest validation macro-F1 (then top-1) on " + validation + scored + ": network " + Text(c.val_network) +
             ", " + trees_name + " " + Text(c.val_trees) + ", blend (network weight " + w + ") " + Text(c.val_blend) +
             " (top-1 / macro-F1)";
  if (by_units) {
    char g[220];
    std::snprintf(g, sizeof(g),
                  "; over the trees per %s, macro-F1 gain (mean, standard error): blend %+.3f (%.3f), network %+.3f "
                  "(%.3f); one replaces the trees only above one standard error",
                  per_person ? "participant" : "fold", c.blend_gain, c.blend_gain_se, c.network_gain,
                  c.network_gain_se);
    c.reason += g;
    if (!std::isnan(c.streams_gain)) {
      std::snprintf(g, sizeof(g), "; every stream's trees over the best stream's alone %+.3f (%.3f)", c.streams_gain,
                    c.streams_gain_se);
      c.reason += g;
    }
  }
  return c;
}

TreeData PrepareTrees(const dataset::DatasetInfo& info, const model::ModelConfig& c, Observation limit,
                      const model::TreeParams& params, StreamTrees* streams) {
  std::vector<size_t> all(info.motions.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  const TensorSet windows = LoadTensors(info, all, c, limit);
  TreeData t;
  t.spec = model::TreeFeatureSpec::For(c, windows.data);
  t.features = model::TreeFeatures(windows.data, t.spec);
  t.params = params;
  t.params.threads = std::max(1, params.threads);
  const model::ModalitySet present = c.Modalities();
  if (streams != nullptr && present.Count() > 1) {
    for (model::Branch b : model::kAllBranches) {
      if (!present.Has(b)) continue;
      TreeData s = t;
      s.spec.face = b == model::Branch::kFace;
      s.spec.imu = b == model::Branch::kImu;
      s.spec.depth = b == model::Branch::kDepth;
      s.spec.face_per_frame = s.spec.face && t.spec.face_per_frame;
      if (!s.spec.face) s.spec.face_rows = 0;
      if (!s.spec.imu) s.spec.imu_rows = 0;
      if (!s.spec.depth) s.spec.depth_rows = 0;
      s.features = model::TreeFeatures(windows.data, s.spec);
      streams->emplace_back(std::string(model::BranchName(b)), std::move(s));
    }
  }
  return t;
}

model::TreeModel FitTrees(const TreeData& t, const dataset::DatasetInfo& info, const std::vector<size_t>& fit,
                          const std::function<void(int, int)>& round_done) {
  return model::TreeModel::Fit(t.features.Rows(fit), Labels(info, fit), static_cast<int>(info.classes.size()), t.params,
                               t.spec, round_done);
}

ValidationFolds CandidateFolds(const dataset::DatasetInfo& info, const std::vector<size_t>& fit, uint64_t seed) {
  ValidationFolds v;
  v.folds = ParticipantFolds(info, fit, kInnerParticipantFolds, seed);
  if (!v.folds.empty()) {
    v.by = std::to_string(v.folds.size()) + " folds of whole participants";
    v.across_people = true;
    return v;
  }
  std::vector<int> people;
  for (size_t i : fit) {
    if (std::find(people.begin(), people.end(), info.motions[i].participant) == people.end())
      people.push_back(info.motions[i].participant);
  }
  if (people.size() == 2) {
    // Two participants: each validates the candidates fitted on the other alone.
    v.folds.resize(2);
    for (size_t i : fit) {
      const size_t g = info.motions[i].participant == people[0] ? 0 : 1;
      v.folds[g].second.push_back(i);
      v.folds[1 - g].first.push_back(i);
    }
    v.by = "2 folds of whole participants (one person each: two training participants)";
    v.across_people = true;
    return v;
  }
  // One participant: no validation across people is possible. Stratified folds of the
  // motions (the same person in fitting and validation; the choice says so).
  const std::vector<int> fold = StratifiedFolds(Labels(info, fit), kInnerParticipantFolds, seed + 11);
  v.folds.resize(kInnerParticipantFolds);
  for (size_t i = 0; i < fit.size(); ++i) {
    for (int g = 0; g < kInnerParticipantFolds; ++g) {
      (fold[i] == g ? v.folds[static_cast<size_t>(g)].second : v.folds[static_cast<size_t>(g)].first).push_back(fit[i]);
    }
  }
  v.by = std::to_string(kInnerParticipantFolds) +
         " stratified folds of one participant's motions (one training participant: not across people)";
  v.across_people = false;
  return v;
}

}  // namespace reachcast::train
