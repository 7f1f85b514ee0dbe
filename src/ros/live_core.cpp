// What both live nodes share (live_core.h): the model and predictor, the face mesh, the counters,
// and the decision, marker and diagnostics messages.
#include "live_core.h"

#include <cstdio>
#include <spdlog/spdlog.h>

#include "reachcast/facemesh/face_mesh.h"
#include "reachcast/io/image_codecs.h"
#include "reachcast/io/msg_conversion.h"

namespace reachcast::rosnode {

namespace {

// The predictor's options at the window the node decides at (model::DeployedWindow).
realtime::PredictorOptions AtWindow(const NodeOptions& o, const model::DeployedModel& m) {
  realtime::PredictorOptions p = o.predictor;
  bool off = false;
  p.features.window_s =
      model::DeployedWindow(m.info(), m.path(), o.window_on_purpose ? o.window_s : 0, o.window_on_purpose, &off);
  return p;
}

TimeNs Wall() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

visualization_msgs::MarkerArray ShelfMarkers(const realtime::Decision& d, const std::vector<std::string>& classes,
                                             const std::string& frame, const ros::Time& stamp) {
  visualization_msgs::MarkerArray a;
  for (size_t k = 0; k < d.probabilities.size() && k < 9; ++k) {
    const double p = d.probabilities[k];
    const int row = static_cast<int>(k) / 3, col = static_cast<int>(k) % 3;
    visualization_msgs::Marker m;
    m.header.frame_id = frame;
    m.header.stamp = stamp;
    m.ns = "cells";
    m.id = static_cast<int>(k);
    m.type = visualization_msgs::Marker::CUBE;
    m.action = visualization_msgs::Marker::ADD;
    m.pose.position.x = 0.0;
    m.pose.position.y = 0.35 * (1 - col);  // left is +y when facing the shelf along +x
    m.pose.position.z = 0.35 * (2 - row);
    m.pose.orientation.w = 1.0;
    m.scale.x = 0.05;
    m.scale.y = m.scale.z = 0.32;
    m.color.r = static_cast<float>(p);
    m.color.g = 0.2f;
    m.color.b = static_cast<float>(1 - p);
    m.color.a = static_cast<float>(0.25 + 0.75 * p);
    a.markers.push_back(m);
    visualization_msgs::Marker t = m;
    t.ns = "labels";
    t.type = visualization_msgs::Marker::TEXT_VIEW_FACING;
    t.pose.position.x = -0.05;
    t.scale.z = 0.06;
    t.color.r = t.color.g = t.color.b = t.color.a = 1.0f;
    char b[48];
    std::snprintf(b, sizeof(b), "%s %.0f%%", k < classes.size() ? classes[k].c_str() : "?", 100 * p);
    t.text = b;
    a.markers.push_back(t);
  }
  return a;
}

LiveCore::LiveCore(const NodeOptions& o, std::function<ros::Time()> now, Sink sink)
    : o_(o),
      stale_s_(o.stale_s),
      topics_(o.topic_map.empty() ? TopicMap{} : TopicMap::FromJsonFile(o.topic_map)),
      model_(std::make_shared<const model::DeployedModel>(o.model)),
      predictor_(model_, AtWindow(o, *model_)),
      now_(std::move(now)),
      sink_(std::move(sink)) {
  if (o.facemesh) {
    facemesh::FaceMeshOptions fo = facemesh::DefaultFaceMeshOptions();
    if (!o.facemesh_models.empty()) {
      fo.detector = o.facemesh_models + "/face_detection_short_range.tflite";
      fo.landmarks = o.facemesh_models + "/face_landmark.tflite";
    }
    mesher_ = std::make_unique<facemesh::FaceMesher>(fo);
  }
}

LiveCore::~LiveCore() = default;

double LiveCore::window_s() const { return o_.window_on_purpose ? o_.window_s : model_->info().window_s; }

template <typename F>
void LiveCore::Guarded(F&& f) {
  try {
    f();
    Publish();
  } catch (const InputError& e) {
    Bad(e);
  }
}

void LiveCore::Bad(const InputError& e) {
  ++bad_messages_;
  last_error_ = e.what();
  const TimeNs now = Wall();
  if (now - last_warned_ > SecondsToNs(5.0)) {  // at most one line per 5 s
    spdlog::warn("{}", e.what());
    last_warned_ = now;
  }
}

void LiveCore::Depth(const std::function<sensor_msgs::Image()>& read) {
  if (!wants_depth()) return;
  Guarded([&] {
    predictor_.AddDepth(FromRosImage(read(), {"live", topics_.depth}));
    last_depth_ = Wall();
  });
}

void LiveCore::Face(const std::function<sensor_msgs::PointCloud2()>& read) {
  if (!wants_face()) return;
  Guarded([&] {
    predictor_.AddFace(FromRosFaceCloud(read(), {"live", topics_.face}));
    last_face_ = Wall();
  });
}

void LiveCore::Imu(const std::function<sensor_msgs::Imu()>& read) {
  Guarded([&] {
    predictor_.AddImu(FromRosImu(read(), {"live", topics_.imu}));
    last_imu_ = Wall();
  });
  // A model of field or pressure channels cannot decide on a 6-axis IMU: said once, by name.
  if (++imu_messages_ == 300 && lacking_.empty()) {
    const unsigned want = model_->config().ImuGroups();
    lacking_ = realtime::LackingImuChannels(model_->config(), mag_seen_, pressure_seen_, topics_);
    if (!lacking_.empty()) {
      spdlog::error("{}", InputError(o_.model, "IMU channels", lacking_,
                                     "the model reads these IMU channels (it learnt from " + ImuGroupsToString(want) +
                                         "), and 300 IMU readings came without them: no decision can be made; train "
                                         "a model on recordings of this IMU (a 6-axis IMU's dataset holds accel,gyro)")
                              .what());
    }
  }
}

void LiveCore::Mag(const std::function<sensor_msgs::MagneticField()>& read) {
  mag_seen_ = true;
  Guarded([&] { predictor_.AddMag(FromRosMag(read(), {"live", topics_.mag})); });
}

void LiveCore::Pressure(const std::function<sensor_msgs::FluidPressure()>& read) {
  pressure_seen_ = true;
  Guarded([&] { predictor_.AddPressure(FromRosPressure(read(), {"live", topics_.pressure})); });
}

bool LiveCore::IsCompressedTopic(const std::string& topic) {
  const std::string tail = "/compressed";
  return topic.size() > tail.size() && topic.compare(topic.size() - tail.size(), tail.size(), tail) == 0;
}

std::optional<sensor_msgs::PointCloud2> LiveCore::Mesh(const std::function<ColourImage()>& read,
                                                       const std::string& frame) {
  std::optional<sensor_msgs::PointCloud2> out;
  Guarded([&] {
    const ColourImage c = read();
    const cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.rgb.data()));
    FaceMesh f;
    f.stamp = c.stamp;
    f.xyz = mesher_->Process(rgb).xyz;
    out = ToRosFaceCloud(f);
    out->header.frame_id = frame;
    if (wants_face()) predictor_.AddFace(f);
    last_face_ = Wall();
  });
  return out;
}

std::optional<sensor_msgs::PointCloud2> LiveCore::Colour(const std::function<sensor_msgs::Image()>& read) {
  std::string frame;
  return Mesh(
      [&] {
        const sensor_msgs::Image m = read();
        frame = m.header.frame_id;
        return FromRosColourImage(m, {"live", topics_.colour});
      },
      frame);
}

std::optional<sensor_msgs::PointCloud2> LiveCore::CompressedColour(
    const std::function<sensor_msgs::CompressedImage()>& read) {
  std::string frame;
  return Mesh(
      [&] {
        const sensor_msgs::CompressedImage m = read();
        frame = m.header.frame_id;
        return DecodeCompressedColour(FromRosCompressedImage(m), "live", topics_.colour);
      },
      frame);
}

void LiveCore::Publish() {
  const auto& classes = model_->classes();
  for (const realtime::Decision& d : predictor_.Poll()) {
    DecisionMessages m;
    m.json.data = DecisionJson(d, classes);
    std_msgs::MultiArrayDimension dim;
    std::string names;
    for (size_t k = 0; k < classes.size(); ++k) names += (k ? "," : "") + classes[k];
    dim.label = names;
    dim.size = static_cast<uint32_t>(d.probabilities.size());
    dim.stride = dim.size;
    m.probabilities.layout.dim.push_back(dim);
    m.probabilities.data = d.probabilities;
    m.shelf = ShelfMarkers(d, classes, o_.frame_id, now_());
    sink_(m);
    ++published_;
    watch_latency_.Add(d);
    spdlog::info("decision {} ({:.2f}) at {:.2f} s after onset, {:.2f} ms", d.region, d.confidence, d.observed_s,
                 d.total_ms);
  }
}

diagnostic_msgs::DiagnosticArray LiveCore::Diagnostics(const std::vector<std::pair<std::string, std::string>>& extra) {
  diagnostic_msgs::DiagnosticArray a;
  a.header.stamp = now_();
  diagnostic_msgs::DiagnosticStatus s;
  s.name = (o_.node_name.rfind('/', 0) == 0 ? o_.node_name.substr(1) : o_.node_name) + ": predictor";
  s.hardware_id = o_.model;
  const TimeNs now = Wall();
  std::vector<std::string> stale;
  auto check = [&](const char* name, TimeNs last, bool wanted) {
    if (wanted && (last == 0 || now - last > SecondsToNs(stale_s_))) stale.push_back(name);
  };
  check("face", last_face_, wants_face());
  check("depth", last_depth_, wants_depth());
  check("imu", last_imu_, true);
  const realtime::LatencyWatch::Period lat = watch_latency_.Take();
  const bool stretched = lat.stretched > 0;
  s.level =
      stale.empty() && !stretched ? diagnostic_msgs::DiagnosticStatus::OK : diagnostic_msgs::DiagnosticStatus::WARN;
  s.message = stale.empty() ? "streams live" : "stale or absent: ";
  for (size_t i = 0; i < stale.size(); ++i) s.message += (i ? ", " : "") + stale[i];
  if (!lacking_.empty()) {
    s.level = diagnostic_msgs::DiagnosticStatus::ERROR;
    s.message = "the model reads IMU channels no message brings: " + lacking_;
  }
  if (stretched) s.message += "; " + realtime::LatencyWatch::Describe(lat);
  auto kv = [&](const std::string& k, const std::string& v) {
    diagnostic_msgs::KeyValue x;
    x.key = k;
    x.value = v;
    s.values.push_back(x);
  };
  const auto& c = predictor_.counters();
  kv("decisions", std::to_string(published_));
  kv("messages", std::to_string(c.messages));
  kv("late_dropped", std::to_string(c.late_dropped));
  kv("clock_jumps", std::to_string(c.clock_jumps));
  kv("onsets_detected", std::to_string(c.onsets_detected));
  kv("bad_messages", std::to_string(bad_messages_));
  for (const auto& [k, v] : extra) kv(k, v);
  kv("threads", std::to_string(o_.threads));
  kv("scheduling", scheduling);
  kv("decisions_stretched", std::to_string(watch_latency_.stretched()));
  if (lat.decisions > 0) {
    kv("slowest_decision_ms", std::to_string(lat.max_total_ms));
    kv("slowest_decision_cpu_ms", std::to_string(lat.max_cpu_ms));
    kv("preemptions", std::to_string(lat.preemptions));
  }
  if (!last_error_.empty()) kv("last_error", last_error_);
  a.status.push_back(s);
  return a;
}

std::string LiveCore::StartLine(const std::string& transport) const {
  const auto& info = model_->info();
  return fmt::format(
      "reachcast node ({}): model {} ({}, trained on {:.2f} s), window {:.2f} s{}, listening on {}, {}, {}", transport,
      o_.model, model::DeployKindName(info.kind), info.window_s, window_s(),
      o_.window_on_purpose && !info.TrainedOn(window_s()) ? " (off the trained window)" : "", topics_.imu,
      o_.facemesh ? topics_.colour : topics_.face, topics_.depth);
}

}  // namespace reachcast::rosnode
