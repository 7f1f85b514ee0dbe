#include "reachcast/io/files.h"

#include <filesystem>
#include <fstream>

#include "reachcast/core/error.h"

namespace reachcast {

void WriteFileAtomic(const std::string& path, const std::string& content) {
  const std::string tmp = path + ".partial";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw InputError(path, "", "", "cannot create file");
    out << content;
    out.flush();
    if (!out) throw InputError(path, "", "", "write failed (disk full?)");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw InputError(path, "", "", "cannot move the file into place: " + ec.message());
}

nlohmann::json ReadJsonFile(const std::string& path, const std::string& if_missing) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", if_missing);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path, "", "", std::string("not valid JSON: ") + e.what());
  }
  return j;
}

}  // namespace reachcast
