#include <ros/ros.h>

#include <cstdio>
#include <memory>

#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/ros/node.h"
#include "reachcast/ros/protocol.h"

namespace reachcast::app {

void AddNodeCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("node", NetworkCommandDescription("node"));
  cmd->allow_extras();
  cmd->callback([cmd] {
    // The node's log (rosconsole writes to stdout) reaches a file or journal line by line,
    // not in 4 KiB blocks lost when the node is killed.
    std::setvbuf(stdout, nullptr, _IOLBF, 0);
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

namespace reachcast::app {

void AddProtocolCommand(CLI::App& app) {
  auto o = std::make_shared<rosnode::ProtocolSessionOptions>();
  auto windowed = std::make_shared<bool>(false);
  auto no_ros = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("protocol", NetworkCommandDescription("protocol"));
  cmd->add_option("--participant", o->participant, "participant number")->required();
  cmd->add_option("--set", o->set, "set number")->required();
  cmd->add_option("--seed", o->seed, "the study's seed (the simulator's schedule for the same seed)")->capture_default_str();
  cmd->add_option("--out", o->out, "annotation file to write (cue column; onset and end left to annotate)");
  cmd->add_option("--screenshot", o->screenshot, "PNG of the first cue's screen");
  cmd->add_option("--trials", o->max_trials, "stop after this many trials (0: all 36)")->capture_default_str();
  cmd->add_option("--countdown", o->countdown_s, "countdown seconds")->capture_default_str();
  cmd->add_option("--show", o->show_s, "seconds the target stays on screen")->capture_default_str();
  cmd->add_option("--cue-topic", o->cue_topic, "topic of the cue events")->capture_default_str();
  cmd->add_flag("--windowed", *windowed, "a window instead of full screen");
  cmd->add_flag("--no-ros", *no_ros, "do not publish the cues (no ROS master needed)");
  cmd->callback([o, windowed, no_ros] {
    o->fullscreen = !*windowed;
    o->ros = !*no_ros;
    if (o->ros) {
      int argc = 1;
      char name[] = "reachcast_protocol";
      char* argv[] = {name, nullptr};
      ros::init(argc, argv, "reachcast_protocol");
      if (!ros::master::check()) {
        throw InputError("ROS master", "ROS_MASTER_URI", ros::master::getURI(),
                         "no ROS master answers there (run roscore, or give --no-ros)");
      }
    }
    const auto r = rosnode::RunProtocolSession(*o);
    std::printf("%d trials shown%s%s%s\n", r.shown, r.aborted ? " (aborted)" : "",
                o->out.empty() ? "" : ", cues written to ", o->out.c_str());
  });
}

}  // namespace reachcast::app
