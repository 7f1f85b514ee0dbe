// The streaming predictor (predictor.h): inputs buffered by their own stamps, the per-frame work
// run as frames arrive, a decision at each window's end with its latency.
#include "reachcast/realtime/predictor.h"

#include <algorithm>
#include <map>
#include <deque>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>

#include <torch/torch.h>

#include "reachcast/core/cpu_clock.h"
#include "reachcast/core/error.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"

namespace reachcast::realtime {

bool PredictorOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (!(features.window_s > 0 && features.window_s <= 10))
    return fail("window_s", features.window_s, "must be in (0, 10] s");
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

// Everything the predictor holds, and its steps.
struct StreamingPredictor::Impl {
  Impl(std::shared_ptr<const model::DeployedModel> model, const PredictorOptions& o);
  void AddFace(const FaceMesh& m);
  void AddDepth(const DepthFrame& f);
  void AddImu(const ImuReading& r);
  void AddMag(const MagReading& m);
  void AddPressure(const PressureReading& p);
  std::vector<Decision> Flush();

  struct Pending;
  struct Sequence;
  void Advance(Sequence* s, model::Branch branch, const std::vector<float>& rows, int upto, int width);
  void AdvanceFace(Pending& p);
  void AdvanceImu(Pending& p);
  void AdvanceDepth(Pending& p);
  // A depth frame's pixels in a crop as the dataset stores them, into scratch_ (the network's
  // latent and the trees' blocks are made from them).
  const float* FramePixels(const DepthFrame& f, const features::CropBox& crop);
  // The trees' blocks of a depth frame for a crop, from the cache or computed now (counted in
  // *computed).
  const std::vector<float>& TreeBlocks(const DepthFrame& f, const features::CropBox& crop, int* computed = nullptr);
  // The trees' depth slots of a window: each slot's blocks (nullptr for a gap).
  void TreeDepth(Pending& p, int* computed);
  // The branch's contribution, once `rows` (the window's count) have been run and it is not known yet.
  void Contribute(Sequence* s, model::Branch branch, int rows);
  // The depth LSTM's rows [latent, elapsed] per slot; returns the settled count; counts in
  // *at_decision the latents not computed before (nullptr: not counted).
  int DepthRows(Pending& p, std::vector<float>* rows, int* at_decision);
  // A depth frame's latent for a crop (and, for a depth_relative model, the window's first
  // frame, nullptr while it has not arrived), from the cache or computed now (counted in
  // *computed).
  const std::vector<float>& Latent(const DepthFrame& f, const DepthFrame* first, const features::CropBox& crop,
                                   int* computed = nullptr);
  // The arrival work of the Add call under way, when record_work and a window was or is open.
  void RecordWork(std::vector<double>* log, bool was_open);
  void Warm();
  void Observe(TimeNs stamp);
  void CountLate(TimeNs stamp, bool camera);
  void OnImuSample(const ImuSample& s);
  void DrainJoiner();  // the joined IMU samples that are complete, to OnImuSample
  void StartWindows(TimeNs onset);
  Decision Decide(Pending& p);
  std::vector<Decision> Collect(bool flushing);

  std::shared_ptr<const model::DeployedModel> deployed_;
  std::shared_ptr<model::ScriptedReachNet> model_;  // the network (network, blend); null for trees
  PredictorOptions o_;
  features::OnsetDetector detector_;
  ImuJoiner joiner_;
  std::deque<TimeNs> held_;  // stamps of Imu samples completed without field or pressure (recent)
  std::deque<FaceMesh> face_;
  std::deque<DepthFrame> depth_;
  std::deque<ImuSample> imu_;
  TimeNs newest_ = 0, newest_face_ = 0, newest_depth_ = 0, newest_imu_ = 0;
  bool seen_ = false;
  std::vector<std::unique_ptr<Pending>> pending_;
  std::vector<TimeNs> decided_onsets_;  // onsets with windows (recent), to ignore duplicates
  struct ClosedWindow {
    TimeNs onset, camera_until, imu_until;
  };
  std::vector<ClosedWindow> closed_;  // decided windows (recent): inputs for their slots are late
  PredictorCounters counters_;
  bool want_face_, want_imu_, want_depth_;  // the streams the model reads (the windows assemble them)
  bool net_face_, net_imu_, net_depth_;     // and those the network runs on as they arrive
  bool tree_face_ = false, tree_imu_ = false, tree_depth_ = false;  // the streams the trees read
  // Depth latents by (frame stamp, first frame's stamp or -1, crop x, y, width, height),
  // shared by every window.
  std::map<std::array<long long, 6>, std::vector<float>> latents_;
  std::array<long long, 6> first_key_{};  // the first frame whose pixels first_pixels_ holds
  std::vector<float> first_pixels_;
  std::vector<float> zero_latent_;  // a gap's (a zero row's) latent
  std::vector<float> tree_probs_;   // the trees' probabilities of a decision
  // The trees' blocks of depth frames by (frame stamp, -1, crop), shared by every window.
  std::map<std::array<long long, 6>, std::vector<float>> tree_blocks_;
  std::vector<float> scratch_;                     // one depth row
  std::chrono::steady_clock::time_point arrived_;  // entry of the latest Add call
  CpuClock arrived_cpu_;                           // and the scheduler's counters then
  bool arrived_since_poll_ = false;
  ArrivalWork work_;
};

// One sequence branch's forward LSTM direction, run as the window's rows arrive: the rows
// consumed so far and, per chunk of rows run together, the state after it and the rows'
// projections for the decision (ScriptedReachNet::Project).
struct StreamingPredictor::Impl::Sequence {
  int done = 0;             // rows run
  std::vector<float> rows;  // those rows, raw (done x width)
  struct Chunk {
    int end;
    torch::Tensor h, c;         // the state after the chunk's last row
    torch::Tensor rev_in, qkv;  // the direct decision's per-row projections (face, imu)
  };
  std::vector<Chunk> chunks;
  // The branch's contribution to the classifier (ScriptedReachNet::SequenceContribution,
  // DepthContribution), computed once the window's rows are all in; cleared when they change.
  torch::Tensor part;
  std::vector<float> laid;  // scratch: the window's rows as laid now
  // The per-row projections of all chunks, [done, ...].
  void Stacked(torch::Tensor* rev_in, torch::Tensor* qkv) const {
    std::vector<torch::Tensor> rs, qs;
    for (const auto& ch : chunks) {
      rs.push_back(ch.rev_in);
      qs.push_back(ch.qkv);
    }
    *rev_in = rs.size() == 1 ? rs[0] : torch::cat(rs, 0);
    *qkv = qs.size() == 1 ? qs[0] : torch::cat(qs, 0);
  }
};

struct StreamingPredictor::Impl::Pending {
  Pending(const features::FeatureOptions& o, TimeNs on, double w, int k, bool depth, bool face = true, bool imu = true)
      : onset(on), window_s(w), refinement(k), assembler(o, on, w, depth, face, imu) {}
  TimeNs onset;
  double window_s;
  int refinement;
  features::WindowAssembler assembler;
  Sequence face, imu, depth;  // depth: the LSTM over [latent, elapsed] rows
  // The trees' features of the window as its rows arrive (trees and blend); else null.
  std::unique_ptr<model::TreeWindowFeatures> trees;
};

namespace {
// The joiner waits for the field and pressure streams as long as the predictor waits for a
// silent stream: stall_s of Imu readings (at least 10).
size_t JoinerPending(const PredictorOptions& o) {
  const double n = std::ceil(o.stall_s * o.features.imu_hz);
  return n > 10 && n < 1e6 ? static_cast<size_t>(n) : 10;  // options are checked before use (IsValid)
}
}  // namespace

StreamingPredictor::Impl::Impl(std::shared_ptr<const model::DeployedModel> model, const PredictorOptions& o)
    : deployed_(std::move(model)),
      o_(o),
      detector_(o.onset),
      joiner_(JoinerPending(o), deployed_->config().ImuGroups()) {
  SettingProblem err;
  if (!o_.IsValid(&err)) throw InvalidSetting("predictor", err);
  RC_CHECK(deployed_ != nullptr, "no model");
  model_ = deployed_->network();
  const auto& c = deployed_->config();
  want_face_ = c.face;
  want_imu_ = c.imu;
  want_depth_ = c.depth;
  net_face_ = model_ && c.face;
  net_imu_ = model_ && c.imu;
  net_depth_ = model_ && c.depth;
  if (const model::TreeModel* t = deployed_->trees()) {
    tree_face_ = t->spec().face;
    tree_imu_ = t->spec().imu;
    tree_depth_ = t->spec().depth;
  }
  const std::string crop = c.depth ? features::DepthCropRule(o_.features) : std::string();
  if (!c.DepthCropMatches(crop)) {
    throw InputError(deployed_->path(), "depth_crop", model::ModelConfig::DepthCropText(c.depth_crop),
                     "the model learnt from depth frames cropped by another rule than this predictor's (" + crop +
                         "): extract the dataset again and train again");
  }
  if (net_depth_) {
    const torch::Tensor z = model_->DepthFrames(torch::zeros({1, c.depth_width * c.depth_height})).contiguous();
    zero_latent_.assign(z.data_ptr<float>(), z.data_ptr<float>() + z.numel());
  }
  Warm();
}

// The first calls of each piece are slow (TorchScript's profiling executor optimises the
// preparation methods over their first calls; buffers and thread pools start): make them
// now, with the shapes of a window, not on the first motion.
void StreamingPredictor::Impl::Warm() {
  if (const model::TreeModel* t = deployed_->trees()) {
    // The trees' features and walk of an empty window, a few times (first allocations).
    Pending p(o_.features, 0, o_.features.window_s, 0, want_depth_, want_face_, want_imu_);
    std::vector<float> probs(static_cast<size_t>(t->classes()));
    for (int round = 0; round < 3; ++round) {
      model::TreeWindowFeatures w(t->spec());
      const features::MotionFeatures f = p.assembler.Finish(/*depth_pixels=*/false);
      w.Face(f.face, f.face_frames);
      w.Imu(f.imu, f.imu_samples);
      w.Depth(std::vector<const float*>(static_cast<size_t>(f.depth_frames), nullptr));
      const model::FeatureMatrix& x = w.Features();
      t->PredictOne(x.values.data(), x.cols, probs.data());
    }
  }
  if (!model_) {
    counters_ = PredictorCounters();
    return;
  }
  const auto& c = model_->config();
  for (int round = 0; round < 3; ++round) {
    Pending p(o_.features, 0, o_.features.window_s, 0, want_depth_, want_face_, want_imu_);
    const int n_cam = features::CameraFramesInWindow(o_.features, p.window_s);
    const int n_imu = features::ImuSamplesInWindow(o_.features, p.window_s);
    model::ScriptedReachNet::Streamed s;
    auto run = [&](Sequence* q, model::Branch branch, int n, int width) {
      q->laid.assign(static_cast<size_t>(n) * width, 0.0f);
      for (int k = 0; k < n; ++k) {
        q->laid[static_cast<size_t>(k + 1) * width - 1] = 0.01f * static_cast<float>(k + 1);
        Advance(q, branch, q->laid, k + 1, width);
      }
    };
    if (c.face) {
      run(&p.face, model::Branch::kFace, n_cam, c.face_in);
      Contribute(&p.face, model::Branch::kFace, n_cam);
      s.face_part = p.face.part;
    }
    if (c.imu) {
      run(&p.imu, model::Branch::kImu, n_imu, c.imu_in);
      Contribute(&p.imu, model::Branch::kImu, n_imu);
      s.imu_part = p.imu.part;
    }
    if (c.depth) {
      for (int k = 0; k < 2; ++k) model_->DepthFrames(torch::zeros({1, c.depth_width * c.depth_height}));
      run(&p.depth, model::Branch::kDepth, n_cam, c.depth_latent + 1);
      Contribute(&p.depth, model::Branch::kDepth, n_cam);
      s.depth_part = p.depth.part;
    }
    model_->LogitsDirect(s);
  }
  counters_ = PredictorCounters();
}

void StreamingPredictor::Impl::Observe(TimeNs t) {
  arrived_ = std::chrono::steady_clock::now();
  arrived_cpu_ = ReadCpuClock();
  arrived_since_poll_ = true;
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
    latents_.clear();
    tree_blocks_.clear();
    detector_ = features::OnsetDetector(o_.onset);
    joiner_ = ImuJoiner(JoinerPending(o_), deployed_->config().ImuGroups());
    held_.clear();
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

void StreamingPredictor::Impl::CountLate(TimeNs t, bool camera) {
  for (const ClosedWindow& w : closed_) {
    if (t >= w.onset && t < (camera ? w.camera_until : w.imu_until)) {
      ++counters_.late_dropped;
      return;
    }
  }
}

namespace {
std::array<long long, 6> LatentKey(TimeNs stamp, TimeNs first, const features::CropBox& crop) {
  return {stamp, first, crop.x, crop.y, crop.width, crop.height};
}
}  // namespace

void StreamingPredictor::Impl::RecordWork(std::vector<double>* log, bool was_open) {
  if (!o_.record_work || !(was_open || !pending_.empty())) return;
  log->push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - arrived_).count());
}

void StreamingPredictor::Impl::Advance(Sequence* s, model::Branch branch, const std::vector<float>& rows, int upto,
                                       int width) {
  // Rows already run that no longer match (an out-of-order arrival filled a gap, or came
  // before them): back to the last chunk before the first change.
  const size_t w = static_cast<size_t>(width);
  int same = 0;
  const int limit = std::min(s->done, upto);
  while (same < limit &&
         std::equal(rows.begin() + same * w, rows.begin() + (same + 1) * w, s->rows.begin() + same * w)) {
    ++same;
  }
  if (same < s->done) {
    s->part = torch::Tensor();
    while (!s->chunks.empty() && s->chunks.back().end > same) s->chunks.pop_back();
    const int back = s->chunks.empty() ? 0 : s->chunks.back().end;
    counters_.recomputed += s->done - back;
    s->done = back;
    s->rows.resize(back * w);
  }
  if (upto <= s->done) return;
  s->part = torch::Tensor();
  s->rows.insert(s->rows.end(), rows.begin() + s->done * w, rows.begin() + upto * w);
  const torch::Tensor raw =
      torch::from_blob(const_cast<float*>(rows.data()) + s->done * w, {1, upto - s->done, width}, torch::kFloat);
  Sequence::Chunk ch;
  ch.end = upto;
  // The prepared rows and the forward outputs are needed here only: what the decision takes
  // from them (Project) is kept.
  torch::Tensor first;
  if (branch == model::Branch::kFace && model_->config().face_relative) {
    // The window's first row with landmarks (zeros while none has come): rows before it are
    // all zero, so their prepared rows are zero whatever the reference.
    first = torch::zeros({1, 1, width});
    for (int k = 0; k < upto; ++k) {
      const float* row = rows.data() + k * w;
      if (std::any_of(row, row + w - 1, [](float v) { return v != 0.0f; })) {
        first = torch::from_blob(const_cast<float*>(row), {1, 1, width}, torch::kFloat);
        break;
      }
    }
  }
  const torch::Tensor x = branch == model::Branch::kDepth ? raw : model_->Prepare(branch, raw, first);
  const torch::Tensor h = s->chunks.empty() ? torch::Tensor() : s->chunks.back().h;
  const torch::Tensor c = s->chunks.empty() ? torch::Tensor() : s->chunks.back().c;
  auto r = model_->Forward(branch, x, h, c);
  ch.h = std::move(r.h);
  ch.c = std::move(r.c);
  if (branch != model::Branch::kDepth) {
    auto pj = model_->Project(branch, x, r.out);
    ch.rev_in = std::move(pj.rev_in);
    ch.qkv = std::move(pj.qkv);
  }
  s->chunks.push_back(std::move(ch));
  s->done = upto;
}

void StreamingPredictor::Impl::Contribute(Sequence* s, model::Branch branch, int rows) {
  if (s->done < rows || s->part.defined() || s->chunks.empty()) return;
  if (branch == model::Branch::kDepth) {
    s->part = model_->DepthContribution(s->chunks.back().h);
    return;
  }
  torch::Tensor rev_in, qkv;
  s->Stacked(&rev_in, &qkv);
  s->part = model_->SequenceContribution(branch, rev_in, qkv);
}

void StreamingPredictor::Impl::AdvanceFace(Pending& p) {
  const int settled = p.assembler.FaceRows(&p.face.laid);
  if (net_face_) Advance(&p.face, model::Branch::kFace, p.face.laid, settled, features::kFaceFeature);
  if (tree_face_) {
    // Every slot (those to come laid as the decision lays them), and the columns made now.
    p.trees->Face(p.face.laid, features::CameraFramesInWindow(o_.features, p.window_s));
    p.trees->Prepare();
  }
}

void StreamingPredictor::Impl::AdvanceImu(Pending& p) {
  const int settled = p.assembler.ImuRows(&p.imu.laid);
  if (tree_imu_) p.trees->Imu(p.imu.laid, features::ImuSamplesInWindow(o_.features, p.window_s));
  if (!net_imu_) return;
  Advance(&p.imu, model::Branch::kImu, p.imu.laid, settled, features::kImuFeature);
  Contribute(&p.imu, model::Branch::kImu, features::ImuSamplesInWindow(o_.features, p.window_s));
}

const float* StreamingPredictor::Impl::FramePixels(const DepthFrame& f, const features::CropBox& crop) {
  const features::FeatureOptions& fo = o_.features;
  scratch_.resize(static_cast<size_t>(fo.DepthFeatureSize()));
  features::DepthFeature(f, crop, f.stamp, fo, scratch_.data());
  return scratch_.data();
}

const std::vector<float>& StreamingPredictor::Impl::TreeBlocks(const DepthFrame& f, const features::CropBox& crop,
                                                               int* computed) {
  const auto key = LatentKey(f.stamp, -1, crop);
  auto it = tree_blocks_.find(key);
  if (it != tree_blocks_.end()) return it->second;
  if (computed) ++*computed;
  std::vector<float> blocks(model::kTreeDepthBlocks);
  model::TreeDepthBlocks(FramePixels(f, crop), o_.features.depth_width, o_.features.depth_height, blocks.data());
  return tree_blocks_.emplace(key, std::move(blocks)).first->second;
}

void StreamingPredictor::Impl::TreeDepth(Pending& p, int* computed) {
  const features::CropBox crop = p.assembler.Crop();
  std::vector<const float*> slots;
  for (const auto& s : p.assembler.DepthSlots())
    slots.push_back(s.frame ? TreeBlocks(*s.frame, crop, computed).data() : nullptr);
  p.trees->Depth(slots);
}

const std::vector<float>& StreamingPredictor::Impl::Latent(const DepthFrame& f, const DepthFrame* first,
                                                           const features::CropBox& crop, int* computed) {
  const bool relative = model_->config().depth_relative;
  const auto key = LatentKey(f.stamp, relative && first ? first->stamp : -1, crop);
  auto it = latents_.find(key);
  if (it != latents_.end()) return it->second;
  if (computed) ++*computed;
  const features::FeatureOptions& fo = o_.features;
  const int64_t hw = static_cast<int64_t>(fo.depth_width) * fo.depth_height;
  const torch::Tensor pixels = torch::from_blob(const_cast<float*>(FramePixels(f, crop)), {1, hw}, torch::kFloat);
  torch::Tensor reference;
  if (relative && first) {
    const auto fk = LatentKey(first->stamp, -1, crop);
    if (fk != first_key_ || first_pixels_.empty()) {
      first_pixels_.resize(static_cast<size_t>(fo.DepthFeatureSize()));
      features::DepthFeature(*first, crop, first->stamp, fo, first_pixels_.data());
      first_key_ = fk;
    }
    reference = torch::from_blob(first_pixels_.data(), {1, hw}, torch::kFloat);
  }
  const torch::Tensor z = model_->DepthFrames(pixels, reference).contiguous();
  return latents_.emplace(key, std::vector<float>(z.data_ptr<float>(), z.data_ptr<float>() + z.numel())).first->second;
}

int StreamingPredictor::Impl::DepthRows(Pending& p, std::vector<float>* rows, int* at_decision) {
  const features::CropBox crop = p.assembler.Crop();
  const auto slots = p.assembler.DepthSlots();
  const size_t latent = zero_latent_.size(), width = latent + 1;
  rows->assign(slots.size() * width, 0.0f);
  int settled = 0;
  for (size_t k = 0; k < slots.size(); ++k) {
    float* row = rows->data() + k * width;
    if (const DepthFrame* f = slots[k].frame) {
      const std::vector<float>& z = Latent(*f, slots.empty() ? nullptr : slots[0].frame, crop, at_decision);
      std::copy(z.begin(), z.end(), row);
      settled = static_cast<int>(k) + 1;
    } else {
      std::copy(zero_latent_.begin(), zero_latent_.end(), row);
    }
    row[latent] = slots[k].elapsed;
  }
  return settled;
}

void StreamingPredictor::Impl::AdvanceDepth(Pending& p) {
  const int settled = DepthRows(p, &p.depth.laid, nullptr);
  Advance(&p.depth, model::Branch::kDepth, p.depth.laid, settled, static_cast<int>(zero_latent_.size()) + 1);
}

void StreamingPredictor::Impl::AddFace(const FaceMesh& m) {
  const bool open = !pending_.empty();
  Observe(m.stamp);
  CountLate(m.stamp, true);
  newest_face_ = std::max(newest_face_, m.stamp);
  face_.push_back(m);
  Trim(&face_, newest_ - SecondsToNs(o_.keep_s));
  for (auto& p : pending_) {
    p->assembler.AddFace(m);
    if ((net_face_ || tree_face_) && m.stamp >= p->onset) AdvanceFace(*p);
  }
  RecordWork(&work_.face, open);
}

void StreamingPredictor::Impl::AddDepth(const DepthFrame& f) {
  const bool open = !pending_.empty();
  Observe(f.stamp);
  CountLate(f.stamp, true);
  newest_depth_ = std::max(newest_depth_, f.stamp);
  depth_.push_back(f);
  const TimeNs cutoff = newest_ - SecondsToNs(o_.keep_s);
  Trim(&depth_, cutoff);
  while (!latents_.empty() && latents_.begin()->first[0] < cutoff) latents_.erase(latents_.begin());
  while (!tree_blocks_.empty() && tree_blocks_.begin()->first[0] < cutoff) tree_blocks_.erase(tree_blocks_.begin());
  for (auto& p : pending_) {
    p->assembler.AddDepth(f);
    if (!p->assembler.HasDepth(f.stamp)) continue;
    if (net_depth_) AdvanceDepth(*p);
    // The trees' blocks of the frame and the depth columns now, on its arrival, not at the decision.
    if (tree_depth_) {
      TreeDepth(*p, nullptr);
      p->trees->Prepare();
    }
  }
  RecordWork(&work_.depth, open);
}

void StreamingPredictor::Impl::OnImuSample(const ImuSample& s) {
  newest_imu_ = std::max(newest_imu_, s.stamp);
  imu_.push_back(s);
  Trim(&imu_, newest_ - SecondsToNs(o_.keep_s));
  for (auto& p : pending_) {
    p->assembler.AddImu(s);
    if ((net_imu_ || tree_imu_) && s.stamp >= p->onset) AdvanceImu(*p);
    // The camera branches' contributions once their windows are complete: here, in the next
    // IMU sample's work (every 10 ms), not in the camera frame's, which already carries the
    // frame's CNN and LSTM steps; the decision computes any still missing.
    const int n_cam = features::CameraFramesInWindow(o_.features, p->window_s);
    if (net_face_) Contribute(&p->face, model::Branch::kFace, n_cam);
    if (net_depth_) Contribute(&p->depth, model::Branch::kDepth, n_cam);
  }
  if (o_.detect_onsets) {
    if (const auto onset = detector_.Add(s)) {
      ++counters_.onsets_detected;
      StartWindows(*onset);
    }
  }
}

void StreamingPredictor::Impl::DrainJoiner() {
  ImuSample s;
  bool held = false;
  while (joiner_.Pop(&s, &held)) {
    if (held) {
      held_.push_back(s.stamp);
      if (held_.size() > 4096) held_.pop_front();
    }
    OnImuSample(s);
  }
}

void StreamingPredictor::Impl::AddImu(const ImuReading& r) {
  const bool open = !pending_.empty();
  Observe(r.stamp);
  CountLate(r.stamp, false);
  joiner_.AddImu(r);
  DrainJoiner();
  RecordWork(&work_.imu, open);
}

void StreamingPredictor::Impl::AddMag(const MagReading& m) {
  Observe(m.stamp);
  joiner_.AddMag(m);
  DrainJoiner();
}

void StreamingPredictor::Impl::AddPressure(const PressureReading& p) {
  Observe(p.stamp);
  joiner_.AddPressure(p);
  DrainJoiner();
}

void StreamingPredictor::Impl::StartWindows(TimeNs onset) {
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
    auto p = std::make_unique<Pending>(o_.features, onset, windows[k], static_cast<int>(k), want_depth_, want_face_,
                                       want_imu_);
    for (const auto& m : face_) p->assembler.AddFace(m);
    for (const auto& f : depth_) p->assembler.AddDepth(f);
    for (const auto& s : imu_) p->assembler.AddImu(s);
    if (const model::TreeModel* t = deployed_->trees())
      p->trees = std::make_unique<model::TreeWindowFeatures>(t->spec());
    // What arrived before the onset was known runs now, not at the decision.
    if (net_face_ || tree_face_) AdvanceFace(*p);
    if (net_imu_ || tree_imu_) AdvanceImu(*p);
    if (net_depth_) AdvanceDepth(*p);
    if (tree_depth_) TreeDepth(*p, nullptr);
    pending_.push_back(std::move(p));
  }
}

Decision StreamingPredictor::Impl::Decide(Pending& p) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  // The clock starts when the window's last input came in: the latest Add call's entry.
  const auto start = arrived_since_poll_ ? arrived_ : t0;
  const CpuClock start_cpu = arrived_since_poll_ ? arrived_cpu_ : ReadCpuClock();
  Decision d;
  d.onset = p.onset;
  d.observed_s = p.window_s;
  d.refinement = p.refinement;
  d.off_window = deployed_->info().window_s > 0 && !deployed_->info().Covers(p.window_s);
  d.window_end = p.assembler.window_end();
  d.last_input = newest_;
  d.partial = !p.assembler.Complete();
  {
    // A sample stamped before the window's last slot (N periods, less half a period) that
    // arrives from now on is late.
    const auto& fo = o_.features;
    const int n_cam = features::CameraFramesInWindow(fo, p.window_s),
              n_imu = features::ImuSamplesInWindow(fo, p.window_s);
    const TimeNs imu_until = p.onset + SecondsToNs((n_imu - 0.5) / fo.imu_hz);
    closed_.push_back({p.onset, p.onset + SecondsToNs((n_cam - 0.5) / fo.camera_hz), imu_until});
    // IMU rows completed with the field or pressure at hand, not waited for (they lagged by
    // more than stall_s): the window is not the one the recording holds.
    if (want_imu_) {
      const TimeNs from = p.onset - SecondsToNs(0.5 / fo.imu_hz);
      for (TimeNs h : held_) d.partial = d.partial || (h >= from && h <= imu_until);
    }
  }
  if (closed_.size() > 64) closed_.erase(closed_.begin());
  // No depth pixels: the network's depth rows are its latents, the trees' their blocks, both
  // computed as the frames arrived.
  const features::MotionFeatures f = p.assembler.Finish(/*depth_pixels=*/false);
  d.gaps = f.face_gaps + f.depth_gaps + f.imu_gaps;
  d.face_missing = f.face_missing;
  const auto& c = deployed_->config();
  model::ScriptedReachNet::Streamed s;
  const auto t1 = Clock::now();
  // What is left of the network: the rows not run yet (trailing gaps, a rerun after an
  // out-of-order arrival), the depth frames not seen on arrival, then the decision.
  // A branch whose window was complete before has its contribution ready (Contribute).
  auto finish = [&](Sequence* q, model::Branch branch, const std::vector<float>& rows, int n, int width,
                    torch::Tensor* part) {
    Advance(q, branch, rows, n, width);
    Contribute(q, branch, n);
    *part = q->part;
  };
  if (net_face_) finish(&p.face, model::Branch::kFace, f.face, f.face_frames, c.face_in, &s.face_part);
  if (net_imu_) finish(&p.imu, model::Branch::kImu, f.imu, f.imu_samples, c.imu_in, &s.imu_part);
  if (net_depth_) {
    std::vector<float> depth_rows;
    DepthRows(p, &depth_rows, &d.depth_at_decision);
    finish(&p.depth, model::Branch::kDepth, depth_rows, f.depth_frames, static_cast<int>(zero_latent_.size()) + 1,
           &s.depth_part);
  }
  torch::Tensor net_probs;
  if (model_) net_probs = torch::softmax(model_->LogitsDirect(s), 1);
  // Trees and blend: the trees on the window's features, kept as its rows came (what changed
  // or is left is computed now: the rows laid at the decision are every slot's).
  d.probabilities.resize(deployed_->classes().size());
  const float* net = nullptr;
  torch::Tensor net_float;
  if (net_probs.defined()) {
    net_float = net_probs.to(torch::kFloat).contiguous();
    net = net_float.data_ptr<float>();
  }
  if (const model::TreeModel* t = deployed_->trees()) {
    if (tree_face_) p.trees->Face(f.face, f.face_frames);
    if (tree_imu_) p.trees->Imu(f.imu, f.imu_samples);
    if (tree_depth_) TreeDepth(p, &d.depth_at_decision);
    const model::FeatureMatrix& x = p.trees->Features();
    tree_probs_.resize(d.probabilities.size());
    t->PredictOne(x.values.data(), x.cols, tree_probs_.data());
    deployed_->MixOne(net, tree_probs_.data(), d.probabilities.data());
  } else {
    std::copy(net, net + d.probabilities.size(), d.probabilities.begin());
  }
  const auto t2 = Clock::now();
  d.top = static_cast<int>(std::max_element(d.probabilities.begin(), d.probabilities.end()) - d.probabilities.begin());
  d.region = deployed_->classes().at(static_cast<size_t>(d.top));
  d.confidence = d.probabilities[static_cast<size_t>(d.top)];
  if (d.probabilities.size() == 9) {
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        d.row[i] += d.probabilities[static_cast<size_t>(3 * i + j)];
        d.column[j] += d.probabilities[static_cast<size_t>(3 * i + j)];
      }
    }
  }
  d.arrival_ms = std::chrono::duration<double, std::milli>(t0 - start).count();
  d.convert_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
  d.infer_ms = std::chrono::duration<double, std::milli>(t2 - t1).count();
  d.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  const CpuClock end_cpu = ReadCpuClock();
  d.cpu_ms = static_cast<double>(end_cpu.thread_cpu_ns - start_cpu.thread_cpu_ns) / 1e6;
  d.preemptions = end_cpu.involuntary_switches - start_cpu.involuntary_switches;
  return d;
}

std::vector<Decision> StreamingPredictor::Impl::Collect(bool flushing) {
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
  arrived_since_poll_ = false;
  return out;
}

std::vector<Decision> StreamingPredictor::Impl::Flush() {
  joiner_.Flush();
  DrainJoiner();
  return Collect(true);
}

StreamingPredictor::StreamingPredictor(std::shared_ptr<const model::DeployedModel> model, const PredictorOptions& o)
    : impl_(std::make_unique<Impl>(std::move(model), o)) {}
StreamingPredictor::~StreamingPredictor() = default;
void StreamingPredictor::AddFace(const FaceMesh& m) { impl_->AddFace(m); }
void StreamingPredictor::AddDepth(const DepthFrame& f) { impl_->AddDepth(f); }
void StreamingPredictor::AddImu(const ImuReading& r) { impl_->AddImu(r); }
void StreamingPredictor::AddMag(const MagReading& m) { impl_->AddMag(m); }
void StreamingPredictor::AddPressure(const PressureReading& p) { impl_->AddPressure(p); }
void StreamingPredictor::SetOnset(TimeNs onset) { impl_->StartWindows(onset); }
std::vector<Decision> StreamingPredictor::Poll() { return impl_->Collect(false); }
std::vector<Decision> StreamingPredictor::Flush() { return impl_->Flush(); }
const PredictorCounters& StreamingPredictor::counters() const { return impl_->counters_; }
const ArrivalWork& StreamingPredictor::work_ms() const { return impl_->work_; }
const std::vector<std::string>& StreamingPredictor::classes() const { return impl_->deployed_->classes(); }

std::string LackingImuChannels(const model::ModelConfig& c, bool has_mag, bool has_pressure, const TopicMap& topics) {
  if (!c.imu) return "";
  const unsigned want = c.ImuGroups();
  std::string lacking;
  if ((want & kImuMag) && !has_mag) lacking += "mag (" + topics.mag + ")";
  if ((want & kImuPressure) && !has_pressure)
    lacking += (lacking.empty() ? "" : ", ") + ("pressure (" + topics.pressure + ")");
  return lacking;
}

}  // namespace reachcast::realtime
