// What the ROS 1 node (roscpp) and the ROS 2 node (DDS) share: the model, the streaming
// predictor, the face mesh, the counters, and the messages each decision and each second
// produce, on the ROS 1 message structs (io's CDR codec writes them for ROS 2). The transport
// only moves messages. The ros layer's private header.
#pragma once

#include <diagnostic_msgs/DiagnosticArray.h>
#include <sensor_msgs/CompressedImage.h>
#include <sensor_msgs/FluidPressure.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/Imu.h>
#include <sensor_msgs/MagneticField.h>
#include <sensor_msgs/PointCloud2.h>
#include <std_msgs/Float32MultiArray.h>
#include <std_msgs/String.h>
#include <visualization_msgs/MarkerArray.h>

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/io/recording.h"
#include "reachcast/model/deploy.h"
#include "reachcast/realtime/latency_watch.h"
#include "reachcast/ros/node.h"

namespace reachcast::facemesh {
class FaceMesher;
}

namespace reachcast::rosnode {

// One decision as the node publishes it.
struct DecisionMessages {
  std_msgs::String json;
  std_msgs::Float32MultiArray probabilities;
  visualization_msgs::MarkerArray shelf;
};

class LiveCore {
 public:
  using Sink = std::function<void(const DecisionMessages&)>;
  // `now`: the stamp of the messages the node makes (markers, diagnostics).
  LiveCore(const NodeOptions& o, std::function<ros::Time()> now, Sink sink);
  ~LiveCore();

  const NodeOptions& options() const { return o_; }
  const TopicMap& topics() const { return topics_; }
  const model::DeployedModel& model() const { return *model_; }
  double window_s() const;
  bool wants_face() const { return model_->config().face; }
  bool wants_depth() const { return model_->config().depth; }

  // The inputs. Each runs the message's work and publishes the decisions it completed; a
  // message that cannot be read (`read` throws InputError) is counted, reported at most once
  // per 5 s, and skipped: the node keeps running.
  void Depth(const std::function<sensor_msgs::Image()>& read);
  void Face(const std::function<sensor_msgs::PointCloud2()>& read);
  void Imu(const std::function<sensor_msgs::Imu()>& read);
  void Mag(const std::function<sensor_msgs::MagneticField()>& read);
  void Pressure(const std::function<sensor_msgs::FluidPressure()>& read);
  // --facemesh: a colour image through the face mesh; the mesh as the cloud to republish on
  // the face topic (none when the image could not be read). The colour topic carries
  // sensor_msgs/Image, or, when its name ends in /compressed (image_transport's compressed
  // stream), sensor_msgs/CompressedImage in JPEG or PNG.
  std::optional<sensor_msgs::PointCloud2> Colour(const std::function<sensor_msgs::Image()>& read);
  std::optional<sensor_msgs::PointCloud2> CompressedColour(const std::function<sensor_msgs::CompressedImage()>& read);
  static bool IsCompressedTopic(const std::string& topic);
  void Bad(const InputError& e);  // a message the transport could not decode

  // Once a second: stream ages, counters, the deciding threads, the stretched decisions;
  // `extra` key-values after the node's own (the transport's).
  diagnostic_msgs::DiagnosticArray Diagnostics(const std::vector<std::pair<std::string, std::string>>& extra = {});
  // The line the node logs when it starts, naming its model, window and inputs.
  std::string StartLine(const std::string& transport) const;

  std::string scheduling;  // what the deciding threads got
  // The parameter that can change while the node runs (`ros2 param set NODE stale 2.0`): how
  // long a silent stream is before the diagnostics call it stale.
  double stale_s() const { return stale_s_; }
  void set_stale_s(double s) { stale_s_ = s; }

 private:
  template <typename F>
  void Guarded(F&& f);
  std::optional<sensor_msgs::PointCloud2> Mesh(const std::function<ColourImage()>& read, const std::string& frame);
  void Publish();

  const NodeOptions o_;
  double stale_s_;
  const TopicMap topics_;
  std::shared_ptr<const model::DeployedModel> model_;
  realtime::StreamingPredictor predictor_;
  std::function<ros::Time()> now_;
  Sink sink_;
  std::unique_ptr<facemesh::FaceMesher> mesher_;
  realtime::LatencyWatch watch_latency_;
  long published_ = 0, bad_messages_ = 0;
  std::string last_error_;
  TimeNs last_warned_ = 0;
  TimeNs last_face_ = 0, last_depth_ = 0, last_imu_ = 0;  // wall clock of the last message per stream
  // The IMU channels the model reads that no message has brought (a 6-axis IMU under a model
  // of a 9-axis one): named in an error once 3 s of IMU readings came without them.
  long imu_messages_ = 0;
  bool mag_seen_ = false, pressure_seen_ = false;
  std::string lacking_;
};

// The 3 x 3 shelf as rviz markers, each cell shaded by its probability.
visualization_msgs::MarkerArray ShelfMarkers(const realtime::Decision& d, const std::vector<std::string>& classes,
                                             const std::string& frame, const ros::Time& stamp);

}  // namespace reachcast::rosnode
