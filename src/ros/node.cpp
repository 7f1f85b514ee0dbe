// The ROS 1 live node (node.h) on roscpp: subscriptions, decisions published, diagnostics, and
// registering again when the master restarts.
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
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "reachcast/model/threads.h"
#include "live_core.h"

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
  j["latency_ms"] = {{"arrival", d.arrival_ms},
                     {"convert", d.convert_ms},
                     {"infer", d.infer_ms},
                     {"total", d.total_ms},
                     {"cpu", d.cpu_ms}};
  j["preemptions"] = d.preemptions;
  return j.dump();
}

NodeOptions ReadNodeParameters(const NodeParameters& p) {
  NodeOptions o;
  auto bad = [&](const std::string& name, const std::string& value, const std::string& why) {
    return InputError("ROS parameters", p.Where(name), value, why);
  };
  static const std::vector<std::string> known = {
      "model",       "window",    "refine",   "stall",    "stale",           "threads", "scheduling", "priority",
      "lock_memory", "topic_map", "frame_id", "facemesh", "facemesh_models", "onset",   "sensor_qos", "use_sim_time"};
  for (const std::string& name : p.Given()) {
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      std::string list;
      for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
      throw bad(name, "", "not a parameter of this node (" + list + ")");
    }
  }
  if (!p.Get("model", &o.model) || o.model.empty()) {
    throw bad("model", "", "required: the TorchScript artefact (RUN/reachnet.ts.pt) or its run folder");
  }
  if (std::filesystem::is_directory(o.model)) o.model += "/reachnet.ts.pt";
  if (!std::filesystem::exists(o.model)) throw bad("model", o.model, "no such file");
  // The window: the artefact's unless window is given (on purpose: decisions off the
  // trained window are then marked so, model::DeployedWindow).
  o.window_on_purpose = p.Get("window", &o.window_s);
  std::vector<double> refine;
  p.Get("refine", &refine);
  o.predictor.refine_s = refine;
  p.Get("stall", &o.predictor.stall_s);
  p.Get("stale", &o.stale_s);
  p.Get("threads", &o.threads);
  std::string scheduling = SchedulingName(o.scheduling.policy);
  p.Get("scheduling", &scheduling);
  if (const auto policy = SchedulingFromName(scheduling)) {
    o.scheduling.policy = *policy;
  } else {
    throw bad("scheduling", scheduling, "expected " + NameChoices(kSchedulingNames));
  }
  p.Get("priority", &o.scheduling.priority);
  p.Get("lock_memory", &o.lock_memory);
  p.Get("topic_map", &o.topic_map);
  p.Get("frame_id", &o.frame_id);
  p.Get("facemesh", &o.facemesh);
  p.Get("facemesh_models", &o.facemesh_models);
  if (!o.facemesh_models.empty() && !std::filesystem::is_directory(o.facemesh_models)) {
    throw bad("facemesh_models", o.facemesh_models, "no such folder");
  }
  std::string onset = "detected";
  p.Get("onset", &onset);
  if (onset != "detected") throw bad("onset", onset, "a live node detects onsets itself: only 'detected'");
  std::string qos = "sensor_data";
  p.Get("sensor_qos", &qos);
  if (qos != "sensor_data" && qos != "reliable") throw bad("sensor_qos", qos, "expected sensor_data or reliable");
  o.sensor_reliable = qos == "reliable";
  bool sim_time = false;
  p.Get("use_sim_time", &sim_time);
  if (sim_time) throw bad("use_sim_time", "true", "the node decides on the messages' own stamps: no clock is needed");
  if (o.threads < 0 || o.threads > 64) throw bad("threads", std::to_string(o.threads), "must be 0 (auto) .. 64");
  if (!(o.stale_s > 0)) throw bad("stale", std::to_string(o.stale_s), "must be positive seconds");
  SettingProblem err;
  if (!o.scheduling.IsValid(&err)) throw bad(err.field, err.value, err.problem);
  realtime::PredictorOptions check = o.predictor;
  if (o.window_on_purpose) check.features.window_s = o.window_s;  // else the artefact's, checked at load
  if (!check.IsValid(&err)) throw bad(err.field, err.value, err.problem);
  return o;
}

namespace {

// ROS 1's parameter server: the node's private parameters.
class Ros1Parameters : public NodeParameters {
 public:
  std::string Where(const std::string& name) const override { return ros::this_node::getName() + "/" + name; }
  bool Has(const std::string& name) const override { return pn_.hasParam(name); }
  bool Get(const std::string& name, std::string* v) const override { return Typed(name, v, "a string"); }
  bool Get(const std::string& name, double* v) const override {
    int i = 0;
    if (pn_.hasParam(name) && !pn_.getParam(name, *v) && pn_.getParam(name, i)) {  // _window:=1 is an int
      *v = i;
      return true;
    }
    return Typed(name, v, "seconds");
  }
  bool Get(const std::string& name, int* v) const override { return Typed(name, v, "an integer"); }
  bool Get(const std::string& name, bool* v) const override { return Typed(name, v, "true or false"); }
  bool Get(const std::string& name, std::vector<double>* v) const override {
    return Typed(name, v, "a list of seconds, e.g. [0.8, 1.1]");
  }

 private:
  template <typename T>
  bool Typed(const std::string& name, T* v, const char* expected) const {
    if (!pn_.hasParam(name)) return false;
    if (pn_.getParam(name, *v)) return true;
    XmlRpc::XmlRpcValue raw;
    pn_.getParam(name, raw);
    throw InputError("ROS parameters", Where(name), raw.toXml(), std::string("expected ") + expected);
  }
  ros::NodeHandle pn_{"~"};
};

}  // namespace

NodeOptions ReadNodeParameters() {
  NodeOptions o = ReadNodeParameters(Ros1Parameters());
  o.node_name = ros::this_node::getName();
  return o;
}

namespace {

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

// The ROS 1 node: LiveCore between roscpp's subscriptions and publications, with the master
// watch.
class LiveNode {
 public:
  explicit LiveNode(const NodeOptions& o)
      : core_(
            o, [] { return ros::Time::now(); }, [this](const DecisionMessages& m) { Publish(m); }),
        pn_("~") {
    pub_json_ = pn_.advertise<std_msgs::String>("decision", 50);
    pub_probs_ = pn_.advertise<std_msgs::Float32MultiArray>("probabilities", 50);
    pub_shelf_ = pn_.advertise<visualization_msgs::MarkerArray>("shelf", 5, true);
    pub_diag_ = nh_.advertise<diagnostic_msgs::DiagnosticArray>("/diagnostics", 5);
    Subscribe();
    diag_ = nh_.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) {
      pub_diag_.publish(core_.Diagnostics({{"master_restarts", std::to_string(master_restarts_)}}));
    });
    // The master is watched: when it comes back after a restart (a new process), the node
    // registers again and goes on; while it is away, connections already made keep working.
    master_id_ = MasterIdentity();
    watch_ = nh_.createWallTimer(ros::WallDuration(1.0), [this](const ros::WallTimerEvent&) { WatchMaster(); });
  }

  LiveCore& core() { return core_; }

 private:
  void Subscribe() {
    const std::size_t q = 1000;  // replayed bags arrive in bursts: keep them all
    const TopicMap& t = core_.topics();
    s_depth_ = nh_.subscribe<sensor_msgs::Image>(
        t.depth, q, [this](const sensor_msgs::ImageConstPtr& m) { core_.Depth([&] { return *m; }); });
    if (core_.options().facemesh) {
      pub_face_ = nh_.advertise<sensor_msgs::PointCloud2>(t.face, 50);
      if (LiveCore::IsCompressedTopic(t.colour)) {
        s_colour_ = nh_.subscribe<sensor_msgs::CompressedImage>(
            t.colour, 30, [this](const sensor_msgs::CompressedImageConstPtr& m) {
              if (const auto cloud = core_.CompressedColour([&] { return *m; })) pub_face_.publish(*cloud);
            });
      } else {
        s_colour_ = nh_.subscribe<sensor_msgs::Image>(t.colour, 30, [this](const sensor_msgs::ImageConstPtr& m) {
          if (const auto cloud = core_.Colour([&] { return *m; })) pub_face_.publish(*cloud);
        });
      }
    } else {
      s_face_ = nh_.subscribe<sensor_msgs::PointCloud2>(
          t.face, q, [this](const sensor_msgs::PointCloud2ConstPtr& m) { core_.Face([&] { return *m; }); });
    }
    s_imu_ = nh_.subscribe<sensor_msgs::Imu>(
        t.imu, q, [this](const sensor_msgs::ImuConstPtr& m) { core_.Imu([&] { return *m; }); });
    s_mag_ = nh_.subscribe<sensor_msgs::MagneticField>(
        t.mag, q, [this](const sensor_msgs::MagneticFieldConstPtr& m) { core_.Mag([&] { return *m; }); });
    s_press_ = nh_.subscribe<sensor_msgs::FluidPressure>(
        t.pressure, q, [this](const sensor_msgs::FluidPressureConstPtr& m) { core_.Pressure([&] { return *m; }); });
  }

  void Publish(const DecisionMessages& m) {
    pub_json_.publish(m.json);
    pub_probs_.publish(m.probabilities);
    pub_shelf_.publish(m.shelf);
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

  LiveCore core_;
  ros::NodeHandle nh_, pn_;
  ros::Publisher pub_json_, pub_probs_, pub_shelf_, pub_diag_, pub_face_;
  ros::Subscriber s_depth_, s_face_, s_colour_, s_imu_, s_mag_, s_press_;
  ros::WallTimer diag_, watch_;
  long master_restarts_ = 0;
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
  node.core().scheduling = scheduling;
  if (o.lock_memory) spdlog::info("{}", LockMemory());  // after the model is loaded: its pages are mapped now
  spdlog::info("{}", node.core().StartLine("ROS 1"));
  ros::spin();
}

}  // namespace reachcast::rosnode
