// The network's training loop (trainer.h): options checked, normalisation from the training
// part, epochs with augmentation and early stopping on validation macro-F1, checkpoints that
// resume, restarts from a plateau, and distributed data parallelism across ranks.
#include "reachcast/train/trainer.h"
#include "reachcast/core/json_text.h"

#include <torch/cuda.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <tuple>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/io/files.h"
#include "reachcast/core/rng.h"
#include "reachcast/train/metrics.h"
#include "augment.h"

namespace fs = std::filesystem;

namespace reachcast::train {

std::string DeviceProblem(const std::string& device, bool distributed) {
  try {
    const torch::Device d(device);
    if (!d.is_cpu() && !d.is_cuda()) return "expected cpu, cuda or cuda:N";
    if (d.is_cuda() && !torch::cuda::is_available()) {
      return "no CUDA device (this LibTorch was built without CUDA or sees no GPU; Debian's libtorch is built for "
             "the CPU only)";
    }
    if (d.is_cuda() && d.has_index() && d.index() >= static_cast<int>(torch::cuda::device_count())) {
      return "there are " + std::to_string(torch::cuda::device_count()) + " CUDA devices";
    }
    if (!d.is_cpu() && distributed) return "data-parallel training (Gloo) runs on the CPU";
  } catch (const c10::Error&) {
    return "expected cpu, cuda or cuda:N";
  }
  return "";
}

std::string ParseDevice(const std::string& text, const std::string& file, const std::string& field) {
  if (const std::string why = DeviceProblem(text, false); !why.empty()) throw InputError(file, field, text, why);
  return text;
}

bool TrainOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (epochs < 1) return fail("epochs", epochs, "at least 1");
  if (batch_size < 1) return fail("batch_size", batch_size, "at least 1");
  if (!(learning_rate >= 0)) return fail("learning_rate", learning_rate, "must be positive (0: the preset's)");
  if (min_epochs < 0) return fail("min_epochs", min_epochs, "must be >= 0");
  if (!(weight_decay >= 0)) return fail("weight_decay", weight_decay, "must be >= 0");
  if (!(modality_dropout >= 0 && modality_dropout < 1))
    return fail("modality_dropout", modality_dropout, "must be in [0, 1)");
  if (patience < 1) return fail("patience", patience, "at least 1");
  if (plateau_restarts < 0) return fail("plateau_restarts", plateau_restarts, "must be >= 0");
  if (!(val_fraction > 0 && val_fraction < 0.5)) return fail("val_fraction", val_fraction, "must be in (0, 0.5)");
  if (threads < 1) return fail("threads", threads, "at least 1");
  if (anytime && !(anytime_min_s > 0)) return fail("anytime_min_s", anytime_min_s, "must be positive");
  if (!(camera_hz > 0) || !(imu_hz > 0)) return fail("camera_hz/imu_hz", camera_hz, "rates must be positive");
  if (augment && !augmentation.IsValid(error)) return false;
  if (const std::string why = DeviceProblem(device, distributed.enabled()); !why.empty()) {
    if (error) *error = {"device", device, why};
    return false;
  }
  SettingProblem derr;
  if (!distributed.IsValid(&derr)) {
    if (error) *error = derr.Within("distributed");
    return false;
  }
  return true;
}

double PresetLearningRate(const model::ModelConfig& c) { return c.preset == model::Preset::kCompact ? 3e-3 : 1e-3; }

namespace {

// [B, T]: the rows of each window, inside its length, that hold landmarks (any coordinate
// non-zero).
torch::Tensor RowsWithLandmarks(const model::Batch& b) {
  const int64_t T = b.face.size(1);
  const auto present = b.face.narrow(2, 0, b.face.size(2) - 1).abs().sum(2) > 0;
  if (!b.face_lengths.defined()) return present;
  return present.logical_and(torch::arange(T).unsqueeze(0) < b.face_lengths.unsqueeze(1));
}

// The spread of landmark displacements from each window's first row with landmarks, per
// coordinate x, y, z, over the rows with landmarks (a face_relative model's scale: the
// dataset's spread of positions includes where each person sits).
std::vector<double> RelativeFaceSd(const model::Batch& b) {
  const int64_t B = b.face.size(0), T = b.face.size(1), coords = b.face.size(2) - 1;
  const auto xyz = b.face.narrow(2, 0, coords);
  const auto present = RowsWithLandmarks(b);
  const auto first = model::FirstRowWithReading(xyz);
  const auto d = (xyz - first).reshape({B * T, coords / 3, 3}).index({present.reshape({B * T})}).reshape({-1, 3});
  std::vector<double> sd(3, 1.0);
  if (d.size(0) < 2) return sd;
  const auto s = d.to(torch::kDouble).std(0);
  for (int64_t k = 0; k < 3; ++k) {
    const double v = s[k].item<double>();
    if (std::isfinite(v) && v > 1e-9) sd[static_cast<size_t>(k)] = v;
  }
  return sd;
}

// The mean and spread of every landmark coordinate (x, y, z of landmark 0, then 1, ...)
// over the training windows' rows with landmarks: a positions model's scale. The dataset's
// per-axis figures pool all landmarks, so they hold the face's own extent (each landmark sits
// several of those SDs from the mean, and what a reach changes is a small part of the input);
// per coordinate, the head's turn is what varies. A coordinate that does not vary keeps the
// dataset's SD for its axis.
std::pair<std::vector<double>, std::vector<double>> PerLandmarkFaceStats(const model::Batch& b,
                                                                         const std::vector<double>& axis_sd) {
  const int64_t B = b.face.size(0), T = b.face.size(1), coords = b.face.size(2) - 1;
  const auto xyz = b.face.narrow(2, 0, coords);
  const auto present = RowsWithLandmarks(b);
  const auto rows = xyz.reshape({B * T, coords}).index({present.reshape({B * T})}).to(torch::kDouble);
  std::vector<double> mean(static_cast<size_t>(coords), 0.0), sd(static_cast<size_t>(coords), 1.0);
  for (int64_t k = 0; k < coords; ++k) sd[static_cast<size_t>(k)] = axis_sd.size() == 3 ? axis_sd[k % 3] : 1.0;
  if (rows.size(0) < 2) return {mean, sd};
  const auto m = rows.mean(0).contiguous(), s = rows.std(0).contiguous();
  const double* mp = m.data_ptr<double>();
  const double* sp = s.data_ptr<double>();
  for (int64_t k = 0; k < coords; ++k) {
    if (std::isfinite(mp[k])) mean[static_cast<size_t>(k)] = mp[k];
    if (std::isfinite(sp[k]) && sp[k] > 1e-9) sd[static_cast<size_t>(k)] = sp[k];
  }
  return {mean, sd};
}

}  // namespace

namespace {

// The checkpoint of a run: one folder (model, optimizer, best model, state) replaced whole
// after each epoch, so a kill at any moment leaves the previous epoch's checkpoint intact.
struct Checkpoint {
  std::string dir;  // empty: none
  std::string In(const char* name) const { return (fs::path(dir) / name).string(); }
  bool Exists() const { return !dir.empty() && fs::exists(In("state.json")); }
  // The attempt (0: the first initialisation) the checkpoint belongs to.
  int Attempt() const {
    const nlohmann::json st = ReadJsonFile(In("state.json"), "cannot read the checkpoint's state");
    return st.value("attempt", 0);
  }

  // Loads a finished epoch's state into r, opt and best; returns the epoch to start from.
  int Resume(TrainResult* r, torch::optim::Adam* opt, model::ReachNet* best, int* since_best) const {
    const nlohmann::json st = ReadJsonFile(In("state.json"), "cannot read the checkpoint's state");
    r->net->CopyFrom(*model::ReachNetImpl::Load(In("model.pt")), In("model.pt"));
    (*best)->CopyFrom(*model::ReachNetImpl::Load(In("best.pt")), In("best.pt"));
    try {
      torch::load(*opt, In("optim.pt"));
    } catch (const c10::Error& e) {
      throw InputError(In("optim.pt"), "optimizer", "",
                       std::string("cannot load the checkpoint (of another network?): ") + e.what_without_backtrace());
    }
    r->best_epoch = st.at("best_epoch");
    r->best_val_macro_f1 = st.at("best_val_macro_f1");
    *since_best = st.at("since_best");
    for (const auto& e : st.at("log")) {
      EpochLog l{e.at(0), e.at(1), e.at(2), e.at(3)};
      if (e.size() >= 6) l.val_loss = e[4], l.learning_rate = e[5];  // older checkpoints have four
      r->log.push_back(l);
    }
    r->resumed = true;
    return st.at("epoch").get<int>() + 1;
  }

  void Write(int epoch, const TrainResult& r, torch::optim::Adam& opt, const model::ReachNet& best, int since_best,
             const model::ModelConfig& config, int attempt) const {
    AtomicDirectory out(dir, [](const std::string& p) { return fs::exists(fs::path(p) / "state.json"); });
    WriteFileAtomic(out / "model.pt", r.net->Serialized());
    WriteFileAtomic(out / "optim.pt", model::Serialized(opt));
    WriteFileAtomic(out / "best.pt", best->Serialized());
    nlohmann::json st = {{"epoch", epoch},
                         {"best_epoch", r.best_epoch},
                         {"best_val_macro_f1", r.best_val_macro_f1},
                         {"since_best", since_best},
                         {"attempt", attempt},
                         {"config", config.ToJson()},
                         {"log", nlohmann::json::array()}};
    for (const auto& l : r.log) {
      st["log"].push_back({l.epoch, l.loss, l.val_macro_f1, l.seconds, l.val_loss, l.learning_rate});
    }
    WriteFileAtomic(out / "state.json", JsonText(st, out / "state.json", 1));
    out.Commit();
  }
};

// The network for a run: its normalisation (RunNormalization) and its modality dropout.
model::ReachNet NewNetwork(const model::ModelConfig& config, const TrainOptions& o, const dataset::Normalization& n) {
  model::ReachNet net(config);
  net->SetNormalization(n.imu_mean, n.imu_sd, n.face_mean, n.face_sd, n.depth_mean, n.depth_sd);
  net->modality_dropout = o.modality_dropout;
  return net;
}

// Class weights: inverse frequency in the training motions, mean 1.
torch::Tensor ClassWeights(const TensorSet& train, int num_classes) {
  auto counts = torch::bincount(train.data.labels, {}, num_classes).to(torch::kFloat).clamp_min(1);
  auto weights = (1.0 / counts);
  return weights * (num_classes / weights.sum());
}

// The epoch's batches draw from these, in this order, so that a resumed run draws what an
// uninterrupted one would.
struct EpochDraws {
  Rng prefix, augment;
  EpochDraws(uint64_t seed, int epoch)
      : prefix(StreamSeed(seed, Stream::kPrefix, {static_cast<uint64_t>(epoch)})),
        augment(StreamSeed(seed, Stream::kAugment, {static_cast<uint64_t>(epoch)})) {}
};

// One batch of training motions: these rows, an anytime prefix of them, augmented, and this
// rank's share of it when the training is data-parallel.
TensorSet TrainingBatch(const TensorSet& train, const std::vector<int64_t>& rows, const TrainOptions& o,
                        const dataset::Normalization& norm, double anytime_lo, double horizon,
                        const ProcessGroup* group, EpochDraws* draws) {
  TensorSet batch;
  if (!o.anytime) {
    batch = train.Select(rows);
  } else {
    const double t = anytime_lo + (horizon - anytime_lo) * draws->prefix.Uniform();
    Observation ob = ObserveSeconds(t, o.camera_hz, o.imu_hz);
    ob.camera_rows = std::min<int>(ob.camera_rows, static_cast<int>(train.camera_rows()));
    ob.imu_rows = std::min<int>(ob.imu_rows, static_cast<int>(train.imu_rows()));
    batch = train.Prefix(ob).Select(rows);  // cut first: copies only the rows used
  }
  if (o.augment) batch.data = Augment(batch.data, o.augmentation, norm, o.camera_hz, o.imu_hz, &draws->augment);
  if (group) {
    // This rank's share of the batch: rows rank, rank + world, ...
    std::vector<int64_t> mine;
    for (int64_t i = group->rank(); i < batch.size(); i += group->world_size()) mine.push_back(i);
    if (mine.empty()) mine.push_back(0);  // a last batch smaller than the world: repeat a row
    batch = batch.Select(mine);
  }
  return batch;
}

// One optimiser step on a batch (gradients averaged over the ranks); returns the loss.
double TrainStep(model::ReachNet& net, torch::optim::Adam& opt, const TensorSet& batch, const torch::Tensor& weights,
                 ProcessGroup* group) {
  opt.zero_grad();
  const model::Batch on = batch.data.To(net->device());
  auto loss = torch::nn::functional::cross_entropy(net->forward(on), on.labels,
                                                   torch::nn::functional::CrossEntropyFuncOptions().weight(weights));
  loss.backward();
  if (group) {
    std::vector<torch::Tensor> grads;
    for (auto& p : net->parameters()) {
      if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
      grads.push_back(p.grad());
    }
    group->AverageInPlace(grads);
    std::vector<torch::Tensor> l{loss.detach().reshape({1}).clone()};
    group->AverageInPlace(l);
    loss = l[0].squeeze();
  }
  opt.step();
  return loss.item<double>();
}

// The validation macro-F1 that picks the epoch; anytime models are judged on the mean over
// four prefixes (a quarter of the window up to all of it).
// The validation part's macro-F1 and cross-entropy (anytime: the means over four observed
// lengths, a quarter of the window to all of it).
struct ValidationScore {
  double macro_f1 = 0, loss = 0;
};
ValidationScore ScoreOn(model::ReachNet& net, const TensorSet& s) {
  const torch::Tensor probs = PredictProbabilities(net, s);
  const torch::Tensor p = probs.argmax(1);
  std::vector<int> truth, pred;
  for (int64_t i = 0; i < s.size(); ++i) {
    truth.push_back(static_cast<int>(s.data.labels[i].item<int64_t>()));
    pred.push_back(static_cast<int>(p[i].item<int64_t>()));
  }
  ValidationScore v;
  v.macro_f1 =
      Evaluate(truth, pred, std::vector<std::string>(static_cast<size_t>(net->config.num_classes), "")).macro_f1;
  v.loss =
      -probs.gather(1, s.data.labels.to(torch::kLong).reshape({-1, 1})).clamp_min(1e-12).log().mean().item<double>();
  return v;
}
ValidationScore Validate(model::ReachNet& net, const TensorSet& val, bool anytime) {
  if (!val.size()) return {};
  if (!anytime) return ScoreOn(net, val);
  ValidationScore sum;
  for (int q = 1; q <= 4; ++q) {
    Observation ob;
    ob.camera_rows = std::max<int>(1, static_cast<int>(val.camera_rows() * q / 4));
    ob.imu_rows = std::max<int>(1, static_cast<int>(val.imu_rows() * q / 4));
    const ValidationScore v = ScoreOn(net, val.Prefix(ob));
    sum.macro_f1 += v.macro_f1 / 4;
    sum.loss += v.loss / 4;
  }
  return sum;
}

// Every rank starts from rank 0's weights.
void StartFromRankZero(model::ReachNet& net, ProcessGroup* group) {
  std::vector<torch::Tensor> params;
  torch::NoGradGuard g;
  for (auto& p : net->parameters()) params.push_back(p.data());
  group->BroadcastInPlace(params);
}

// The cosine schedule's rate: a function of the epoch alone, so a resumed run sets what an
// uninterrupted one would.
void SetCosineRate(torch::optim::Adam* opt, double lr0, int epoch, int epochs) {
  const double lr = 0.5 * lr0 * (1 + std::cos(M_PI * (epoch - 1) / std::max(1, epochs)));
  for (auto& g : opt->param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
}

// One pass over the training motions in this epoch's shuffled order (drawn from
// order_rng): the mean loss of its batches.
double TrainEpoch(model::ReachNet& net, torch::optim::Adam& opt, const TensorSet& train, const TrainOptions& o,
                  const dataset::Normalization& norm, const torch::Tensor& weights, int epoch, Rng* order_rng,
                  ProcessGroup* group) {
  // Dropout's generator, seeded per epoch so that a resumed run draws what an uninterrupted one would.
  torch::manual_seed(StreamSeed(o.seed, Stream::kTorchGenerator, {static_cast<uint64_t>(epoch)}) >> 1);
  // Anytime prefixes are drawn from [anytime_lo, horizon]: the stored window, in seconds.
  const double horizon = std::max(static_cast<double>(train.camera_rows()) / o.camera_hz,
                                  static_cast<double>(train.imu_rows()) / o.imu_hz);
  const double anytime_lo = std::min(o.anytime_min_s, horizon);
  net->train();
  EpochDraws draws(o.seed, epoch);
  std::vector<int64_t> order(static_cast<size_t>(train.size()));
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
  for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[order_rng->Below(i)]);
  double loss_sum = 0;
  int batches = 0;
  for (size_t b = 0; b < order.size(); b += static_cast<size_t>(o.batch_size)) {
    const std::vector<int64_t> rows(order.begin() + static_cast<long>(b),
                                    order.begin() + static_cast<long>(std::min(order.size(), b + o.batch_size)));
    const TensorSet batch = TrainingBatch(train, rows, o, norm, anytime_lo, horizon, group, &draws);
    loss_sum += TrainStep(net, opt, batch, weights, group);
    ++batches;
  }
  return loss_sum / std::max(1, batches);
}

// The training windows with each landmark row in its own reference (a face_per_frame
// model's input before the standardisation), or as they are.
model::Batch LandmarksAsTheNetworkTakesThem(const model::ModelConfig& config, const model::Batch& b) {
  if (!config.face_per_frame) return b;
  model::Batch out = b;
  out.face = model::FaceRowsInOwnFrame(b.face);
  return out;
}

// The median over the training rows with landmarks of their RMS distance from their own
// mean: a face_per_frame model's unit in the recordings' units (pixels, metres).
double MedianLandmarkSpread(const model::Batch& b) {
  const int64_t B = b.face.size(0), T = b.face.size(1), coords = b.face.size(2) - 1;
  const auto p = b.face.narrow(2, 0, coords).reshape({B * T, coords / 3, 3}).to(torch::kDouble);
  const auto r = (p - p.mean(1, true)).pow(2).sum(2).mean(1).sqrt().index({RowsWithLandmarks(b).reshape({B * T})});
  if (r.numel() == 0) return 1.0;
  const double m = r.median().item<double>();
  return std::isfinite(m) && m > 1e-12 ? m : 1.0;
}

}  // namespace

dataset::Normalization RunNormalization(const model::ModelConfig& config, const TensorSet& train,
                                        const dataset::Normalization& norm) {
  dataset::Normalization n = norm;
  if (!config.face) return n;
  const model::Batch b = LandmarksAsTheNetworkTakesThem(config, train.data);
  // In a row's own reference a coordinate that does not vary falls back to 1 (the dataset's
  // per-axis SD is in the recordings' units).
  const std::vector<double> axis_sd = config.face_per_frame ? std::vector<double>(3, 1.0) : norm.face_sd;
  if (config.face_relative) {
    n.face_sd = RelativeFaceSd(b);
  } else {
    std::tie(n.face_mean, n.face_sd) = PerLandmarkFaceStats(b, axis_sd);
  }
  return n;
}

dataset::Normalization AugmentationUnits(const model::ModelConfig& config, const TensorSet& train,
                                         const dataset::Normalization& scale) {
  dataset::Normalization n = scale;
  if (!config.face || !config.face_per_frame) return n;
  const double spread = MedianLandmarkSpread(train.data);
  for (double& v : n.face_sd) v *= spread;
  return n;
}

namespace {

// The training loss of the initial plateau, where the network outputs the class prior
// whatever the input: 0.99 ln(classes).
double PlateauLoss(int num_classes) { return 0.99 * std::log(static_cast<double>(num_classes)); }

// Whether a fit's training loss never went below PlateauLoss.
bool NeverLeftPlateau(const std::vector<EpochLog>& log, int num_classes) {
  const double plateau = PlateauLoss(num_classes);
  for (const EpochLog& e : log) {
    if (!(e.loss >= plateau)) return false;
  }
  return !log.empty();
}

// One initialisation's fit (Train): the network's normalisation `scale` and the augmentation's
// noise unit are the run's, whatever the attempt. With may_give_up, a fit still on the initial
// plateau at epoch min_epochs stops there and sets *stuck. resume: continue the checkpoint's epochs.
TrainResult TrainAttempt(const model::ModelConfig& config, const TrainOptions& o, const TensorSet& train,
                         const TensorSet& val, const dataset::Normalization& scale,
                         const dataset::Normalization& noise_unit, const Checkpoint& ckpt, const EpochFn& on_epoch,
                         int attempt, bool resume, bool may_give_up, bool* stuck) {
  torch::manual_seed(o.seed);
  TrainResult r;
  r.net = NewNetwork(config, o, scale);
  const torch::Device device(o.device);
  r.net->to(device);  // before the optimiser takes the parameters
  std::unique_ptr<ProcessGroup> group;
  if (o.distributed.enabled()) {
    group = std::make_unique<ProcessGroup>(o.distributed);
    StartFromRankZero(r.net, group.get());
  }
  const bool writes = !group || group->rank() == 0;
  const double lr0 = o.learning_rate > 0 ? o.learning_rate : PresetLearningRate(config);
  torch::optim::Adam opt(r.net->parameters(), torch::optim::AdamOptions(lr0).weight_decay(o.weight_decay));
  const torch::Tensor weights = ClassWeights(train, config.num_classes).to(device);

  int start = 1, since_best = 0;
  model::ReachNet best = model::ReachNet(config);
  best->to(device);
  if (resume && ckpt.Exists()) start = ckpt.Resume(&r, &opt, &best, &since_best);
  Rng order_rng(StreamSeed(o.seed, Stream::kEpochOrder));
  for (int epoch = 1; epoch < start; ++epoch) {  // replay the shuffles of finished epochs
    for (int64_t i = train.size(); i > 1; --i) order_rng.Below(static_cast<uint64_t>(i));
  }
  // A cosine schedule runs to its end (stopping early would leave the rate high); the best
  // epoch on validation is still the one kept.
  for (int epoch = start; epoch <= o.epochs && (since_best < o.patience || epoch <= o.min_epochs || o.cosine_schedule);
       ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    if (o.cosine_schedule) SetCosineRate(&opt, lr0, epoch, o.epochs);
    EpochLog e;
    e.epoch = epoch;
    e.loss = TrainEpoch(r.net, opt, train, o, noise_unit, weights, epoch, &order_rng, group.get());
    e.learning_rate = static_cast<torch::optim::AdamOptions&>(opt.param_groups()[0].options()).lr();
    const ValidationScore v = Validate(r.net, val, o.anytime);
    e.val_macro_f1 = v.macro_f1;
    e.val_loss = v.loss;
    e.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.log.push_back(e);
    if (e.val_macro_f1 > r.best_val_macro_f1) {
      r.best_val_macro_f1 = e.val_macro_f1;
      r.best_epoch = epoch;
      since_best = 0;
      best->CopyFrom(*r.net);
    } else {
      ++since_best;
    }
    if (on_epoch) on_epoch(e);
    if (!ckpt.dir.empty() && writes) ckpt.Write(epoch, r, opt, best, since_best, config, attempt);
    if (may_give_up && epoch >= o.min_epochs && NeverLeftPlateau(r.log, config.num_classes)) {
      *stuck = true;
      break;
    }
  }
  r.net = best;  // the epoch with the best validation macro-F1
  r.net->to(torch::kCPU);
  r.net->eval();
  return r;
}

}  // namespace

TrainResult Train(const model::ModelConfig& config, const TrainOptions& o, const TensorSet& train, const TensorSet& val,
                  const dataset::Normalization& norm, const std::string& checkpoint, const EpochFn& on_epoch) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting("train", err);
  if (train.size() == 0) throw InputError("train", "motions", "0", "no training motions");
  torch::set_num_threads(o.threads);
  // The network's scale is also the unit of the augmentation's noise (in the recordings'
  // units, where the network takes landmarks in each row's own reference).
  const dataset::Normalization scale = RunNormalization(config, train, norm);
  const dataset::Normalization noise_unit = AugmentationUnits(config, train, scale);
  // A checkpoint continues the attempt it was written by (the same seed, the same draws).
  const Checkpoint ckpt{checkpoint.empty() ? "" : checkpoint + ".ckpt"};
  int attempt = ckpt.Exists() ? ckpt.Attempt() : 0;
  bool resume = true;
  for (;; ++attempt, resume = false) {
    TrainOptions oa = o;
    if (attempt > 0) oa.seed = StreamSeed(o.seed, Stream::kRestart, {static_cast<uint64_t>(attempt)});
    const bool may_give_up = attempt < o.plateau_restarts && o.min_epochs >= 1 && !o.distributed.enabled();
    bool stuck = false;
    TrainResult r =
        TrainAttempt(config, oa, train, val, scale, noise_unit, ckpt, on_epoch, attempt, resume, may_give_up, &stuck);
    if (!stuck) {
      r.restarts = attempt;
      return r;
    }
    spdlog::warn(
        "training loss {:.4f} after {} epochs: still on the initial plateau (0.99 ln {} = {:.4f}); starting "
        "over from a new initialisation ({} of at most {})",
        r.log.back().loss, r.log.size(), config.num_classes, PlateauLoss(config.num_classes), attempt + 1,
        o.plateau_restarts);
  }
}

}  // namespace reachcast::train
