// The live node end to end: a ROS master on loopback, `reachcast node`, a simulated bag
// played into it by Debian's `rosbag play`, and the decisions that come out, checked
// against the replay of the same bag (same stamps, same detector, same model).
#include <gtest/gtest.h>
#include <ros/master.h>
#include <ros/ros.h>
#include <std_msgs/String.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <diagnostic_msgs/DiagnosticArray.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <thread>

#include "reachcast/core/region.h"
#include "reachcast/core/time.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/realtime/replay.h"
#include "reachcast/sim/simulator.h"
#include "reachcast/train/run.h"
#include "replay_reference.h"
#include "small_study.h"
#include "test_util.h"

namespace reachcast::rosnode {
namespace {

using Child = testing_util::Background;

TEST(RosNode, DecisionsFromAPlayedBagEqualTheReplay) {
  testing_util::ScratchDir dir("rosnode");
  const std::string d = dir.path().string();
  // A small study and a model (the test checks the plumbing, not the accuracy).
  const sim::SimSummary study = testing_util::SmallStudyWithModel(d, 8, 1);
  const std::map<TimeNs, realtime::Decision> by_onset = testing_util::ReplayedDecisionsByOnset(d);
  ASSERT_GT(by_onset.size(), 10u);

  const int port = 21000 + static_cast<int>(getpid() % 20000);
  const std::string uri = "http://127.0.0.1:" + std::to_string(port);
  setenv("ROS_MASTER_URI", uri.c_str(), 1);
  setenv("ROS_IP", "127.0.0.1", 1);
  setenv("ROS_HOME", d.c_str(), 1);
  Child master("exec roscore -p " + std::to_string(port) + " > " + d + "/roscore.log 2>&1");
  int argc = 1;
  char name[] = "reachcast_test";
  char* argv[] = {name, nullptr};
  ros::init(argc, argv, "reachcast_test", ros::init_options::NoSigintHandler | ros::init_options::AnonymousName);
  for (int i = 0; i < 300 && !ros::master::check(); ++i) usleep(100000);
  ASSERT_TRUE(ros::master::check()) << "no ROS master at " << uri;

  // A bad parameter stops the node with a message that names it.
  std::string out;
  EXPECT_EQ(testing_util::RunCommand(std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast node __name:=bad 2>&1", &out),
            2);
  EXPECT_NE(out.find("/bad/model"), std::string::npos) << out;
  EXPECT_EQ(testing_util::RunCommand(std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast node __name:=bad2 _model:=" +
                                         d + "/run _window:=0.1 _refine:=[0.05] 2>&1",
                                     &out),
            2);
  EXPECT_NE(out.find("refine"), std::string::npos) << out;

  ros::NodeHandle nh;
  std::mutex mu;
  std::vector<nlohmann::json> got;
  int diagnostics = 0;
  ros::Subscriber sub =
      nh.subscribe<std_msgs::String>("/reachcast_node/decision", 100, [&](const std_msgs::StringConstPtr& m) {
        std::lock_guard<std::mutex> l(mu);
        got.push_back(nlohmann::json::parse(m->data));
      });
  ros::Subscriber dsub = nh.subscribe<diagnostic_msgs::DiagnosticArray>(
      "/diagnostics", 10, [&](const diagnostic_msgs::DiagnosticArrayConstPtr& m) {
        std::lock_guard<std::mutex> l(mu);
        for (const auto& s : m->status) diagnostics += s.name == "reachcast_node: predictor";  // named by the node
      });
  ros::AsyncSpinner spinner(1);
  spinner.start();
  Child node(std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast node __name:=reachcast_node _model:=" + d + "/run > " +
             d + "/node.log 2>&1");
  for (int i = 0; i < 300 && sub.getNumPublishers() == 0; ++i) usleep(100000);
  ASSERT_GT(sub.getNumPublishers(), 0u) << testing_util::ReadFileBytes(d + "/node.log");
  usleep(1500000);  // the node's subscriptions to the sensor topics settle
  // 60 s of the recording at 4x.
  const std::string bag = d + "/rec/" + study.bags.at(0).file;
  ASSERT_EQ(testing_util::RunCommand("rosbag play -q -r 4 -u 60 " + bag + " 2>&1", &out), 0) << out;
  usleep(2500000);
  spinner.stop();
  sub.shutdown();
  dsub.shutdown();
  {
    std::lock_guard<std::mutex> l(mu);
    EXPECT_GT(diagnostics, 0);
    ASSERT_GE(got.size(), 4u) << testing_util::ReadFileBytes(d + "/node.log");
    const testing_util::ReplayMatch m = testing_util::ExpectAsReplayed(got, by_onset);
    const int matched = m.matched, partial = m.partial;
    EXPECT_GE(matched, 4);
    EXPECT_LE(partial, matched / 2);
    std::printf("node: %zu decisions, %d matched to the replay, %d of them partial\n", got.size(), matched, partial);
  }

  // The master dies under the running node and comes back (a new roscore, so a new
  // /run_id): the node keeps running, registers again by itself and decides on from a new
  // player. This process registers again the simple way, by subscribing anew.
  {
    // The master process itself is killed (roscore starts it in a session of its own), then
    // roscore is stopped, which takes its rosout node down.
    XmlRpc::XmlRpcValue args, result, payload;
    args[0] = ros::this_node::getName();
    ASSERT_TRUE(ros::master::execute("getPid", args, result, payload, false));
    ASSERT_EQ(kill(static_cast<pid_t>(static_cast<int>(payload)), SIGKILL), 0);
  }
  master.Stop();
  for (int i = 0; i < 50 && ros::master::check(); ++i) usleep(100000);
  ASSERT_FALSE(ros::master::check());
  usleep(2500000);  // the node notices
  ASSERT_TRUE(node.Running()) << testing_util::ReadFileBytes(d + "/node.log");
  Child master2("exec roscore -p " + std::to_string(port) + " > " + d + "/roscore2.log 2>&1");
  for (int i = 0; i < 300 && !ros::master::check(); ++i) usleep(100000);
  ASSERT_TRUE(ros::master::check()) << "no ROS master after the restart";
  std::vector<nlohmann::json> after;
  ros::Subscriber sub2 =
      nh.subscribe<std_msgs::String>("/reachcast_node/decision", 100, [&](const std_msgs::StringConstPtr& m) {
        std::lock_guard<std::mutex> l(mu);
        after.push_back(nlohmann::json::parse(m->data));
      });
  ros::AsyncSpinner spinner_after(1);
  spinner_after.start();
  // The node's publication reaches this new subscription only once the node has registered
  // it with the new master.
  for (int i = 0; i < 300 && sub2.getNumPublishers() == 0; ++i) usleep(100000);
  ASSERT_GT(sub2.getNumPublishers(), 0u) << testing_util::ReadFileBytes(d + "/node.log");
  usleep(1500000);
  ASSERT_EQ(testing_util::RunCommand("rosbag play -q -r 4 -s 60 -u 50 " + bag + " 2>&1", &out), 0) << out;
  usleep(2500000);
  spinner_after.stop();
  sub2.shutdown();
  {
    std::lock_guard<std::mutex> l(mu);
    ASSERT_GE(after.size(), 2u) << testing_util::ReadFileBytes(d + "/node.log");
    int matched = 0;
    for (const auto& j : after) {
      TimeNs onset = 0;
      ASSERT_TRUE(ParseSecondsExact(j.at("onset").get<std::string>(), &onset));
      const auto it = by_onset.find(onset);
      if (it == by_onset.end()) continue;
      ++matched;
      EXPECT_EQ(j.at("region").get<std::string>(), it->second.region);
    }
    EXPECT_GE(matched, 2);
    std::printf("after the master restarted: %zu decisions, %d matched to the replay\n", after.size(), matched);
  }
  EXPECT_NE(testing_util::ReadFileBytes(d + "/node.log").find("registered again"), std::string::npos);
  node.Stop();

  // The node computing face meshes itself from the colour topic (~facemesh): each colour
  // image (bgra8, as the Azure Kinect driver sends it) comes back as a mesh on the face
  // topic, with the image's stamp.
  const cv::Mat bgr = cv::imread("/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg", cv::IMREAD_COLOR);
  ASSERT_FALSE(bgr.empty());
  std::mutex mesh_mu;
  std::vector<sensor_msgs::PointCloud2> meshes;
  ros::Subscriber msub = nh.subscribe<sensor_msgs::PointCloud2>("/face_mesh/landmarks", 10,
                                                                [&](const sensor_msgs::PointCloud2ConstPtr& m) {
                                                                  std::lock_guard<std::mutex> ml(mesh_mu);
                                                                  meshes.push_back(*m);
                                                                });
  ros::Publisher colour = nh.advertise<sensor_msgs::Image>("/rgb/image_raw", 10);
  ros::AsyncSpinner spinner2(1);
  spinner2.start();
  Child mesh_node(std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast node __name:=mesh_node _facemesh:=true _model:=" +
                  d + "/run > " + d + "/mesh_node.log 2>&1");
  for (int i = 0; i < 300 && (msub.getNumPublishers() == 0 || colour.getNumSubscribers() == 0); ++i) usleep(100000);
  ASSERT_GT(colour.getNumSubscribers(), 0u) << testing_util::ReadFileBytes(d + "/mesh_node.log");
  usleep(500000);
  for (int k = 0; k < 3; ++k) {
    sensor_msgs::Image img;
    img.header.stamp.fromNSec(static_cast<uint64_t>(SecondsToNs(50.0 + k / 15.0)));
    img.width = static_cast<uint32_t>(bgr.cols);
    img.height = static_cast<uint32_t>(bgr.rows);
    img.encoding = "bgra8";
    img.step = img.width * 4;
    img.data.resize(static_cast<size_t>(img.step) * img.height);
    for (size_t p = 0; p < bgr.total(); ++p) {
      for (int ch = 0; ch < 3; ++ch) img.data[4 * p + ch] = bgr.data[3 * p + ch];
      img.data[4 * p + 3] = 255;
    }
    colour.publish(img);
    usleep(200000);
  }
  for (int i = 0; i < 100; ++i) {
    {
      std::lock_guard<std::mutex> ml(mesh_mu);
      if (meshes.size() >= 3) break;
    }
    usleep(100000);
  }
  spinner2.stop();
  mesh_node.Stop();
  std::lock_guard<std::mutex> ml(mesh_mu);
  ASSERT_EQ(meshes.size(), 3u) << testing_util::ReadFileBytes(d + "/mesh_node.log");
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(static_cast<TimeNs>(meshes[k].header.stamp.toNSec()), SecondsToNs(50.0 + k / 15.0));
    EXPECT_EQ(static_cast<int>(meshes[k].width * meshes[k].height), 468);  // a face in every frame
  }
}

}  // namespace
}  // namespace reachcast::rosnode
