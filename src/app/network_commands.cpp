// Looking up the command table (command_table.cpp) and handing a network command to
// reachcast-nn.
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/core/install_paths.h"

namespace reachcast::app {

const Command* FindCommand(std::string_view name) {
  for (int i = 0; i < kCommandCount; ++i) {
    if (name == kCommands[i].name) return &kCommands[i];
  }
  return nullptr;
}

const char* CommandDescription(std::string_view name) {
  if (const Command* c = FindCommand(name)) return c->description;
  throw std::logic_error("not a command: " + std::string(name));
}

bool IsNetworkCommand(std::string_view name) {
  const Command* c = FindCommand(name);
  return c && c->network;
}

void ExecNetworkCommands(char** argv) {
  std::string error;
  const std::string self = RunningExecutable(&error);
  if (self.empty()) throw InputError("/proc/self/exe", "path", "", "cannot find this executable's folder: " + error);
  const std::string nn = (std::filesystem::path(self).parent_path() / "reachcast-nn").string();
  ::execv(nn.c_str(), argv);
  const int err = errno;
  throw InputError(nn, "executable", argv[1] ? argv[1] : "",
                   std::string("the network commands run in reachcast-nn beside reachcast, which cannot be started (") +
                       std::strerror(err) + "); build it: cmake --build build --target reachcast-nn");
}

}  // namespace reachcast::app
