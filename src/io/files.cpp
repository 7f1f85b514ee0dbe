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

}  // namespace reachcast
