#include "reachcast/realtime/predictor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>

#include "reachcast/core/error.h"
#include "reachcast/model/export.h"
#include "reachcast/stats/stats.h"

namespace reachcast::realtime {

bool PredictorOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = f + " = '" + std::to_string(v) + "': " + why;
    return false;
  };
  if (!(features.window_s > 0 && features.window_s <= 10)) return fail("window_s", features.window_s, "must be in (0, 10] s");
  double last = features.window_s;
  for (double r : refine_s) {
    if (!(r > last && r <= 10)) return fail("refine_s", r, "must rise above the window and stay <= 10 s");
    last = r;
  }
  if (!(keep_s >= last + 0.5)) return fail("keep_s", keep_s, "must exceed the longest window by 0.5 s");
  if (!(stall_s > 0 && stall_s <= 5)) return fail("stall_s", stall_s, "must be in (0, 5] s");
  if (!(jump_s > keep_s)) return fail("jump_s", jump_s, "must exceed keep_s");
  return features.IsValid(error) && onset.IsValid(error);
}

struct StreamingPredictor::Pending {
  Pending(const features::FeatureOptions& o, TimeNs on, double w, int k, bool depth)
      : onset(on), window_s(w), refinement(k), assembler(o, on, w, depth) {}
  TimeNs onset;
  double window_s;
  int refinement;
  features::WindowAssembler assembler;
};

StreamingPredictor::StreamingPredictor(std::shared_ptr<model::ScriptedReachNet> model, const PredictorOptions& o)
    : model_(std::move(model)), o_(o), detector_(o.onset) {
  std::string err;
  if (!o_.IsValid(&err)) throw InputError("predictor", "options", "", err);
  RC_CHECK(model_ != nullptr, "no model");
  const auto& c = model_->config();
  want_face_ = c.face;
  want_imu_ = c.imu;
  want_depth_ = c.depth;
  // TorchScript's profiling executor optimises the graph over the first calls: run them
  // now, on inputs of the window's shapes, not on the first motion.
  model::Batch warm;
  const int n_cam = features::CameraFramesInWindow(o_.features, o_.features.window_s);
  const int n_imu = features::ImuSamplesInWindow(o_.features, o_.features.window_s);
  if (c.face) warm.face = torch::zeros({1, n_cam, c.face_in});
  if (c.imu) warm.imu = torch::zeros({1, n_imu, c.imu_in});
  if (c.depth) warm.depth = torch::zeros({1, n_cam, c.depth_width * c.depth_height + 1});
  for (int i = 0; i < 3; ++i) model_->Logits(warm);
}

StreamingPredictor::~StreamingPredictor() = default;

const std::vector<std::string>& StreamingPredictor::classes() const { return model_->classes(); }

void StreamingPredictor::Observe(TimeNs t) {
  ++counters_.messages;
  const TimeNs jump = SecondsToNs(o_.jump_s);
  if (seen_ && (t < newest_ - jump || t > newest_ + jump)) {
    // A clock jump: nothing buffered can be joined with what follows.
    ++counters_.clock_jumps;
    face_.clear();
    depth_.clear();
    imu_.clear();
    pending_.clear();
    decided_onsets_.clear();
    closed_.clear();
    detector_ = features::OnsetDetector(o_.onset);
    joiner_ = ImuJoiner();
    newest_ = newest_face_ = newest_depth_ = newest_imu_ = t;
  }
  if (!seen_ || t > newest_) newest_ = t;
  seen_ = true;
}

namespace {
template <typename T>
void Trim(std::deque<T>* d, TimeNs cutoff) {
  while (!d->empty() && d->front().stamp < cutoff) d->pop_front();
}
}  // namespace

void StreamingPredictor::CountLate(TimeNs t, bool camera) {
  for (const ClosedWindow& w : closed_) {
    if (t >= w.onset && t < (camera ? w.camera_until : w.imu_until)) {
      ++counters_.late_dropped;
      return;
    }
  }
}

void StreamingPredictor::AddFace(const FaceMesh& m) {
  Observe(m.stamp);
  CountLate(m.stamp, true);
  newest_face_ = std::max(newest_face_, m.stamp);
  face_.push_back(m);
  Trim(&face_, newest_ - SecondsToNs(o_.keep_s));
  for (auto& p : pending_) p->assembler.AddFace(m);
}

void StreamingPredictor::AddDepth(const DepthFrame& f) {
  Observe(f.stamp);
  CountLate(f.stamp, true);
  newest_depth_ = std::max(newest_depth_, f.stamp);
  depth_.push_back(f);
  Trim(&depth_, newest_ - SecondsToNs(o_.keep_s));
  for (auto& p : pending_) p->assembler.AddDepth(f);
}

void StreamingPredictor::OnImuSample(const ImuSample& s) {
  newest_imu_ = std::max(newest_imu_, s.stamp);
  imu_.push_back(s);
  Trim(&imu_, newest_ - SecondsToNs(o_.keep_s));
  for (auto& p : pending_) p->assembler.AddImu(s);
  if (o_.detect_onsets) {
    if (const auto onset = detector_.Add(s)) {
      ++counters_.onsets_detected;
      StartWindows(*onset);
    }
  }
}

void StreamingPredictor::DrainJoiner() {
  ImuSample s;
  while (joiner_.Pop(&s)) OnImuSample(s);
}

void StreamingPredictor::AddImu(const ImuReading& r) {
  Observe(r.stamp);
  CountLate(r.stamp, false);
  joiner_.AddImu(r);
  DrainJoiner();
}

void StreamingPredictor::AddMag(const MagReading& m) {
  Observe(m.stamp);
  joiner_.AddMag(m);
  DrainJoiner();
}

void StreamingPredictor::AddPressure(const PressureReading& p) {
  Observe(p.stamp);
  joiner_.AddPressure(p);
  DrainJoiner();
}

void StreamingPredictor::SetOnset(TimeNs onset) { StartWindows(onset); }

void StreamingPredictor::StartWindows(TimeNs onset) {
  // One motion, one set of windows: a second onset within 0.3 s of one already taken (the
  // detector and an annotation, say) is ignored.
  for (TimeNs d : decided_onsets_) {
    if (std::llabs(d - onset) < SecondsToNs(0.3)) {
      ++counters_.onsets_ignored;
      return;
    }
  }
  decided_onsets_.push_back(onset);
  if (decided_onsets_.size() > 64) decided_onsets_.erase(decided_onsets_.begin());
  std::vector<double> windows = {o_.features.window_s};
  windows.insert(windows.end(), o_.refine_s.begin(), o_.refine_s.end());
  for (size_t k = 0; k < windows.size(); ++k) {
    auto p = std::make_unique<Pending>(o_.features, onset, windows[k], static_cast<int>(k), want_depth_);
    for (const auto& m : face_) p->assembler.AddFace(m);
    for (const auto& f : depth_) p->assembler.AddDepth(f);
    for (const auto& s : imu_) p->assembler.AddImu(s);
    pending_.push_back(std::move(p));
  }
}

Decision StreamingPredictor::Decide(Pending& p) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  Decision d;
  d.onset = p.onset;
  d.observed_s = p.window_s;
  d.refinement = p.refinement;
  d.window_end = p.assembler.window_end();
  d.last_input = newest_;
  d.partial = !p.assembler.Complete();
  {
    // A sample stamped before the window's last slot (N periods, less half a period) that
    // arrives from now on is late.
    const auto& fo = o_.features;
    const int n_cam = features::CameraFramesInWindow(fo, p.window_s), n_imu = features::ImuSamplesInWindow(fo, p.window_s);
    closed_.push_back({p.onset, p.onset + SecondsToNs((n_cam - 0.5) / fo.camera_hz),
                       p.onset + SecondsToNs((n_imu - 0.5) / fo.imu_hz)});
  }
  if (closed_.size() > 64) closed_.erase(closed_.begin());
  const features::MotionFeatures f = p.assembler.Finish();
  d.gaps = f.face_gaps + f.depth_gaps + f.imu_gaps;
  d.face_missing = f.face_missing;
  const auto& c = model_->config();
  model::Batch b;
  auto rows = [](const std::vector<float>& v, int n, int width) {
    return torch::from_blob(const_cast<float*>(v.data()), {1, n, width}, torch::kFloat);
  };
  if (c.face) b.face = rows(f.face, f.face_frames, c.face_in);
  if (c.imu) b.imu = rows(f.imu, f.imu_samples, c.imu_in);
  if (c.depth) b.depth = rows(f.depth, f.depth_frames, c.depth_width * c.depth_height + 1);
  const auto t1 = Clock::now();
  const torch::Tensor probs = torch::softmax(model_->Logits(b), 1).contiguous();
  const auto t2 = Clock::now();
  const float* pp = probs.data_ptr<float>();
  d.probabilities.assign(pp, pp + probs.size(1));
  d.top = static_cast<int>(std::max_element(d.probabilities.begin(), d.probabilities.end()) - d.probabilities.begin());
  d.region = model_->classes().at(static_cast<size_t>(d.top));
  d.confidence = d.probabilities[static_cast<size_t>(d.top)];
  if (d.probabilities.size() == 9) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        d.row[i] += d.probabilities[static_cast<size_t>(3 * i + j)];
        d.column[j] += d.probabilities[static_cast<size_t>(3 * i + j)];
      }
    }
  }
  d.convert_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  d.infer_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
  d.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return d;
}

std::vector<Decision> StreamingPredictor::Collect(bool flushing) {
  std::vector<Decision> out;
  const TimeNs stall = SecondsToNs(o_.stall_s);
  for (auto it = pending_.begin(); it != pending_.end();) {
    Pending& p = **it;
    const bool stalled = newest_ > p.assembler.window_end() + stall;
    if (p.assembler.Complete() || stalled || flushing) {
      out.push_back(Decide(p));
      it = pending_.erase(it);
    } else {
      ++it;
    }
  }
  std::sort(out.begin(), out.end(), [](const Decision& a, const Decision& b) {
    return a.onset != b.onset ? a.onset < b.onset : a.refinement < b.refinement;
  });
  return out;
}

std::vector<Decision> StreamingPredictor::Poll() { return Collect(false); }

std::vector<Decision> StreamingPredictor::Flush() {
  joiner_.Flush();
  DrainJoiner();
  return Collect(true);
}

LatencySummary SummarizeLatency(const std::vector<double>& ms) {
  const stats::Descriptive d = stats::Describe(ms);
  LatencySummary s;
  s.n = d.n;
  s.mean = d.mean;
  s.sd = d.sd;
  s.p50 = d.median;
  s.p99 = stats::Quantile(ms, 0.99);
  s.max = d.max;
  return s;
}

}  // namespace reachcast::realtime
