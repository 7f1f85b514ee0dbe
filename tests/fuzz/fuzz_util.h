// Shared by the fuzz targets: each target is one LLVMFuzzerTestOneInput that hands the bytes
// to one reader of outside data, the way a user's file reaches it. An InputError is the
// expected answer to bad input; anything else (a crash, a sanitizer report, another
// exception, a hang, an allocation the input cannot need) is a finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "reachcast/core/error.h"

namespace reachcast::fuzz {

// A private folder for this process's scratch files (removed at exit).
inline const std::filesystem::path& ScratchFolder() {
  static const struct Folder {
    std::filesystem::path path;
    Folder() {
      const char* tmp = std::getenv("TMPDIR");
      path = std::filesystem::path(tmp ? tmp : "/tmp") / ("reachcast_fuzz_" + std::to_string(::getpid()));
      std::filesystem::create_directories(path);
    }
    ~Folder() {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
  } folder;
  return folder.path;
}

// Writes the input to a file of the given name in the scratch folder and returns its path.
inline std::string WriteInput(const uint8_t* data, size_t size, const std::string& name) {
  const std::string path = (ScratchFolder() / name).string();
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) std::abort();
  if (size > 0 && std::fwrite(data, 1, size, f) != size) std::abort();
  std::fclose(f);
  return path;
}

// Runs a reader; an InputError is the right answer to bad input, everything else escapes.
// REACHCAST_FUZZ_VERBOSE=1 prints each answer (to see what a corpus exercises).
template <typename F>
void ExpectCleanOrInputError(F&& f) {
  static const bool verbose = std::getenv("REACHCAST_FUZZ_VERBOSE") != nullptr;
  try {
    f();
    if (verbose) std::fprintf(stderr, "  read cleanly\n");
  } catch (const InputError& e) {
    if (verbose) std::fprintf(stderr, "  InputError: %s\n", e.what());
  }
}

}  // namespace reachcast::fuzz
