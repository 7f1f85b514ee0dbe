// Where an installed reachcast keeps its data (cmake --install, the Debian package):
// PREFIX/share/reachcast, holding MediaPipe's face mesh package (mediapipe/face_mesh) and the
// face models extracted from it (models/). Found from the file this code runs from (the
// executable, or the Python module), so an installed tree can move: its folder's ancestors
// are searched, nearest first, for share/reachcast.
#pragma once

#include <string>

namespace reachcast {

// PREFIX/share/reachcast of the running installation; "" when not run from one (a build tree).
std::string InstalledDataDir();

// The running executable's whole path, as the kernel names it (/proc/self/exe); "" when it
// cannot be read, with the reason in *error.
std::string RunningExecutable(std::string* error = nullptr);

// The first that is set: the environment variable `env`, InstalledDataDir()/`installed` when
// that folder exists, then `built` (the build tree's path, compiled in).
std::string DataPath(const char* env, const std::string& installed, const std::string& built);

}  // namespace reachcast
