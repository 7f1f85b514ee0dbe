// A CDR payload as a rosbag2 recording carries it: decoded as each study type, then converted
// to a sample with the checks the readers apply.
#include "cdr.h"
#include "fuzz_util.h"
#include "reachcast/io/msg_conversion.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const MsgContext ctx{"payload", "/topic"};
  auto decode = [&](auto tag) {
    using M = decltype(tag);
    return cdr::Decode<M>(data, size, "payload", "/topic");
  };
  fuzz::ExpectCleanOrInputError([&] { FromRosImage(decode(sensor_msgs::Image{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosColourImage(decode(sensor_msgs::Image{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosCameraInfo(decode(sensor_msgs::CameraInfo{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosImu(decode(sensor_msgs::Imu{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosMag(decode(sensor_msgs::MagneticField{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosPressure(decode(sensor_msgs::FluidPressure{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { FromRosFaceCloud(decode(sensor_msgs::PointCloud2{}), ctx); });
  fuzz::ExpectCleanOrInputError([&] { CueFromJson(decode(std_msgs::String{}).data, 1, ctx); });
  fuzz::ExpectCleanOrInputError([&] { decode(sensor_msgs::CompressedImage{}); });
  return 0;
}
