// ROS 2's wire on Fast DDS (dds.h): participants, topics and types named as ROS 2 names them,
// so that ROS 2 nodes on any middleware talk to ours.
#include "reachcast/ros/dds.h"

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/common/SampleIdentity.h>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastrtps/utils/IPLocator.h>

#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <spdlog/spdlog.h>

#include "reachcast/core/error.h"

namespace reachcast::ros2 {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;

// ---------------------------------------------------------------- names

std::string DdsTopicName(const std::string& ros_topic, const std::string& ns) {
  if (!ros_topic.empty() && ros_topic[0] == '/') return "rt" + ros_topic;
  std::string base = ns.empty() ? "/" : ns;
  if (base.back() != '/') base += '/';
  return "rt" + base + ros_topic;
}

std::string RosTopicName(const std::string& dds_topic) {
  if (dds_topic.rfind("rt/", 0) != 0) return "";
  return dds_topic.substr(2);
}

std::string DdsTypeName(const std::string& ros2_type) {
  // pkg/msg/T -> pkg::msg::dds_::T_
  const size_t a = ros2_type.find('/'), b = ros2_type.rfind('/');
  if (a == std::string::npos || a == b) return ros2_type;
  return ros2_type.substr(0, a) + "::" + ros2_type.substr(a + 1, b - a - 1) + "::dds_::" + ros2_type.substr(b + 1) +
         "_";
}

std::string RosTypeName(const std::string& dds_type) {
  const std::string mark = "::dds_::";
  const size_t m = dds_type.find(mark);
  const size_t a = dds_type.find("::");
  if (m == std::string::npos || a >= m || dds_type.size() < m + mark.size() + 2 || dds_type.back() != '_') return "";
  return dds_type.substr(0, a) + "/" + dds_type.substr(a + 2, m - a - 2) + "/" +
         dds_type.substr(m + mark.size(), dds_type.size() - m - mark.size() - 1);
}

std::string Qos::Describe() const {
  return std::string(reliable ? "reliable" : "best effort") + ", " +
         (transient_local ? "transient local" : "volatile") + ", " +
         (keep_all ? std::string("keep all") : "keep last " + std::to_string(depth));
}

// ---------------------------------------------------------------- the environment

namespace {

std::string Env(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

}  // namespace

DomainOptions DomainOptions::FromEnvironment() {
  DomainOptions o;
  const std::string id = Env("ROS_DOMAIN_ID");
  if (!id.empty()) {
    char* end = nullptr;
    const long v = std::strtol(id.c_str(), &end, 10);
    if (end == id.c_str() || *end != '\0' || v < 0 || v > 232) {
      throw InputError("environment", "ROS_DOMAIN_ID", id, "expected a DDS domain 0 .. 232 (ROS 2's range)");
    }
    o.domain_id = static_cast<int>(v);
  }
  const std::string localhost = Env("ROS_LOCALHOST_ONLY");
  if (!localhost.empty() && localhost != "0" && localhost != "1") {
    throw InputError("environment", "ROS_LOCALHOST_ONLY", localhost, "expected 0 or 1");
  }
  o.localhost_only = localhost == "1";
  const std::string range = Env("ROS_AUTOMATIC_DISCOVERY_RANGE");
  if (!range.empty()) {
    if (range == "LOCALHOST") {
      o.localhost_only = true;
    } else if (range != "SUBNET" && range != "SYSTEM_DEFAULT") {
      throw InputError("environment", "ROS_AUTOMATIC_DISCOVERY_RANGE", range,
                       "expected LOCALHOST or SUBNET (OFF, no discovery, is not supported)");
    }
  }
  const std::string peers = Env("ROS_STATIC_PEERS");
  size_t start = 0;
  while (start <= peers.size() && !peers.empty()) {
    const size_t end = peers.find(';', start);
    const std::string p = peers.substr(start, end == std::string::npos ? std::string::npos : end - start);
    if (!p.empty()) {
      if (!rtps::IPLocator::isIPv4(p)) {
        throw InputError("environment", "ROS_STATIC_PEERS", p, "expected IPv4 addresses separated by ';'");
      }
      o.static_peers.push_back(p);
    }
    if (end == std::string::npos) break;
    start = end + 1;
  }
  const std::string distro = Env("ROS_DISTRO");
  if (distro == "humble" || distro == "galactic" || distro == "foxy") o.gid_bytes = 24;
  return o;
}

bool DomainOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& field, const std::string& value, const std::string& why) {
    if (error) *error = {field, value, why};
    return false;
  };
  if (domain_id < 0 || domain_id > 232) return fail("domain", std::to_string(domain_id), "expected 0 .. 232");
  if (node_name.empty() || node_name.find('/') != std::string::npos) {
    return fail("node name", node_name, "a ROS 2 node name has no '/' and is not empty");
  }
  if (node_namespace.empty() || node_namespace[0] != '/') {
    return fail("namespace", node_namespace, "a ROS 2 namespace starts with '/'");
  }
  if (gid_bytes != 16 && gid_bytes != 24) return fail("gid bytes", std::to_string(gid_bytes), "16 or 24");
  return true;
}

// ---------------------------------------------------------------- the raw type

namespace {

// A sample as its CDR bytes (encapsulation header included): the payload goes to the wire
// as it is, and comes back as it was sent.
struct RawSample {
  std::vector<uint8_t> bytes;
};

class RawType : public dds::TopicDataType {
 public:
  explicit RawType(const std::string& dds_name) {
    setName(dds_name.c_str());
    m_typeSize = 4 + 4;  // unbounded: payloads are sized per sample (getSerializedSizeProvider)
    m_isGetKeyDefined = false;
    auto_fill_type_object(false);
    auto_fill_type_information(false);
  }
  bool serialize(void* data, rtps::SerializedPayload_t* payload) override {
    const auto& b = static_cast<RawSample*>(data)->bytes;
    if (b.size() < 4) return false;
    if (payload->max_size < b.size()) payload->reserve(static_cast<uint32_t>(b.size()));
    std::memcpy(payload->data, b.data(), b.size());
    payload->length = static_cast<uint32_t>(b.size());
    payload->encapsulation = b[1] == 1 ? CDR_LE : CDR_BE;
    return true;
  }
  bool deserialize(rtps::SerializedPayload_t* payload, void* data) override {
    auto& b = static_cast<RawSample*>(data)->bytes;
    b.assign(payload->data, payload->data + payload->length);
    return true;
  }
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    return [data] { return static_cast<uint32_t>(static_cast<RawSample*>(data)->bytes.size()); };
  }
  void* createData() override { return new RawSample(); }
  void deleteData(void* data) override { delete static_cast<RawSample*>(data); }
  bool getKey(void*, rtps::InstanceHandle_t*, bool) override { return false; }
};

void ApplyQos(const Qos& q, dds::ReliabilityQosPolicy* rel, dds::DurabilityQosPolicy* dur, dds::HistoryQosPolicy* his) {
  rel->kind = q.reliable ? dds::RELIABLE_RELIABILITY_QOS : dds::BEST_EFFORT_RELIABILITY_QOS;
  dur->kind = q.transient_local ? dds::TRANSIENT_LOCAL_DURABILITY_QOS : dds::VOLATILE_DURABILITY_QOS;
  his->kind = q.keep_all ? dds::KEEP_ALL_HISTORY_QOS : dds::KEEP_LAST_HISTORY_QOS;
  his->depth = q.depth;
}

rtps::Locator_t Loopback(uint32_t port = 0) {
  rtps::Locator_t l;
  l.kind = LOCATOR_KIND_UDPv4;
  rtps::IPLocator::setIPv4(l, 127, 0, 0, 1);
  l.port = port;
  return l;
}

// rmw_dds_common's Gid of a DDS entity: its GUID (prefix, then entity id), zero-padded.
std::vector<uint8_t> Gid(const rtps::GUID_t& g, int bytes) {
  std::vector<uint8_t> out(static_cast<size_t>(bytes), 0);
  std::memcpy(out.data(), g.guidPrefix.value, 12);
  std::memcpy(out.data() + 12, g.entityId.value, 4);
  return out;
}

// CDR of rmw_dds_common/msg/ParticipantEntitiesInfo: gid (fixed octets), then one
// NodeEntitiesInfo (namespace, name, reader gids, writer gids).
class GraphWriter {
 public:
  void U32(uint32_t v) {
    while ((b_.size() - 4) % 4) b_.push_back(0);
    for (int i = 0; i < 4; ++i) b_.push_back(static_cast<uint8_t>(v >> (8 * i)));
  }
  void Str(const std::string& s) {
    U32(static_cast<uint32_t>(s.size() + 1));
    b_.insert(b_.end(), s.begin(), s.end());
    b_.push_back(0);
  }
  void Octets(const std::vector<uint8_t>& v) { b_.insert(b_.end(), v.begin(), v.end()); }
  std::vector<uint8_t> b_{0x00, 0x01, 0x00, 0x00};
};

}  // namespace

// ---------------------------------------------------------------- the participant

struct Participant::Impl : public dds::DomainParticipantListener {
  DomainOptions o;
  dds::DomainParticipant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::Subscriber* subscriber = nullptr;
  std::map<std::string, dds::Topic*> topics;       // by DDS name
  std::map<std::string, std::string> topic_types;  // DDS topic -> DDS type
  std::set<std::string> registered_types;

  struct WriterImpl;
  struct Reader : public dds::DataReaderListener {
    Impl* owner = nullptr;
    int index = 0;
    std::string ros_topic, ros_type;
    dds::DataReader* reader = nullptr;
    Callback callback;
    // A service's request reader: its handler and the writer of its replies.
    ServiceHandler handler;
    std::shared_ptr<WriterImpl> reply;
    void on_data_available(dds::DataReader* r) override {
      RawSample s;
      dds::SampleInfo info;
      while (r->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
        if (!info.valid_data) continue;
        const TimeNs t = static_cast<TimeNs>(info.source_timestamp.seconds()) * 1000000000LL +
                         static_cast<TimeNs>(info.source_timestamp.nanosec());
        // A request's identity, as rmw_fastrtps's service takes it: the client's reply
        // reader where the request names it (related_sample_identity), with the request's
        // sequence number.
        rtps::SampleIdentity id = info.sample_identity;
        if (info.related_sample_identity.writer_guid() != rtps::GUID_t::unknown())
          id.writer_guid(info.related_sample_identity.writer_guid());
        owner->Push(index, std::move(s.bytes), t, id);
      }
    }
  };
  std::vector<std::unique_ptr<Reader>> readers;

  struct WriterImpl : public Writer {
    dds::DataWriter* w = nullptr;
    std::string topic;
    void Write(const std::vector<uint8_t>& cdr) override {
      RawSample s{cdr};
      if (!w->write(&s))
        throw InputError("DDS", topic, std::to_string(cdr.size()) + " bytes", "the DDS writer refused the sample");
    }
    int Matched() const override {
      dds::PublicationMatchedStatus st;
      w->get_publication_matched_status(st);
      return st.current_count;
    }
  };
  std::vector<std::shared_ptr<WriterImpl>> writers;

  // The queue between DDS's receiving threads and Spin.
  struct Item {
    int index;
    std::vector<uint8_t> bytes;
    TimeNs t;
    rtps::SampleIdentity id;
  };
  std::mutex mu;
  std::condition_variable cv;
  std::deque<Item> queue;
  size_t queued_bytes = 0;
  long dropped = 0;
  bool stop = false;
  static constexpr size_t kMaxQueuedBytes = size_t{1} << 30;

  std::map<std::string, std::string> discovered;  // ROS topic -> ROS type of remote writers
  std::set<std::string> warned;

  dds::DataWriter* graph = nullptr;

  // Runs queued callbacks in the calling thread: until *until (waiting for samples) or Stop,
  // or, without until, those queued now.
  long Run(const std::chrono::steady_clock::time_point* until) {
    long n = 0;
    for (;;) {
      Item item;
      {
        std::unique_lock<std::mutex> l(mu);
        if (until && !cv.wait_until(l, *until, [&] { return stop || !queue.empty(); })) return n;
        if (stop || queue.empty()) return n;
        item = std::move(queue.front());
        queue.pop_front();
        queued_bytes -= item.bytes.size();
      }
      Reader& r = *readers[static_cast<size_t>(item.index)];
      if (r.handler) {
        Answer(r, item);
      } else {
        r.callback(item.bytes, item.t);
      }
      ++n;
    }
  }

  // A service's reply to one request, with the request's identity (rmw_fastrtps's
  // convention); a request the handler refuses is logged and left unanswered.
  void Answer(Reader& r, const Item& item) {
    std::vector<uint8_t> reply;
    try {
      reply = r.handler(item.bytes);
    } catch (const InputError& e) {
      spdlog::warn("{}", e.what());
      return;
    }
    // A client's reply reader may not have matched the reply writer yet (discovery of the two
    // topics races): wait for it a moment, as rmw_fastrtps's service does, or the reply is lost.
    for (int i = 0; i < 20 && r.reply->Matched() == 0; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    RawSample s{std::move(reply)};
    rtps::WriteParams params;
    params.related_sample_identity(item.id);
    if (!r.reply->w->write(&s, params)) spdlog::warn("DDS: {}: the reply writer refused the reply", r.ros_topic);
  }

  void Push(int index, std::vector<uint8_t>&& bytes, TimeNs t, const rtps::SampleIdentity& id = {}) {
    {
      std::lock_guard<std::mutex> l(mu);
      if (queued_bytes + bytes.size() > kMaxQueuedBytes) {
        ++dropped;
        return;
      }
      queued_bytes += bytes.size();
      queue.push_back({index, std::move(bytes), t, id});
    }
    cv.notify_one();
  }

  void on_publisher_discovery(dds::DomainParticipant*, rtps::WriterDiscoveryInfo&& info) override {
    if (info.status != rtps::WriterDiscoveryInfo::DISCOVERED_WRITER) return;
    const std::string topic = RosTopicName(info.info.topicName().to_string());
    const std::string type = RosTypeName(info.info.typeName().to_string());
    if (topic.empty()) return;
    std::lock_guard<std::mutex> l(mu);
    discovered[topic] = type.empty() ? info.info.typeName().to_string() : type;
    for (const auto& r : readers) {
      if (r->ros_topic == topic && r->ros_type != discovered[topic] &&
          warned.insert(topic + discovered[topic]).second) {
        spdlog::warn("{}", InputError("ROS 2 graph", topic, discovered[topic],
                                      "a writer on this topic publishes this type, the node reads " + r->ros_type +
                                          ": DDS does not match them, and nothing of it arrives")
                               .what());
      }
    }
  }

  dds::Topic* TopicFor(const std::string& dds_topic, const std::string& dds_type) {
    auto it = topics.find(dds_topic);
    if (it != topics.end()) {
      if (topic_types[dds_topic] != dds_type) {
        throw InputError("ROS 2 graph", RosTopicName(dds_topic), RosTypeName(dds_type),
                         "this node already uses the topic with type " + RosTypeName(topic_types[dds_topic]));
      }
      return it->second;
    }
    if (registered_types.insert(dds_type).second) {
      dds::TypeSupport ts(new RawType(dds_type));
      if (ts.register_type(participant) != ReturnCode_t::RETCODE_OK) {
        throw InputError("DDS", "type", dds_type, "Fast DDS refused to register the type");
      }
    }
    dds::Topic* t = participant->create_topic(dds_topic, dds_type, dds::TOPIC_QOS_DEFAULT);
    if (!t) throw InputError("DDS", "topic", dds_topic, "Fast DDS could not create the topic (type " + dds_type + ")");
    topics[dds_topic] = t;
    topic_types[dds_topic] = dds_type;
    return t;
  }

  // A writer of the DDS topic (its ROS name `name` in errors), listed in the node's graph.
  std::shared_ptr<WriterImpl> MakeWriter(const std::string& dds_topic, const std::string& dds_type, const Qos& qos,
                                         const std::string& name) {
    dds::Topic* t = TopicFor(dds_topic, dds_type);
    dds::DataWriterQos wq = publisher->get_default_datawriter_qos();
    ApplyQos(qos, &wq.reliability(), &wq.durability(), &wq.history());
    wq.endpoint().history_memory_policy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
    auto w = std::make_shared<WriterImpl>();
    w->topic = name;
    w->w = publisher->create_datawriter(t, wq);
    if (!w->w) {
      throw InputError("DDS", name, RosTypeName(dds_type),
                       "Fast DDS could not create the writer (" + qos.Describe() + ")");
    }
    writers.push_back(w);
    PublishGraph();
    return w;
  }

  // A reader of the DDS topic for `r` (its callback or service handler set), listed in the
  // node's graph; its index.
  int MakeReader(const std::string& dds_topic, const std::string& dds_type, const Qos& qos, std::unique_ptr<Reader> r) {
    dds::Topic* t = TopicFor(dds_topic, dds_type);
    dds::DataReaderQos rq = subscriber->get_default_datareader_qos();
    ApplyQos(qos, &rq.reliability(), &rq.durability(), &rq.history());
    rq.endpoint().history_memory_policy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
    r->owner = this;
    Reader* raw = r.get();
    {
      std::lock_guard<std::mutex> l(mu);
      r->index = static_cast<int>(readers.size());
      readers.push_back(std::move(r));
    }
    raw->reader = subscriber->create_datareader(t, rq, raw, dds::StatusMask::data_available());
    if (!raw->reader) {
      throw InputError("DDS", raw->ros_topic, raw->ros_type,
                       "Fast DDS could not create the reader (" + qos.Describe() + ")");
    }
    PublishGraph();
    return raw->index;
  }

  void PublishGraph() {
    if (!graph) return;
    GraphWriter w;
    w.Octets(Gid(participant->guid(), o.gid_bytes));
    w.U32(1);  // one node
    w.Str(o.node_namespace);
    w.Str(o.node_name);
    w.U32(static_cast<uint32_t>(readers.size()));
    for (const auto& r : readers) w.Octets(Gid(r->reader->guid(), o.gid_bytes));
    w.U32(static_cast<uint32_t>(writers.size()));
    for (const auto& x : writers) w.Octets(Gid(x->w->guid(), o.gid_bytes));
    RawSample s{w.b_};
    graph->write(&s);
  }
};

Participant::Participant(const DomainOptions& options) : impl_(std::make_unique<Impl>()) {
  SettingProblem err;
  if (!options.IsValid(&err)) throw InvalidSetting("ROS 2 node", err);
  impl_->o = options;
  auto* factory = dds::DomainParticipantFactory::get_instance();
  dds::DomainParticipantQos q = factory->get_default_participant_qos();  // a lab's XML profile applies
  q.name(options.node_name);
  const std::string enclave = "enclave=/;";
  q.user_data().data_vec(std::vector<rtps::octet>(enclave.begin(), enclave.end()));
  auto& builtin = q.wire_protocol().builtin;
  if (options.localhost_only) {
    // Every packet on 127.0.0.1: UDP on the loopback interface only, unicast discovery to
    // the participant ports of 127.0.0.1, no multicast locator at all.
    q.transport().use_builtin_transports = false;
    auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
    udp->interfaceWhiteList.push_back("127.0.0.1");
    udp->sendBufferSize = udp->receiveBufferSize = 4 * 1024 * 1024;
    q.transport().user_transports.push_back(udp);
    builtin.initialPeersList.clear();
    builtin.initialPeersList.push_back(Loopback());
    builtin.metatrafficMulticastLocatorList.clear();
    builtin.metatrafficUnicastLocatorList.clear();
    builtin.metatrafficUnicastLocatorList.push_back(Loopback());
    q.wire_protocol().default_unicast_locator_list.clear();
    q.wire_protocol().default_unicast_locator_list.push_back(Loopback());
    q.wire_protocol().default_multicast_locator_list.clear();
    // The initial peer without a port: the discovery ports of participant ids 0 .. 31 on
    // 127.0.0.1 are probed (Fast DDS's default range is 4).
    udp->maxInitialPeersRange = 32;
  }
  for (const std::string& p : options.static_peers) {
    rtps::Locator_t l;
    l.kind = LOCATOR_KIND_UDPv4;
    rtps::IPLocator::setIPv4(l, p);
    builtin.initialPeersList.push_back(l);
  }
  impl_->participant = factory->create_participant(options.domain_id, q, impl_.get(), dds::StatusMask::none());
  if (!impl_->participant) {
    throw InputError("environment", "ROS_DOMAIN_ID", std::to_string(options.domain_id),
                     "Fast DDS could not join this DDS domain (no free participant port, or no usable network "
                     "interface; see the Fast DDS messages above)");
  }
  impl_->publisher = impl_->participant->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  impl_->subscriber = impl_->participant->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (!impl_->publisher || !impl_->subscriber)
    throw InputError("DDS", "participant", options.node_name, "no publisher or subscriber");
  // The ROS 2 graph: ros_discovery_info, reliable and transient local, keep last 1 (rmw_dds_common).
  dds::Topic* t = impl_->TopicFor("ros_discovery_info", "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_");
  dds::DataWriterQos wq = impl_->publisher->get_default_datawriter_qos();
  ApplyQos(Qos::Latched(), &wq.reliability(), &wq.durability(), &wq.history());
  wq.endpoint().history_memory_policy = rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  impl_->graph = impl_->publisher->create_datawriter(t, wq);
  impl_->PublishGraph();
}

Participant::~Participant() {
  if (!impl_->participant) return;
  impl_->participant->set_listener(nullptr);
  impl_->participant->delete_contained_entities();
  dds::DomainParticipantFactory::get_instance()->delete_participant(impl_->participant);
}

std::shared_ptr<Participant::Writer> Participant::Advertise(const std::string& ros_topic, const std::string& ros2_type,
                                                            const Qos& qos) {
  const std::string topic = DdsTopicName(ros_topic, impl_->o.node_namespace);
  return impl_->MakeWriter(topic, DdsTypeName(ros2_type), qos, RosTopicName(topic));
}

int Participant::Subscribe(const std::string& ros_topic, const std::string& ros2_type, const Qos& qos,
                           Callback callback) {
  const std::string topic = DdsTopicName(ros_topic, impl_->o.node_namespace);
  auto r = std::make_unique<Impl::Reader>();
  r->ros_topic = RosTopicName(topic);
  r->ros_type = ros2_type;
  r->callback = std::move(callback);
  return impl_->MakeReader(topic, DdsTypeName(ros2_type), qos, std::move(r));
}

void Participant::Serve(const std::string& service, const std::string& srv_type, ServiceHandler handler) {
  const std::string name = DdsTopicName(service, impl_->o.node_namespace).substr(2);  // "/ns/srv"
  const std::string request = "rq" + name + "Request", reply = "rr" + name + "Reply";
  // rmw_qos_profile_services_default: reliable, volatile, keep last 10.
  auto r = std::make_unique<Impl::Reader>();
  r->ros_topic = request;
  r->ros_type = srv_type + "_Request";
  r->handler = std::move(handler);
  r->reply = impl_->MakeWriter(reply, DdsTypeName(srv_type + "_Response"), Qos::Default(), reply);
  const std::string request_type = DdsTypeName(r->ros_type);
  impl_->MakeReader(request, request_type, Qos::Default(), std::move(r));
}

int Participant::Matched(int subscription) const {
  dds::SubscriptionMatchedStatus st;
  impl_->readers.at(static_cast<size_t>(subscription))->reader->get_subscription_matched_status(st);
  return st.current_count;
}

long Participant::Spin(std::chrono::steady_clock::time_point until) { return impl_->Run(&until); }

long Participant::SpinSome() { return impl_->Run(nullptr); }

void Participant::Stop() {
  {
    std::lock_guard<std::mutex> l(impl_->mu);
    impl_->stop = true;
  }
  impl_->cv.notify_all();
}

std::vector<std::pair<std::string, std::string>> Participant::DiscoveredTopics() const {
  std::lock_guard<std::mutex> l(impl_->mu);
  return {impl_->discovered.begin(), impl_->discovered.end()};
}

long Participant::Dropped() const {
  std::lock_guard<std::mutex> l(impl_->mu);
  return impl_->dropped;
}

const DomainOptions& Participant::options() const { return impl_->o; }

std::string Participant::Describe() const {
  std::string s = "ROS 2 (Fast DDS " + std::string("2.9") + "), domain " + std::to_string(impl_->o.domain_id) +
                  ", node " + (impl_->o.node_namespace == "/" ? "/" : impl_->o.node_namespace + "/") +
                  impl_->o.node_name;
  if (impl_->o.localhost_only) s += ", loopback only (unicast on 127.0.0.1)";
  for (const auto& p : impl_->o.static_peers) s += ", peer " + p;
  return s;
}

// ---------------------------------------------------------------- --ros-args

RosArgs RosArgs::Parse(const std::vector<std::string>& args) {
  RosArgs r;
  if (args.empty()) return r;
  auto bad = [](const std::string& arg, const std::string& why) {
    return InputError("command line", "--ros-args", arg, why);
  };
  if (args[0] != "--ros-args") throw bad(args[0], "ROS 2 arguments start with --ros-args");
  auto split = [&](const std::string& kv, const std::string& flag) {
    const size_t eq = kv.find(":=");
    if (eq == std::string::npos || eq == 0) throw bad(flag + " " + kv, "expected name:=value");
    return std::make_pair(kv.substr(0, eq), kv.substr(eq + 2));
  };
  for (size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    if (a == "--ros-args" || a == "--") continue;
    if ((a == "-p" || a == "--param" || a == "-r" || a == "--remap") && i + 1 < args.size()) {
      const auto kv = split(args[++i], a);
      if (a == "-p" || a == "--param") {
        r.params.push_back(kv);
      } else if (kv.first == "__node" || kv.first == "__name") {
        r.node_name = kv.second;
      } else if (kv.first == "__ns") {
        r.node_namespace = kv.second;
      } else {
        r.remaps.push_back(kv);
      }
    } else if (a == "--params-file") {
      throw bad(a, "parameter files are not read: give each parameter with -p name:=value");
    } else if (a == "--log-level" && i + 1 < args.size()) {
      ++i;  // spdlog's level is set by the command's own --log-level
    } else {
      throw bad(a, "expected -p name:=value or -r from:=to");
    }
  }
  return r;
}

std::string RosArgs::Remap(const std::string& topic) const {
  for (const auto& [from, to] : remaps) {
    if (from == topic) return to;
  }
  return topic;
}

}  // namespace reachcast::ros2
