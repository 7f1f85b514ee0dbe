#include "reachcast/ros/node.h"

#include <diagnostic_msgs/DiagnosticArray.h>
#include <ros/ros.h>
#include <std_msgs/Float32MultiArray.h>
#include <std_msgs/String.h>
#include <torch/torch.h>
#include <visualization_msgs/MarkerArray.h>

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "msg_conversion.h"
#include "reachcast/core/error.h"
#include "reachcast/facemesh/face_mesh.h"
#include "reachcast/model/export.h"

namespace reachcast::rosnode {

std::string DecisionJson(const realtime::Decision& d, const std::vector<std::string>& classes) {
  nlohmann::ordered_json j;
  j["stamp"] = FormatSecondsExact(d.last_input);
  j["onset"] = FormatSecondsExact(d.onset);
  j["observed_s"] = d.observed_s;
  j["refinement"] = d.refinement;
  j["region"] = d.region;
  j["confidence"] = d.confidence;
  nlohmann::ordered_json p = nlohmann::ordered_json::object();
  for (size_t k = 0; k < classes.size() && k < d.probabilities.size(); ++k) p[classes[k]] = d.probabilities[k];
  j["probabilities"] = p;
  if (d.probabilities.size() == 9) {
    j["column"] = {{"left", d.column[0]}, {"centre", d.column[1]}, {"right", d.column[2]}};
    j["row"] = {{"top", d.row[0]}, {"middle", d.row[1]}, {"bottom", d.row[2]}};
  }
  j["partial"] = d.partial;
  j["gaps"] = d.gaps;
  j["latency_ms"] = {
      {"arrival", d.arrival_ms}, {"convert", d.convert_ms}, {"infer", d.infer_ms}, {"total", d.total_ms}};
  return j.dump();
}

NodeOptions ReadNodeParameters() {
  ros::NodeHandle pn("~");
  NodeOptions o;
  auto bad = [](const std::string& name, const std::string& value, const std::string& why) {
    return InputError("ROS parameters", ros::this_node::getName() + "/" + name, value, why);
  };
  if (!pn.getParam("model", o.model) || o.model.empty()) {
    throw bad("model", "", "required: the TorchScript artefact (RUN/reachnet.ts.pt) or its run folder");
  }
  if (std::filesystem::is_directory(o.model)) o.model += "/reachnet.ts.pt";
  if (!std::filesystem::exists(o.model)) throw bad("model", o.model, "no such file");
  double window = o.predictor.features.window_s;
  pn.param("window", window, window);
  o.predictor.features.window_s = window;
  std::vector<double> refine;
  if (pn.hasParam("refine") && !pn.getParam("refine", refine)) {
    std::string text;
    pn.getParam("refine", text);
    throw bad("refine", text, "expected a list of seconds, e.g. [0.8, 1.1]");
  }
  o.predictor.refine_s = refine;
  pn.param("stall", o.predictor.stall_s, o.predictor.stall_s);
  pn.param("stale", o.stale_s, o.stale_s);
  pn.param("threads", o.threads, o.threads);
  pn.param("topic_map", o.topic_map, o.topic_map);
  pn.param("frame_id", o.frame_id, o.frame_id);
  pn.param("facemesh", o.facemesh, o.facemesh);
  pn.param("facemesh_models", o.facemesh_models, o.facemesh_models);
  if (!o.facemesh_models.empty() && !std::filesystem::is_directory(o.facemesh_models)) {
    throw bad("facemesh_models", o.facemesh_models, "no such folder");
  }
  std::string onset = "detected";
  pn.param("onset", onset, onset);
  if (onset != "detected") throw bad("onset", onset, "a live node detects onsets itself: only 'detected'");
  if (o.threads < 1 || o.threads > 64) throw bad("threads", std::to_string(o.threads), "must be 1..64");
  if (!(o.stale_s > 0)) throw bad("stale", std::to_string(o.stale_s), "must be positive seconds");
  std::string err;
  if (!o.predictor.IsValid(&err)) throw bad("window/refine/stall", "", err);
  return o;
}

namespace {

visualization_msgs::MarkerArray Shelf(const realtime::Decision& d, const std::vector<std::string>& classes,
                                      const std::string& frame) {
  visualization_msgs::MarkerArray a;
  const ros::Time now = ros::Time::now();
  for (size_t k = 0; k < d.probabilities.size() && k < 9; ++k) {
    const double p = d.probabilities[k];
    const int row = static_cast<int>(k) / 3, col = static_cast<int>(k) % 3;
    visualization_msgs::Marker m;
    m.header.frame_id = frame;
    m.header.stamp = now;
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

}  // namespace

void RunNode(const NodeOptions& o) {
  torch::set_num_threads(o.threads);
  const TopicMap topics = o.topic_map.empty() ? TopicMap{} : TopicMap::FromJsonFile(o.topic_map);
  auto model = std::make_shared<model::ScriptedReachNet>(o.model);
  realtime::StreamingPredictor predictor(model, o.predictor);
  ros::NodeHandle nh, pn("~");
  ros::Publisher pub_json = pn.advertise<std_msgs::String>("decision", 50);
  ros::Publisher pub_probs = pn.advertise<std_msgs::Float32MultiArray>("probabilities", 50);
  ros::Publisher pub_shelf = pn.advertise<visualization_msgs::MarkerArray>("shelf", 5, true);
  ros::Publisher pub_diag = nh.advertise<diagnostic_msgs::DiagnosticArray>("/diagnostics", 5);
  const auto& classes = model->classes();
  long published = 0, bad_messages = 0;
  std::string last_error;
  TimeNs last_face = 0, last_depth = 0, last_imu = 0;  // wall clock of the last message per stream

  auto publish = [&] {
    for (const realtime::Decision& d : predictor.Poll()) {
      std_msgs::String s;
      s.data = DecisionJson(d, classes);
      pub_json.publish(s);
      std_msgs::Float32MultiArray p;
      std_msgs::MultiArrayDimension dim;
      std::string names;
      for (size_t k = 0; k < classes.size(); ++k) names += (k ? "," : "") + classes[k];
      dim.label = names;
      dim.size = static_cast<uint32_t>(d.probabilities.size());
      dim.stride = dim.size;
      p.layout.dim.push_back(dim);
      p.data = d.probabilities;
      pub_probs.publish(p);
      pub_shelf.publish(Shelf(d, classes, o.frame_id));
      ++published;
      ROS_INFO("decision %s (%.2f) at %.2f s after onset, %.2f ms", d.region.c_str(), d.confidence, d.observed_s,
               d.total_ms);
    }
  };
  auto wall = [] { return static_cast<TimeNs>(ros::WallTime::now().toNSec()); };
  // A malformed message is reported and skipped; the node keeps running.
  auto guarded = [&](auto&& f) {
    try {
      f();
      publish();
    } catch (const InputError& e) {
      ++bad_messages;
      last_error = e.what();
      ROS_WARN_THROTTLE(5.0, "%s", e.what());
    }
  };
  const std::size_t q = 1000;  // replayed bags arrive in bursts: keep them all
  auto s_depth = nh.subscribe<sensor_msgs::Image>(topics.depth, q, [&](const sensor_msgs::ImageConstPtr& m) {
    if (!model->config().depth) return;
    guarded([&] {
      predictor.AddDepth(FromRosImage(*m, {"live", topics.depth}));
      last_depth = wall();
    });
  });
  ros::Subscriber s_face, s_colour;
  ros::Publisher pub_face;
  std::unique_ptr<facemesh::FaceMesher> mesher;
  if (o.facemesh) {
    facemesh::FaceMeshOptions fo = facemesh::DefaultFaceMeshOptions();
    if (!o.facemesh_models.empty()) {
      fo.detector = o.facemesh_models + "/face_detection_short_range.tflite";
      fo.landmarks = o.facemesh_models + "/face_landmark.tflite";
    }
    mesher = std::make_unique<facemesh::FaceMesher>(fo);
    pub_face = nh.advertise<sensor_msgs::PointCloud2>(topics.face, 50);
    s_colour = nh.subscribe<sensor_msgs::Image>(topics.colour, 30, [&](const sensor_msgs::ImageConstPtr& m) {
      guarded([&] {
        const ColourImage c = FromRosColourImage(*m, {"live", topics.colour});
        const cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.rgb.data()));
        FaceMesh f;
        f.stamp = c.stamp;
        f.xyz = mesher->Process(rgb).xyz;
        sensor_msgs::PointCloud2 cloud = ToRosFaceCloud(f);
        cloud.header.frame_id = m->header.frame_id;
        pub_face.publish(cloud);
        if (model->config().face) predictor.AddFace(f);
        last_face = wall();
      });
    });
  } else {
    s_face = nh.subscribe<sensor_msgs::PointCloud2>(topics.face, q, [&](const sensor_msgs::PointCloud2ConstPtr& m) {
      if (!model->config().face) return;
      guarded([&] {
        predictor.AddFace(FromRosFaceCloud(*m, {"live", topics.face}));
        last_face = wall();
      });
    });
  }
  auto s_imu = nh.subscribe<sensor_msgs::Imu>(topics.imu, q, [&](const sensor_msgs::ImuConstPtr& m) {
    guarded([&] {
      predictor.AddImu(FromRosImu(*m, {"live", topics.imu}));
      last_imu = wall();
    });
  });
  auto s_mag = nh.subscribe<sensor_msgs::MagneticField>(topics.mag, q, [&](const sensor_msgs::MagneticFieldConstPtr& m) {
    guarded([&] { predictor.AddMag(FromRosMag(*m, {"live", topics.mag})); });
  });
  auto s_press = nh.subscribe<sensor_msgs::FluidPressure>(topics.pressure, q,
                                                          [&](const sensor_msgs::FluidPressureConstPtr& m) {
    guarded([&] { predictor.AddPressure(FromRosPressure(*m, {"live", topics.pressure})); });
  });
  ros::WallTimer diag = nh.createWallTimer(ros::WallDuration(1.0), [&](const ros::WallTimerEvent&) {
    diagnostic_msgs::DiagnosticArray a;
    a.header.stamp = ros::Time::now();
    diagnostic_msgs::DiagnosticStatus s;
    s.name = "reachcast: predictor";
    s.hardware_id = o.model;
    const TimeNs now = wall();
    std::vector<std::string> stale;
    auto check = [&](const char* name, TimeNs last, bool wanted) {
      if (wanted && (last == 0 || now - last > SecondsToNs(o.stale_s))) stale.push_back(name);
    };
    check("face", last_face, model->config().face);
    check("depth", last_depth, model->config().depth);
    check("imu", last_imu, true);
    s.level = stale.empty() ? diagnostic_msgs::DiagnosticStatus::OK : diagnostic_msgs::DiagnosticStatus::WARN;
    s.message = stale.empty() ? "streams live" : "stale or absent: ";
    for (size_t i = 0; i < stale.size(); ++i) s.message += (i ? ", " : "") + stale[i];
    auto kv = [&](const std::string& k, const std::string& v) {
      diagnostic_msgs::KeyValue x;
      x.key = k;
      x.value = v;
      s.values.push_back(x);
    };
    const auto& c = predictor.counters();
    kv("decisions", std::to_string(published));
    kv("messages", std::to_string(c.messages));
    kv("late_dropped", std::to_string(c.late_dropped));
    kv("clock_jumps", std::to_string(c.clock_jumps));
    kv("onsets_detected", std::to_string(c.onsets_detected));
    kv("bad_messages", std::to_string(bad_messages));
    if (!last_error.empty()) kv("last_error", last_error);
    a.status.push_back(s);
    pub_diag.publish(a);
  });
  ROS_INFO("reachcast node: model %s, window %.2f s, listening on %s, %s, %s", o.model.c_str(),
           o.predictor.features.window_s, topics.imu.c_str(), o.facemesh ? topics.colour.c_str() : topics.face.c_str(),
           topics.depth.c_str());
  ros::spin();
}

}  // namespace reachcast::rosnode
