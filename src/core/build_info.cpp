// The software facts a run records: version and git revision (generated at build time by
// cmake/GitRevision.cmake) and the command line main hands over.
#include "reachcast/core/build_info.h"

namespace reachcast {

const char* GitRevisionText();  // the generated git_revision.cpp

namespace {
std::vector<std::string>& Args() {
  static std::vector<std::string> args;
  return args;
}
}  // namespace

const char* SoftwareVersion() { return REACHCAST_VERSION; }
const char* GitRevision() { return GitRevisionText(); }

void SetCommandLine(int argc, const char* const* argv) { Args().assign(argv, argv + argc); }

const std::vector<std::string>& CommandLine() { return Args(); }

std::string CommandLineText() {
  std::string out;
  for (const std::string& a : Args()) {
    if (!out.empty()) out += ' ';
    const bool plain = !a.empty() && a.find_first_of(" \t\n'\"\\$`*?;&|<>()") == std::string::npos;
    if (plain) {
      out += a;
      continue;
    }
    out += '\'';
    for (char c : a) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    out += '\'';
  }
  return out;
}

}  // namespace reachcast
