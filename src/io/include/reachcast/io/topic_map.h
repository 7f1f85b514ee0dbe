// Topic names of a recording. The defaults follow the real drivers (docs/study.md §3:
// Azure Kinect ROS driver, microstrain_inertial_driver, a MediaPipe publisher, the protocol);
// a JSON file with any subset of the keys maps recordings that use other names.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <string>

#include "reachcast/core/error.h"

namespace reachcast {

struct TopicMap {
  std::string depth = "/depth/image_raw";         // sensor_msgs/Image, 16UC1 mm or 32FC1 m
  std::string depth_info = "/depth/camera_info";  // sensor_msgs/CameraInfo
  std::string imu = "/imu/data";                  // sensor_msgs/Imu
  std::string mag = "/imu/mag";                   // sensor_msgs/MagneticField
  std::string pressure = "/imu/pressure";         // sensor_msgs/FluidPressure
  std::string face = "/face_mesh/landmarks";      // sensor_msgs/PointCloud2, 468 x (x,y,z) float32
  std::string colour = "/rgb/image_raw";          // sensor_msgs/Image, bgra8 (reachcast facemesh --bag reads it)
  std::string cue = "/experiment/cue";            // std_msgs/String, JSON event

  // Each name must be a valid ROS graph resource name starting with '/', and names distinct.
  bool IsValid(SettingProblem* error) const;

  // Reads {"depth": "/k4a/depth/image_raw", ...}; unknown keys and bad names are InputErrors
  // naming the file and key.
  static TopicMap FromJsonFile(const std::string& path);
  nlohmann::ordered_json ToJson() const;  // an object (keys in a stable order); .dump(2) for text
};

}  // namespace reachcast
