// The topic map (topic_map.h): the recording's topic names, the drivers' defaults or a JSON
// file's, checked for empty and duplicate names.
#include "reachcast/io/topic_map.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <utility>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/io/files.h"

namespace reachcast {
namespace {

std::vector<std::pair<const char*, std::string TopicMap::*>> Fields() {
  return {{"depth", &TopicMap::depth},       {"depth_info", &TopicMap::depth_info},
          {"imu", &TopicMap::imu},           {"mag", &TopicMap::mag},
          {"pressure", &TopicMap::pressure}, {"face", &TopicMap::face},
          {"colour", &TopicMap::colour},     {"cue", &TopicMap::cue}};
}

bool ValidName(const std::string& n) {
  if (n.size() < 2 || n[0] != '/') return false;
  for (char c : n) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '/')) return false;
  }
  return n.find("//") == std::string::npos && n.back() != '/';
}

}  // namespace

bool TopicMap::IsValid(SettingProblem* error) const {
  std::set<std::string> seen;
  for (const auto& [key, member] : Fields()) {
    const std::string& name = this->*member;
    if (!ValidName(name)) {
      if (error) *error = {std::string("topics.") + key, name, "not a ROS topic name (e.g. /imu/data)"};
      return false;
    }
    if (!seen.insert(name).second) {
      if (error) *error = {std::string("topics.") + key, name, "the same topic is mapped twice"};
      return false;
    }
  }
  return true;
}

TopicMap TopicMap::FromJsonFile(const std::string& path) {
  const nlohmann::json j = ReadJsonFile(path, "cannot open topic map file");
  if (!j.is_object())
    throw InputError(path, "json", j.type_name(), "a topic map is a JSON object {\"imu\": \"/imu/data\", ...}");
  TopicMap map;
  auto fields = Fields();
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool known = false;
    for (const auto& [key, member] : fields) {
      if (it.key() != key) continue;
      known = true;
      if (!it.value().is_string()) throw InputError(path, it.key(), it.value().dump(), "topic names are strings");
      map.*member = it.value().get<std::string>();
    }
    if (!known) {
      throw InputError(path, it.key(), it.value().dump(),
                       "unknown key (known: depth, depth_info, imu, mag, pressure, face, colour, cue)");
    }
  }
  SettingProblem err;
  if (!map.IsValid(&err)) throw InvalidSetting(path, err);
  return map;
}

nlohmann::ordered_json TopicMap::ToJson() const {
  nlohmann::json j;
  for (const auto& [key, member] : Fields()) j[key] = this->*member;
  return j;
}

}  // namespace reachcast
