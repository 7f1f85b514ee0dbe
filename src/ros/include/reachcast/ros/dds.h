// ROS 2's wire without a ROS 2 installation: DDS (eProsima Fast DDS, ROS 2's default
// middleware, from Debian's libfastrtps-dev) with ROS 2's documented mapping (the rmw
// design, "Topic and Service name mapping to DDS"):
//   - a ROS topic /a/b is the DDS topic rt/a/b;
//   - a ROS type pkg/msg/T is the DDS type pkg::msg::dds_::T_, its samples CDR with the
//     4-byte encapsulation header (XCDR1, what rmw_fastrtps and rmw_cyclonedds write), the
//     bytes io's CDR codec reads and writes;
//   - the domain is ROS_DOMAIN_ID (0 by default);
//   - the node is announced on ros_discovery_info (rmw_dds_common's ParticipantEntitiesInfo),
//     so that `ros2 node list` and `ros2 topic info -v` show it by name;
//   - ROS_LOCALHOST_ONLY=1, or ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, keeps every packet on
//     127.0.0.1 (unicast discovery, multicast off); ROS_STATIC_PEERS adds unicast peers.
// Fast DDS's own XML profiles (FASTRTPS_DEFAULT_PROFILES_FILE) apply as they do to a ROS 2
// node on rmw_fastrtps. Fast DDS stays out of this header.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/core/time.h"

namespace reachcast::ros2 {

// ROS 2's names on the DDS wire. DdsTopicName: "/imu/data" -> "rt/imu/data" (a relative
// name is resolved against the namespace). DdsTypeName: "sensor_msgs/msg/Imu" ->
// "sensor_msgs::msg::dds_::Imu_"; RosTypeName is its inverse (empty when not of that form).
std::string DdsTopicName(const std::string& ros_topic, const std::string& ns = "/");
std::string RosTopicName(const std::string& dds_topic);  // "rt/a" -> "/a"; empty when not rt/
std::string DdsTypeName(const std::string& ros2_type);
std::string RosTypeName(const std::string& dds_type);

// The QoS profiles of rclcpp (rmw_qos_profile_*).
struct Qos {
  bool reliable = true;
  bool transient_local = false;  // late joiners get the last `depth` samples
  bool keep_all = false;
  int depth = 10;
  static Qos Default() { return {}; }                           // reliable, volatile, keep last 10
  static Qos SensorData() { return {false, false, false, 5}; }  // best effort, keep last 5
  static Qos Latched() { return {true, true, false, 1}; }       // a map or a shelf: the last one
  std::string Describe() const;
};

struct DomainOptions {
  int domain_id = 0;                      // ROS_DOMAIN_ID
  bool localhost_only = false;            // ROS_LOCALHOST_ONLY=1 / ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
  std::vector<std::string> static_peers;  // ROS_STATIC_PEERS (';'-separated addresses)
  std::string node_name = "reachcast", node_namespace = "/";
  // rmw_dds_common's Gid: 24 bytes up to Humble, 16 from Iron (ROS_DISTRO picks).
  int gid_bytes = 16;
  // From the environment; InputError naming the variable and its value when one is not valid
  // (a domain outside 0..232, an unknown discovery range).
  static DomainOptions FromEnvironment();
  bool IsValid(SettingProblem* error) const;
};

// One DDS participant: the node's presence on a ROS 2 domain. Samples of every subscription
// are queued and handed to their callbacks by Spin (in the thread that calls it, as an rclcpp
// executor does), so that the deciding thread's scheduling is the caller's.
class Participant {
 public:
  // InputError naming ROS_DOMAIN_ID and the domain when it cannot be joined.
  explicit Participant(const DomainOptions& options);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  class Writer {
   public:
    virtual ~Writer() = default;
    // A CDR payload with its encapsulation header (cdr::Encode's bytes).
    virtual void Write(const std::vector<uint8_t>& cdr) = 0;
    virtual int Matched() const = 0;  // readers matched
  };
  // ros_topic as ROS names it ("/decision"; relative names under the node's namespace),
  // ros2_type "std_msgs/msg/String".
  std::shared_ptr<Writer> Advertise(const std::string& ros_topic, const std::string& ros2_type, const Qos& qos);

  // cdr: the payload with its header; source_time: the writer's timestamp.
  using Callback = std::function<void(const std::vector<uint8_t>& cdr, TimeNs source_time)>;
  // Returns an index for Matched(). A topic that the domain already carries with another
  // type is refused (InputError naming the topic, both types).
  int Subscribe(const std::string& ros_topic, const std::string& ros2_type, const Qos& qos, Callback callback);
  int Matched(int subscription) const;  // writers matched

  // A ROS 2 service as rmw_fastrtps (ROS 2's default middleware) maps it: requests on
  // rq<service>Request (type pkg::srv::dds_::T_Request_), replies on rr<service>Reply, each
  // reply carrying its request's sample identity (related_sample_identity), by which rclcpp's
  // clients (`ros2 param`, `ros2 service call`) match it to their request. service: the full
  // name ("/reachcast/get_parameters"); srv_type "rcl_interfaces/srv/GetParameters".
  // handler: the request's CDR -> the reply's, run in Spin's thread; an InputError from it is
  // logged and the request gets no reply.
  using ServiceHandler = std::function<std::vector<uint8_t>(const std::vector<uint8_t>& request)>;
  void Serve(const std::string& service, const std::string& srv_type, ServiceHandler handler);

  // Runs queued callbacks until `until` (steady clock) or Stop(); returns the number run.
  long Spin(std::chrono::steady_clock::time_point until);
  long SpinSome();  // what is queued now
  void Stop();

  // The topics and types other participants write (ROS names), as discovered so far.
  std::vector<std::pair<std::string, std::string>> DiscoveredTopics() const;
  // Samples dropped because the queue was full (callbacks far slower than the input).
  long Dropped() const;

  const DomainOptions& options() const;
  std::string Describe() const;  // "domain 0, loopback only" and so on

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ROS 2 command-line arguments after --ros-args: -p name:=value, -r from:=to (__node,
// __ns, topic remaps), --params-file is not supported (InputError saying so). Values are
// kept as text and read by type when asked.
struct RosArgs {
  std::vector<std::pair<std::string, std::string>> params;
  std::vector<std::pair<std::string, std::string>> remaps;  // topic remaps, __node and __ns removed
  std::string node_name, node_namespace;                    // empty when not remapped
  // args: what follows the command's own arguments (the first must be --ros-args);
  // InputError naming the argument otherwise.
  static RosArgs Parse(const std::vector<std::string>& args);
  std::string Remap(const std::string& topic) const;  // the remapped name, or topic
};

}  // namespace reachcast::ros2
