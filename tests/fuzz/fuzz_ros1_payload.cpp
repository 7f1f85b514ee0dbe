// A ROS 1 message payload (Image, PointCloud2) as a bag's message data holds it, decoded the
// way the bag reader decodes it (cdr.h's bounded reader in ROS 1 mode), then converted to a
// sample with the readers' checks.
#include "cdr.h"
#include "fuzz_util.h"
#include "reachcast/io/msg_conversion.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const MsgContext ctx{"payload", "/topic"};
  auto decode = [&](auto tag) { return cdr::DecodeRos1<decltype(tag)>(data, size, "payload", "/topic"); };
  fuzz::ExpectCleanOrInputError([&] { FromRosImage(decode(sensor_msgs::Image{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosColourImage(decode(sensor_msgs::Image{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosFaceCloud(decode(sensor_msgs::PointCloud2{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosImu(decode(sensor_msgs::Imu{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosCameraInfo(decode(sensor_msgs::CameraInfo{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { CueFromJson(decode(std_msgs::String{}).data, 1, ctx); });
  return 0;
}
