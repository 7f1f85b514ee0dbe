// Finds an installation's share/reachcast from the file this code was loaded from (dladdr:
// the executable, or the shared Python module that links the libraries).
#include "reachcast/core/install_paths.h"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>

namespace reachcast {

std::string InstalledDataDir() {
  namespace fs = std::filesystem;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&InstalledDataDir), &info) == 0 || !info.dli_fname) return "";
  std::error_code ec;
  fs::path p = fs::canonical(info.dli_fname, ec);
  if (ec) return "";
  // bin/reachcast: one level up; lib/python3/dist-packages/reachcast/_reachcast.so: four.
  for (int up = 0; up < 5 && p.has_parent_path() && p != p.parent_path(); ++up) {
    p = p.parent_path();
    const fs::path share = p / "share" / "reachcast";
    if (fs::is_directory(share, ec)) return share.string();
  }
  return "";
}

std::string DataPath(const char* env, const std::string& installed, const std::string& built) {
  if (const char* v = std::getenv(env); v && *v) return v;
  const std::string dir = InstalledDataDir();
  if (!dir.empty()) {
    const std::string p = dir + "/" + installed;
    std::error_code ec;
    if (std::filesystem::exists(p, ec)) return p;
  }
  return built;
}

}  // namespace reachcast
