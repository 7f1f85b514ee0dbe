// The ROS 2 node end to end, checked by the other DDS implementation: `reachcast node
// --ros-args` runs on Fast DDS; this test's publisher and subscriber run on Cyclone DDS with
// the message types compiled by Cyclone's idlc from ROS 2's definitions (tests/ros2_idl), so
// that they meet the node only through ROS 2's names (rt/..., pkg::msg::dds_::T_), ROS 2's
// CDR and DDS discovery. The recording is played at 4x and the node's decisions must equal
// the replay's of the same recording. Both implementations run unicast on 127.0.0.1 with
// multicast off, so nothing leaves the loopback interface.
#include <gtest/gtest.h>
#include <dds/dds.h>
extern "C" {
#include "ros2_types.h"  // Cyclone idlc's C, from tests/ros2_idl/ros2_types.idl
}
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "cdr.h"
#include "reachcast/core/region.h"
#include "reachcast/core/time.h"
#include "reachcast/io/recording.h"
#include "reachcast/realtime/replay.h"
#include "reachcast/ros/dds.h"
#include "reachcast/sim/simulator.h"
#include "replay_reference.h"
#include "small_study.h"
#include "test_util.h"

namespace reachcast::rosnode {
namespace {

using Child = testing_util::Background;

// Cyclone DDS on loopback only: one interface (127.0.0.1), no multicast, unicast discovery
// of the participant indices 0 .. 32 on 127.0.0.1.
std::string CycloneLoopback() {
  return "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>"
         "<AllowMulticast>false</AllowMulticast></General>"
         "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>"
         "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>";
}

char* Dup(const std::string& s) {
  char* p = static_cast<char*>(dds_alloc(s.size() + 1));
  std::memcpy(p, s.c_str(), s.size() + 1);
  return p;
}

template <typename Seq, typename V>
void Fill(Seq& seq, const V& v) {
  using T = std::remove_pointer_t<decltype(seq._buffer)>;
  seq._length = seq._maximum = static_cast<uint32_t>(v.size());
  seq._buffer = static_cast<T*>(dds_alloc(sizeof(T) * std::max<size_t>(1, v.size())));
  seq._release = true;
  for (size_t i = 0; i < v.size(); ++i) seq._buffer[i] = static_cast<T>(v[i]);
}

void Header(std_msgs_msg_dds__Header_& h, const std_msgs::Header& r) {
  h.stamp.sec = static_cast<int32_t>(r.stamp.sec);
  h.stamp.nanosec = r.stamp.nsec;
  h.frame_id = Dup(r.frame_id);
}

// A Cyclone participant and its topics: writers of the recording's types, readers of the
// node's outputs.
class Cyclone {
 public:
  // The first participant of a domain in this process configures it; later ones join it.
  explicit Cyclone(int domain, bool first = true) {
    if (first) domain_ = dds_create_domain(static_cast<dds_domainid_t>(domain), CycloneLoopback().c_str());
    participant_ = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
  }
  ~Cyclone() {
    if (participant_ > 0) dds_delete(participant_);
    if (domain_ > 0) dds_delete(domain_);
  }
  bool ok() const { return domain_ >= 0 && participant_ > 0; }

  dds_entity_t Writer(const dds_topic_descriptor_t* desc, const std::string& topic) {
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_SECS(10));
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 1000);
    dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
    dds_qset_data_representation(q, 1, &xcdr1);
    const dds_entity_t t = dds_create_topic(participant_, desc, topic.c_str(), nullptr, nullptr);
    const dds_entity_t w = dds_create_writer(participant_, t, q, nullptr);
    dds_delete_qos(q);
    return w;
  }
  dds_entity_t Reader(const dds_topic_descriptor_t* desc, const std::string& topic, bool transient_local = false,
                      bool reliable = true) {
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, reliable ? DDS_RELIABILITY_RELIABLE : DDS_RELIABILITY_BEST_EFFORT, DDS_SECS(1));
    dds_qset_history(q, DDS_HISTORY_KEEP_ALL, 0);
    if (transient_local) dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    dds_data_representation_id_t xcdr1 = DDS_DATA_REPRESENTATION_XCDR1;
    dds_qset_data_representation(q, 1, &xcdr1);
    const dds_entity_t t = dds_create_topic(participant_, desc, topic.c_str(), nullptr, nullptr);
    const dds_entity_t r = dds_create_reader(participant_, t, q, nullptr);
    dds_delete_qos(q);
    return r;
  }
  static int Matched(dds_entity_t e, bool writer) {
    if (writer) {
      dds_publication_matched_status_t s;
      return dds_get_publication_matched_status(e, &s) == DDS_RETCODE_OK ? static_cast<int>(s.current_count) : -1;
    }
    dds_subscription_matched_status_t s;
    return dds_get_subscription_matched_status(e, &s) == DDS_RETCODE_OK ? static_cast<int>(s.current_count) : -1;
  }
  // Takes every sample waiting on r into f (as the generated C type T).
  template <typename T, typename F>
  static int Take(dds_entity_t r, F&& f) {
    int n = 0;
    for (;;) {
      void* samples[16] = {};
      dds_sample_info_t info[16];
      const dds_return_t k = dds_take(r, samples, info, 16, 16);
      if (k <= 0) break;
      for (int i = 0; i < k; ++i) {
        if (info[i].valid_data) {
          f(*static_cast<const T*>(samples[i]));
          ++n;
        }
      }
      dds_return_loan(r, samples, k);
    }
    return n;
  }

 private:
  dds_entity_t domain_ = 0, participant_ = 0;
};

// The resident memory (VmRSS, KiB) of the largest process in a process group: the node that
// `sh -c` started there.
long GroupResidentKiB(pid_t group) {
  long most = -1;
  for (const auto& e : std::filesystem::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::stol(name));
    if (getpgid(pid) != group) continue;
    std::ifstream status(e.path() / "status");
    for (std::string line; std::getline(status, line);) {
      if (line.rfind("VmRSS:", 0) == 0) most = std::max(most, std::stol(line.substr(6)));
    }
  }
  return most;
}

TEST(Ros2Node, DecisionsThroughCycloneDdsEqualTheReplay) {
  testing_util::ScratchDir dir("ros2node");
  const std::string d = dir.path().string();
  const sim::SimSummary study = testing_util::SmallStudyWithModel(d, 8, 1);
  const std::map<TimeNs, realtime::Decision> by_onset = testing_util::ReplayedDecisionsByOnset(d);
  ASSERT_GT(by_onset.size(), 10u);

  // A domain of this test's own, and loopback only, for the node and for Cyclone.
  const int domain = 1 + static_cast<int>(getpid() % 100);  // 101 .. 200: the protocol test's
  setenv("ROS_DOMAIN_ID", std::to_string(domain).c_str(), 1);
  setenv("ROS_LOCALHOST_ONLY", "1", 1);
  const std::string bin = std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast";
  std::string out;
  // Bad input stops the node with a message naming what is wrong.
  EXPECT_EQ(testing_util::RunCommand(bin + " node --ros-args -p model:=" + d + "/run -p windw:=0.5 2>&1", &out), 2);
  EXPECT_NE(out.find("windw"), std::string::npos) << out;
  EXPECT_EQ(testing_util::RunCommand(bin + " node --ros-args -p model:=" + d + "/run -p window:=half 2>&1", &out), 2);
  EXPECT_NE(out.find("window"), std::string::npos) << out;
  EXPECT_EQ(
      testing_util::RunCommand("ROS_DOMAIN_ID=300 " + bin + " node --ros-args -p model:=" + d + "/run 2>&1", &out), 2);
  EXPECT_NE(out.find("ROS_DOMAIN_ID"), std::string::npos) << out;

  Cyclone cy(domain);
  ASSERT_TRUE(cy.ok());
  const dds_entity_t decisions = cy.Reader(&std_msgs_msg_dds__String__desc, "rt/reachcast_node/decision");
  const dds_entity_t probs = cy.Reader(&std_msgs_msg_dds__Float32MultiArray__desc, "rt/reachcast_node/probabilities");
  const dds_entity_t shelf = cy.Reader(&visualization_msgs_msg_dds__MarkerArray__desc, "rt/reachcast_node/shelf", true);
  const dds_entity_t diag = cy.Reader(&diagnostic_msgs_msg_dds__DiagnosticArray__desc, "rt/diagnostics");
  const dds_entity_t graph =
      cy.Reader(&rmw_dds_common_msg_dds__ParticipantEntitiesInfo__desc, "ros_discovery_info", true);
  // ROS 2's standard topics of a node: its log and its parameters (rcl_interfaces' types).
  const dds_entity_t rosout = cy.Reader(&rcl_interfaces_msg_dds__Log__desc, "rt/rosout", true);
  const dds_entity_t parameter_events = cy.Reader(&rcl_interfaces_msg_dds__ParameterEvent__desc, "rt/parameter_events");
  const TopicMap topics;
  const dds_entity_t w_depth = cy.Writer(&sensor_msgs_msg_dds__Image__desc, "rt" + topics.depth);
  const dds_entity_t w_face = cy.Writer(&sensor_msgs_msg_dds__PointCloud2__desc, "rt" + topics.face);
  const dds_entity_t w_imu = cy.Writer(&sensor_msgs_msg_dds__Imu__desc, "rt" + topics.imu);
  const dds_entity_t w_mag = cy.Writer(&sensor_msgs_msg_dds__MagneticField__desc, "rt" + topics.mag);
  const dds_entity_t w_press = cy.Writer(&sensor_msgs_msg_dds__FluidPressure__desc, "rt" + topics.pressure);
  for (dds_entity_t e :
       {decisions, probs, shelf, diag, graph, rosout, parameter_events, w_depth, w_face, w_imu, w_mag, w_press})
    ASSERT_GT(e, 0);

  Child node(bin + " node --ros-args -p model:=" + d + "/run -p sensor_qos:=reliable -r __node:=reachcast_node > " + d +
             "/node.log 2>&1");
  auto wait = [&](auto&& ready, double seconds) {
    for (int i = 0; i < seconds * 20 && !ready(); ++i) usleep(50000);
    return ready();
  };
  ASSERT_TRUE(wait([&] { return Cyclone::Matched(decisions, false) > 0; }, 60))
      << testing_util::ReadFileBytes(d + "/node.log");
  ASSERT_TRUE(wait([&] { return Cyclone::Matched(w_imu, true) > 0 && Cyclone::Matched(w_mag, true) > 0; }, 30))
      << testing_util::ReadFileBytes(d + "/node.log");
  usleep(500000);

  // The node in ROS 2's graph: its name and namespace on ros_discovery_info.
  std::vector<std::string> nodes;
  wait(
      [&] {
        Cyclone::Take<rmw_dds_common_msg_dds__ParticipantEntitiesInfo_>(graph, [&](const auto& p) {
          for (uint32_t i = 0; i < p.node_entities_info_seq._length; ++i) {
            const auto& n = p.node_entities_info_seq._buffer[i];
            nodes.push_back(std::string(n.node_namespace) + " " + n.node_name + " " +
                            std::to_string(n.reader_gid_seq._length) + " readers " +
                            std::to_string(n.writer_gid_seq._length) + " writers");
          }
        });
        return !nodes.empty();
      },
      10);
  ASSERT_FALSE(nodes.empty());
  EXPECT_EQ(nodes.back().rfind("/ reachcast_node ", 0), 0u) << nodes.back();

  // 60 s of the first recording at 4x, each message converted into Cyclone's C type.
  const std::string rec = d + "/rec/" + study.bags.at(0).file;
  const auto [first, last] = RecordingTimeRange(rec);
  const auto t0 = std::chrono::steady_clock::now();
  long sent = 0;
  VisitSerialized(rec, [&](const SerializedMessage& m) {
    if (m.log_time - first > SecondsToNs(60.0)) return false;
    std::this_thread::sleep_until(t0 + std::chrono::nanoseconds((m.log_time - first) / 4));
    const std::string where = m.topic;
    if (m.topic == topics.imu) {
      const auto r = cdr::Decode<sensor_msgs::Imu>(m.data, m.size, rec, where);
      sensor_msgs_msg_dds__Imu_ s{};
      Header(s.header, r.header);
      s.orientation = {r.orientation.x, r.orientation.y, r.orientation.z, r.orientation.w};
      s.angular_velocity = {r.angular_velocity.x, r.angular_velocity.y, r.angular_velocity.z};
      s.linear_acceleration = {r.linear_acceleration.x, r.linear_acceleration.y, r.linear_acceleration.z};
      for (int k = 0; k < 9; ++k) {
        s.orientation_covariance[k] = r.orientation_covariance[k];
        s.angular_velocity_covariance[k] = r.angular_velocity_covariance[k];
        s.linear_acceleration_covariance[k] = r.linear_acceleration_covariance[k];
      }
      EXPECT_EQ(dds_write(w_imu, &s), DDS_RETCODE_OK);
      dds_sample_free(&s, &sensor_msgs_msg_dds__Imu__desc, DDS_FREE_CONTENTS);
    } else if (m.topic == topics.mag) {
      const auto r = cdr::Decode<sensor_msgs::MagneticField>(m.data, m.size, rec, where);
      sensor_msgs_msg_dds__MagneticField_ s{};
      Header(s.header, r.header);
      s.magnetic_field = {r.magnetic_field.x, r.magnetic_field.y, r.magnetic_field.z};
      for (int k = 0; k < 9; ++k) s.magnetic_field_covariance[k] = r.magnetic_field_covariance[k];
      EXPECT_EQ(dds_write(w_mag, &s), DDS_RETCODE_OK);
      dds_sample_free(&s, &sensor_msgs_msg_dds__MagneticField__desc, DDS_FREE_CONTENTS);
    } else if (m.topic == topics.pressure) {
      const auto r = cdr::Decode<sensor_msgs::FluidPressure>(m.data, m.size, rec, where);
      sensor_msgs_msg_dds__FluidPressure_ s{};
      Header(s.header, r.header);
      s.fluid_pressure = r.fluid_pressure;
      s.variance = r.variance;
      EXPECT_EQ(dds_write(w_press, &s), DDS_RETCODE_OK);
      dds_sample_free(&s, &sensor_msgs_msg_dds__FluidPressure__desc, DDS_FREE_CONTENTS);
    } else if (m.topic == topics.depth) {
      const auto r = cdr::Decode<sensor_msgs::Image>(m.data, m.size, rec, where);
      sensor_msgs_msg_dds__Image_ s{};
      Header(s.header, r.header);
      s.height = r.height;
      s.width = r.width;
      s.encoding = Dup(r.encoding);
      s.is_bigendian = r.is_bigendian;
      s.step = r.step;
      Fill(s.data, r.data);
      EXPECT_EQ(dds_write(w_depth, &s), DDS_RETCODE_OK);
      dds_sample_free(&s, &sensor_msgs_msg_dds__Image__desc, DDS_FREE_CONTENTS);
    } else if (m.topic == topics.face) {
      const auto r = cdr::Decode<sensor_msgs::PointCloud2>(m.data, m.size, rec, where);
      sensor_msgs_msg_dds__PointCloud2_ s{};
      Header(s.header, r.header);
      s.height = r.height;
      s.width = r.width;
      s.fields._length = s.fields._maximum = static_cast<uint32_t>(r.fields.size());
      s.fields._buffer = static_cast<sensor_msgs_msg_dds__PointField_*>(
          dds_alloc(sizeof(sensor_msgs_msg_dds__PointField_) * std::max<size_t>(1, r.fields.size())));
      s.fields._release = true;
      for (size_t k = 0; k < r.fields.size(); ++k) {
        s.fields._buffer[k] = {Dup(r.fields[k].name), r.fields[k].offset, r.fields[k].datatype, r.fields[k].count};
      }
      s.is_bigendian = r.is_bigendian;
      s.point_step = r.point_step;
      s.row_step = r.row_step;
      Fill(s.data, r.data);
      s.is_dense = r.is_dense;
      EXPECT_EQ(dds_write(w_face, &s), DDS_RETCODE_OK);
      dds_sample_free(&s, &sensor_msgs_msg_dds__PointCloud2__desc, DDS_FREE_CONTENTS);
    } else {
      return true;
    }
    ++sent;
    return true;
  });
  std::printf("Cyclone DDS sent %ld messages in %.1f s\n", sent,
              std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  usleep(3000000);

  std::vector<nlohmann::json> got;
  Cyclone::Take<std_msgs_msg_dds__String_>(decisions,
                                           [&](const auto& s) { got.push_back(nlohmann::json::parse(s.data)); });
  std::vector<std::vector<float>> prob_rows;
  std::string labels;
  Cyclone::Take<std_msgs_msg_dds__Float32MultiArray_>(probs, [&](const auto& p) {
    prob_rows.emplace_back(p.data._buffer, p.data._buffer + p.data._length);
    if (p.layout.dim._length == 1) labels = p.layout.dim._buffer[0].label;
  });
  int shelves = 0, markers = 0;
  std::string first_ns, first_text;
  Cyclone::Take<visualization_msgs_msg_dds__MarkerArray_>(shelf, [&](const auto& a) {
    ++shelves;
    markers = static_cast<int>(a.markers._length);
    if (a.markers._length > 1) {
      first_ns = a.markers._buffer[0].ns;
      first_text = a.markers._buffer[1].text;
    }
  });
  int predictor_status = 0;
  Cyclone::Take<diagnostic_msgs_msg_dds__DiagnosticArray_>(diag, [&](const auto& a) {
    for (uint32_t i = 0; i < a.status._length; ++i)
      predictor_status += std::string(a.status._buffer[i].name) == "reachcast_node: predictor";  // by the node
  });
  EXPECT_GT(predictor_status, 0);
  ASSERT_GE(got.size(), 4u) << testing_util::ReadFileBytes(d + "/node.log");
  EXPECT_EQ(prob_rows.size(), got.size());
  EXPECT_GE(shelves, 1);
  EXPECT_EQ(markers, 18);  // a cell and its label for each of the nine regions
  EXPECT_EQ(first_ns, "cells");
  EXPECT_NE(first_text.find('%'), std::string::npos) << first_text;
  EXPECT_EQ(labels.substr(0, 3), "TL,") << labels;
  // The probabilities message says what the JSON says.
  for (size_t i = 0; i < got.size() && i < prob_rows.size(); ++i) {
    for (size_t k = 0; k < 9 && k < prob_rows[i].size(); ++k) {
      EXPECT_NEAR(prob_rows[i][k],
                  got[i].at("probabilities").at(std::string(RegionToString(AllRegions()[k]))).get<double>(), 1e-6);
    }
  }
  // Reliable delivery and the recording's own stamps give the replay's windows.
  const testing_util::ReplayMatch m = testing_util::ExpectAsReplayed(got, by_onset);
  const int matched = m.matched, partial = m.partial;
  EXPECT_GE(matched, 4);
  EXPECT_LE(partial, matched / 2);
  std::printf("ROS 2 node: %zu decisions, %d matched to the replay, %d of them partial; graph: %s\n", got.size(),
              matched, partial, nodes.back().c_str());

  // Bad input on the wire: a writer of another type on the IMU topic (a second Cyclone
  // participant), and a payload whose string length runs past its end (written raw by
  // reachcast's own DDS layer). The node names the topic and types or the field, counts the
  // bad message and keeps deciding.
  {
    Cyclone other(domain, false);
    ASSERT_TRUE(other.ok());
    const dds_entity_t wrong = other.Writer(&sensor_msgs_msg_dds__MagneticField__desc, "rt" + topics.imu);
    ASSERT_GT(wrong, 0);
    ros2::DomainOptions o = ros2::DomainOptions::FromEnvironment();
    o.node_name = "liar";
    ros2::Participant liar(o);
    auto w = liar.Advertise(topics.pressure, "sensor_msgs/msg/FluidPressure", ros2::Qos::Default());
    ASSERT_TRUE(wait([&] { return w->Matched() > 0; }, 20));
    std::vector<uint8_t> lie = {0x00, 0x01, 0x00, 0x00, 0,    0,    0,    0,
                                0,    0,    0,    0,    0xff, 0xff, 0x00, 0x00};  // frame_id of 65535 bytes
    w->Write(lie);
    usleep(2500000);
  }
  ASSERT_TRUE(node.Running()) << testing_util::ReadFileBytes(d + "/node.log");
  // `ros2 param` as rclcpp's clients on Fast DDS call it (requests on rq/NODE/<srv>Request,
  // replies on rr/NODE/<srv>Reply, rcl_interfaces' types): get, set (live for stale, refused
  // with the reason for window), get again, list.
  {
    const dds_entity_t get_rq =
        cy.Writer(&rcl_interfaces_srv_dds__GetParameters_Request__desc, "rq/reachcast_node/get_parametersRequest");
    const dds_entity_t get_rr =
        cy.Reader(&rcl_interfaces_srv_dds__GetParameters_Response__desc, "rr/reachcast_node/get_parametersReply");
    const dds_entity_t set_rq =
        cy.Writer(&rcl_interfaces_srv_dds__SetParameters_Request__desc, "rq/reachcast_node/set_parametersRequest");
    const dds_entity_t set_rr =
        cy.Reader(&rcl_interfaces_srv_dds__SetParameters_Response__desc, "rr/reachcast_node/set_parametersReply");
    const dds_entity_t list_rq =
        cy.Writer(&rcl_interfaces_srv_dds__ListParameters_Request__desc, "rq/reachcast_node/list_parametersRequest");
    const dds_entity_t list_rr =
        cy.Reader(&rcl_interfaces_srv_dds__ListParameters_Response__desc, "rr/reachcast_node/list_parametersReply");
    for (dds_entity_t e : {get_rq, get_rr, set_rq, set_rr, list_rq, list_rr}) ASSERT_GT(e, 0);
    ASSERT_TRUE(wait(
        [&] {
          return Cyclone::Matched(get_rq, true) > 0 && Cyclone::Matched(get_rr, false) > 0 &&
                 Cyclone::Matched(set_rq, true) > 0 && Cyclone::Matched(set_rr, false) > 0 &&
                 Cyclone::Matched(list_rq, true) > 0 && Cyclone::Matched(list_rr, false) > 0;
        },
        30));
    auto strings = [](rcl_interfaces_msg_dds__string_seq& seq, const std::vector<std::string>& v) {
      seq._length = seq._maximum = static_cast<uint32_t>(v.size());
      seq._buffer = static_cast<char**>(dds_alloc(sizeof(char*) * std::max<size_t>(1, v.size())));
      seq._release = true;
      for (size_t i = 0; i < v.size(); ++i) seq._buffer[i] = Dup(v[i]);
    };
    auto get = [&](const std::vector<std::string>& names) {
      rcl_interfaces_srv_dds__GetParameters_Request_ rq{};
      strings(rq.names, names);
      EXPECT_EQ(dds_write(get_rq, &rq), DDS_RETCODE_OK);
      dds_sample_free(&rq, &rcl_interfaces_srv_dds__GetParameters_Request__desc, DDS_FREE_CONTENTS);
      std::vector<std::string> values;  // "type value"
      wait(
          [&] {
            Cyclone::Take<rcl_interfaces_srv_dds__GetParameters_Response_>(get_rr, [&](const auto& r) {
              for (uint32_t i = 0; i < r.values._length; ++i) {
                const auto& v = r.values._buffer[i];
                values.push_back(std::to_string(v.type) + " " +
                                 (v.type == 4   ? std::string(v.string_value)
                                  : v.type == 3 ? std::to_string(v.double_value)
                                                : std::string()));
              }
            });
            return !values.empty();
          },
          10);
      return values;
    };
    const std::vector<std::string> before = get({"model", "stale", "window", "nope"});
    ASSERT_EQ(before.size(), 4u);
    EXPECT_EQ(before[0], "4 " + d + "/run/reachnet.ts.pt");
    EXPECT_EQ(before[1], "3 " + std::to_string(1.0));
    EXPECT_EQ(before[2], "3 " + std::to_string(0.5));
    EXPECT_EQ(before[3], "0 ");  // not a parameter: not set
    rcl_interfaces_srv_dds__SetParameters_Request_ set{};
    set.parameters._length = set.parameters._maximum = 2;
    set.parameters._buffer =
        static_cast<rcl_interfaces_msg_dds__Parameter_*>(dds_alloc(sizeof(rcl_interfaces_msg_dds__Parameter_) * 2));
    set.parameters._release = true;
    std::memset(set.parameters._buffer, 0, sizeof(rcl_interfaces_msg_dds__Parameter_) * 2);
    const char* names[] = {"stale", "window"};
    for (int k = 0; k < 2; ++k) {
      auto& p = set.parameters._buffer[k];
      p.name = Dup(names[k]);
      p.value.type = 3;
      p.value.double_value = k == 0 ? 2.5 : 0.3;
      p.value.string_value = Dup("");
    }
    EXPECT_EQ(dds_write(set_rq, &set), DDS_RETCODE_OK);
    dds_sample_free(&set, &rcl_interfaces_srv_dds__SetParameters_Request__desc, DDS_FREE_CONTENTS);
    std::vector<std::pair<bool, std::string>> results;
    wait(
        [&] {
          Cyclone::Take<rcl_interfaces_srv_dds__SetParameters_Response_>(set_rr, [&](const auto& r) {
            for (uint32_t i = 0; i < r.results._length; ++i)
              results.emplace_back(r.results._buffer[i].successful, r.results._buffer[i].reason);
          });
          return !results.empty();
        },
        10);
    ASSERT_EQ(results.size(), 2u);
    EXPECT_TRUE(results[0].first) << results[0].second;
    EXPECT_FALSE(results[1].first);
    EXPECT_NE(results[1].second.find("restart"), std::string::npos) << results[1].second;
    EXPECT_EQ(get({"stale"}), std::vector<std::string>{"3 " + std::to_string(2.5)});
    rcl_interfaces_srv_dds__ListParameters_Request_ list{};
    strings(list.prefixes, {});
    EXPECT_EQ(dds_write(list_rq, &list), DDS_RETCODE_OK);
    dds_sample_free(&list, &rcl_interfaces_srv_dds__ListParameters_Request__desc, DDS_FREE_CONTENTS);
    std::vector<std::string> listed;
    wait(
        [&] {
          Cyclone::Take<rcl_interfaces_srv_dds__ListParameters_Response_>(list_rr, [&](const auto& r) {
            for (uint32_t i = 0; i < r.result.names._length; ++i) listed.push_back(r.result.names._buffer[i]);
          });
          return !listed.empty();
        },
        10);
    for (const char* n : {"model", "window", "stale", "sensor_qos", "use_sim_time"})
      EXPECT_NE(std::find(listed.begin(), listed.end(), n), listed.end()) << n;
  }
  // Its memory locked (the default) is what it touches, not every page LibTorch maps
  // (MCL_ONFAULT; locking them all made it 1 GiB).
  const long rss = GroupResidentKiB(node.pid());
  std::printf("ROS 2 node: resident memory %.0f MiB, memory locked\n", rss / 1024.0);
  EXPECT_GT(rss, 0);
  EXPECT_LT(rss, 350 * 1024);
  EXPECT_NE(testing_util::ReadFileBytes(d + "/node.log").find("memory locked"), std::string::npos);
  node.Stop();
  const std::string log = testing_util::ReadFileBytes(d + "/node.log");
  // The node's log on /rosout, named by the node, its levels as rcl's; its parameters on
  // /parameter_events, typed as ROS 2 types them.
  std::vector<std::string> log_lines;
  int warnings = 0;
  Cyclone::Take<rcl_interfaces_msg_dds__Log_>(rosout, [&](const auto& m) {
    EXPECT_EQ(std::string(m.name), "reachcast_node");
    log_lines.push_back(m.msg);
    warnings += m.level == 30;
    EXPECT_GT(m.stamp.sec, 1600000000);
  });
  ASSERT_GE(log_lines.size(), 4u) << log;
  EXPECT_TRUE(
      std::any_of(log_lines.begin(), log_lines.end(), [](const std::string& l) { return l.find("decision ") == 0; }));
  EXPECT_GE(warnings, 1);  // the wrong type on the IMU topic
  std::map<std::string, std::string> given;
  std::string event_node;
  std::string changed;
  Cyclone::Take<rcl_interfaces_msg_dds__ParameterEvent_>(parameter_events, [&](const auto& e) {
    event_node = e.node;
    for (uint32_t i = 0; i < e.changed_parameters._length; ++i) {
      const auto& p = e.changed_parameters._buffer[i];
      changed += std::string(p.name) + " " + std::to_string(p.value.double_value);
    }
    for (uint32_t i = 0; i < e.new_parameters._length; ++i) {
      const auto& p = e.new_parameters._buffer[i];
      given[p.name] = std::to_string(p.value.type) + " " + (p.value.type == 4 ? std::string(p.value.string_value) : "");
    }
  });
  EXPECT_EQ(event_node, "/reachcast_node");
  EXPECT_EQ(given["model"], "4 " + d + "/run");  // a string
  EXPECT_EQ(given["sensor_qos"], "4 reliable");
  EXPECT_EQ(changed, "stale 2.500000");  // ros2 param set's change, announced

  // play --clock: the recording's time on /clock while it plays (best effort, as ClockQoS).
  {
    const dds_entity_t clock = cy.Reader(&rosgraph_msgs_msg_dds__Clock__desc, "rt/clock", false, false);
    ASSERT_GT(clock, 0);
    const std::string bag = d + "/rec/" + study.bags.at(0).file;
    const auto [first, last] = RecordingTimeRange(bag);
    ASSERT_EQ(testing_util::RunCommand(bin + " play " + bag +
                                           " --clock 50 --start-offset 10 --playback-duration 2 --topics " +
                                           topics.imu + " --delay 1.5 2>&1",
                                       &out),
              0)
        << out;
    std::vector<int64_t> ticks;
    Cyclone::Take<rosgraph_msgs_msg_dds__Clock_>(clock, [&](const auto& c) {
      ticks.push_back(static_cast<int64_t>(c.clock.sec) * 1000000000 + c.clock.nanosec);
    });
    ASSERT_GE(ticks.size(), 60u) << out;  // 50 Hz over the 1.5 s delay and 2 s of playing
    EXPECT_TRUE(std::is_sorted(ticks.begin(), ticks.end()));
    EXPECT_GE(ticks.front(), first + SecondsToNs(10) - 1);
    EXPECT_LE(ticks.back(), first + SecondsToNs(12) + 1);
    EXPECT_GE(ticks.back(), first + SecondsToNs(11.5));
    (void)last;
  }
  EXPECT_NE(log.find("sensor_msgs/msg/MagneticField"), std::string::npos) << log;
  EXPECT_NE(log.find(topics.imu), std::string::npos);
  EXPECT_NE(log.find("header.frame_id"), std::string::npos) << log;
  EXPECT_NE(log.find(topics.pressure), std::string::npos);

  // A node computing face meshes itself from a compressed colour stream (image_transport's
  // /compressed topic, JPEG): each image comes back as a mesh of 468 points with its stamp.
  {
    const cv::Mat bgr = cv::imread("/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg", cv::IMREAD_COLOR);
    ASSERT_FALSE(bgr.empty());
    std::vector<uint8_t> jpeg;
    ASSERT_TRUE(cv::imencode(".jpg", bgr, jpeg, {cv::IMWRITE_JPEG_QUALITY, 80}));
    const dds_entity_t w_jpeg = cy.Writer(&sensor_msgs_msg_dds__CompressedImage__desc, "rt/rgb/image_raw/compressed");
    const dds_entity_t meshes = cy.Reader(&sensor_msgs_msg_dds__PointCloud2__desc, "rt" + topics.face);
    ASSERT_GT(w_jpeg, 0);
    Child mesh_node(bin + " node --ros-args -p model:=" + d + "/run -p facemesh:=true -r " + topics.colour +
                    ":=/rgb/image_raw/compressed -r __node:=mesh_node > " + d + "/mesh_node.log 2>&1");
    ASSERT_TRUE(wait([&] { return Cyclone::Matched(w_jpeg, true) > 0 && Cyclone::Matched(meshes, false) > 0; }, 60))
        << testing_util::ReadFileBytes(d + "/mesh_node.log");
    usleep(300000);
    for (int k = 0; k < 3; ++k) {
      sensor_msgs_msg_dds__CompressedImage_ m{};
      m.header.stamp.sec = 50;
      m.header.stamp.nanosec = static_cast<uint32_t>(k * 66666667);
      m.header.frame_id = Dup("rgb_camera_link");
      m.format = Dup("jpeg");
      Fill(m.data, jpeg);
      EXPECT_EQ(dds_write(w_jpeg, &m), DDS_RETCODE_OK);
      dds_sample_free(&m, &sensor_msgs_msg_dds__CompressedImage__desc, DDS_FREE_CONTENTS);
      usleep(200000);
    }
    std::vector<std::pair<uint32_t, uint32_t>> got_meshes;  // (nanosec, points)
    wait(
        [&] {
          Cyclone::Take<sensor_msgs_msg_dds__PointCloud2_>(
              meshes, [&](const auto& c) { got_meshes.emplace_back(c.header.stamp.nanosec, c.width * c.height); });
          return got_meshes.size() >= 3;
        },
        20);
    mesh_node.Stop();
    ASSERT_EQ(got_meshes.size(), 3u) << testing_util::ReadFileBytes(d + "/mesh_node.log");
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(got_meshes[static_cast<size_t>(k)].first, static_cast<uint32_t>(k * 66666667));
      EXPECT_EQ(got_meshes[static_cast<size_t>(k)].second, 468u);  // a face in every frame
    }
  }

  std::istringstream lines(log);
  for (std::string line; std::getline(lines, line);) {
    if (line.find("[warning]") != std::string::npos) std::printf("node: %s\n", line.c_str());
  }
}

}  // namespace
}  // namespace reachcast::rosnode
