// The network's configuration (config.h): presets, modality sets and their JSON form, checked
// so that a bad value names its field.
#include "reachcast/model/config.h"

#include "reachcast/core/samples.h"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <utility>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/core/error.h"

namespace reachcast::model {

std::string_view BranchName(Branch b) {
  switch (b) {
    case Branch::kFace: return "face";
    case Branch::kImu: return "imu";
    case Branch::kDepth: return "depth";
  }
  RC_CHECK(false, "unknown branch");
  return {};
}

bool ModalitySet::Has(Branch b) const {
  switch (b) {
    case Branch::kFace: return face;
    case Branch::kImu: return imu;
    case Branch::kDepth: return depth;
  }
  return false;
}

std::string ModalitySet::Text(char sep) const {
  std::string s;
  for (Branch b : kAllBranches) {
    if (Has(b)) s += (s.empty() ? "" : std::string(1, sep)) + std::string(BranchName(b));
  }
  return s;
}

bool ModalitySet::Parse(const std::string& list, ModalitySet* out, std::string* error) {
  ModalitySet m{false, false, false};
  std::string entry;
  for (size_t i = 0; i <= list.size(); ++i) {
    if (i < list.size() && list[i] != ',' && list[i] != '+') {
      entry += list[i];
      continue;
    }
    if (entry == "face") {
      m.face = true;
    } else if (entry == "imu" || entry == "motion") {
      m.imu = true;
    } else if (entry == "depth") {
      m.depth = true;
    } else {
      if (error) *error = "unknown modality '" + entry + "' (face, imu, depth)";
      return false;
    }
    entry.clear();
  }
  if (m.Count() == 0) {
    if (error) *error = "at least one of face, imu, depth";
    return false;
  }
  *out = m;
  return true;
}

ModalitySet ParseModalities(const std::string& list, const std::string& source, const std::string& field) {
  ModalitySet m;
  std::string err;
  if (!ModalitySet::Parse(list, &m, &err)) throw InputError(source, field, list, err);
  return m;
}

std::string_view PresetName(Preset p) { return NameOf(kPresetNames, p); }

std::optional<Preset> PresetFromName(std::string_view name) { return FindName(kPresetNames, name); }

Preset ParsePreset(const std::string& name, const std::string& source, const std::string& field) {
  return ParseName(kPresetNames, name, source, field);
}

ModelConfig ModelConfig::For(model::Preset p) {
  ModelConfig c;
  c.preset = p;
  if (p == model::Preset::kCompact) {
    c.face_hidden = 32;
    c.face_heads = 4;
    c.imu_hidden = 32;
    c.imu_heads = 4;
    c.depth_input_pool = 4;  // 256 x 188 -> 64 x 47
    c.conv1_filters = 4;
    c.conv1_kernel = 4;
    c.pool1_h = 2;
    c.pool1_w = 3;
    c.conv2_filters = 8;
    c.conv2_kernel = 2;
    c.pool2_h = 2;
    c.pool2_w = 2;
    c.depth_latent = 63;
    c.depth_lstm_hidden = 64;
    c.classifier_hidden = {128, 64, 32};
    // The paper's rates (0.6 / 0.4 / 0.2) belong to layers of 1024 / 256 / 64 units; at 128 /
    // 64 / 32 they leave the depth model on its initial plateau (loss ln 9 after 80 epochs,
    // docs/model.md), so the compact preset drops less.
    c.classifier_dropout = {0.2, 0.1, 0.0};
    c.conv_dropout = 0.1;
  }
  return c;
}

void ModelConfig::SetModalities(const ModalitySet& m) {
  face = m.face;
  imu = m.imu;
  depth = m.depth;
}

ModalitySet ModelConfig::Modalities() const { return ModalitySet{face, imu, depth}; }

int ModelConfig::DepthFlatten() const {
  int h = depth_height / depth_input_pool, w = depth_width / depth_input_pool;
  h = (h - conv1_kernel + 1) / pool1_h;
  w = (w - conv1_kernel + 1) / pool1_w;
  h = (h - conv2_kernel + 1) / pool2_h;
  w = (w - conv2_kernel + 1) / pool2_w;
  return h > 0 && w > 0 ? conv2_filters * h * w : 0;
}

std::string ModelConfig::DepthCropText(const std::string& rule) {
  return rule.empty() ? "not recorded (the centre's median depth as the user, 80 % of the width, before the rule was "
                        "recorded)"
                      : rule;
}

int ModelConfig::FusionWidth() const {
  return (face ? 2 * face_hidden : 0) + (imu ? 2 * imu_hidden : 0) + (depth ? depth_lstm_hidden : 0);
}

bool ModelConfig::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, long long v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (num_classes < 2 || num_classes > 10000) return fail("num_classes", num_classes, "must be 2..10000");
  // Sizes from a file (a run's manifest, an artefact) are bounded before any layer is made.
  constexpr int kMaxWidth = 1 << 16;
  const std::pair<const char*, int> sizes[] = {{"face_hidden", face_hidden},
                                               {"face_heads", face_heads},
                                               {"imu_hidden", imu_hidden},
                                               {"imu_heads", imu_heads},
                                               {"depth_input_pool", depth_input_pool},
                                               {"conv1_filters", conv1_filters},
                                               {"conv1_kernel", conv1_kernel},
                                               {"pool1_h", pool1_h},
                                               {"pool1_w", pool1_w},
                                               {"conv2_filters", conv2_filters},
                                               {"conv2_kernel", conv2_kernel},
                                               {"pool2_h", pool2_h},
                                               {"pool2_w", pool2_w},
                                               {"depth_latent", depth_latent},
                                               {"depth_lstm_hidden", depth_lstm_hidden},
                                               {"depth_width", depth_width},
                                               {"depth_height", depth_height}};
  for (const auto& [name, v] : sizes) {
    if (v < 1 || v > kMaxWidth) return fail(name, v, "must be 1..65536");
  }
  if (face_in > (1 << 24) || imu_in > (1 << 24))
    return fail("inputs", std::max(face_in, imu_in), "at most 2^24 features");
  for (int h : classifier_hidden) {
    if (h < 1 || h > kMaxWidth) return fail("classifier_hidden", h, "must be 1..65536");
  }
  for (double d : classifier_dropout) {
    if (!(d >= 0 && d < 1)) return fail("classifier_dropout", static_cast<long long>(d * 100), "percent must be 0..99");
  }
  if (!(conv_dropout >= 0 && conv_dropout < 1)) {
    return fail("conv_dropout", static_cast<long long>(conv_dropout * 100), "percent must be 0..99");
  }
  if (face && (2 * face_hidden) % face_heads) return fail("face_heads", face_heads, "must divide 2 x face_hidden");
  if (imu && (2 * imu_hidden) % imu_heads) return fail("imu_heads", imu_heads, "must divide 2 x imu_hidden");
  if (depth && DepthFlatten() <= 0) return fail("conv kernels", conv1_kernel, "too large for the depth image");
  if (classifier_hidden.size() != classifier_dropout.size()) {
    return fail("classifier_dropout", static_cast<long long>(classifier_dropout.size()), "one per hidden layer");
  }
  // An absent modality's size is kept (a dataset without IMU has 1) but not used.
  if (face && face_in < 2) return fail("face_in", face_in, "rows hold features + elapsed time");
  if (imu && imu_in < 2) return fail("imu_in", imu_in, "rows hold features + elapsed time");
  if (face_in < 1 || imu_in < 1) return fail("inputs", std::min(face_in, imu_in), "at least the elapsed time");
  return true;
}

nlohmann::ordered_json ModelConfig::ToJson() const {
  nlohmann::ordered_json j = {{"preset", std::string(PresetName(preset))},
                              {"modalities", Modalities().Text()},
                              {"num_classes", num_classes},
                              {"face_in", face_in},
                              {"imu_in", imu_in},
                              {"depth_width", depth_width},
                              {"depth_height", depth_height},
                              {"face_hidden", face_hidden},
                              {"face_heads", face_heads},
                              {"imu_hidden", imu_hidden},
                              {"imu_heads", imu_heads},
                              {"depth_input_pool", depth_input_pool},
                              {"depth_relative", depth_relative},
                              {"face_relative", face_relative},
                              {"face_per_frame", face_per_frame},
                              {"conv1", {conv1_filters, conv1_kernel, pool1_h, pool1_w}},
                              {"conv2", {conv2_filters, conv2_kernel, pool2_h, pool2_w}},
                              {"conv_dropout", conv_dropout},
                              {"depth_latent", depth_latent},
                              {"depth_lstm_hidden", depth_lstm_hidden},
                              {"classifier_hidden", classifier_hidden},
                              {"classifier_dropout", classifier_dropout}};
  if (depth) j["depth_crop"] = depth_crop;  // how the frames it learnt from were cropped
  if (imu && !imu_groups.empty()) j["imu_groups"] = imu_groups;
  return j;
}

unsigned ModelConfig::ImuGroups() const {
  if (imu_groups.empty()) return kImuAllGroups;
  return ImuGroupsFromString(imu_groups).value_or(kImuAllGroups);
}

namespace {
// A whole number of int range from a configuration (a file's): anything else (a float, 1e78,
// text) is an InputError naming the key, never a conversion.
int Int(const nlohmann::json& v, const std::string& key) {
  if (!v.is_number_integer() || v.get<int64_t>() < std::numeric_limits<int>::min() ||
      v.get<int64_t>() > std::numeric_limits<int>::max()) {
    throw InputError("model config", key, v.dump(), "must be a whole number");
  }
  return static_cast<int>(v.get<int64_t>());
}
double Real(const nlohmann::json& v, const std::string& key) {
  if (!v.is_number()) throw InputError("model config", key, v.dump(), "must be a number");
  return v.get<double>();
}
// An optional true / false (absent: `absent`, what files from before the key meant).
bool Flag(const nlohmann::json& j, const std::string& key, bool absent) {
  if (!j.contains(key)) return absent;
  const nlohmann::json& v = j.at(key);
  if (!v.is_boolean()) throw InputError("model config", key, v.dump(), "must be true or false");
  return v.get<bool>();
}
}  // namespace

ModelConfig ModelConfig::FromJson(const std::string& text) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError("model config", "json", e.what(), "malformed model configuration");
  }
  return FromJson(j);
}

ModelConfig ModelConfig::FromJson(const nlohmann::json& j) {
  ModelConfig c;
  try {
    c.preset = ParsePreset(j.at("preset").get<std::string>(), "model config", "preset");
    std::string err;
    ModalitySet m;
    const std::string list = j.at("modalities").get<std::string>();
    if (!ModalitySet::Parse(list, &m, &err)) throw InputError("model config", "modalities", list, err);
    c.SetModalities(m);
    auto get = [&](const char* key) { return Int(j.at(key), key); };
    c.num_classes = get("num_classes");
    c.face_in = get("face_in");
    c.imu_in = get("imu_in");
    c.depth_width = get("depth_width");
    c.depth_height = get("depth_height");
    c.face_hidden = get("face_hidden");
    c.face_heads = get("face_heads");
    c.imu_hidden = get("imu_hidden");
    c.imu_heads = get("imu_heads");
    c.depth_input_pool = get("depth_input_pool");
    c.depth_relative = Flag(j, "depth_relative", false);
    c.face_relative = Flag(j, "face_relative", false);
    c.face_per_frame = Flag(j, "face_per_frame", false);
    if (j.contains("depth_crop") && !j.at("depth_crop").is_string()) {
      throw InputError("model config", "depth_crop", j.at("depth_crop").dump(), "must be text");
    }
    c.depth_crop = j.value("depth_crop", "");
    if (j.contains("imu_groups") &&
        (!j.at("imu_groups").is_string() || !ImuGroupsFromString(j.at("imu_groups").get<std::string>()))) {
      throw InputError("model config", "imu_groups", j.at("imu_groups").dump(),
                       "expected IMU channel groups, e.g. \"accel,gyro,mag,pressure\"");
    }
    c.imu_groups = j.value("imu_groups", "");
    const auto &c1 = j.at("conv1"), &c2 = j.at("conv2");
    c.conv1_filters = Int(c1.at(0), "conv1[0]"), c.conv1_kernel = Int(c1.at(1), "conv1[1]");
    c.pool1_h = Int(c1.at(2), "conv1[2]"), c.pool1_w = Int(c1.at(3), "conv1[3]");
    c.conv2_filters = Int(c2.at(0), "conv2[0]"), c.conv2_kernel = Int(c2.at(1), "conv2[1]");
    c.pool2_h = Int(c2.at(2), "conv2[2]"), c.pool2_w = Int(c2.at(3), "conv2[3]");
    c.conv_dropout = Real(j.at("conv_dropout"), "conv_dropout");
    c.depth_latent = get("depth_latent");
    c.depth_lstm_hidden = get("depth_lstm_hidden");
    c.classifier_hidden.clear();
    for (const auto& v : j.at("classifier_hidden")) c.classifier_hidden.push_back(Int(v, "classifier_hidden"));
    c.classifier_dropout.clear();
    for (const auto& v : j.at("classifier_dropout")) c.classifier_dropout.push_back(Real(v, "classifier_dropout"));
  } catch (const nlohmann::json::exception& e) {
    throw InputError("model config", "json", e.what(), "malformed model configuration");
  }
  return c;
}

std::string ModelInfo::Report() const {
  std::ostringstream s;
  char b[200];
  std::snprintf(b, sizeof(b), "  %-12s %15s %15s %9s\n", "part", "parameters", "paper", "ratio");
  s << b;
  for (const BranchCount& c : branches) {
    if (c.paper > 0) {
      std::snprintf(b, sizeof(b), "  %-12s %15lld %15lld %8.3fx\n", c.name.c_str(), c.ours, c.paper,
                    static_cast<double>(c.ours) / c.paper);
    } else {
      std::snprintf(b, sizeof(b), "  %-12s %15lld %15s %9s\n", c.name.c_str(), c.ours, "-", "");
    }
    s << b;
  }
  std::snprintf(b, sizeof(b), "  %.3g FLOPs per prediction (batch 1), %.1f MB of float32 weights\n",
                flops_per_prediction, weight_bytes / 1e6);
  s << b;
  std::snprintf(b, sizeof(b),
                "  streaming decision (the window's last IMU sample closes it; the rest ran on arrival): %.3g FLOPs, "
                "%.1f MB of weights\n",
                decision_flops, decision_weight_bytes / 1e6);
  s << b;
  return s.str();
}

}  // namespace reachcast::model
