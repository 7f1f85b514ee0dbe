#include "reachcast/core/allocator.h"
#include "reachcast/ros/node.h"

#include <diagnostic_msgs/DiagnosticArray.h>
#include <ros/master.h>
#include <ros/network.h>
#include <ros/ros.h>
#include <ros/xmlrpc_manager.h>
#include <xmlrpcpp/XmlRpcClient.h>
#include <std_msgs/Float32MultiArray.h>
#include <std_msgs/String.h>
#include <torch/torch.h>
#include <visualization_msgs/MarkerArray.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "reachcast/io/msg_conversion.h"
#include "reachcast/core/error.h"
#include "reachcast/facemesh/face_mesh.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "reachcast/model/threads.h"
#include "reachcast/realtime/latency_watch.h"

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
  j["off_window"] = d.off_window;
  j["gaps"] = d.gaps;
  j["latency_ms"] = {
      {"arrival", d.arrival_ms}, {"convert", d.convert_ms}, {"infer", d.infer_ms}, {"total", d.total_ms},
      {"cpu", d.cpu_ms}};
  j["preemptions"] = d.preemptions;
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
  // The window: the artefact's unless ~window is given (on purpose: decisions off the
  // trained window are then marked so, model::DeployedWindow).
  if (pn.hasParam("window")) {
    if (!pn.getParam("window", o.window_s)) {
      std::string text;
      pn.getParam("window", text);
      throw bad("window", text, "expected seconds");
    }
    o.window_on_purpose = true;
  }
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
  std::string scheduling = SchedulingName(o.scheduling.policy);
  pn.param("scheduling", scheduling, scheduling);
  if (const auto policy = SchedulingFromName(scheduling)) {
    o.scheduling.policy = *policy;
  } else {
    throw bad("scheduling", scheduling, std::string("expected ") + SchedulingNames());
  }
  pn.param("priority", o.scheduling.priority, o.scheduling.priority);
  pn.param("lock_memory", o.lock_memory, o.lock_memory);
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
  if (o.threads < 0 || o.threads > 64) throw bad("threads", std::to_string(o.threads), "must be 0 (auto) .. 64");
  if (!(o.stale_s > 0)) throw bad("stale", std::to_string(o.stale_s), "must be positive seconds");
  std::string err;
  if (!o.scheduling.IsValid(&err)) throw bad("priority", std::to_string(o.scheduling.priority), err);
  realtime::PredictorOptions check = o.predictor;
  if (o.window_on_purpose) check.features.window_s = o.window_s;  // else the artefact's, checked at load
  if (!check.IsValid(&err)) throw bad("window/refine/stall", "", err);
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

// One call to this node's own Slave API (the XML-RPC interface every ROS node serves, which
// the master calls): its payload, or false.
bool CallSelf(const char* method, XmlRpc::XmlRpcValue& args, XmlRpc::XmlRpcValue* payload) {
  std::string host;
  uint32_t port = 0;
  if (!ros::network::splitURI(ros::XMLRPCManager::instance()->getServerURI(), host, port)) return false;
  XmlRpc::XmlRpcClient client(host.c_str(), static_cast<int>(port), "/");
  XmlRpc::XmlRpcValue result;
  const bool ok = client.execute(method, args, result) && !client.isFault() &&
                  result.getType() == XmlRpc::XmlRpcValue::TypeArray && result.size() == 3 &&
                  result[0].getType() == XmlRpc::XmlRpcValue::TypeInt && static_cast<int>(result[0]) == 1;
  client.close();
  if (ok) *payload = result[2];
  return ok;
}

bool IsString(const XmlRpc::XmlRpcValue& v) { return v.getType() == XmlRpc::XmlRpcValue::TypeString; }

// Which master answers: its process id (a restarted master is a new process; roslaunch's
// /run_id is set a moment after the master starts, and a bare rosmaster has none); empty
// while none answers.
std::string MasterIdentity() {
  XmlRpc::XmlRpcValue args, result, payload;
  args[0] = ros::this_node::getName();
  if (!ros::master::execute("getPid", args, result, payload, false) ||
      payload.getType() != XmlRpc::XmlRpcValue::TypeInt) {
    return "";
  }
  return "pid " + std::to_string(static_cast<int>(payload));
}

}  // namespace

int RegisterWithMaster() {
  // roscpp registers topics once, when they are advertised or subscribed, and never again:
  // a restarted master knows nothing of this node. Every publication and subscription is
  // registered again through the master's API, as roscpp itself does at advertise() and
  // subscribe(), and each subscription is told of the publishers the new master knows,
  // together with those it is still connected to (a driver that kept publishing while the
  // master was away), so that no live connection is dropped.
  const std::string me = ros::this_node::getName();
  const std::string uri = ros::XMLRPCManager::instance()->getServerURI();
  XmlRpc::XmlRpcValue self;
  self[0] = me;
  XmlRpc::XmlRpcValue pubs, subs, bus;
  if (!CallSelf("getPublications", self, &pubs) || !CallSelf("getSubscriptions", self, &subs) ||
      !CallSelf("getBusInfo", self, &bus)) {
    return -1;
  }
  int registered = 0;
  auto each = [](XmlRpc::XmlRpcValue& list, auto&& f) {
    if (list.getType() != XmlRpc::XmlRpcValue::TypeArray) return;
    for (int i = 0; i < list.size(); ++i) {
      XmlRpc::XmlRpcValue& e = list[i];
      if (e.getType() == XmlRpc::XmlRpcValue::TypeArray && e.size() >= 2 && IsString(e[0]) && IsString(e[1])) {
        f(static_cast<std::string>(e[0]), static_cast<std::string>(e[1]));
      }
    }
  };
  // The master API's register calls: (caller_id, topic, type, caller_api).
  auto reg = [&](const char* method, const std::string& topic, const std::string& type, XmlRpc::XmlRpcValue* payload) {
    XmlRpc::XmlRpcValue args, result;
    args[0] = me;
    args[1] = topic;
    args[2] = type;
    args[3] = uri;
    const bool ok = ros::master::execute(method, args, result, *payload, false);
    registered += ok;
    return ok;
  };
  each(pubs, [&](const std::string& topic, const std::string& type) {
    XmlRpc::XmlRpcValue subscribers;
    reg("registerPublisher", topic, type, &subscribers);
  });
  each(subs, [&](const std::string& topic, const std::string& type) {
    XmlRpc::XmlRpcValue payload;
    if (!reg("registerSubscriber", topic, type, &payload)) return;
    std::vector<std::string> publishers;
    if (payload.getType() == XmlRpc::XmlRpcValue::TypeArray) {
      for (int i = 0; i < payload.size(); ++i) {
        if (IsString(payload[i])) publishers.push_back(payload[i]);
      }
    }
    // getBusInfo rows: [id, publisher's URI, direction, transport, topic, connected, ...].
    if (bus.getType() == XmlRpc::XmlRpcValue::TypeArray) {
      for (int i = 0; i < bus.size(); ++i) {
        XmlRpc::XmlRpcValue& c = bus[i];
        if (c.getType() == XmlRpc::XmlRpcValue::TypeArray && c.size() >= 5 && IsString(c[1]) && IsString(c[2]) &&
            IsString(c[4]) && static_cast<std::string>(c[2]) == "i" && static_cast<std::string>(c[4]) == topic) {
          const std::string p = c[1];
          if (std::find(publishers.begin(), publishers.end(), p) == publishers.end()) publishers.push_back(p);
        }
      }
    }
    XmlRpc::XmlRpcValue update, ignored;
    update[0] = std::string("/master");
    update[1] = topic;
    update[2].setSize(static_cast<int>(publishers.size()));
    for (size_t i = 0; i < publishers.size(); ++i) update[2][static_cast<int>(i)] = publishers[i];
    CallSelf("publisherUpdate", update, &ignored);
  });
  return registered;
}

namespace {

// The live node: the predictor between the sensor subscriptions and the decision topics, with
// the diagnostics and the master watch. Each callback is one named method.
class LiveNode {
 public:
  explicit LiveNode(const NodeOptions& o)
      : o_(o),
        topics_(o.topic_map.empty() ? TopicMap{} : TopicMap::FromJsonFile(o.topic_map)),
        model_(std::make_shared<const model::DeployedModel>(o.model)),
        predictor_(model_, AtWindow(o, *model_)),
        pn_("~") {
    pub_json_ = pn_.advertise<std_msgs::String>("decision", 50);
    pub_probs_ = pn_.advertise<std_msgs::Float32MultiArray>("probabilities", 50);
    pub_shelf_ = pn_.advertise<visualization_msgs::MarkerArray>("shelf", 5, true);
    pub_diag_ = nh_.advertise<diagnostic_msgs::DiagnosticArray>("/diagnostics", 5);
    Subscribe();
    diag_ = nh_.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { PublishDiagnostics(); });
    // The master is watched: when it comes back after a restart (a new process), the node
    // registers again and goes on; while it is away, connections already made keep working.
    master_id_ = MasterIdentity();
    watch_ = nh_.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { WatchMaster(); });
  }

  const TopicMap& topics() const { return topics_; }
  double window_s() const { return o_.window_on_purpose ? o_.window_s : model_->info().window_s; }
  const model::DeployInfo& deployed() const { return model_->info(); }

 private:
  // The predictor's options at the window the node decides at (model::DeployedWindow).
  static realtime::PredictorOptions AtWindow(const NodeOptions& o, const model::DeployedModel& m) {
    realtime::PredictorOptions p = o.predictor;
    bool off = false;
    p.features.window_s = model::DeployedWindow(m.info(), m.path(), o.window_on_purpose ? o.window_s : 0,
                                                 o.window_on_purpose, &off);
    return p;
  }

  static TimeNs Wall() { return static_cast<TimeNs>(ros::WallTime::now().toNSec()); }

  void Subscribe() {
    const std::size_t q = 1000;  // replayed bags arrive in bursts: keep them all
    s_depth_ = nh_.subscribe<sensor_msgs::Image>(topics_.depth, q, [this](const sensor_msgs::ImageConstPtr& m) {
      if (!model_->config().depth) return;
      Guarded([&] {
        predictor_.AddDepth(FromRosImage(*m, {"live", topics_.depth}));
        last_depth_ = Wall();
      });
    });
    if (o_.facemesh) {
      SubscribeColour();
    } else {
      s_face_ = nh_.subscribe<sensor_msgs::PointCloud2>(topics_.face, q, [this](const sensor_msgs::PointCloud2ConstPtr& m) {
        if (!model_->config().face) return;
        Guarded([&] {
          predictor_.AddFace(FromRosFaceCloud(*m, {"live", topics_.face}));
          last_face_ = Wall();
        });
      });
    }
    s_imu_ = nh_.subscribe<sensor_msgs::Imu>(topics_.imu, q, [this](const sensor_msgs::ImuConstPtr& m) {
      Guarded([&] {
        predictor_.AddImu(FromRosImu(*m, {"live", topics_.imu}));
        last_imu_ = Wall();
      });
    });
    s_mag_ = nh_.subscribe<sensor_msgs::MagneticField>(topics_.mag, q, [this](const sensor_msgs::MagneticFieldConstPtr& m) {
      Guarded([&] { predictor_.AddMag(FromRosMag(*m, {"live", topics_.mag})); });
    });
    s_press_ = nh_.subscribe<sensor_msgs::FluidPressure>(topics_.pressure, q,
                                                         [this](const sensor_msgs::FluidPressureConstPtr& m) {
      Guarded([&] { predictor_.AddPressure(FromRosPressure(*m, {"live", topics_.pressure})); });
    });
  }

  // --facemesh: the colour camera's images through the face mesh, republished as the face
  // cloud and fed to the predictor.
  void SubscribeColour() {
    facemesh::FaceMeshOptions fo = facemesh::DefaultFaceMeshOptions();
    if (!o_.facemesh_models.empty()) {
      fo.detector = o_.facemesh_models + "/face_detection_short_range.tflite";
      fo.landmarks = o_.facemesh_models + "/face_landmark.tflite";
    }
    mesher_ = std::make_unique<facemesh::FaceMesher>(fo);
    pub_face_ = nh_.advertise<sensor_msgs::PointCloud2>(topics_.face, 50);
    s_colour_ = nh_.subscribe<sensor_msgs::Image>(topics_.colour, 30, [this](const sensor_msgs::ImageConstPtr& m) {
      Guarded([&] {
        const ColourImage c = FromRosColourImage(*m, {"live", topics_.colour});
        const cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.rgb.data()));
        FaceMesh f;
        f.stamp = c.stamp;
        f.xyz = mesher_->Process(rgb).xyz;
        sensor_msgs::PointCloud2 cloud = ToRosFaceCloud(f);
        cloud.header.frame_id = m->header.frame_id;
        pub_face_.publish(cloud);
        if (model_->config().face) predictor_.AddFace(f);
        last_face_ = Wall();
      });
    });
  }

  // A message's work, then the decisions it completed. A malformed message is reported and
  // skipped; the node keeps running.
  template <typename F>
  void Guarded(F&& f) {
    try {
      f();
      Publish();
    } catch (const InputError& e) {
      ++bad_messages_;
      last_error_ = e.what();
      const TimeNs now = Wall();
      if (now - last_warned_ > SecondsToNs(5.0)) {  // at most one line per 5 s
        spdlog::warn("{}", e.what());
        last_warned_ = now;
      }
    }
  }

  void Publish() {
    const auto& classes = model_->classes();
    for (const realtime::Decision& d : predictor_.Poll()) {
      std_msgs::String s;
      s.data = DecisionJson(d, classes);
      pub_json_.publish(s);
      std_msgs::Float32MultiArray p;
      std_msgs::MultiArrayDimension dim;
      std::string names;
      for (size_t k = 0; k < classes.size(); ++k) names += (k ? "," : "") + classes[k];
      dim.label = names;
      dim.size = static_cast<uint32_t>(d.probabilities.size());
      dim.stride = dim.size;
      p.layout.dim.push_back(dim);
      p.data = d.probabilities;
      pub_probs_.publish(p);
      pub_shelf_.publish(Shelf(d, classes, o_.frame_id));
      ++published_;
      watch_latency_.Add(d);
      spdlog::info("decision {} ({:.2f}) at {:.2f} s after onset, {:.2f} ms", d.region, d.confidence, d.observed_s,
                   d.total_ms);
    }
  }

  void PublishDiagnostics() {
    diagnostic_msgs::DiagnosticArray a;
    a.header.stamp = ros::Time::now();
    diagnostic_msgs::DiagnosticStatus s;
    s.name = "reachcast: predictor";
    s.hardware_id = o_.model;
    const TimeNs now = Wall();
    std::vector<std::string> stale;
    auto check = [&](const char* name, TimeNs last, bool wanted) {
      if (wanted && (last == 0 || now - last > SecondsToNs(o_.stale_s))) stale.push_back(name);
    };
    check("face", last_face_, model_->config().face);
    check("depth", last_depth_, model_->config().depth);
    check("imu", last_imu_, true);
    const realtime::LatencyWatch::Period lat = watch_latency_.Take();
    const bool stretched = lat.stretched > 0;
    s.level = stale.empty() && !stretched ? diagnostic_msgs::DiagnosticStatus::OK : diagnostic_msgs::DiagnosticStatus::WARN;
    s.message = stale.empty() ? "streams live" : "stale or absent: ";
    for (size_t i = 0; i < stale.size(); ++i) s.message += (i ? ", " : "") + stale[i];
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
    kv("master_restarts", std::to_string(master_restarts_));
    kv("threads", std::to_string(o_.threads));
    kv("scheduling", scheduling_);
    kv("decisions_stretched", std::to_string(watch_latency_.stretched()));
    if (lat.decisions > 0) {
      kv("slowest_decision_ms", std::to_string(lat.max_total_ms));
      kv("slowest_decision_cpu_ms", std::to_string(lat.max_cpu_ms));
      kv("preemptions", std::to_string(lat.preemptions));
    }
    if (!last_error_.empty()) kv("last_error", last_error_);
    a.status.push_back(s);
    pub_diag_.publish(a);
  }

  void WatchMaster() {
    const std::string id = MasterIdentity();  // getPid, the call ros::master::check() makes
    if (id.empty()) {
      if (master_up_) spdlog::warn("the ROS master at {} is gone; waiting for it", ros::master::getURI());
      master_up_ = false;
      return;
    }
    const bool was_up = master_up_;
    master_up_ = true;
    if (master_id_.empty()) master_id_ = id;  // not known at start
    if (id == master_id_) {
      if (!was_up) spdlog::info("the ROS master is reachable again");
      return;
    }
    master_id_ = id;
    ++master_restarts_;
    const int n = RegisterWithMaster();
    if (n < 0) {
      spdlog::error("the ROS master restarted ({}) and this node could not read its own registrations", id);
    } else {
      std::string run_id;
      ros::param::get("/run_id", run_id);
      spdlog::info("the ROS master restarted ({}{}): {} topics registered again", id,
                   run_id.empty() ? "" : ", run_id " + run_id, n);
    }
  }

 public:
  std::string scheduling_;  // what the deciding threads got (RunNode sets it)

 private:
  realtime::LatencyWatch watch_latency_;
  const NodeOptions& o_;
  const TopicMap topics_;
  std::shared_ptr<const model::DeployedModel> model_;
  realtime::StreamingPredictor predictor_;
  ros::NodeHandle nh_, pn_;
  ros::Publisher pub_json_, pub_probs_, pub_shelf_, pub_diag_, pub_face_;
  ros::Subscriber s_depth_, s_face_, s_colour_, s_imu_, s_mag_, s_press_;
  ros::WallTimer diag_, watch_;
  std::unique_ptr<facemesh::FaceMesher> mesher_;
  long published_ = 0, bad_messages_ = 0, master_restarts_ = 0;
  std::string last_error_;
  TimeNs last_warned_ = 0;
  TimeNs last_face_ = 0, last_depth_ = 0, last_imu_ = 0;  // wall clock of the last message per stream
  std::string master_id_;
  bool master_up_ = true;
};

}  // namespace

void RunNode(const NodeOptions& o) {
  // The node's own messages go through spdlog, as every other command's do, not rosconsole:
  // in Debian's build, a logger that code outside roscpp creates in rosconsole's log4cxx
  // backend never prints (and listing the loggers crashes inside log4cxx), so the node's
  // rosconsole messages were lost.
  spdlog::flush_on(spdlog::level::info);
  NodeOptions run = o;
  std::string scheduling;
  run.threads = model::StartDecisionThreads(o.threads, o.scheduling, &scheduling);
  spdlog::info("{} thread{}, {}", run.threads, run.threads == 1 ? "" : "s", scheduling);
  LiveNode node(run);
  node.scheduling_ = scheduling;
  if (o.lock_memory) spdlog::info("{}", LockMemory());  // after the model is loaded: its pages are mapped now
  spdlog::info("reachcast node: model {} ({}, trained on {:.2f} s), window {:.2f} s{}, listening on {}, {}, {}",
               o.model, model::DeployKindName(node.deployed().kind), node.deployed().window_s, node.window_s(),
               o.window_on_purpose && !node.deployed().TrainedOn(node.window_s()) ? " (off the trained window)" : "", node.topics().imu, o.facemesh ? node.topics().colour : node.topics().face,
               node.topics().depth);
  ros::spin();
}

}  // namespace reachcast::rosnode
