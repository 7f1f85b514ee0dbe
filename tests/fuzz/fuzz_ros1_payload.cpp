// A ROS 1 message payload (Image, PointCloud2) as a bag's message data holds it: deserialised
// with ROS 1's serialization, then converted to a sample with the readers' checks. A payload
// that ends early is rosbag's StreamOverrunException, which the bag reader turns into an
// InputError.
#include <ros/exception.h>
#include <ros/serialization.h>

#include "fuzz_util.h"
#include "msg_conversion.h"

namespace {
template <typename M>
M Deserialize(const uint8_t* data, size_t size) {
  M m;
  ros::serialization::IStream s(const_cast<uint8_t*>(data), static_cast<uint32_t>(size));
  ros::serialization::deserialize(s, m);
  return m;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const MsgContext ctx{"payload", "/topic"};
  auto guarded = [](auto&& f) {
    try {
      fuzz::ExpectCleanOrInputError(f);
    } catch (const ros::Exception&) {
    }
  };
  guarded([&] { FromRosImage(Deserialize<sensor_msgs::Image>(data, size), ctx); });
  guarded([&] { FromRosColourImage(Deserialize<sensor_msgs::Image>(data, size), ctx); });
  guarded([&] { FromRosFaceCloud(Deserialize<sensor_msgs::PointCloud2>(data, size), ctx); });
  return 0;
}
