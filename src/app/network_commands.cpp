#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <string>

#include "commands.h"
#include "reachcast/core/error.h"

namespace reachcast::app {

const NetworkCommand kNetworkCommands[] = {
    {"demo", "the main job, end to end, on a small simulated study"},
    {"calibrate",
     "the simulator against the paper: a study at the paper's scale, Table 1, and every model on the paper's "
     "protocol beside Table 3 (OUT/calibration.md)"},
    {"model", "the networks"},
    {"train", "cross-validation on the training split, then the test split (the paper's protocol)"},
    {"evaluate", "a trained run on a dataset's split: predictions.csv and metrics.json"},
    {"compare", "the paper's comparison: unimodal baselines and the fusion model, same protocol, beside gradient-boosted trees"},
    {"baseline", "the classical peer: gradient-boosted trees (XGBoost) on the same windows, folds and metrics"},
    {"early",
     "early-prediction curves of a trained run on the test split: accuracy against observed time and fraction of "
     "the motion, confidence stopping"},
    {"replay", "recorded bags through the streaming predictor: decisions, latency, grace time per motion"},
    {"node",
     "the live ROS node: subscribes to the recording topics, publishes decisions (docs/realtime.md). ROS 1: "
     "parameters as private parameters, e.g. _model:=RUN _window:=0.5; ROS 2 (DDS, no ROS 2 installation "
     "needed): --ros-args -p model:=RUN -p window:=0.5"},
    {"play", "plays a ROS 1 bag or rosbag2 recording onto ROS 2's wire with its timing, as ros2 bag play does"},
    {"record", "records the ROS 2 node's outputs (and any topics listed) into a rosbag2 MCAP folder"},
    {"protocol",
     "run the study's seeded schedule for a real participant: full-screen countdown and target, cues published on "
     "/experiment/cue (space: pause/resume, q or Esc: abort)"},
    {"facemesh", "MediaPipe's 468 face landmarks from a colour image, on MediaPipe's own models (docs/facemesh.md)"},
    {"completion",
     "a bash completion script of every command and flag: source <(reachcast completion bash) (run by reachcast-nn, "
     "which knows every command's flags)"},
};
const int kNetworkCommandCount = static_cast<int>(sizeof(kNetworkCommands) / sizeof(kNetworkCommands[0]));

namespace {
const NetworkCommand* Find(std::string_view name) {
  for (int i = 0; i < kNetworkCommandCount; ++i) {
    if (name == kNetworkCommands[i].name) return &kNetworkCommands[i];
  }
  return nullptr;
}
}  // namespace

const char* NetworkCommandDescription(std::string_view name) {
  if (const NetworkCommand* c = Find(name)) return c->description;
  throw std::logic_error("not a network command: " + std::string(name));
}

bool IsNetworkCommand(std::string_view name) { return Find(name) != nullptr; }

void ExecNetworkCommands(char** argv) {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) throw InputError("/proc/self/exe", "path", "", "cannot find this executable's folder: " + ec.message());
  const std::string nn = (self.parent_path() / "reachcast-nn").string();
  ::execv(nn.c_str(), argv);
  const int err = errno;
  throw InputError(nn, "executable", argv[1] ? argv[1] : "",
                   std::string("the network commands run in reachcast-nn beside reachcast, which cannot be started (") +
                       std::strerror(err) + "); build it: cmake --build build --target reachcast-nn");
}

}  // namespace reachcast::app
