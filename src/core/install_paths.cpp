// Finds an installation's share/reachcast from the file this code was loaded from (dladdr:
// the executable, or the shared Python module that links the libraries).
#include "reachcast/core/install_paths.h"

#include <dlfcn.h>
#include <sys/auxv.h>

#include <cstdlib>
#include <filesystem>

namespace reachcast {

std::string RunningExecutable(std::string* error) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) {
    if (error) *error = ec.message();
    return "";
  }
  return self.string();
}

namespace {

// The file this code was loaded from. For the main program glibc's dladdr gives argv[0], only a
// name when the program was started through PATH (`reachcast demo`), which would then be looked
// for in the working folder; the kernel's /proc/self/exe names the running executable whole.
// The main program is the object holding its own program headers (AT_PHDR).
std::string LoadedFrom() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&InstalledDataDir), &info) == 0 || !info.dli_fname) return "";
  Dl_info main_program{};
  const auto headers = reinterpret_cast<void*>(getauxval(AT_PHDR));
  if (headers && dladdr(headers, &main_program) != 0 && main_program.dli_fbase == info.dli_fbase) {
    return RunningExecutable();
  }
  return info.dli_fname;
}

}  // namespace

std::string InstalledDataDir() {
  namespace fs = std::filesystem;
  const std::string file = LoadedFrom();
  if (file.empty()) return "";
  std::error_code ec;
  fs::path p = fs::canonical(file, ec);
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
