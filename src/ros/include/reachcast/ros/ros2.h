// reachcast on ROS 2's wire (dds.h): the live node, `play` and `record`
// (docs/realtime.md, "ROS 2").
//
// The node's topics, in its namespace (-r __ns:=/lab) and under its name (-r __node:=...):
//   ~/decision       std_msgs/msg/String (JSON, as the ROS 1 node's)     reliable, keep last 10
//   ~/probabilities  std_msgs/msg/Float32MultiArray                      reliable, keep last 10
//   ~/shelf          visualization_msgs/msg/MarkerArray                   reliable, transient local
//   /diagnostics     diagnostic_msgs/msg/DiagnosticArray, once a second   reliable, keep last 10
// and it reads the topic map's streams (remappable with -r from:=to) with sensor_qos.
#pragma once

#include <atomic>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/ros/dds.h"
#include "reachcast/ros/node.h"

namespace reachcast::rosnode {

struct Ros2NodeSetup {
  NodeOptions node;
  ros2::DomainOptions domain;
  ros2::RosArgs args;
};

// The node's parameters from `--ros-args -p name:=value ...` and the domain from the
// environment (ROS_DOMAIN_ID, ROS_LOCALHOST_ONLY, ...). InputError names the parameter.
Ros2NodeSetup ReadRos2Node(const std::vector<std::string>& args);

// Runs until SIGINT or SIGTERM (or *stop, when given, becomes true).
void RunRos2Node(const Ros2NodeSetup& setup, const std::atomic<bool>* stop = nullptr);

struct PlayOptions {
  std::string recording;  // ROS 1 bag or rosbag2 folder / .mcap
  double rate = 1.0;      // times the recording's own timing
  bool loop = false;
  double delay_s = 1.0;                // after the writers are made, before the first message (discovery)
  double start_s = 0, duration_s = 0;  // from the recording's first message; 0: to the end
  std::vector<std::string> topics;     // empty: all
  bool reliable = true;                // QoS of the writers: reliable (keep last 1000), or best effort
  // Publishes the recording's time on /clock (rosgraph_msgs/msg/Clock) this many times a
  // second while it plays, for nodes on simulated time (use_sim_time); 0: none.
  double clock_hz = 0;
  bool IsValid(SettingProblem* error) const;
};
struct PlaySummary {
  long messages = 0, loops = 0;
  double seconds = 0;                // wall time
  std::vector<std::string> skipped;  // "topic (type): N" a ROS 1 bag holds of other types
};
// Plays a recording onto ROS 2's wire with its timing, as `ros2 bag play` does; stops early
// on SIGINT (or *stop).
PlaySummary Play(const PlayOptions& o, const ros2::DomainOptions& domain, const std::atomic<bool>* stop = nullptr);

struct RecordOptions {
  std::string out;                  // rosbag2 folder (or .mcap file)
  std::string node = "/reachcast";  // whose outputs: NODE/decision, NODE/probabilities, NODE/shelf, /diagnostics
  std::vector<std::string> topics;  // further topics; their types as the graph announces them
  bool all = false;                 // every topic the graph announces (ros2 bag record -a)
  double duration_s = 0;            // 0: until SIGINT or SIGTERM
  bool IsValid(SettingProblem* error) const;
};
struct RecordSummary {
  uint64_t messages = 0;
  std::vector<std::string> topics;  // "topic (type): N"
};
RecordSummary Record(const RecordOptions& o, const ros2::DomainOptions& domain,
                     const std::atomic<bool>* stop = nullptr);

}  // namespace reachcast::rosnode
