// `reachcast protocol` under a virtual X server (Xvfb) with a ROS master on loopback: the
// window shows the target on the 3 x 3 layout (read back from the X server's framebuffer),
// the cues come out on /experiment/cue as the simulator writes them, and the annotation
// file holds the seeded schedule's targets in order.
#include <gtest/gtest.h>
#include <ros/ros.h>
#include <std_msgs/String.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>

#include "reachcast/io/annotations.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/csv.h"
#include "reachcast/ros/protocol.h"
#include "reachcast/study/facts.h"
#include "test_util.h"

namespace reachcast::rosnode {
namespace {

using testing_util::Background;

uint32_t Be32(const std::string& b, size_t at) {
  return (static_cast<uint32_t>(static_cast<uint8_t>(b[at])) << 24) |
         (static_cast<uint32_t>(static_cast<uint8_t>(b[at + 1])) << 16) |
         (static_cast<uint32_t>(static_cast<uint8_t>(b[at + 2])) << 8) | static_cast<uint8_t>(b[at + 3]);
}

// Pixels of the target colour (RGB 255, 200, 40) in Xvfb's framebuffer file (XWD, 32 bpp).
long TargetPixels(const std::string& xwd) {
  if (xwd.size() < 100) return -1;
  const uint32_t header = Be32(xwd, 0), width = Be32(xwd, 16), height = Be32(xwd, 20), bpp = Be32(xwd, 44);
  const uint32_t line = Be32(xwd, 48), ncolors = Be32(xwd, 76), byte_order = Be32(xwd, 28);
  if (bpp != 32) return -1;
  const size_t data = header + static_cast<size_t>(ncolors) * 12;
  long n = 0;
  for (uint32_t y = 0; y < height; ++y) {
    for (uint32_t x = 0; x < width; ++x) {
      const size_t at = data + static_cast<size_t>(y) * line + static_cast<size_t>(x) * 4;
      if (at + 4 > xwd.size()) return n;
      // LSB first: B, G, R, pad.
      const uint8_t b0 = static_cast<uint8_t>(xwd[at]), b1 = static_cast<uint8_t>(xwd[at + 1]),
                    b2 = static_cast<uint8_t>(xwd[at + 2]), b3 = static_cast<uint8_t>(xwd[at + 3]);
      const uint8_t r = byte_order == 0 ? b2 : b1, g = byte_order == 0 ? b1 : b2, b = byte_order == 0 ? b0 : b3;
      n += r > 240 && g > 185 && g < 215 && b < 60;
    }
  }
  return n;
}

TEST(ProtocolWindow, UnderXvfbPublishesTheSeededCues) {
  testing_util::ScratchDir dir("protocol");
  const std::string d = dir.path().string();
  const int display = 50 + static_cast<int>(getpid() % 200);
  Background x("exec Xvfb :" + std::to_string(display) + " -screen 0 1280x720x24 -fbdir " + d + " -nolisten tcp > " +
               d + "/xvfb.log 2>&1");
  const int port = 22000 + static_cast<int>(getpid() % 20000);
  const std::string uri = "http://127.0.0.1:" + std::to_string(port);
  setenv("ROS_MASTER_URI", uri.c_str(), 1);
  setenv("ROS_IP", "127.0.0.1", 1);
  setenv("ROS_HOME", d.c_str(), 1);
  setenv("DISPLAY", (":" + std::to_string(display)).c_str(), 1);
  setenv("QT_QPA_PLATFORM", "xcb", 1);
  Background master("exec roscore -p " + std::to_string(port) + " > " + d + "/roscore.log 2>&1");
  int argc = 1;
  char name[] = "protocol_test";
  char* argv[] = {name, nullptr};
  ros::init(argc, argv, "protocol_test", ros::init_options::NoSigintHandler | ros::init_options::AnonymousName);
  for (int i = 0; i < 300 && !ros::master::check(); ++i) usleep(100000);
  ASSERT_TRUE(ros::master::check());
  ros::NodeHandle nh;
  std::mutex mu;
  std::vector<nlohmann::json> cues;
  ros::Subscriber sub = nh.subscribe<std_msgs::String>("/experiment/cue", 50, [&](const std_msgs::StringConstPtr& m) {
    std::lock_guard<std::mutex> l(mu);
    cues.push_back(nlohmann::json::parse(m->data));
  });
  ros::AsyncSpinner spinner(1);
  spinner.start();

  Background session(
      std::string(REACHCAST_BINARY_DIR) +
      "/bin/reachcast protocol --participant 2 --set 3 --seed 7 --trials 3 --countdown 1 --show 2 --out " + d +
      "/annotations.csv --screenshot " + d + "/cue.png > " + d + "/protocol.log 2>&1");
  // While the first target is on screen (1 s countdown, then 2 s), read the X framebuffer
  // (again while it is being drawn: a read can catch a frame half painted on a busy machine).
  long lit = -1;
  for (int i = 0; i < 80 && lit <= 2000; ++i) {
    usleep(100000);
    lit = TargetPixels(testing_util::ReadFileBytes(d + "/Xvfb_screen0"));
  }
  EXPECT_GT(lit, 2000) << testing_util::ReadFileBytes(d + "/protocol.log");
  ASSERT_EQ(session.Wait(), 0) << testing_util::ReadFileBytes(d + "/protocol.log");
  usleep(500000);
  spinner.stop();

  Rng rng = study::SetRng(7, 2, 3);
  const std::vector<Region> order = study::TargetOrder(&rng, 4);
  std::lock_guard<std::mutex> l(mu);
  ASSERT_EQ(cues.size(), 3u);
  CsvReader csv(d + "/annotations.csv");
  EXPECT_EQ(csv.header_line(), "bag,participant,set,trial,target,cue_s,onset_s,end_s");
  std::vector<std::string> row;
  for (int i = 0; i < 3; ++i) {
    const std::string target(RegionToString(order[static_cast<size_t>(i)]));
    EXPECT_EQ(cues[static_cast<size_t>(i)].at("target").get<std::string>(), target);
    EXPECT_EQ(cues[static_cast<size_t>(i)].at("trial").get<int>(), i + 1);
    ASSERT_TRUE(csv.Next(&row));
    EXPECT_EQ(row[0], "p02_s3.bag");
    EXPECT_EQ(row[4], target);
    EXPECT_EQ(row[5], cues[static_cast<size_t>(i)].at("cue_time").get<std::string>());
  }
  EXPECT_FALSE(csv.Next(&row));
  EXPECT_TRUE(std::filesystem::exists(d + "/cue.png"));
}

// The same session on ROS 2: the cues on the DDS wire (loopback only), taken by `reachcast
// record -a` (every topic announced, as ros2 bag record -a) into a rosbag2 recording that
// reads back as the simulator's cue events.
TEST(ProtocolWindow, OnRos2TheCuesReachARecording) {
  testing_util::ScratchDir dir("protocol2");
  const std::string d = dir.path().string();
  const int display = 260 + static_cast<int>(getpid() % 200);  // apart from the ROS 1 test's displays
  Background x("exec Xvfb :" + std::to_string(display) + " -screen 0 1280x720x24 -nolisten tcp > " + d +
               "/xvfb.log 2>&1");
  setenv("DISPLAY", (":" + std::to_string(display)).c_str(), 1);
  setenv("QT_QPA_PLATFORM", "xcb", 1);
  setenv("ROS_LOCALHOST_ONLY", "1", 1);
  setenv("ROS_DOMAIN_ID", std::to_string(101 + getpid() % 100).c_str(), 1);  // apart from ros2_test's domains
  const std::string bin = std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast";
  // The recorder runs until Ctrl-C, a second after the session ends; it subscribes to the cue
  // topic once discovery announces its writer, which the countdown before the first cue leaves
  // time for even on a loaded machine.
  Background rec("exec " + bin + " record --out " + d + "/cues --node /none -a --duration 0 > " + d +
                 "/record.log 2>&1");
  usleep(1500000);
  Background session(bin +
                     " protocol --ros2 --participant 2 --set 3 --seed 7 --trials 3 --countdown 3 --show 1 --out " + d +
                     "/annotations.csv > " + d + "/protocol.log 2>&1");
  ASSERT_EQ(session.Wait(), 0) << testing_util::ReadFileBytes(d + "/protocol.log");
  usleep(1000000);
  ASSERT_EQ(rec.Interrupt(), 0) << testing_util::ReadFileBytes(d + "/record.log");
  RecordingReadOptions ro;
  ro.depth = ro.face = ro.imu = false;
  const Recording r = ReadRecording(d + "/cues", ro);
  Rng rng = study::SetRng(7, 2, 3);
  const std::vector<Region> order = study::TargetOrder(&rng, 4);
  ASSERT_EQ(r.cues.size(), 3u) << testing_util::ReadFileBytes(d + "/record.log");
  for (size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(r.cues[i].target, order[i]);
    EXPECT_EQ(r.cues[i].trial, static_cast<int>(i) + 1);
    EXPECT_EQ(r.cues[i].participant, 2);
  }
  // The annotation file names the recording as `ros2 bag record -o p02_s3` makes it: a folder.
  CsvReader csv(d + "/annotations.csv");
  std::vector<std::string> row;
  ASSERT_TRUE(csv.Next(&row));
  EXPECT_EQ(row[0], "p02_s3");
}

// Without a display the session stops before any cue, with status 2 and one line saying why
// (not Qt's abort); with --no-window it runs on the clock alone and prints each cue.
TEST(ProtocolWindow, WithoutADisplayItSaysSoOrRunsWithoutAWindow) {
  testing_util::ScratchDir dir("protocol_nodisplay");
  const std::string d = dir.path().string();
  const std::string bin = std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast";
  std::string out;
  const int unset = testing_util::RunCommand(
      "env -u DISPLAY -u WAYLAND_DISPLAY -u QT_QPA_PLATFORM " + bin +
          " protocol --no-ros --participant 1 --set 1 --trials 1 --countdown 0 --show 0.1 --out " + d + "/a.csv 2>&1",
      &out);
  EXPECT_EQ(unset, 2) << out;
  EXPECT_NE(out.find("DISPLAY"), std::string::npos) << out;
  EXPECT_NE(out.find("--no-window"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_FALSE(std::filesystem::exists(d + "/a.csv"));
  // A display number nobody serves is refused the same way.
  const int stale = testing_util::RunCommand(
      "env -u WAYLAND_DISPLAY -u QT_QPA_PLATFORM DISPLAY=:987 " + bin +
          " protocol --no-ros --participant 1 --set 1 --trials 1 --countdown 0 --show 0.1 2>&1",
      &out);
  EXPECT_EQ(stale, 2) << out;
  EXPECT_NE(out.find(":987"), std::string::npos) << out;

  const int clock = testing_util::RunCommand(
      "env -u DISPLAY -u WAYLAND_DISPLAY " + bin +
          " protocol --no-ros --no-window --participant 1 --set 2 --seed 7 --trials 2 --countdown 0.1 --show 0.1 "
          "--out " +
          d + "/b.csv 2>&1",
      &out);
  ASSERT_EQ(clock, 0) << out;
  Rng rng = study::SetRng(7, 1, 2);
  const std::vector<Region> order = study::TargetOrder(&rng, 4);
  for (int i = 0; i < 2; ++i) {
    const std::string line =
        "trial " + std::to_string(i + 1) + ": reach " + std::string(RegionToString(order[static_cast<size_t>(i)]));
    EXPECT_NE(out.find(line), std::string::npos) << out;
  }
  CsvReader csv(d + "/b.csv");
  std::vector<std::string> row;
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(csv.Next(&row));
    EXPECT_EQ(row[0], "p01_s2.bag");
    EXPECT_EQ(row[4], std::string(RegionToString(order[static_cast<size_t>(i)])));
  }
  EXPECT_FALSE(csv.Next(&row));
}

// README's "Your own recordings" on ROS 2, step by step with the commands a lab runs: the
// session's annotation file names the recording as the other format does (`p01_s1.bag`, where
// `ros2 bag record -o session/p01_s1` made a folder), and annotate, extract, train and the node
// take it. The session's streams are the simulator's (no one reaches here); the protocol's own
// step, its cues recorded by `record -a`, is ProtocolWindow.OnRos2TheCuesReachARecording.
TEST(ProtocolWindow, TheReadmeSessionStepsRunInOrderOnRos2) {
  testing_util::ScratchDir dir("readme_ros2");
  const std::string d = dir.path().string();
  setenv("ROS_LOCALHOST_ONLY", "1", 1);
  setenv("ROS_DOMAIN_ID", std::to_string(202 + getpid() % 30).c_str(), 1);  // apart from the other tests' domains
  const std::string bin = std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast";
  std::string out;
  auto run = [&](const std::string& args) {
    const int rc = testing_util::RunCommand(bin + " " + args + " 2>&1", &out);
    EXPECT_EQ(rc, 0) << args << "\n" << out;
    return rc == 0;
  };
  // 1. record: the protocol's window and cues, recorded as `ros2 bag record -o session/p01_s1`.
  const int display = 480 + static_cast<int>(getpid() % 200);  // apart from the other tests' displays
  Background x("exec Xvfb :" + std::to_string(display) + " -screen 0 1280x720x24 -nolisten tcp > " + d +
               "/xvfb.log 2>&1");
  setenv("DISPLAY", (":" + std::to_string(display)).c_str(), 1);
  setenv("QT_QPA_PLATFORM", "xcb", 1);
  std::filesystem::create_directories(d + "/session");
  {
    Background cues("exec " + bin + " record -a --node /none --out " + d + "/session/p01_s1 --duration 0 > " + d +
                    "/cues.log 2>&1");
    usleep(1500000);
    ASSERT_TRUE(run("protocol --ros2 --participant 1 --set 1 --seed 3 --trials 2 --countdown 2 --show 0.5 --out " + d +
                    "/session/annotations.csv"));
    usleep(1000000);
    ASSERT_EQ(cues.Interrupt(), 0) << testing_util::ReadFileBytes(d + "/cues.log");
  }
  RecordingReadOptions ro;
  ro.depth = ro.face = ro.imu = false;
  ASSERT_EQ(ReadRecording(d + "/session/p01_s1", ro).cues.size(), 2u);
  const std::vector<Annotation> cued = ReadAnnotations(d + "/session/annotations.csv", true);
  ASSERT_EQ(cued.size(), 2u);
  EXPECT_EQ(cued[0].bag, "p01_s1");  // the folder ros2 bag record -o makes
  // The session's streams: the simulator's for the same seed, its schedule the protocol's.
  ASSERT_TRUE(
      run("simulate --participants 1 --sets 1 --seed 3 --format mcap --depth-mode nfov_binned --out " + d + "/sim"));
  std::filesystem::remove_all(d + "/session/p01_s1");
  std::filesystem::copy(d + "/sim/p01_s1", d + "/session/p01_s1", std::filesystem::copy_options::recursive);
  std::vector<Annotation> rows = ReadAnnotations(d + "/sim/annotations.csv");
  ASSERT_EQ(rows.size(), 36u);
  for (size_t i = 0; i < cued.size(); ++i) EXPECT_EQ(rows[i].target, cued[i].target) << i;
  for (Annotation& a : rows) {
    a.bag = "p01_s1.bag";
    a.has_onset = a.has_end = false;
  }
  WriteAnnotations(d + "/session/annotations.csv", rows);
  // 2. annotate: onsets and ends from the wrist IMU, marked detected.
  ASSERT_TRUE(run("annotate --recordings " + d + "/session"));
  const std::vector<Annotation> annotated = ReadAnnotations(d + "/session/annotations.csv");
  const long filled = std::count_if(annotated.begin(), annotated.end(), [](const Annotation& a) {
    return a.has_onset && a.has_end && a.detected == "onset+end";
  });
  EXPECT_GE(filled, 34) << out;
  // 4. extract and train.
  ASSERT_TRUE(run("extract --recordings " + d + "/session --out " + d + "/session_ds"));
  ASSERT_TRUE(run("train --dataset " + d + "/session_ds --out " + d +
                  "/session_run --folds 0 --epochs 2 --model network --threads 2"));
  // 5. deploy live: the node on the run, the session played to it, its decisions recorded.
  Background node("exec " + bin + " node --ros-args -p model:=" + d + "/session_run -p sensor_qos:=reliable > " + d +
                  "/node.log 2>&1");
  Background rec("exec " + bin + " record --out " + d + "/session_decisions --duration 0 > " + d + "/record.log 2>&1");
  usleep(3000000);  // both discover each other, and the player next
  ASSERT_TRUE(run("play " + d + "/session/p01_s1 --rate 4 --playback-duration 40 --delay 2"));
  usleep(2000000);
  ASSERT_EQ(rec.Interrupt(), 0) << testing_util::ReadFileBytes(d + "/record.log");
  ASSERT_TRUE(node.Running()) << testing_util::ReadFileBytes(d + "/node.log");
  node.Stop();
  ASSERT_TRUE(run("bag-info " + d + "/session_decisions"));
  EXPECT_NE(out.find("/reachcast/decision"), std::string::npos) << out;
  const std::string log = testing_util::ReadFileBytes(d + "/node.log");
  EXPECT_NE(log.find("decision "), std::string::npos) << log;
}

TEST(ProtocolWindow, ScreenShowsTheTargetCell) {
  const cv::Mat a = ProtocolScreen(640, 480, Region::TL, true, "reach: TL");
  const cv::Mat b = ProtocolScreen(640, 480, Region::TL, false, "3");
  EXPECT_GT(cv::norm(a, b, cv::NORM_L1), 1e5);
  ProtocolSessionOptions o;
  o.participant = 0;
  SettingProblem err;
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.Text().find("participant"), std::string::npos);
}

}  // namespace
}  // namespace reachcast::rosnode
