// The study's protocol for a real session (docs/study.md §2): the seeded schedule of one
// participant's set, shown full screen (OpenCV highgui): a 3-second countdown, then the
// target cell on the 3 x 3 layout. Each cue is published on the cue topic
// (std_msgs/String, the JSON the simulator writes) so that `rosbag record` of a real session
// yields the bag the simulator writes, and it is written to the annotation file's cue column
// (onset and end stay empty until the motions are annotated).
// Keys: space pauses and resumes, q or Esc aborts (what was shown is kept).
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "reachcast/core/error.h"
#include "reachcast/core/region.h"
#include "reachcast/ros/dds.h"
#include "reachcast/study/facts.h"

namespace reachcast::rosnode {

struct ProtocolSessionOptions {
  int participant = 1, set = 1;
  uint64_t seed = 1;                                  // the study's seed: the simulator's schedule for the same seed
  int repeats_per_region = study::kRepeatsPerRegion;  // 36 trials
  int max_trials = 0;                                 // 0: all
  double countdown_s = study::kCountdownS;
  double show_s = 4.0;     // target on screen after the cue, before the next countdown
  std::string out;         // annotation file (CSV); empty: none
  std::string screenshot;  // PNG of the first cue's screen; empty: none
  bool fullscreen = true;
  bool window = true;          // false: no window (the lab cues by sound or a second screen); cues printed
  bool ros = true;             // publish the cues on ROS 1 (needs a ROS master)
  bool ros2 = false;           // publish the cues on ROS 2's wire (DDS, dds.h)
  ros2::DomainOptions domain;  // ROS 2's domain (from the environment)
  std::string cue_topic = "/experiment/cue";
  int width = 1280, height = 720;
  bool IsValid(SettingProblem* error) const;
};

struct ProtocolSessionResult {
  int shown = 0;
  bool aborted = false;
};

// The screen: the 3 x 3 layout, the target cell filled when `target_shown`, a caption.
cv::Mat ProtocolScreen(int width, int height, Region target, bool target_shown, const std::string& caption);

// The recording's name the annotation file gives a session: what `rosbag record -O p01_s1.bag`
// writes on ROS 1, and what `ros2 bag record -o p01_s1` makes on ROS 2 (a folder).
std::string SessionRecordingName(int participant, int set, bool ros2);

// Why no window can be shown here, or empty: no DISPLAY (nor WAYLAND_DISPLAY), or a local X
// display nobody serves (Qt would abort the process on it).
std::string NoDisplayReason();

// Runs the session in a window (or, with options.window false, on the clock alone); ros::init
// must have been called when options.ros. InputError when a window is asked for and there is
// no display.
ProtocolSessionResult RunProtocolSession(const ProtocolSessionOptions& options);

}  // namespace reachcast::rosnode
