// reachcast on ROS 2 (ros2.h): the live node, `play` and `record` over DDS, with ROS 2's QoS
// profiles and topic names.
#include "reachcast/ros/ros2.h"

#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cmath>
#include <map>
#include <mutex>
#include <sstream>
#include <set>
#include <thread>

#include <spdlog/sinks/base_sink.h>
#include <spdlog/spdlog.h>

#include "cdr.h"
#include "live_core.h"
#include "reachcast/core/allocator.h"
#include "reachcast/core/error.h"
#include "reachcast/io/recording.h"
#include "reachcast/model/threads.h"

namespace reachcast::rosnode {

namespace {

using Clock = std::chrono::steady_clock;

// SIGINT and SIGTERM end the node, play and record through a flag the loops look at (at
// least every 100 ms): what was recorded is closed, not lost.
std::atomic<bool> g_signalled{false};
void OnSignal(int) { g_signalled.store(true); }
void CatchSignals() {
  g_signalled.store(false);
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}
bool Stopping(const std::atomic<bool>* stop) { return g_signalled.load() || (stop && stop->load()); }

TimeNs WallNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

ros::Time WallStamp() {
  ros::Time t;
  t.fromNSec(static_cast<uint64_t>(WallNs()));
  return t;
}

// A whole finite number ("0.5", "2", "1e-3"), as a ROS 2 parameter's text gives one.
bool ParseNumber(const std::string& s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return !s.empty() && *end == '\0' && std::isfinite(*v);
}

// ROS 2's parameters as --ros-args gave them, read by type as ROS 2 reads them (YAML
// scalars): 0.5 is a double, 2 an integer (a double where one is asked for), true a bool,
// [0.8, 1.1] a list, anything else a string (quotes removed).
class Ros2Parameters : public NodeParameters {
 public:
  Ros2Parameters(const ros2::RosArgs& a, std::string node) : node_(std::move(node)) {
    for (const auto& [k, v] : a.params) values_[k] = v;
  }
  std::string Where(const std::string& name) const override { return node_ + " parameter " + name; }
  bool Has(const std::string& name) const override { return values_.count(name) > 0; }
  bool Get(const std::string& name, std::string* v) const override {
    const std::string* t = Text(name);
    if (!t) return false;
    std::string s = *t;
    if (s.size() >= 2 && (s.front() == '"' || s.front() == '\'') && s.back() == s.front())
      s = s.substr(1, s.size() - 2);
    *v = s;
    return true;
  }
  bool Get(const std::string& name, double* v) const override {
    const std::string* t = Text(name);
    if (!t) return false;
    if (!Number(*t, v)) throw Wrong(name, *t, "seconds (a number)");
    return true;
  }
  bool Get(const std::string& name, int* v) const override {
    const std::string* t = Text(name);
    if (!t) return false;
    char* end = nullptr;
    const long x = std::strtol(t->c_str(), &end, 10);
    if (t->empty() || *end != '\0' || x < -1000000 || x > 1000000) throw Wrong(name, *t, "an integer");
    *v = static_cast<int>(x);
    return true;
  }
  bool Get(const std::string& name, bool* v) const override {
    const std::string* t = Text(name);
    if (!t) return false;
    if (*t == "true" || *t == "True") {
      *v = true;
    } else if (*t == "false" || *t == "False") {
      *v = false;
    } else {
      throw Wrong(name, *t, "true or false");
    }
    return true;
  }
  bool Get(const std::string& name, std::vector<double>* v) const override {
    const std::string* t = Text(name);
    if (!t) return false;
    if (t->size() < 2 || t->front() != '[' || t->back() != ']')
      throw Wrong(name, *t, "a list of seconds, e.g. [0.8, 1.1]");
    v->clear();
    const std::string body = t->substr(1, t->size() - 2);
    size_t start = 0;
    while (start < body.size()) {
      size_t comma = body.find(',', start);
      if (comma == std::string::npos) comma = body.size();
      std::string item = body.substr(start, comma - start);
      item.erase(0, item.find_first_not_of(' '));
      item.erase(item.find_last_not_of(' ') + 1);
      double x = 0;
      if (!Number(item, &x)) throw Wrong(name, *t, "a list of seconds, e.g. [0.8, 1.1]");
      v->push_back(x);
      start = comma + 1;
    }
    return true;
  }
  std::vector<std::string> Given() const override {
    std::vector<std::string> out;
    for (const auto& [k, v] : values_) out.push_back(k);
    return out;
  }

 private:
  const std::string* Text(const std::string& name) const {
    auto it = values_.find(name);
    return it == values_.end() ? nullptr : &it->second;
  }
  static bool Number(const std::string& s, double* v) { return ParseNumber(s, v); }
  InputError Wrong(const std::string& name, const std::string& value, const std::string& expected) const {
    return InputError("ROS parameters", Where(name), value, "expected " + expected);
  }
  std::string node_;
  std::map<std::string, std::string> values_;
};

std::string NodePath(const ros2::DomainOptions& d) {
  return (d.node_namespace == "/" ? "" : d.node_namespace) + "/" + d.node_name;
}

// Decodes a CDR payload on a topic into the ROS 1 struct M; InputError names the topic,
// the field and the bytes when the payload does not hold an M.
template <typename M>
std::function<M()> Reading(const std::vector<uint8_t>& b, const std::string& topic, TimeNs t) {
  return [&b, &topic, t] {
    return cdr::Decode<M>(b.data(), b.size(), "ROS 2 topic", topic + " @ " + FormatSecondsExact(t));
  };
}

template <typename M>
std::string TypeOf() {
  return cdr::Type<M>::kRos2;
}

// A parameter's text as ROS 2 types it (YAML scalars, as Ros2Parameters reads them): true and
// false are bools, 2 an integer, 0.5 a double, [0.8, 1.1] a list of doubles, the rest strings.
cdr::ParameterValue ParameterValueOf(const std::string& text) {
  cdr::ParameterValue v;
  double x = 0;
  if (text == "true" || text == "True" || text == "false" || text == "False") {
    v.type = 1;
    v.bool_value = text[0] == 't' || text[0] == 'T';
  } else if (!text.empty() && text.find_first_not_of("+-0123456789") == std::string::npos && ParseNumber(text, &x)) {
    v.type = 2;
    v.integer_value = std::strtoll(text.c_str(), nullptr, 10);
  } else if (ParseNumber(text, &x)) {
    v.type = 3;
    v.double_value = x;
  } else if (text.size() >= 2 && text.front() == '[' && text.back() == ']') {
    v.type = 8;
    std::string body = text.substr(1, text.size() - 2);
    for (char& c : body) c = c == ',' ? ' ' : c;
    std::istringstream items(body);
    for (std::string item; items >> item;) {
      if (!ParseNumber(item, &x)) {  // not numbers: a list of strings
        v.type = 9;
        v.double_array_value.clear();
        break;
      }
      v.double_array_value.push_back(x);
    }
    if (v.type == 9) {
      std::istringstream words(body);
      for (std::string item; words >> item;) v.string_array_value.push_back(item);
    }
  } else {
    v.type = 4;
    v.string_value = text;
    if (text.size() >= 2 && (text.front() == '"' || text.front() == '\'') && text.back() == text.front())
      v.string_value = text.substr(1, text.size() - 2);
  }
  return v;
}

cdr::Ros2Time Ros2TimeOf(TimeNs t) {
  return {static_cast<int32_t>(t / 1000000000), static_cast<uint32_t>(t % 1000000000)};
}

// The node's log on /rosout (rcl_interfaces/msg/Log, named by the node as rclcpp names its
// logger), beside the terminal: rqt_console and `ros2 topic echo /rosout` see it.
class RosoutSink : public spdlog::sinks::base_sink<std::mutex> {
 public:
  RosoutSink(std::shared_ptr<ros2::Participant::Writer> writer, std::string name)
      : writer_(std::move(writer)), name_(std::move(name)) {}

 protected:
  void sink_it_(const spdlog::details::log_msg& m) override {
    cdr::Log log;
    log.stamp = Ros2TimeOf(std::chrono::duration_cast<std::chrono::nanoseconds>(m.time.time_since_epoch()).count());
    switch (m.level) {
      case spdlog::level::trace:
      case spdlog::level::debug: log.level = cdr::Log::kDebug; break;
      case spdlog::level::warn: log.level = cdr::Log::kWarn; break;
      case spdlog::level::err: log.level = cdr::Log::kError; break;
      case spdlog::level::critical: log.level = cdr::Log::kFatal; break;
      default: log.level = cdr::Log::kInfo;
    }
    log.name = name_;
    log.msg.assign(m.payload.data(), m.payload.size());
    if (m.source.filename) log.file = m.source.filename;
    if (m.source.funcname) log.function = m.source.funcname;
    log.line = static_cast<uint32_t>(std::max(0, m.source.line));
    try {
      writer_->Write(cdr::Encode(log));
    } catch (const std::exception&) {
      // A line /rosout refused is still on the terminal; the log never stops the node.
    }
  }
  void flush_() override {}

 private:
  std::shared_ptr<ros2::Participant::Writer> writer_;
  std::string name_;
};

// One parameter as the node's parameter services serve it: the value it runs with, and
// whether `ros2 param set` may change it while it runs (the others are read at start).
struct NodeParameter {
  std::string name, description;
  cdr::ParameterValue value;
  bool live = false;
  std::string constraints;
};

cdr::ParameterValue BoolValue(bool b) {
  cdr::ParameterValue v;
  v.type = 1;
  v.bool_value = b;
  return v;
}
cdr::ParameterValue IntValue(int64_t i) {
  cdr::ParameterValue v;
  v.type = 2;
  v.integer_value = i;
  return v;
}
cdr::ParameterValue DoubleValue(double d) {
  cdr::ParameterValue v;
  v.type = 3;
  v.double_value = d;
  return v;
}
cdr::ParameterValue StringValue(const std::string& s) {
  cdr::ParameterValue v;
  v.type = 4;
  v.string_value = s;
  return v;
}
cdr::ParameterValue DoublesValue(const std::vector<double>& d) {
  cdr::ParameterValue v;
  v.type = 8;
  v.double_array_value = d;
  return v;
}

// Every parameter of the node (ReadNodeParameters' list) with the value it runs with.
std::vector<NodeParameter> ParameterTable(const NodeOptions& o, double window_s) {
  return {
      {"model", "the deployed artefact", StringValue(o.model)},
      {"window", "seconds after onset the first decision sees", DoubleValue(window_s)},
      {"refine", "further decisions of an anytime model, seconds", DoublesValue(o.predictor.refine_s)},
      {"stall", "seconds a stream may lag before a decision goes on without it", DoubleValue(o.predictor.stall_s)},
      {"stale", "seconds a silent stream may be before the diagnostics call it stale", DoubleValue(o.stale_s), true,
       "> 0 seconds"},
      {"threads", "LibTorch threads (0: auto)", IntValue(o.threads)},
      {"scheduling", "the deciding threads' scheduling", StringValue(SchedulingName(o.scheduling.policy))},
      {"priority", "their SCHED_FIFO priority", IntValue(o.scheduling.priority)},
      {"lock_memory", "pages locked as touched", BoolValue(o.lock_memory)},
      {"topic_map", "the topic map's file", StringValue(o.topic_map)},
      {"frame_id", "the shelf markers' frame", StringValue(o.frame_id)},
      {"facemesh", "face meshes computed from the colour topic", BoolValue(o.facemesh)},
      {"facemesh_models", "the face mesh models' folder", StringValue(o.facemesh_models)},
      {"onset", "where onsets come from", StringValue("detected")},
      {"sensor_qos", "the sensor subscriptions' QoS", StringValue(o.sensor_reliable ? "reliable" : "sensor_data")},
      {"use_sim_time", "the node decides on the messages' own stamps", BoolValue(false)},
  };
}

// The ROS 2 node: LiveCore between DDS subscriptions and DDS writers.
class Ros2Node {
 public:
  Ros2Node(const NodeOptions& o, const ros2::DomainOptions& d, const ros2::RosArgs& args)
      : core_(o, WallStamp, [this](const DecisionMessages& m) { Publish(m); }), dds_(d), args_(args) {
    const std::string me = NodePath(d);
    const ros2::Qos out = ros2::Qos::Default();
    json_ = dds_.Advertise(me + "/decision", TypeOf<std_msgs::String>(), out);
    probs_ = dds_.Advertise(me + "/probabilities", TypeOf<std_msgs::Float32MultiArray>(), out);
    shelf_ = dds_.Advertise(me + "/shelf", TypeOf<visualization_msgs::MarkerArray>(), ros2::Qos::Latched());
    diag_ = dds_.Advertise("/diagnostics", TypeOf<diagnostic_msgs::DiagnosticArray>(), out);
    // ROS 2's standard topics of every node (rcl's QoS): its log, and its parameters as they
    // were set at start.
    rosout_ = dds_.Advertise("/rosout", TypeOf<cdr::Log>(), ros2::Qos{true, true, false, 1000});
    parameter_events_ =
        dds_.Advertise("/parameter_events", TypeOf<cdr::ParameterEvent>(), ros2::Qos{true, false, false, 1000});
    Subscribe(o);
    ServeParameters(me);
  }

  // The sink that copies the log to /rosout; its logger name is the node's, without the
  // leading slash and with dots for the namespace's slashes (as rcl names a node's logger).
  std::shared_ptr<RosoutSink> RosoutLog() const {
    std::string name = core_.options().node_name;
    if (!name.empty() && name[0] == '/') name.erase(0, 1);
    std::replace(name.begin(), name.end(), '/', '.');
    return std::make_shared<RosoutSink>(rosout_, name);
  }

  // ROS 2's parameter services on the node's name (rcl_interfaces/srv/*), so that `ros2 param
  // list|get|describe|set` work: every parameter with the value the node runs with; `set`
  // changes `stale` live and refuses the others with the reason.
  void ServeParameters(const std::string& me) {
    params_ = ParameterTable(core_.options(), core_.window_s());
    ServeOne<cdr::ParameterNames>(me, "get_parameters", "GetParameters", [this](const cdr::ParameterNames& r) {
      cdr::ParameterValues out;
      for (const std::string& n : r.names) {
        const NodeParameter* p = Find(n);
        out.values.push_back(p ? p->value : cdr::ParameterValue{});  // not set: type 0
      }
      return out;
    });
    ServeOne<cdr::ParameterNames>(me, "get_parameter_types", "GetParameterTypes", [this](const cdr::ParameterNames& r) {
      cdr::ParameterTypes out;
      for (const std::string& n : r.names) out.types.push_back(Find(n) ? Find(n)->value.type : 0);
      return out;
    });
    ServeOne<cdr::ParameterNames>(me, "describe_parameters", "DescribeParameters",
                                  [this](const cdr::ParameterNames& r) {
                                    cdr::ParameterDescriptors out;
                                    for (const std::string& n : r.names) {
                                      cdr::ParameterDescriptor d;
                                      d.name = n;
                                      if (const NodeParameter* p = Find(n)) {
                                        d.type = p->value.type;
                                        d.description = p->description;
                                        d.additional_constraints = p->constraints;
                                        d.read_only = !p->live;
                                      }
                                      out.descriptors.push_back(d);
                                    }
                                    return out;
                                  });
    ServeOne<cdr::ListParametersRequest>(
        me, "list_parameters", "ListParameters", [this](const cdr::ListParametersRequest& r) {
          cdr::ListParametersResult out;
          for (const NodeParameter& p : params_) {
            const bool wanted =
                r.prefixes.empty() || std::any_of(r.prefixes.begin(), r.prefixes.end(), [&](const auto& x) {
                  return p.name == x || p.name.rfind(x + ".", 0) == 0;
                });
            if (wanted) out.names.push_back(p.name);
          }
          return out;
        });
    ServeOne<cdr::ParameterList>(me, "set_parameters", "SetParameters", [this](const cdr::ParameterList& r) {
      cdr::SetParametersResults out;
      std::vector<cdr::Parameter> changed;
      for (const cdr::Parameter& p : r.parameters) {
        out.results.push_back(Set(p, /*apply=*/true));
        if (out.results.back().successful) changed.push_back(p);
      }
      Changed(changed);
      return out;
    });
    ServeOne<cdr::ParameterList>(me, "set_parameters_atomically", "SetParametersAtomically",
                                 [this](const cdr::ParameterList& r) {
                                   cdr::SetParametersResult out{true, ""};
                                   for (const cdr::Parameter& p : r.parameters) {
                                     const cdr::SetParametersResult one = Set(p, /*apply=*/false);
                                     if (!one.successful) return one;  // none applied
                                   }
                                   for (const cdr::Parameter& p : r.parameters) Set(p, /*apply=*/true);
                                   Changed(r.parameters);
                                   return out;
                                 });
  }

  template <typename Request, typename F>
  void ServeOne(const std::string& me, const std::string& name, const std::string& type, F fn) {
    const std::string where = me + "/" + name;
    dds_.Serve(where, "rcl_interfaces/srv/" + type, [fn, where](const std::vector<uint8_t>& b) {
      return cdr::Encode(fn(cdr::Decode<Request>(b.data(), b.size(), "ROS 2 service", where)));
    });
  }

  NodeParameter* Find(const std::string& name) {
    for (NodeParameter& p : params_) {
      if (p.name == name) return &p;
    }
    return nullptr;
  }

  // One parameter set (or, without apply, only checked): why not, where it cannot be.
  cdr::SetParametersResult Set(const cdr::Parameter& p, bool apply) {
    NodeParameter* mine = Find(p.name);
    if (!mine) return {false, "no parameter " + p.name + " on this node"};
    if (!mine->live) {
      return {false, p.name + " is read when the node starts: restart it with -p " + p.name + ":=VALUE"};
    }
    // stale: a positive number of seconds (an integer is taken as seconds too).
    const double v = p.value.type == 3   ? p.value.double_value
                     : p.value.type == 2 ? static_cast<double>(p.value.integer_value)
                                         : std::nan("");
    if (!(v > 0)) return {false, p.name + " must be a positive number of seconds"};
    if (apply) {
      core_.set_stale_s(v);
      mine->value = DoubleValue(v);
      spdlog::info("parameter {} set to {} s", p.name, v);
    }
    return {true, ""};
  }

  // A parameter event of this node, stamped now.
  cdr::ParameterEvent Event() const {
    cdr::ParameterEvent e;
    e.stamp = Ros2TimeOf(WallNs());
    e.node = core_.options().node_name;
    return e;
  }

  void Changed(const std::vector<cdr::Parameter>& changed) {
    if (changed.empty()) return;
    cdr::ParameterEvent e = Event();
    for (const cdr::Parameter& p : changed) e.changed_parameters.push_back({p.name, Find(p.name)->value});
    parameter_events_->Write(cdr::Encode(e));
  }

  // The node's parameters, as given, in one event (new_parameters), once a reader of
  // /parameter_events has matched (the topic is volatile: an event before that reaches no one);
  // true once sent.
  bool PublishParameters() {
    if (parameters_sent_ || parameter_events_->Matched() == 0) return parameters_sent_;
    cdr::ParameterEvent e = Event();
    for (const auto& [name, text] : args_.params) e.new_parameters.push_back({name, ParameterValueOf(text)});
    parameter_events_->Write(cdr::Encode(e));
    return parameters_sent_ = true;
  }

  LiveCore& core() { return core_; }
  ros2::Participant& dds() { return dds_; }

  void PublishDiagnostics() {
    diag_->Write(cdr::Encode(core_.Diagnostics(
        {{"middleware", "ROS 2, " + dds_.Describe()}, {"queue_dropped", std::to_string(dds_.Dropped())}})));
  }

 private:
  void Subscribe(const NodeOptions& o) {
    ros2::Qos in = ros2::Qos::SensorData();
    if (o.sensor_reliable) in = {true, false, true, 1000};
    const TopicMap& t = core_.topics();
    auto topic = [&](const std::string& name) { return args_.Remap(name); };
    const std::string depth = topic(t.depth), face = topic(t.face), imu = topic(t.imu), mag = topic(t.mag),
                      pressure = topic(t.pressure), colour = topic(t.colour);
    if (core_.wants_depth()) {
      dds_.Subscribe(depth, TypeOf<sensor_msgs::Image>(), in, [this, depth](const std::vector<uint8_t>& b, TimeNs ts) {
        core_.Depth(Reading<sensor_msgs::Image>(b, depth, ts));
      });
    }
    if (o.facemesh) {
      face_ = dds_.Advertise(face, TypeOf<sensor_msgs::PointCloud2>(), ros2::Qos::Default());
      if (LiveCore::IsCompressedTopic(colour)) {
        dds_.Subscribe(
            colour, TypeOf<sensor_msgs::CompressedImage>(), in,
            [this, colour](const std::vector<uint8_t>& b, TimeNs ts) {
              if (const auto cloud = core_.CompressedColour(Reading<sensor_msgs::CompressedImage>(b, colour, ts))) {
                face_->Write(cdr::Encode(*cloud));
              }
            });
      } else {
        dds_.Subscribe(colour, TypeOf<sensor_msgs::Image>(), in,
                       [this, colour](const std::vector<uint8_t>& b, TimeNs ts) {
                         if (const auto cloud = core_.Colour(Reading<sensor_msgs::Image>(b, colour, ts)))
                           face_->Write(cdr::Encode(*cloud));
                       });
      }
    } else if (core_.wants_face()) {
      dds_.Subscribe(face, TypeOf<sensor_msgs::PointCloud2>(), in,
                     [this, face](const std::vector<uint8_t>& b, TimeNs ts) {
                       core_.Face(Reading<sensor_msgs::PointCloud2>(b, face, ts));
                     });
    }
    dds_.Subscribe(imu, TypeOf<sensor_msgs::Imu>(), in, [this, imu](const std::vector<uint8_t>& b, TimeNs ts) {
      core_.Imu(Reading<sensor_msgs::Imu>(b, imu, ts));
    });
    dds_.Subscribe(mag, TypeOf<sensor_msgs::MagneticField>(), in,
                   [this, mag](const std::vector<uint8_t>& b, TimeNs ts) {
                     core_.Mag(Reading<sensor_msgs::MagneticField>(b, mag, ts));
                   });
    dds_.Subscribe(pressure, TypeOf<sensor_msgs::FluidPressure>(), in,
                   [this, pressure](const std::vector<uint8_t>& b, TimeNs ts) {
                     core_.Pressure(Reading<sensor_msgs::FluidPressure>(b, pressure, ts));
                   });
  }

  void Publish(const DecisionMessages& m) {
    json_->Write(cdr::Encode(m.json));
    probs_->Write(cdr::Encode(m.probabilities));
    shelf_->Write(cdr::Encode(m.shelf));
  }

  LiveCore core_;
  ros2::Participant dds_;
  ros2::RosArgs args_;
  std::shared_ptr<ros2::Participant::Writer> json_, probs_, shelf_, diag_, face_, rosout_, parameter_events_;
  bool parameters_sent_ = false;
  std::vector<NodeParameter> params_;
};

}  // namespace

Ros2NodeSetup ReadRos2Node(const std::vector<std::string>& args) {
  Ros2NodeSetup s;
  s.args = ros2::RosArgs::Parse(args);
  s.domain = ros2::DomainOptions::FromEnvironment();
  if (!s.args.node_name.empty()) s.domain.node_name = s.args.node_name;
  if (!s.args.node_namespace.empty()) s.domain.node_namespace = s.args.node_namespace;
  SettingProblem err;
  if (!s.domain.IsValid(&err)) throw InvalidSetting("--ros-args", err);
  s.node = ReadNodeParameters(Ros2Parameters(s.args, NodePath(s.domain)));
  s.node.node_name = NodePath(s.domain);
  return s;
}

void RunRos2Node(const Ros2NodeSetup& setup, const std::atomic<bool>* stop) {
  CatchSignals();
  spdlog::flush_on(spdlog::level::info);
  NodeOptions run = setup.node;
  std::string scheduling;
  run.threads = model::StartDecisionThreads(setup.node.threads, setup.node.scheduling, &scheduling);
  spdlog::info("{} thread{}, {}", run.threads, run.threads == 1 ? "" : "s", scheduling);
  Ros2Node node(run, setup.domain, setup.args);
  node.core().scheduling = scheduling;
  const std::shared_ptr<spdlog::logger> logger = spdlog::default_logger();
  const std::shared_ptr<RosoutSink> rosout = node.RosoutLog();
  logger->sinks().push_back(rosout);
  struct Unhook {  // the sink goes with the node, however the loop ends
    std::shared_ptr<spdlog::logger> logger;
    std::shared_ptr<RosoutSink> sink;
    ~Unhook() {
      auto& v = logger->sinks();
      v.erase(std::remove(v.begin(), v.end(), sink), v.end());
    }
  } unhook{logger, rosout};
  if (setup.node.lock_memory) spdlog::info("{}", LockMemory());
  spdlog::info("{}", node.core().StartLine(node.dds().Describe()));
  auto next = Clock::now() + std::chrono::seconds(1);
  while (!Stopping(stop)) {
    node.dds().Spin(std::min(next, Clock::now() + std::chrono::milliseconds(100)));
    node.PublishParameters();
    if (Clock::now() >= next) {
      node.PublishDiagnostics();
      next += std::chrono::seconds(1);
      if (next < Clock::now()) next = Clock::now() + std::chrono::seconds(1);
    }
  }
  spdlog::info("reachcast node: stopping");
}

// ---------------------------------------------------------------- play

bool PlayOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& field, const std::string& value, const std::string& why) {
    if (error) *error = {field, value, why};
    return false;
  };
  if (!(rate > 0) || rate > 1000) return fail("rate", std::to_string(rate), "must be > 0 and <= 1000");
  if (!(delay_s >= 0) || delay_s > 600) return fail("delay", std::to_string(delay_s), "0 .. 600 seconds");
  if (!(start_s >= 0)) return fail("start", std::to_string(start_s), "must be >= 0");
  if (!(duration_s >= 0)) return fail("duration", std::to_string(duration_s), "must be >= 0 (0: to the end)");
  if (!(clock_hz >= 0) || clock_hz > 10000) return fail("clock", std::to_string(clock_hz), "0 .. 10000 Hz (0: none)");
  return true;
}

PlaySummary Play(const PlayOptions& o, const ros2::DomainOptions& domain, const std::atomic<bool>* stop) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting(o.recording, err);
  CatchSignals();
  const auto [first, last] = RecordingTimeRange(o.recording);
  // Topics and types first: a ROS 1 bag's from its index (its study types under their ROS 2
  // names, the others skipped), a rosbag2 recording's from a pass over its messages (which
  // also skips channels that are not CDR).
  std::map<std::string, std::string> types;
  std::map<std::string, uint64_t> skipped;
  if (DetectRecordingFormat(o.recording) == RecordingFormat::kRos1) {
    for (const TopicSummary& t : SummarizeRecording(o.recording).topics) {
      const std::string type = cdr::Ros2Name(t.type);
      if (type.empty()) {
        skipped[t.topic + " (" + t.type + ")"] += t.count;
      } else {
        types.emplace(t.topic, type);
      }
    }
  } else {
    VisitSerialized(
        o.recording,
        [&](const SerializedMessage& m) {
          types.emplace(m.topic, m.type);
          return true;
        },
        &skipped);
  }
  for (const std::string& t : o.topics) {
    if (!types.count(t))
      throw InputError(o.recording, "topic", t, "not in the recording (reachcast bag-info lists its topics)");
  }
  ros2::DomainOptions d = domain;
  if (d.node_name == "reachcast") d.node_name = "reachcast_play";
  ros2::Participant dds(d);
  const ros2::Qos qos = o.reliable ? ros2::Qos{true, false, false, 1000} : ros2::Qos::SensorData();
  std::map<std::string, std::shared_ptr<ros2::Participant::Writer>> writers;
  for (const auto& [topic, type] : types) {
    if (o.topics.empty() || std::find(o.topics.begin(), o.topics.end(), topic) != o.topics.end()) {
      writers[topic] = dds.Advertise(topic, type, qos);
    }
  }
  spdlog::info("play {}: {} topics on {}, {} at {}x", o.recording, writers.size(), dds.Describe(), qos.Describe(),
               o.rate);
  const auto wait_until =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(o.delay_s));
  while (Clock::now() < wait_until && !Stopping(stop)) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  PlaySummary s;
  const auto t_start = Clock::now();
  const TimeNs begin = first + SecondsToNs(o.start_s);
  const TimeNs end = o.duration_s > 0 ? begin + SecondsToNs(o.duration_s) : last;
  // The recording's time on /clock, from a thread of its own at clock_hz (ros2 bag play's
  // ClockQoS: best effort, keep last 1), while the messages play.
  std::atomic<int64_t> pass_start{Clock::now().time_since_epoch().count()};
  std::atomic<bool> playing{true};
  std::thread clock;
  if (o.clock_hz > 0) {
    std::shared_ptr<ros2::Participant::Writer> w =
        dds.Advertise("/clock", TypeOf<rosgraph_msgs::Clock>(), ros2::Qos{false, false, false, 1});
    clock = std::thread([&, w] {
      const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / o.clock_hz));
      for (auto next = Clock::now(); playing.load() && !Stopping(stop); next += period) {
        const auto since = Clock::now() - Clock::time_point(Clock::duration(pass_start.load()));
        const TimeNs now =
            std::min(end, begin + static_cast<TimeNs>(std::chrono::duration<double>(since).count() * o.rate * 1e9));
        rosgraph_msgs::Clock c;
        c.clock.fromNSec(static_cast<uint64_t>(std::max<TimeNs>(0, now)));
        w->Write(cdr::Encode(c));
        std::this_thread::sleep_until(next + period);
      }
    });
  }
  struct JoinClock {
    std::atomic<bool>& playing;
    std::thread& t;
    ~JoinClock() {
      playing.store(false);
      if (t.joinable()) t.join();
    }
  } join_clock{playing, clock};
  do {
    const auto loop_start = Clock::now();
    pass_start.store(loop_start.time_since_epoch().count());
    VisitSerialized(o.recording, [&](const SerializedMessage& m) {
      if (Stopping(stop)) return false;
      if (m.log_time < begin) return true;
      if (m.log_time > end) return false;
      auto w = writers.find(m.topic);
      if (w == writers.end()) return true;
      const auto due = loop_start + std::chrono::duration_cast<Clock::duration>(
                                        std::chrono::duration<double>(ToSeconds(m.log_time - begin) / o.rate));
      while (Clock::now() < due) {
        if (Stopping(stop)) return false;
        std::this_thread::sleep_until(std::min(due, Clock::now() + std::chrono::milliseconds(100)));
      }
      w->second->Write(std::vector<uint8_t>(m.data, m.data + m.size));
      ++s.messages;
      return true;
    });
    ++s.loops;
  } while (o.loop && !Stopping(stop));
  s.seconds = std::chrono::duration<double>(Clock::now() - t_start).count();
  for (const auto& [k, n] : skipped) s.skipped.push_back(k + ": " + std::to_string(n));
  return s;
}

// ---------------------------------------------------------------- record

bool RecordOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& field, const std::string& value, const std::string& why) {
    if (error) *error = {field, value, why};
    return false;
  };
  if (out.empty()) return fail("out", "", "name the rosbag2 folder to write");
  if (node.empty() || node[0] != '/') return fail("node", node, "the node's full name, e.g. /reachcast");
  if (!(duration_s >= 0)) return fail("duration", std::to_string(duration_s), "must be >= 0 (0: until Ctrl-C)");
  for (const auto& t : topics) {
    if (t.empty() || t[0] != '/') return fail("topics", t, "full topic names, starting with '/'");
  }
  return true;
}

RecordSummary Record(const RecordOptions& o, const ros2::DomainOptions& domain, const std::atomic<bool>* stop) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting(o.out, err);
  CatchSignals();
  SerializedWriter out(o.out);
  ros2::DomainOptions d = domain;
  if (d.node_name == "reachcast") d.node_name = "reachcast_record";
  ros2::Participant dds(d);
  std::map<std::string, uint64_t> counts;
  std::map<std::string, std::string> types;
  // What each topic's writer offers goes into the recording's metadata (the node's shelf is
  // transient local), so that `ros2 bag play` offers the same.
  auto take = [&](const std::string& topic, const std::string& type, const ros2::Qos& q) {
    types[topic] = type;
    const std::string offered = Rosbag2OfferedQos(q.reliable, q.transient_local);
    dds.Subscribe(topic, type, q, [&out, &counts, topic, type, offered](const std::vector<uint8_t>& b, TimeNs) {
      out.Write(topic, type, WallNs(), b.data(), b.size(), offered);
      ++counts[topic];
    });
  };
  const ros2::Qos reliable{true, false, true, 1000};
  take(o.node + "/decision", TypeOf<std_msgs::String>(), reliable);
  take(o.node + "/probabilities", TypeOf<std_msgs::Float32MultiArray>(), reliable);
  take(o.node + "/shelf", TypeOf<visualization_msgs::MarkerArray>(), ros2::Qos{true, true, true, 1000});
  take("/diagnostics", TypeOf<diagnostic_msgs::DiagnosticArray>(), reliable);
  // Further topics: subscribed once the graph says which type they carry (best effort, which
  // matches every writer).
  std::set<std::string> waiting(o.topics.begin(), o.topics.end());
  std::set<std::string> foreign;  // announced with a type that is not ROS 2's
  const auto t0 = Clock::now();
  spdlog::info("record into {}: {} and {} more topic(s), on {}", o.out, o.node, o.topics.size(), dds.Describe());
  while (!Stopping(stop) &&
         (o.duration_s <= 0 || std::chrono::duration<double>(Clock::now() - t0).count() < o.duration_s)) {
    dds.Spin(Clock::now() + std::chrono::milliseconds(100));
    if (waiting.empty() && !o.all) continue;
    for (const auto& [topic, type] : dds.DiscoveredTopics()) {
      if ((waiting.erase(topic) || o.all) && !types.count(topic) && !foreign.count(topic)) {
        if (type.find('/') == std::string::npos) {
          spdlog::warn("{}: type {} is not a ROS 2 type; not recorded", topic, type);
          foreign.insert(topic);
          continue;
        }
        take(topic, type, ros2::Qos{false, false, true, 1000});
        spdlog::info("recording {} ({})", topic, type);
      }
    }
  }
  dds.SpinSome();
  for (const auto& t : waiting) spdlog::warn("{}: no writer announced it; nothing recorded", t);
  RecordSummary s;
  s.messages = out.messages();
  for (const auto& [topic, n] : counts) s.topics.push_back(topic + " (" + types[topic] + "): " + std::to_string(n));
  if (s.messages > 0) {
    out.Close();
  } else {
    spdlog::warn("nothing arrived: no recording written at {}", o.out);
  }
  return s;
}

}  // namespace reachcast::rosnode
