// What a run records about the software that made it (run.json's "software"): the version,
// the git revision of the source tree it was built from, and the command line it was
// started with.
#pragma once

#include <string>
#include <vector>

namespace reachcast {

// The project's version (CMake's project(VERSION)), e.g. "0.1.0".
const char* SoftwareVersion();
// The source tree's git revision at build time, 12 hex digits, "-dirty" appended when
// tracked files had changes; "unknown" when built outside a git clone.
const char* GitRevision();

// The process's command line, as main received it (set once by main; empty in a library
// user that never sets it).
void SetCommandLine(int argc, const char* const* argv);
const std::vector<std::string>& CommandLine();
// The command line as one shell-quoted line (arguments with spaces or quotes in '...').
std::string CommandLineText();

}  // namespace reachcast
