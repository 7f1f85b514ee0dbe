// The live ROS node (roscpp): subscribes to the topic map's streams, runs the streaming
// predictor and publishes every decision (docs/realtime.md, "The live node"):
//   ~decision       std_msgs/String, JSON: stamp, onset, region, confidence, the
//                   probabilities by region name, column and row marginals, latency
//   ~probabilities  std_msgs/Float32MultiArray: the probabilities, dim label = the class
//                   names in order, comma-separated
//   ~shelf          visualization_msgs/MarkerArray: the 3 x 3 shelf, each cell shaded by
//                   its probability, for rviz
//   /diagnostics    diagnostic_msgs/DiagnosticArray once a second: stream ages, counters, the
//                   deciding threads' scheduling, and whether the host stretches decisions
//                   (wall time far above the thread's CPU time, with preemptions: WARN)
#pragma once

#include <string>
#include <vector>

#include "reachcast/core/scheduling.h"
#include "reachcast/io/topic_map.h"
#include "reachcast/realtime/predictor.h"

namespace reachcast::rosnode {

struct NodeOptions {
  std::string model;  // TorchScript artefact (or a run folder holding reachnet.ts.pt)
  // The node's full name (/ns/name), set where the node is made: its diagnostic status is
  // "name: predictor" (without the leading slash, as diagnostic_updater names it), so two
  // nodes stay apart in an aggregator.
  std::string node_name = "/reachcast";
  std::string topic_map;  // JSON file; empty: the defaults
  std::string frame_id = "shelf";
  double stale_s = 1.0;  // a stream silent this long is reported stale
  // LibTorch threads; 0 (auto): two where the deciding threads got real-time scheduling,
  // else one (docs/realtime.md: two threads sharing busy cores wait on each other).
  int threads = 0;
  SchedulingOptions scheduling;  // the deciding threads' (core/scheduling.h): auto tries SCHED_FIFO
  bool lock_memory = true;       // mlockall once the model is loaded (core/allocator.h's LockMemory)
  // Face meshes computed in the node from the colour topic (docs/facemesh.md) instead of
  // taken from the face topic; each is also published on the face topic, so that
  // `rosbag record` keeps it.
  bool facemesh = false;
  std::string facemesh_models;  // folder of the two .tflite files; empty: the setup step's
  // The first decision's window (~window): given, on purpose, a window other than the
  // artefact's is decided at and its decisions marked off_window; not given, the artefact's.
  double window_s = 0;
  bool window_on_purpose = false;
  realtime::PredictorOptions predictor;  // its window_s is set from the above at load
  // ROS 2: the sensor subscriptions' QoS. sensor_data (best effort, as rclcpp's
  // SensorDataQoS: matches every camera and IMU driver) or reliable (keep all: a played
  // recording arrives whole, but a best-effort driver does not match it).
  bool sensor_reliable = false;
};

// The node's parameters wherever they come from: ROS 1's parameter server (~name) or ROS 2's
// command line (--ros-args -p name:=value).
class NodeParameters {
 public:
  virtual ~NodeParameters() = default;
  virtual std::string Where(const std::string& name) const = 0;  // "/reachcast/window"
  virtual bool Has(const std::string& name) const = 0;
  // False when absent; an InputError naming the parameter when its value has another type.
  virtual bool Get(const std::string& name, std::string* v) const = 0;
  virtual bool Get(const std::string& name, double* v) const = 0;
  virtual bool Get(const std::string& name, int* v) const = 0;
  virtual bool Get(const std::string& name, bool* v) const = 0;
  virtual bool Get(const std::string& name, std::vector<double>* v) const = 0;
  // Every parameter given, where the source can list them (ROS 2's); one the node does not
  // know is refused, so that a typo is not silently a default.
  virtual std::vector<std::string> Given() const { return {}; }
};

// Reads the node's parameters once (model, window, refine, stall, stale, threads, scheduling,
// priority, lock_memory, topic_map, frame_id, facemesh, facemesh_models, onset; ROS 2 also
// sensor_qos) and checks them; InputError names the parameter and its value.
NodeOptions ReadNodeParameters(const NodeParameters& p);
NodeOptions ReadNodeParameters();  // ROS 1: the node's private parameters (~name)

// Runs until ROS shuts down. ros::init must have been called.
void RunNode(const NodeOptions& o);

// Registers every publication and subscription of this process again with the master, as
// after a master restart (roscpp registers only once); the count registered, -1 if the
// node's own registrations could not be read. The node calls it when the master's /run_id
// changes.
int RegisterWithMaster();

// The decision as the JSON the node publishes.
std::string DecisionJson(const realtime::Decision& d, const std::vector<std::string>& classes);

}  // namespace reachcast::rosnode
