// Reading and writing the project's files (files.h): whole files, JSON files with errors naming
// the file, and atomic writes.
#include "reachcast/io/files.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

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

std::string ReadWholeFile(const std::string& path, const std::string& if_missing) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "file", errno ? std::strerror(errno) : "unreadable", if_missing);
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path, "file", std::strerror(errno), "read failed");
  return s;
}

}  // namespace reachcast
