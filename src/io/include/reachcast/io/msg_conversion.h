// Converters between ROS messages and reachcast samples: the one place that knows both.
// The From* functions validate the message and throw InputError naming the context (file,
// topic, stamp), the field and the value.
// It is public for the live node (ros), the one layer besides io that includes ROS headers;
// including it needs the ROS message headers (sensor_msgs, std_msgs) on the include path.
#pragma once

#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/MagneticField.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/String.h>

#include <string>

#include "reachcast/core/samples.h"
#include "reachcast/io/recording.h"

namespace reachcast {

// Where a message came from, for error messages.
struct MsgContext {
  std::string file;
  std::string topic;
};

sensor_msgs::Image ToRosImage(const DepthFrame& frame);
// A colour image (rgb8, bgr8, rgba8, bgra8 or mono8) as RGB; InputError naming the file,
// topic and encoding otherwise, or when the data does not hold the image.
ColourImage FromRosColourImage(const sensor_msgs::Image& msg, const MsgContext& ctx);
// A camera's compressed stream (sensor_msgs/CompressedImage) as it is, without decoding
// (reachcast/io/image_codecs.h decodes it).
CompressedColour FromRosCompressedImage(const sensor_msgs::CompressedImage& msg);
sensor_msgs::CompressedImage ToRosCompressedImage(const CompressedColour& c);
// Accepts 16UC1 / mono16 (millimetres) and 32FC1 (metres; NaN, inf, <= 0 -> 0 = no reading).
DepthFrame FromRosImage(const sensor_msgs::Image& msg, const MsgContext& ctx);

sensor_msgs::CameraInfo ToRosCameraInfo(const CameraIntrinsics& info);
CameraIntrinsics FromRosCameraInfo(const sensor_msgs::CameraInfo& msg, const MsgContext& ctx);

sensor_msgs::Imu ToRosImu(const ImuReading& r);
ImuReading FromRosImu(const sensor_msgs::Imu& msg, const MsgContext& ctx);

sensor_msgs::MagneticField ToRosMag(const MagReading& r);
MagReading FromRosMag(const sensor_msgs::MagneticField& msg, const MsgContext& ctx);

sensor_msgs::FluidPressure ToRosPressure(const PressureReading& r);
PressureReading FromRosPressure(const sensor_msgs::FluidPressure& msg, const MsgContext& ctx);

// 468 points x, y, z float32; an empty cloud (width * height = 0) means no face found.
sensor_msgs::PointCloud2 ToRosFaceCloud(const FaceMesh& mesh);
FaceMesh FromRosFaceCloud(const sensor_msgs::PointCloud2& msg, const MsgContext& ctx);

// {"event":"cue","participant":1,"set":1,"trial":3,"target":"TL","target_index":0,
//  "countdown_start":"1700000003.000000000","cue_time":"1700000006.000000000"}
std::string CueToJson(const CueEvent& cue);
CueEvent CueFromJson(const std::string& json, TimeNs stamp, const MsgContext& ctx);

}  // namespace reachcast
