// reachcast._reachcast: the C++ pieces the Python package calls (python/reachcast/): the
// streaming predictor, the very code `reachcast replay` and the live nodes run, and the
// recording reader, both without copying more than one conversion into numpy.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <ATen/Parallel.h>

#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "reachcast/core/build_info.h"
#include "reachcast/core/error.h"
#include "reachcast/core/region.h"
#include "reachcast/io/recording.h"
#include "reachcast/model/deploy.h"
#include "reachcast/realtime/predictor.h"

namespace py = pybind11;
using namespace reachcast;

namespace {

template <typename T>
py::array_t<T> Array(std::vector<T>&& v, std::vector<py::ssize_t> shape) {
  auto* owner = new std::vector<T>(std::move(v));
  py::capsule free(owner, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owner->data(), free);
}

py::dict DecisionDict(const realtime::Decision& d) {
  py::dict out;
  out["onset_ns"] = d.onset;
  out["observed_s"] = d.observed_s;
  out["refinement"] = d.refinement;
  out["off_window"] = d.off_window;
  out["window_end_ns"] = d.window_end;
  out["last_input_ns"] = d.last_input;
  out["probabilities"] = Array(std::vector<float>(d.probabilities), {static_cast<py::ssize_t>(d.probabilities.size())});
  out["top"] = d.top;
  out["region"] = d.region;
  out["confidence"] = d.confidence;
  out["column"] = py::make_tuple(d.column[0], d.column[1], d.column[2]);
  out["row"] = py::make_tuple(d.row[0], d.row[1], d.row[2]);
  out["partial"] = d.partial;
  out["gaps"] = d.gaps;
  out["face_missing"] = d.face_missing;
  out["total_ms"] = d.total_ms;
  out["infer_ms"] = d.infer_ms;
  out["convert_ms"] = d.convert_ms;
  out["arrival_ms"] = d.arrival_ms;
  return out;
}

py::list Decisions(std::vector<realtime::Decision>&& ds) {
  py::list out;
  for (const realtime::Decision& d : ds) out.append(DecisionDict(d));
  return out;
}

std::array<double, 3> Vec3(py::array_t<double, py::array::c_style | py::array::forcecast> a, const char* what) {
  if (a.size() != 3) {
    throw InputError("Predictor", what, std::to_string(a.size()) + " values", "expected 3 (x, y, z)");
  }
  return {a.at(0), a.at(1), a.at(2)};
}

// The streaming predictor on a deployed artefact (RUN/reachnet.ts.pt), as replay runs it.
class Predictor {
 public:
  Predictor(const std::string& artefact, double window_s, std::vector<double> refine_s, bool detect_onsets, int threads)
      : model_(std::make_shared<const model::DeployedModel>(artefact)) {
    if (threads < 1) throw InputError("Predictor", "threads", std::to_string(threads), "at least 1");
    at::set_num_threads(threads);
    realtime::PredictorOptions o;
    o.features.window_s = model::DeployedWindow(model_->info(), artefact, window_s, window_s > 0, &off_window_);
    o.refine_s = std::move(refine_s);
    o.detect_onsets = detect_onsets;
    p_ = std::make_unique<realtime::StreamingPredictor>(model_, o);
    window_s_ = o.features.window_s;
  }
  void AddImu(int64_t stamp, py::array_t<double> accel, py::array_t<double> gyro) {
    ImuReading r;
    r.stamp = stamp;
    r.accel = Vec3(accel, "accel");
    r.gyro = Vec3(gyro, "gyro");
    p_->AddImu(r);
  }
  void AddMag(int64_t stamp, py::array_t<double> field_t) {
    MagReading m;
    m.stamp = stamp;
    m.field_t = Vec3(field_t, "field_t");
    p_->AddMag(m);
  }
  void AddPressure(int64_t stamp, double pascal) { p_->AddPressure({stamp, pascal}); }
  void AddFace(int64_t stamp, py::object landmarks) {
    FaceMesh m;
    m.stamp = stamp;
    if (!landmarks.is_none()) {
      auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(landmarks);
      if (!a || a.size() != kFaceLandmarks * 3) {
        throw InputError("Predictor.add_face", "landmarks", a ? std::to_string(a.size()) + " values" : "not an array",
                         "expected 468 x 3 values (None: no face in this frame)");
      }
      m.xyz.assign(a.data(), a.data() + a.size());
    }
    p_->AddFace(m);
  }
  void AddDepth(int64_t stamp, py::array_t<uint16_t, py::array::c_style | py::array::forcecast> depth_mm) {
    if (depth_mm.ndim() != 2) {
      throw InputError("Predictor.add_depth", "depth_mm", std::to_string(depth_mm.ndim()) + " dimensions",
                       "expected a 2-D array (height, width) of millimetres");
    }
    DepthFrame f;
    f.stamp = stamp;
    f.height = static_cast<int>(depth_mm.shape(0));
    f.width = static_cast<int>(depth_mm.shape(1));
    f.depth_mm.assign(depth_mm.data(), depth_mm.data() + depth_mm.size());
    p_->AddDepth(f);
  }
  void SetOnset(int64_t stamp) { p_->SetOnset(stamp); }
  py::list Poll() { return Decisions(p_->Poll()); }
  py::list Flush() { return Decisions(p_->Flush()); }
  py::dict Counters() const {
    const realtime::PredictorCounters& c = p_->counters();
    py::dict d;
    d["messages"] = c.messages;
    d["late_dropped"] = c.late_dropped;
    d["clock_jumps"] = c.clock_jumps;
    d["onsets_detected"] = c.onsets_detected;
    d["onsets_ignored"] = c.onsets_ignored;
    d["recomputed"] = c.recomputed;
    return d;
  }
  const std::vector<std::string>& Classes() const { return p_->classes(); }
  double Window() const { return window_s_; }
  bool OffWindow() const { return off_window_; }
  std::string Kind() const { return std::string(model::DeployKindName(model_->info().kind)); }
  bool ReadsFace() const { return model_->config().face; }
  bool ReadsImu() const { return model_->config().imu; }
  bool ReadsDepth() const { return model_->config().depth; }

 private:
  std::shared_ptr<const model::DeployedModel> model_;
  std::unique_ptr<realtime::StreamingPredictor> p_;
  double window_s_ = 0;
  bool off_window_ = false;
};

// A recording's streams in the order the bag holds them (what replay feeds the predictor):
// each stream's arrays, and `order`, the (stream, index) of every message in that order.
struct Collector : RecordingVisitor {
  std::vector<int64_t> imu_t, mag_t, pressure_t, face_t, depth_t;
  std::vector<double> accel, gyro, field, pascal;
  std::vector<float> face;
  std::vector<uint8_t> face_detected;
  std::vector<uint16_t> depth;
  int depth_w = 0, depth_h = 0;
  std::vector<uint8_t> order_stream;
  std::vector<int64_t> order_index;
  py::list cues;
  enum Stream : uint8_t { kImu, kMag, kPressure, kFace, kDepth };
  void Note(Stream s, size_t i) {
    order_stream.push_back(s);
    order_index.push_back(static_cast<int64_t>(i));
  }
  void OnImu(ImuReading&& r) override {
    Note(kImu, imu_t.size());
    imu_t.push_back(r.stamp);
    accel.insert(accel.end(), r.accel.begin(), r.accel.end());
    gyro.insert(gyro.end(), r.gyro.begin(), r.gyro.end());
  }
  void OnMag(MagReading&& m) override {
    Note(kMag, mag_t.size());
    mag_t.push_back(m.stamp);
    field.insert(field.end(), m.field_t.begin(), m.field_t.end());
  }
  void OnPressure(PressureReading&& p) override {
    Note(kPressure, pressure_t.size());
    pressure_t.push_back(p.stamp);
    pascal.push_back(p.pascal);
  }
  void OnFace(FaceMesh&& m) override {
    Note(kFace, face_t.size());
    face_t.push_back(m.stamp);
    face_detected.push_back(m.detected());
    if (m.detected()) {
      face.insert(face.end(), m.xyz.begin(), m.xyz.end());
    } else {
      face.insert(face.end(), kFaceLandmarks * 3, std::numeric_limits<float>::quiet_NaN());
    }
  }
  void OnDepth(DepthFrame&& f) override {
    if (depth_t.empty()) depth_w = f.width, depth_h = f.height;
    if (f.width != depth_w || f.height != depth_h) {
      throw InputError("read_recording", "depth frame size", std::to_string(f.width) + "x" + std::to_string(f.height),
                       "differs from the first frame's " + std::to_string(depth_w) + "x" + std::to_string(depth_h));
    }
    Note(kDepth, depth_t.size());
    depth_t.push_back(f.stamp);
    depth.insert(depth.end(), f.depth_mm.begin(), f.depth_mm.end());
  }
  void OnCue(CueEvent&& c) override {
    py::dict d;
    d["stamp_ns"] = c.stamp;
    d["participant"] = c.participant;
    d["set"] = c.set;
    d["trial"] = c.trial;
    d["target"] = RegionToString(c.target);
    d["countdown_start_ns"] = c.countdown_start;
    d["cue_time_ns"] = c.cue_time;
    cues.append(d);
  }
};

py::dict ReadRecordingArrays(const std::string& path, const std::string& topic_map, bool face, bool depth, bool imu) {
  RecordingReadOptions o;
  if (!topic_map.empty()) o.topics = TopicMap::FromJsonFile(topic_map);
  o.face = face;
  o.depth = depth;
  o.imu = imu;
  o.tolerate_missing = true;
  std::vector<std::string> missing;
  o.missing = &missing;
  Collector c;
  VisitRecording(path, o, c);
  py::dict out;
  out["source"] = path;
  const size_t ni = c.imu_t.size(), nm = c.mag_t.size(), np_ = c.pressure_t.size();
  const size_t nf = c.face_t.size(), nd = c.depth_t.size();
  py::dict im;
  im["stamp_ns"] = Array(std::move(c.imu_t), {static_cast<py::ssize_t>(ni)});
  im["accel"] = Array(std::move(c.accel), {static_cast<py::ssize_t>(ni), 3});
  im["gyro"] = Array(std::move(c.gyro), {static_cast<py::ssize_t>(ni), 3});
  out["imu"] = im;
  py::dict mg;
  mg["stamp_ns"] = Array(std::move(c.mag_t), {static_cast<py::ssize_t>(nm)});
  mg["field_t"] = Array(std::move(c.field), {static_cast<py::ssize_t>(nm), 3});
  out["mag"] = mg;
  py::dict pr;
  pr["stamp_ns"] = Array(std::move(c.pressure_t), {static_cast<py::ssize_t>(np_)});
  pr["pascal"] = Array(std::move(c.pascal), {static_cast<py::ssize_t>(np_)});
  out["pressure"] = pr;
  py::dict fc;
  fc["stamp_ns"] = Array(std::move(c.face_t), {static_cast<py::ssize_t>(nf)});
  fc["landmarks"] = Array(std::move(c.face), {static_cast<py::ssize_t>(nf), kFaceLandmarks, 3});
  fc["detected"] = Array(std::move(c.face_detected), {static_cast<py::ssize_t>(nf)});
  out["face"] = fc;
  py::dict dp;
  dp["stamp_ns"] = Array(std::move(c.depth_t), {static_cast<py::ssize_t>(nd)});
  dp["depth_mm"] = Array(std::move(c.depth), {static_cast<py::ssize_t>(nd), c.depth_h, c.depth_w});
  out["depth"] = dp;
  const size_t no = c.order_stream.size();
  out["order_stream"] = Array(std::move(c.order_stream), {static_cast<py::ssize_t>(no)});
  out["order_index"] = Array(std::move(c.order_index), {static_cast<py::ssize_t>(no)});
  out["cues"] = c.cues;
  out["missing_topics"] = missing;
  return out;
}

}  // namespace

PYBIND11_MODULE(_reachcast, m) {
  m.doc() = "reachcast's C++ core: the streaming predictor and the recording reader";
  m.attr("__version__") = SoftwareVersion();
  m.attr("git_revision") = GitRevision();
  // reachcast's errors (a bad file, field or value) as ValueError with the same one line.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  m.def("read_recording", &ReadRecordingArrays, py::arg("path"), py::arg("topic_map") = "", py::arg("face") = true,
        py::arg("depth") = true, py::arg("imu") = true,
        "A ROS 1 bag or rosbag2 recording's streams as numpy arrays, and the order its messages come in.");
  py::class_<Predictor>(m, "Predictor")
      .def(py::init<const std::string&, double, std::vector<double>, bool, int>(), py::arg("artefact"),
           py::arg("window_s") = 0.0, py::arg("refine_s") = std::vector<double>{}, py::arg("detect_onsets") = true,
           py::arg("threads") = 1)
      .def("add_imu", &Predictor::AddImu, py::arg("stamp_ns"), py::arg("accel"), py::arg("gyro"))
      .def("add_mag", &Predictor::AddMag, py::arg("stamp_ns"), py::arg("field_t"))
      .def("add_pressure", &Predictor::AddPressure, py::arg("stamp_ns"), py::arg("pascal"))
      .def("add_face", &Predictor::AddFace, py::arg("stamp_ns"), py::arg("landmarks"))
      .def("add_depth", &Predictor::AddDepth, py::arg("stamp_ns"), py::arg("depth_mm"))
      .def("set_onset", &Predictor::SetOnset, py::arg("stamp_ns"))
      .def("poll", &Predictor::Poll)
      .def("flush", &Predictor::Flush)
      .def_property_readonly("counters", &Predictor::Counters)
      .def_property_readonly("classes", &Predictor::Classes)
      .def_property_readonly("window_s", &Predictor::Window)
      .def_property_readonly("off_window", &Predictor::OffWindow)
      .def_property_readonly("kind", &Predictor::Kind)
      .def_property_readonly("reads_face", &Predictor::ReadsFace)
      .def_property_readonly("reads_imu", &Predictor::ReadsImu)
      .def_property_readonly("reads_depth", &Predictor::ReadsDepth);
}
