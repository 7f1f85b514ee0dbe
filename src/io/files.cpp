#include "reachcast/io/files.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "reachcast/core/error.h"

namespace reachcast {

nlohmann::json ReadJsonFile(const std::string& path, const std::string& if_missing) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "file", errno ? std::strerror(errno) : "unreadable", if_missing);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "json", e.what(), "not valid JSON");
  }
  return j;
}

}  // namespace reachcast
