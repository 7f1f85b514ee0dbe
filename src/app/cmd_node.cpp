#include <ros/ros.h>

#include <cstdio>
#include <memory>

#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/ros/node.h"

namespace reachcast::app {

void AddNodeCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand(
      "node", "the live ROS node: subscribes to the recording topics, publishes decisions (docs/realtime.md). "
              "Parameters as ROS private parameters, e.g. _model:=RUN/reachnet.ts.pt _window:=0.5");
  cmd->allow_extras();
  cmd->callback([cmd] {
    std::vector<std::string> args = cmd->remaining();
    std::vector<char*> argv;
    std::string name = "reachcast";
    argv.push_back(name.data());
    for (auto& a : args) argv.push_back(a.data());
    int argc = static_cast<int>(argv.size());
    ros::init(argc, argv.data(), "reachcast");
    if (argc > 1) {
      throw InputError("command line", "node", argv[1], "not a ROS remapping or parameter (name:=value, _param:=value)");
    }
    if (!ros::master::check()) {
      throw InputError("ROS master", "ROS_MASTER_URI", ros::master::getURI(), "no ROS master answers there (run roscore)");
    }
    const rosnode::NodeOptions o = rosnode::ReadNodeParameters();
    rosnode::RunNode(o);
  });
}

}  // namespace reachcast::app
