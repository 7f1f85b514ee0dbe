// `reachcast node`, `protocol`, `play` and `record`: the live node on ROS 1 (`_name:=value`) or
// ROS 2 (`--ros-args -p name:=value`), the protocol window, and ROS 2's player and recorder.
#include <ros/ros.h>

#include <algorithm>
#include <cstdio>
#include <memory>

#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/ros/node.h"
#include "reachcast/ros/protocol.h"
#include "reachcast/ros/ros2.h"

namespace reachcast::app {

void AddNodeCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("node", CommandDescription("node"));
  cmd->allow_extras();
  cmd->prefix_command();    // everything after `node` is ROS's: remappings, or --ros-args
  cmd->fallthrough(false);  // ... and stays the node's (not the top level's --log-level and --config)
  cmd->callback([cmd] {
    std::vector<std::string> ros_args = cmd->remaining();
    if (std::find(ros_args.begin(), ros_args.end(), "--ros-args") != ros_args.end()) {
      // ROS 2: `reachcast node --ros-args -p model:=RUN -r __node:=reachcast`.
      std::setvbuf(stdout, nullptr, _IOLBF, 0);
      if (ros_args.front() != "--ros-args") {
        throw InputError("command line", "node", ros_args.front(),
                         "ROS 1 arguments (name:=value) and ROS 2's --ros-args do not mix: give one");
      }
      rosnode::RunRos2Node(rosnode::ReadRos2Node(ros_args));
      return;
    }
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
      throw InputError("command line", "node", argv[1],
                       "not a ROS remapping or parameter (name:=value, _param:=value)");
    }
    if (!ros::master::check()) {
      throw InputError("ROS master", "ROS_MASTER_URI", ros::master::getURI(),
                       "no ROS master answers there (run roscore)");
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
  CLI::App* cmd = app.add_subcommand("protocol", CommandDescription("protocol"));
  cmd->add_option("--participant", o->participant, "participant number")->required();
  cmd->add_option("--set", o->set, "set number")->required();
  cmd->add_option("--seed", o->seed, "the study's seed (the simulator's schedule for the same seed)")
      ->capture_default_str();
  cmd->add_option("--out", o->out, "annotation file to write (cue column; onset and end left to annotate)");
  cmd->add_option("--screenshot", o->screenshot, "PNG of the first cue's screen");
  cmd->add_option("--trials", o->max_trials, "stop after this many trials (0: all 36)")->capture_default_str();
  cmd->add_option("--countdown", o->countdown_s, "countdown seconds")->capture_default_str();
  cmd->add_option("--show", o->show_s, "seconds the target stays on screen")->capture_default_str();
  cmd->add_option("--cue-topic", o->cue_topic, "topic of the cue events")->capture_default_str();
  auto no_window = std::make_shared<bool>(false);
  cmd->add_flag("--windowed", *windowed, "a window instead of full screen");
  cmd->add_flag("--no-window", *no_window,
                "no window: the schedule on the clock alone, each cue printed (a lab that cues by sound or a second "
                "screen)");
  cmd->add_flag("--no-ros", *no_ros, "do not publish the cues (no ROS master needed)");
  cmd->add_flag("--ros2", o->ros2,
                "publish the cues on ROS 2 (DDS: ROS_DOMAIN_ID, ROS_LOCALHOST_ONLY) instead of ROS 1");
  cmd->callback([o, windowed, no_ros, no_window] {
    o->fullscreen = !*windowed;
    o->window = !*no_window;
    if (*windowed && *no_window) throw InputError("command line", "--windowed", "--no-window", "give one of them");
    o->ros = !*no_ros && !o->ros2;
    if (o->ros2 && *no_ros) throw InputError("command line", "--ros2", "--no-ros", "give one of them");
    if (o->ros2) o->domain = ros2::DomainOptions::FromEnvironment();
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

namespace reachcast::app {

void AddPlayCommand(CLI::App& app) {
  auto o = std::make_shared<rosnode::PlayOptions>();
  auto best_effort = std::make_shared<bool>(false);
  CLI::App* cmd = app.add_subcommand("play", CommandDescription("play"));
  cmd->add_option("recording", o->recording, "ROS 1 bag, rosbag2 folder or .mcap file")
      ->required()
      ->check(CLI::ExistingPath);
  cmd->add_option("--rate,-r", o->rate, "times the recording's own timing")->capture_default_str();
  cmd->add_flag("--loop,-l", o->loop, "play again from the start until stopped");
  cmd->add_option("--delay,-d", o->delay_s, "seconds between making the writers and the first message (discovery)")
      ->capture_default_str();
  cmd->add_option("--start,--start-offset", o->start_s, "start this many seconds into the recording")
      ->capture_default_str();
  cmd->add_option("--duration,--playback-duration", o->duration_s, "play this many seconds of it (0: to the end)")
      ->capture_default_str();
  cmd->add_option("--clock", o->clock_hz,
                  "publish the recording's time on /clock (rosgraph_msgs/msg/Clock) this many times a "
                  "second (--clock alone: 40, as ros2 bag play; default: none)")
      ->expected(0, 1)
      ->default_str("40")     // what --clock alone gives
      ->configurable(false);  // a config file would read the 40 as given
  cmd->add_option("--topics", o->topics, "only these topics");
  cmd->add_flag("--best-effort", *best_effort, "best-effort writers (default: reliable, keep last 1000)");
  cmd->callback([o, best_effort] {
    o->reliable = !*best_effort;
    const rosnode::PlaySummary s = rosnode::Play(*o, ros2::DomainOptions::FromEnvironment());
    std::printf("played %ld messages in %.1f s (%ld pass%s)\n", s.messages, s.seconds, s.loops,
                s.loops == 1 ? "" : "es");
    for (const auto& k : s.skipped) std::printf("  not played (not a study type): %s\n", k.c_str());
  });
}

void AddRecordCommand(CLI::App& app) {
  auto o = std::make_shared<rosnode::RecordOptions>();
  CLI::App* cmd = app.add_subcommand("record", CommandDescription("record"));
  cmd->add_option("--out,-o", o->out, "rosbag2 folder (or .mcap file) to write")->required();
  cmd->add_option("--node", o->node, "the node whose outputs to record")->capture_default_str();
  cmd->add_option("--topics", o->topics, "further topics (their types as the graph announces them)");
  cmd->add_flag("--all,-a", o->all, "every topic the graph announces, as it is announced (ros2 bag record -a)");
  cmd->add_option("--duration", o->duration_s, "seconds to record (0: until Ctrl-C)")->capture_default_str();
  cmd->callback([o] {
    const rosnode::RecordSummary s = rosnode::Record(*o, ros2::DomainOptions::FromEnvironment());
    std::printf("recorded %llu messages into %s\n", static_cast<unsigned long long>(s.messages), o->out.c_str());
    for (const auto& t : s.topics) std::printf("  %s\n", t.c_str());
  });
}

}  // namespace reachcast::app
