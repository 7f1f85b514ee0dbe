// Tests of training and the protocol: folds, the recipe search, resumed runs, the tree baseline,
// early prediction and two-rank distributed training.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <unistd.h>

#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "reachcast/train/run_artefacts.h"
#include "reachcast/train/comparison.h"
#include "reachcast/core/build_info.h"
#include "reachcast/core/error.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/io/csv.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "reachcast/sim/simulator.h"
#include "reachcast/train/baseline.h"
#include "reachcast/train/early.h"
#include "reachcast/train/metrics.h"
#include "reachcast/train/run.h"
#include "reachcast/train/seeds.h"
#include "reachcast/train/trainer.h"
#include "augment.h"
#include <fstream>
#include <nlohmann/json.hpp>
#include "test_util.h"
#include "folds.h"
#include "records.h"
#include "options_json.h"
#include "recipe_search.h"

namespace reachcast::train {
namespace {

using testing_util::ScratchDir;

// A simulated study of `participants` people x 1 set, extracted without depth (fast) into the
// test process's fixture folder `name` (its recordings in rec/, the dataset in ds/).
dataset::DatasetInfo SimulatedFixture(const std::string& name, int participants) {
  const std::string d = testing_util::ProcessFixtureDir(name);
  sim::SimConfig c;
  c.participants = participants;
  c.sets = 1;
  c.seed = 9;
  c.depth_mode = sim::DepthMode::kNfovBinned;
  sim::RunStudy(c, d + "/rec");
  dataset::ExtractOptions o;
  o.recordings = d + "/rec";
  o.depth = false;
  dataset::ExtractDataset(o, d + "/ds");
  return dataset::LoadDatasetInfo(d + "/ds");
}

// A small simulated dataset: 2 participants x 1 set.
const dataset::DatasetInfo& Data() {
  static const dataset::DatasetInfo info = SimulatedFixture("trainer_fixture", 2);
  return info;
}

// Four people, made once per test process.
const dataset::DatasetInfo& FourPeople() {
  static const dataset::DatasetInfo info = SimulatedFixture("four_people", 4);
  return info;
}

// A copy of Data()'s dataset in `to`, its dataset.json's motions rewritten by `rewrite`.
void CopyOfDataWithMotions(const std::filesystem::path& to, const std::function<void(nlohmann::json*)>& rewrite) {
  std::filesystem::copy(Data().dir, to, std::filesystem::copy_options::recursive);
  nlohmann::json ds;
  std::ifstream(to / "dataset.json") >> ds;
  rewrite(&ds.at("motions"));
  std::ofstream(to / "dataset.json") << ds.dump(1);
}

// Data()'s recordings extracted again with other windows, into ds_<name>.
dataset::DatasetInfo ExtractAgain(const std::string& name, double window_s, double window_fraction) {
  const std::string d = testing_util::ProcessFixtureDir("trainer_fixture");
  Data();  // the recordings
  dataset::ExtractOptions o;
  o.recordings = d + "/rec";
  o.depth = false;
  o.features.window_s = window_s;
  o.features.window_fraction = window_fraction;
  dataset::ExtractDataset(o, d + "/ds_" + name);
  return dataset::LoadDatasetInfo(d + "/ds_" + name);
}

// The same recordings with windows as long as the motions (early prediction).
const dataset::DatasetInfo& LongData() {
  static const dataset::DatasetInfo info = ExtractAgain("long", 2.6, 0.0);
  return info;
}

model::ModelConfig Compact(const std::string& modalities) {
  model::ModelConfig c = model::ModelConfig::For(model::Preset::kCompact);
  std::string err;
  c.SetModalities(model::ParseModalities(modalities));
  return c;
}

struct Split {
  TensorSet train, val;
};
// Every fifth motion for validation.
Split MakeSplit(const model::ModelConfig& c, const dataset::DatasetInfo& info = Data()) {
  std::vector<size_t> tr, va;
  for (size_t i = 0; i < info.motions.size(); ++i) (i % 5 == 0 ? va : tr).push_back(i);
  return {LoadTensors(info, tr, c), LoadTensors(info, va, c)};
}

TEST(Trainer, SameSeedSameModelOnCpu) {
  const auto c = Compact("imu");
  const Split s = MakeSplit(c);
  TrainOptions o;
  o.epochs = 3;
  const TrainResult a = Train(c, o, s.train, s.val, Data().normalization);
  const TrainResult b = Train(c, o, s.train, s.val, Data().normalization);
  ASSERT_EQ(a.log.size(), 3u);
  for (size_t i = 0; i < a.log.size(); ++i) EXPECT_EQ(a.log[i].loss, b.log[i].loss);
  auto na = a.net, nb = b.net;
  EXPECT_TRUE(torch::equal(PredictProbabilities(na, s.val), PredictProbabilities(nb, s.val)));
}

TEST(Trainer, ResumesAfterAnInterruptionAsIfUninterrupted) {
  ScratchDir dir("ckpt");
  const auto c = Compact("face,imu");
  const Split s = MakeSplit(c);
  TrainOptions o;
  o.epochs = 4;
  o.patience = 100;
  const TrainResult full = Train(c, o, s.train, s.val, Data().normalization);
  o.epochs = 2;  // "interrupted" after two epochs
  Train(c, o, s.train, s.val, Data().normalization, dir / "run");
  EXPECT_TRUE(std::filesystem::exists(dir / "run.ckpt/model.pt"));
  EXPECT_TRUE(std::filesystem::exists(dir / "run.ckpt/state.json"));
  EXPECT_FALSE(std::filesystem::exists(dir / "run.ckpt.partial"));
  o.epochs = 4;
  const TrainResult resumed = Train(c, o, s.train, s.val, Data().normalization, dir / "run");
  EXPECT_TRUE(resumed.resumed);
  ASSERT_EQ(resumed.log.size(), 4u);
  for (size_t i = 0; i < 4; ++i) EXPECT_NEAR(resumed.log[i].loss, full.log[i].loss, 1e-6) << i;
}

// A fit whose training loss never leaves the initial plateau (here: a learning rate too small
// to move it) by epoch min_epochs starts over from a new initialisation, at most
// plateau_restarts times; the last attempt runs its course, and its checkpoint says which it is.
TEST(Trainer, AFitStillOnTheInitialPlateauStartsOverFromANewInitialisation) {
  ScratchDir dir("plateau");
  const auto c = Compact("imu");
  const Split s = MakeSplit(c);
  TrainOptions o;
  o.epochs = 3;
  o.min_epochs = 2;
  o.patience = 100;
  o.learning_rate = 1e-12;
  const TrainResult stuck = Train(c, o, s.train, s.val, Data().normalization, dir / "run");
  EXPECT_EQ(stuck.restarts, 2);
  ASSERT_EQ(stuck.log.size(), 3u);  // the last attempt's epochs
  for (const EpochLog& e : stuck.log) EXPECT_GE(e.loss, 0.99 * std::log(9.0));
  const auto state = nlohmann::json::parse(std::ifstream(dir / "run.ckpt/state.json"));
  EXPECT_EQ(state.at("attempt").get<int>(), 2);
  // Another initialisation: not the first attempt's network.
  o.plateau_restarts = 0;
  const TrainResult once = Train(c, o, s.train, s.val, Data().normalization);
  EXPECT_EQ(once.restarts, 0);
  auto a = stuck.net, b = once.net;
  EXPECT_FALSE(torch::equal(PredictProbabilities(a, s.val), PredictProbabilities(b, s.val)));
  // A fit that learns is not started over.
  o = TrainOptions{};
  o.epochs = 6;
  o.min_epochs = 6;  // this fixture's IMU network leaves the plateau by its fifth epoch
  const TrainResult learns = Train(c, o, s.train, s.val, Data().normalization);
  EXPECT_EQ(learns.restarts, 0);
  ASSERT_EQ(learns.log.size(), 6u);
  EXPECT_LT(learns.log.back().loss, 0.99 * std::log(9.0));
  o.plateau_restarts = -1;
  EXPECT_THROW(Train(c, o, s.train, s.val, Data().normalization), InputError);
}

// Landmark positions are standardised per landmark coordinate over the training rows with
// landmarks (the dataset's per-axis figures pool the face's own extent); relative landmarks
// keep one SD per axis, of the displacements.
TEST(Trainer, LandmarkPositionsAreStandardisedPerLandmarkCoordinate) {
  auto c = Compact("face");
  const Split s = MakeSplit(c);
  TrainOptions o;
  o.epochs = 1;
  const TrainResult r = Train(c, o, s.train, s.val, Data().normalization);
  const auto mean = r.net->module().attr("face_mean").toTensor().to(torch::kDouble);
  const auto sd = r.net->module().attr("face_sd").toTensor().to(torch::kDouble);
  const int64_t coords = c.face_in - 1;
  ASSERT_EQ(mean.sizes(), (std::vector<int64_t>{coords / 3, 3}));
  const auto& f = s.train.data.face;
  const auto rows = f.narrow(2, 0, coords).reshape({-1, coords});
  const auto present = rows.abs().sum(1) > 0;
  const auto used = rows.index({present}).to(torch::kDouble);
  ASSERT_GT(used.size(0), 10);
  EXPECT_LT((mean.reshape({-1}) - used.mean(0)).abs().max().item<double>(), 1e-6);
  EXPECT_LT(((sd.reshape({-1}) - used.std(0)).abs() / used.std(0)).max().item<double>(), 1e-4);
  // Landmarks differ: one SD for all of them would not be these.
  EXPECT_GT(sd.max().item<double>(), 1.5 * sd.min().item<double>());

  c.face_relative = true;
  const TrainResult rel = Train(c, o, s.train, s.val, Data().normalization);
  const auto rsd = rel.net->module().attr("face_sd").toTensor();
  for (int64_t k = 0; k < 3; ++k) {
    EXPECT_TRUE(torch::equal(rsd.select(1, k), rsd.select(1, k)[0].expand({coords / 3}))) << "axis " << k;
  }
  // A normalisation of another size is refused with what it expected.
  model::ReachNet n(Compact("face"));
  try {
    n->SetNormalization({}, {}, {0, 0}, {1, 1}, 0, 1);
    FAIL() << "accepted 2 values";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("face_mean"), std::string::npos) << e.what();
  }
}

// Landmarks in each row's own reference (face_per_frame): the network's statistics are those
// of the rows as it takes them, centred on their mean and divided by their RMS spread.
TEST(Trainer, PerFrameLandmarksAreStandardisedAsTheNetworkTakesThem) {
  auto c = Compact("face");
  c.face_per_frame = true;
  const Split s = MakeSplit(c);
  const int64_t coords = c.face_in - 1;
  const dataset::Normalization n = RunNormalization(c, s.train, Data().normalization);
  const auto& f = s.train.data.face;
  const auto present = f.narrow(2, 0, coords).abs().sum(2) > 0;
  const auto rows = model::LandmarksInOwnFrame(f.narrow(2, 0, coords)).reshape({-1, coords});
  const auto used = rows.index({present.reshape({-1})}).to(torch::kDouble);
  ASSERT_GT(used.size(0), 10);
  ASSERT_EQ(static_cast<int64_t>(n.face_mean.size()), coords);
  const auto mean = torch::tensor(n.face_mean, torch::kDouble), sd = torch::tensor(n.face_sd, torch::kDouble);
  EXPECT_LT((mean - used.mean(0)).abs().max().item<double>(), 1e-6);
  EXPECT_LT(((sd - used.std(0)).abs() / used.std(0)).max().item<double>(), 1e-4);
  // In its own reference each row's landmarks average to zero on every axis.
  EXPECT_LT(mean.reshape({-1, 3}).sum(0).abs().max().item<double>(), 1e-3);
  // The augmentation's unit: the network's SDs times the rows' median spread about their mean.
  const auto p = f.narrow(2, 0, coords).reshape({-1, coords / 3, 3}).index({present.reshape({-1})}).to(torch::kDouble);
  const double spread = (p - p.mean(1, true)).pow(2).sum(2).mean(1).sqrt().median().item<double>();
  ASSERT_GT(spread, 0);
  const dataset::Normalization u = AugmentationUnits(c, s.train, n);
  for (size_t k = 0; k < n.face_sd.size(); ++k) ASSERT_NEAR(u.face_sd[k], n.face_sd[k] * spread, 1e-9 * spread) << k;
  c.face_per_frame = false;
  EXPECT_EQ(AugmentationUnits(c, s.train, n).face_sd, n.face_sd);
}

// The augmentation's noise is in the network's own units: noise 0.5 moves every landmark
// coordinate by half of the SD the network divides it by (per landmark coordinate for
// positions, per axis for relative landmarks), not by half of the dataset's pooled per-axis SD.
TEST(Trainer, AugmentationNoiseIsInTheNetworksUnits) {
  for (const auto& [relative, per_frame] : {std::pair{false, false}, {true, false}, {false, true}}) {
    SCOPED_TRACE(per_frame ? "per frame" : relative ? "relative" : "positions");
    auto c = Compact("face");
    c.face_relative = relative;
    c.face_per_frame = per_frame;
    const Split s = MakeSplit(c);
    TrainOptions o;
    o.epochs = 1;
    const TrainResult r = Train(c, o, s.train, s.val, Data().normalization);
    const auto net_sd = r.net->module().attr("face_sd").toTensor().to(torch::kDouble).reshape({-1});
    const dataset::Normalization scale = RunNormalization(c, s.train, Data().normalization);
    ASSERT_EQ(static_cast<int64_t>(scale.face_sd.size()), relative ? 3 : net_sd.size(0));
    for (int64_t k = 0; k < net_sd.size(0); ++k) {
      ASSERT_NEAR(scale.face_sd[static_cast<size_t>(k) % scale.face_sd.size()], net_sd[k].item<double>(), 1e-6) << k;
    }
    // The noise is added to the recordings' values: in each row's own reference the network's
    // SDs are back in pixels or metres through the rows' median spread.
    const dataset::Normalization n = AugmentationUnits(c, s.train, scale);
    AugmentOptions a;
    a.stretch = 0;
    a.shift_s = 0;
    a.scale = 0;
    a.noise = 0.5;
    Rng rng(7);
    const model::Batch& b = s.train.data;
    const model::Batch out = Augment(b, a, n, 15, 100, &rng);
    const int64_t coords = c.face_in - 1;
    const auto present = b.face.narrow(2, 0, coords).abs().sum(2) > 0;
    auto as_taken = [&](const torch::Tensor& f) {
      const auto xyz = f.narrow(2, 0, coords);
      return per_frame ? model::LandmarksInOwnFrame(xyz) : xyz;
    };
    const auto moved = (as_taken(out.face) - as_taken(b.face)).reshape({-1, coords}).index({present.reshape({-1})});
    ASSERT_GT(moved.size(0), 100);
    const auto in_units = (moved.to(torch::kDouble).std(0) / net_sd);
    EXPECT_NEAR(in_units.mean().item<double>(), 0.5, per_frame ? 0.05 : 0.02);
    EXPECT_LT((in_units - 0.5).abs().max().item<double>(), per_frame ? 0.25 : 0.15);
  }
}

TEST(Trainer, LossFallsAndMetricsAreComputed) {
  const auto c = Compact("imu");
  const Split s = MakeSplit(c);
  TrainOptions o;
  o.epochs = 20;
  o.batch_size = 8;
  o.learning_rate = 3e-3;
  o.patience = 100;
  const TrainResult r = Train(c, o, s.train, s.val, Data().normalization);
  EXPECT_LT(r.log.back().loss, r.log.front().loss - 0.1);
  auto net = r.net;
  const auto p = PredictProbabilities(net, s.train).argmax(1);
  std::vector<int> truth, pred;
  for (int64_t i = 0; i < s.train.size(); ++i) {
    truth.push_back(static_cast<int>(s.train.data.labels[i].item<int64_t>()));
    pred.push_back(static_cast<int>(p[i].item<int64_t>()));
  }
  const Metrics m = Evaluate(truth, pred, Data().classes);
  EXPECT_GT(m.top1, 1.0 / 9.0);  // it fits its training data better than chance
}

// Windows of 40 % of each motion differ in length; they are padded and masked, train, and
// each window's probabilities in a padded batch are those it gets alone.
TEST(Trainer, FractionWindowsOfDifferentLengthsTrain) {
  const dataset::DatasetInfo info = ExtractAgain("fraction", 0.5, 0.4);
  const auto c = Compact("face,imu");
  const Split split = MakeSplit(c, info);
  const TensorSet &train = split.train, &val = split.val;
  ASSERT_TRUE(train.data.imu_lengths.defined());
  EXPECT_LT(train.data.imu_lengths.min().item<int64_t>(), train.data.imu_lengths.max().item<int64_t>());
  TrainOptions o;
  o.epochs = 6;
  o.min_epochs = 6;
  o.patience = 100;
  TrainResult r = Train(c, o, train, val, info.normalization);
  ASSERT_EQ(r.log.size(), 6u);
  for (const EpochLog& e : r.log) EXPECT_TRUE(std::isfinite(e.loss));
  EXPECT_LT(r.log.back().loss, r.log.front().loss);
  const torch::Tensor batched = PredictProbabilities(r.net, val, 64);
  for (int64_t i = 0; i < val.size(); i += 3) {
    const torch::Tensor one = PredictProbabilities(r.net, val.Select({i}), 1);
    EXPECT_LT((one[0] - batched[i]).abs().max().item<float>(), 1e-5) << i;
  }
}

// The classical peer's features: rows a shorter window lacks are missing (NaN), summaries
// are over the window's own rows.
TEST(Baseline, FeaturesOfWindowsOfDifferentLengths) {
  model::ModelConfig c = Compact("imu");
  c.imu_in = 3;  // two channels + elapsed
  TensorSet s;
  s.data.imu = torch::zeros({2, 4, 3});
  for (int64_t r = 0; r < 4; ++r) {
    s.data.imu[0][r][0] = static_cast<float>(r);       // 0 1 2 3
    s.data.imu[1][r][0] = static_cast<float>(10 * r);  // 0 10 | padding
    s.data.imu[0][r][2] = s.data.imu[1][r][2] = 0.01f * static_cast<float>(r);
  }
  s.data.imu[1][2][0] = 99.0f;  // padding: must not be read
  s.data.imu_lengths = torch::tensor(std::vector<int64_t>{4, 2}, torch::kLong);
  s.data.labels = torch::tensor(std::vector<int64_t>{0, 1}, torch::kLong);
  const FeatureMatrix f = BaselineFeatures(s, c);
  ASSERT_EQ(f.rows, 2u);
  // 4 rows x 3 channels, then 5 summaries x 3 channels.
  ASSERT_EQ(f.cols, 4u * 3 + 5 * 3);
  auto col = [&](const std::string& name) {
    const auto it = std::find(f.names.begin(), f.names.end(), name);
    EXPECT_NE(it, f.names.end()) << name;
    return static_cast<size_t>(it - f.names.begin());
  };
  EXPECT_EQ(f.values[col("imu.row3.ch0")], 3.0f);
  EXPECT_TRUE(std::isnan(f.values[f.cols + col("imu.row2.ch0")]));
  EXPECT_EQ(f.values[f.cols + col("imu.row1.ch0")], 10.0f);
  EXPECT_FLOAT_EQ(f.values[col("imu.ch0.mean")], 1.5f);
  EXPECT_FLOAT_EQ(f.values[f.cols + col("imu.ch0.mean")], 5.0f);
  EXPECT_FLOAT_EQ(f.values[f.cols + col("imu.ch0.max")], 10.0f);
  EXPECT_FLOAT_EQ(f.values[f.cols + col("imu.ch0.last_minus_first")], 10.0f);
}

// With face_per_frame the trees' landmark features are those of each row in its own
// reference, as such a network takes them; without it, of the rows as recorded.
TEST(Baseline, PerFrameLandmarksAreFeaturesOfTheRowsInTheirOwnReference) {
  model::ModelConfig c = Compact("face");
  c.face_in = 3 * 5 + 1;  // five landmarks + elapsed
  torch::manual_seed(2);
  TensorSet s;
  s.data.face = torch::rand({2, 4, c.face_in}) * 100;
  s.data.labels = torch::tensor(std::vector<int64_t>{0, 1}, torch::kLong);
  TensorSet own = s;
  own.data.face = s.data.face.clone();
  own.data.face.narrow(2, 0, 15).copy_(model::LandmarksInOwnFrame(s.data.face.narrow(2, 0, 15)));
  const FeatureMatrix raw = BaselineFeatures(s, c), expected = BaselineFeatures(own, c);
  c.face_per_frame = true;
  const FeatureMatrix per_frame = BaselineFeatures(s, c);
  ASSERT_EQ(per_frame.names, expected.names);
  EXPECT_EQ(per_frame.values, expected.values);
  EXPECT_NE(per_frame.values, raw.values);
}

// Trees on the same folds and metrics as the networks: they learn the simulated IMU windows.
TEST(Baseline, LearnsOnThePapersProtocolAndWritesItsFiles) {
  ScratchDir dir("baseline");
  BaselineOptions o;
  o.dataset = Data().dir;
  o.modalities = model::ParseModalities("imu");
  o.folds = 2;
  o.rounds = 30;
  const RunSummary s = RunBaseline(o, dir / "xgb");
  EXPECT_EQ(s.folds.size(), 2u);
  EXPECT_GT(s.test.n, 0);
  EXPECT_GT(s.test.top1, 0.3);  // chance: 1/9
  for (const char* f : {"metrics.json", "predictions.csv", "cv_folds.csv", "confusion.png"}) {
    EXPECT_TRUE(std::filesystem::exists(dir.path() / "xgb" / f)) << f;
  }
  // Same seed, same result.
  const RunSummary again = RunBaseline(o, dir / "xgb2");
  EXPECT_EQ(again.test.top1, s.test.top1);
  o.protocol = Protocol::kLopo;
  const RunSummary l = RunBaseline(o, dir / "xgb_lopo");
  EXPECT_EQ(l.folds.size(), 2u);  // two participants
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "xgb_lopo/lopo.csv"));
  o.rounds = 0;
  EXPECT_THROW(RunBaseline(o, dir / "bad"), InputError);
}

// A short run of the protocol on the fixture: these modalities, these CV folds, 2 epochs.
RunOptions ShortRun(const std::string& modalities, int folds) {
  RunOptions o;
  o.dataset = Data().dir;
  o.modalities = model::ParseModalities(modalities);
  o.folds = folds;
  o.train.epochs = 2;
  return o;
}

// One epoch of --model auto on the imu fixture with 2 folds, decisions at 0.5 s, in `protocol`.
RunOptions ShortAutoRun(Protocol protocol) {
  RunOptions o = ShortRun("imu", 2);
  o.train.epochs = 1;
  o.observe_s = 0.5;
  o.protocol = protocol;
  o.model = ModelChoice::kAuto;
  return o;
}

// The files a run of `protocol` writes its folds' and test figures to.
std::vector<std::string> FoldFiles(Protocol protocol) {
  return protocol == Protocol::kLopo ? std::vector<std::string>{"metrics.json", "lopo.csv"}
                                     : std::vector<std::string>{"metrics.json", "cv_folds.csv", "predictions.csv"};
}

// --model auto: the network, the trees and their blend fitted, one chosen on validation folds
// of the training split; every candidate's scores and the reason recorded, and the artefact
// holds what the run says it deployed, at the window it was trained on.
TEST(Protocol, AutoChoosesAmongTheCandidatesAndRecordsWhy) {
  ScratchDir dir("auto");
  RunOptions o = ShortRun("imu", 2);
  o.observe_s = 0.5;
  o.model = ModelChoice::kAuto;
  // The run says first what it compares, and reports each fit as it starts (k of the n it
  // planned: a network and trees per fold and validation fold), its epochs and its trees'
  // rounds.
  std::vector<std::string> lines;
  std::vector<RunProgress> events;
  const RunSummary s = RunProtocol(
      o, dir / "run", [&](const std::string& l) { lines.push_back(l); },
      [&](const RunProgress& p) { events.push_back(p); });
  ASSERT_FALSE(lines.empty());
  EXPECT_EQ(lines.front().rfind("comparing the network, the gradient-boosted trees and their blend", 0), 0u)
      << lines.front();
  ASSERT_FALSE(events.empty());
  const size_t fits = events.front().fits;
  EXPECT_GE(fits, 6u);  // two folds and the final fit, each a network and trees
  size_t last = 0;
  bool epochs = false, rounds = false;
  for (const RunProgress& e : events) {
    EXPECT_EQ(e.fits, fits);
    EXPECT_GE(e.fit, last);  // counted up, once each
    EXPECT_LE(e.fit, fits);
    last = e.fit;
    epochs |= e.what.rfind("network ", 0) == 0 && e.detail.find(" epoch ") != std::string::npos;
    rounds |= e.what.rfind("trees ", 0) == 0 && e.detail.find("round 200/200") != std::string::npos;
  }
  EXPECT_EQ(last, fits);  // every planned fit made
  EXPECT_TRUE(epochs);
  EXPECT_TRUE(rounds);
  ASSERT_EQ(s.candidates.size(), 3u);
  for (const char* name : {"network", "trees", "blend"}) {
    const CandidateSummary* c = s.Candidate(name);
    ASSERT_NE(c, nullptr) << name;
    EXPECT_EQ(c->folds.size(), 2u) << name;
    EXPECT_EQ(c->test.n, s.test.n) << name;
  }
  ASSERT_NE(s.Candidate(s.deployed), nullptr) << s.deployed;
  // The deployed model's test figures are its candidate's.
  EXPECT_DOUBLE_EQ(s.Candidate(s.deployed)->test.macro_f1, s.test.macro_f1);
  EXPECT_NE(s.Report().find("deployed: " + s.deployed), std::string::npos) << s.Report();
  nlohmann::json m;
  std::ifstream(dir / "run/metrics.json") >> m;
  EXPECT_EQ(m["model_choice"], "auto");
  EXPECT_EQ(m["deployed"]["deployed"], s.deployed);
  EXPECT_FALSE(m["deployed"]["reason"].get<std::string>().empty());
  EXPECT_TRUE(m["deployed"].contains("gain_over_trees")) << m["deployed"].dump();
  EXPECT_EQ(m["candidates"].size(), 3u);
  const model::DeployedModel a(dir / "run/reachnet.ts.pt");
  EXPECT_EQ(std::string(model::DeployKindName(a.info().kind)), s.deployed);
  EXPECT_DOUBLE_EQ(a.info().window_s, 0.5);
  // The artefact holds a network where it deploys one; model.pt is the final fit's network
  // candidate, written whether deployed or not.
  EXPECT_EQ(a.info().HasNetwork(), s.deployed != "trees") << s.deployed;
  EXPECT_TRUE(std::filesystem::exists(dir / "run/model.pt"));
  // evaluate runs the artefact: the test split's figures again.
  EXPECT_EQ(EvaluateRun(dir / "run", "", "test", dir / "eval").confusion, s.test.confusion);
}

// The paper protocol's model is for the people it was trained on (its test split holds their
// other motions): its choice is made on the run's own cross-validation folds, as that split is
// drawn, from the candidates' predictions of those folds (pooled, the same figures the folds
// report), and the final fit makes no validation fits of its own; each cross-validation fold is
// then judged by the choice the other folds make (nested). For new people (--recipe-for
// new-people) it chooses on validation folds of its own (of whole participants where there are
// three or more), with their fits, and every fold reports that choice.
TEST(Protocol, ThePaperProtocolChoosesOnItsCrossValidationFoldsForTheSamePeople) {
  ScratchDir dir("choice_cv");
  auto final_validation_checkpoints = [](const std::filesystem::path& run) {
    size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(run)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("final.val", 0) == 0 && e.path().extension() == ".ckpt") ++n;
    }
    return n;
  };
  RunOptions o = ShortAutoRun(Protocol::kPaper);
  const RunSummary s = RunProtocol(o, dir / "seen");
  nlohmann::json m;
  std::ifstream(dir / "seen/metrics.json") >> m;
  const auto& chosen = m.at("deployed");
  EXPECT_EQ(chosen.at("validation"),
            "2 cross-validation folds of the training split (other motions of the same people, as the test split "
            "holds)");
  EXPECT_EQ(chosen.at("scored"), "pooled");
  // Each candidate's validation is its folds' predictions pooled.
  for (const char* name : {"network", "trees"}) {
    const CandidateSummary* c = s.Candidate(name);
    ASSERT_NE(c, nullptr) << name;
    std::vector<int> truth, predicted;
    for (const Metrics& f : c->folds) {
      truth.insert(truth.end(), f.truth.begin(), f.truth.end());
      predicted.insert(predicted.end(), f.predicted.begin(), f.predicted.end());
    }
    const Metrics pooled = Evaluate(truth, predicted, Data().classes);
    EXPECT_DOUBLE_EQ(chosen.at("validation_scores").at(name).at("macro_f1").get<double>(), pooled.macro_f1) << name;
    EXPECT_DOUBLE_EQ(chosen.at("validation_scores").at(name).at("top1").get<double>(), pooled.top1) << name;
  }
  EXPECT_EQ(final_validation_checkpoints(dir / "seen"), 0u);
  // Each fold is judged by the choice the other fold made (nested), recorded per fold; its
  // figures are those of the candidate it deployed on that fold (the blend at that choice's weight).
  EXPECT_NE(m.at("cv").at("deployed_chosen").get<std::string>().find("nested"), std::string::npos);
  ASSERT_EQ(s.fold_deployed.size(), 2u);
  EXPECT_EQ(m.at("cv").at("deployed_per_fold"), s.fold_deployed);
  for (size_t i = 0; i < 2; ++i) {
    const std::string kind = s.fold_deployed[i].substr(0, s.fold_deployed[i].find(' '));
    const CandidateSummary* c = s.Candidate(kind);
    ASSERT_NE(c, nullptr) << s.fold_deployed[i];
    EXPECT_EQ(s.folds[i].confusion, c->folds[i].confusion) << s.fold_deployed[i];
  }
  std::ifstream folds_csv(dir / "seen/cv_folds.csv");
  std::string header;
  std::getline(folds_csv, header);
  EXPECT_EQ(header, "fold,n,top1,ovr_accuracy,macro_precision,macro_recall,macro_f1,deployed");
  o.recipe_for = RecipeFor::kNewPeople;
  RunProtocol(o, dir / "new");
  std::ifstream(dir / "new/metrics.json") >> m;
  // (the fixture's two people: each validates the candidates fitted on the other)
  EXPECT_EQ(m.at("deployed").at("validation"),
            "2 folds of whole participants (one person each: two training participants)");
  EXPECT_EQ(final_validation_checkpoints(dir / "new"), 2u);
  // Chosen on folds of whole participants, every cross-validation fold deploys that choice.
  EXPECT_EQ(m.at("cv").at("deployed_chosen"), "the final fit's choice on every fold");
}

// A fusion whose first stream says nothing of the class (the fixture's face windows dealt to
// other motions) falls back to its IMU's trees alone, which validate better than the trees on
// both streams: the choice says so, the artefact's trees read the IMU alone, and evaluate,
// running the artefact, gives the run's test figures.
TEST(Protocol, AFusionDeploysItsBestStreamsTreesWhenTheyValidateBetter) {
  ScratchDir dir("streams");
  CopyOfDataWithMotions(dir / "ds", [](nlohmann::json* motions) {
    std::vector<nlohmann::json> face;
    for (const auto& m : *motions) face.push_back(m.at("face"));
    for (size_t i = 0; i < motions->size(); ++i) (*motions)[i]["face"] = face[(i * 7 + 3) % face.size()];
  });
  RunOptions o = ShortRun("face,imu", 2);  // its cross-validation folds report the same trees
  o.dataset = dir / "ds";
  o.observe_s = 0.5;
  o.train.epochs = 1;
  o.model = ModelChoice::kAuto;
  const RunSummary s = RunProtocol(o, dir / "run");
  nlohmann::json m;
  std::ifstream(dir / "run/metrics.json") >> m;
  const auto& chosen = m.at("deployed");
  ASSERT_EQ(chosen.at("trees_streams"), "imu") << chosen.dump();
  const auto& by = chosen.at("trees_streams_validation");
  EXPECT_GT(by.at("imu").at("macro_f1").get<double>(), by.at("all").at("macro_f1").get<double>()) << by.dump();
  EXPECT_NE(chosen.at("reason").get<std::string>().find("trees of imu alone"), std::string::npos);
  ASSERT_EQ(s.folds.size(), 2u);
  if (s.deployed == "trees") {
    // The folds' deployed figures are the IMU trees', not the trees on both streams.
    bool differs = false;
    for (size_t i = 0; i < 2; ++i) differs |= s.folds[i].confusion != s.Candidate("trees")->folds[i].confusion;
    EXPECT_TRUE(differs);
  }
  // What each fold deployed is one CSV field, its stream named where its trees are one stream's.
  std::ifstream folds_csv(dir / "run/cv_folds.csv");
  size_t rows = 0;
  for (std::string line; std::getline(folds_csv, line); ++rows)
    EXPECT_EQ(std::count(line.begin(), line.end(), ','), 7) << line;
  EXPECT_EQ(rows, 3u);
  for (const std::string& d : s.fold_deployed) {
    if (d.find("trees of") != std::string::npos) EXPECT_NE(d.find("trees of imu"), std::string::npos) << d;
  }
  const model::DeployedModel a(dir / "run/reachnet.ts.pt");
  ASSERT_NE(a.trees(), nullptr) << s.deployed;
  EXPECT_FALSE(a.trees()->spec().face);
  EXPECT_TRUE(a.trees()->spec().imu);
  EXPECT_EQ(EvaluateRun(dir / "run", "", "test", dir / "eval").confusion, s.test.confusion);
}

// A run asked for its trees as the baseline's run (what a comparison does) writes the files
// RunBaseline writes for the same options, byte for byte, in both protocols: the trees are
// fitted once, not a second time beside the network.
TEST(Protocol, TheRunsTreesAreTheBaselineFoldForFold) {
  ScratchDir dir("trees_run");
  for (Protocol protocol : {Protocol::kPaper, Protocol::kLopo}) {
    RunOptions o = ShortAutoRun(protocol);
    const std::string tag(ProtocolName(protocol));
    o.trees_run = dir / ("written_" + tag);
    std::vector<std::string> log;
    const RunSummary s = RunProtocol(o, dir / ("run_" + tag), [&](const std::string& l) { log.push_back(l); });
    ASSERT_TRUE(s.trees_run) << tag;
    const RunSummary b = RunBaseline(BaselineFor(o), dir / ("fitted_" + tag));
    EXPECT_EQ(s.trees_run->folds.size(), b.folds.size()) << tag;
    for (size_t i = 0; i < b.folds.size(); ++i) EXPECT_EQ(s.trees_run->folds[i].confusion, b.folds[i].confusion);
    EXPECT_EQ(s.trees_run->test.confusion, b.test.confusion) << tag;
    EXPECT_DOUBLE_EQ(s.trees_run->cv_macro_f1.mean, b.cv_macro_f1.mean) << tag;
    // The choice is scored as the protocol scores: per participant when leaving one out.
    nlohmann::json m;
    std::ifstream(dir / ("run_" + tag + "/metrics.json")) >> m;
    if (protocol == Protocol::kLopo) {
      for (const auto& p : m.at("participants")) EXPECT_EQ(p.at("choice").at("scored"), "per participant");
      // The fixture's two people: each left-out person's model is chosen on the other one's
      // motions alone, which the choice, metrics.json and the log say is not across people.
      for (const auto& p : m.at("participants")) {
        EXPECT_NE(p.at("choice").at("validation").get<std::string>().find("not across people"), std::string::npos);
      }
      EXPECT_EQ(
          std::count_if(log.begin(), log.end(),
                        [](const std::string& l) { return l.find("one training participant") != std::string::npos; }),
          2)
          << tag;
      // lopo.csv says what each person's model deployed in cv_folds.csv's words (a blend with
      // its weight), one field per row.
      CsvReader csv(dir / ("run_" + tag + "/lopo.csv"));
      EXPECT_EQ(csv.header().back(), "deployed");
      std::vector<std::string> row;
      for (const auto& p : m.at("participants")) {
        ASSERT_TRUE(csv.Next(&row));
        EXPECT_EQ(row.size(), 8u) << csv.line();
        const std::string& field = row.back();
        const std::string kind = p.at("choice").at("deployed");
        EXPECT_EQ(field.rfind(kind, 0), 0u) << field;
        if (kind == "blend") EXPECT_NE(field.find("network weight 0."), std::string::npos) << field;
      }
    } else {
      EXPECT_EQ(m.at("deployed").at("scored"), "pooled");
    }
    // ... and the run's trees candidate is that baseline.
    ASSERT_NE(s.Candidate("trees"), nullptr);
    EXPECT_EQ(s.Candidate("trees")->folds.size(), b.folds.size());
    for (const std::string& f : FoldFiles(protocol)) {
      EXPECT_EQ(testing_util::ReadFileBytes(dir / ("written_" + tag + "/" + f)),
                testing_util::ReadFileBytes(dir / ("fitted_" + tag + "/" + f)))
          << tag << " " << f;
    }
  }
  // Without trees (--model network) nothing is written.
  RunOptions o = ShortRun("imu", 0);
  o.train.epochs = 1;
  o.trees_run = dir / "none";
  EXPECT_FALSE(RunProtocol(o, dir / "run_network").trees_run);
  EXPECT_FALSE(std::filesystem::exists(dir / "none"));
}

// A comparison whose fits are made in two processes side by side (jobs.h) writes what one
// process writes, byte for byte but for the seconds, whichever process made which fit; the
// child ran (its log), the job folder is gone afterwards, and a child that cannot start or
// fails leaves its fits to the runs, with the same results.
TEST(Protocol, FitsInTwoProcessesGiveTheSameRuns) {
  ScratchDir dir("jobs");
  const std::vector<model::ModalitySet> sets = {model::ParseModalities("imu"), model::ParseModalities("face,imu")};
  const std::string worker = std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast-nn";
  ASSERT_TRUE(std::filesystem::exists(worker)) << worker;
  auto same = [&](const std::string& a, const std::string& b, const std::vector<std::string>& files) {
    for (const char* f : {"comparison.csv"}) {
      EXPECT_EQ(testing_util::ReadFileBytes(dir / (a + "/" + f)), testing_util::ReadFileBytes(dir / (b + "/" + f)))
          << b << " " << f;
    }
    for (const model::ModalitySet& m : sets) {
      for (const std::string& f : files) {
        const std::string rel = "/" + m.Text('+') + "/" + f;
        EXPECT_EQ(testing_util::ReadFileBytes(dir / (a + rel)), testing_util::ReadFileBytes(dir / (b + rel)))
            << b << rel;
      }
    }
    EXPECT_FALSE(std::filesystem::exists(dir / (b + "/.fit_jobs"))) << b;
  };
  for (Protocol protocol : {Protocol::kPaper, Protocol::kLopo}) {
    RunOptions o = ShortAutoRun(protocol);
    o.train.threads = 1;
    const std::string tag(ProtocolName(protocol));
    RunComparison(o, sets, dir / ("one_" + tag), {});
    o.jobs = 2;
    o.job_executable = worker;
    RunComparison(o, sets, dir / ("two_" + tag), {});
    const std::vector<std::string> files = FoldFiles(protocol);
    same("one_" + tag, "two_" + tag, files);
    // The child ran (how many fits it took depends on how soon it started beside this process).
    EXPECT_TRUE(std::filesystem::exists(dir / ("two_" + tag + "/fit_worker1.log"))) << tag;
    if (protocol == Protocol::kLopo) continue;
    // A child that fails at once, and one that cannot be started.
    for (const std::string& bad : {std::string("/bin/false"), dir / "no_such_program"}) {
      o.job_executable = bad;
      const std::string name = "bad_" + std::to_string(bad.size());
      RunComparison(o, sets, dir / name, {});
      same("one_" + tag, name, files);
    }
  }
}

// Leave one of four people out: each left-out person's three inner folds hold out one of the
// other three and train on the remaining two, so the 12 validation fits train on only 6
// different pairs of people (person 1's fold holding out 2 and person 2's holding out 1 both
// train on 3 and 4). Each pair is fitted once: 6 validation checkpoints, 6 log lines naming
// the fit that serves both; the same with a fit job beside the run, whose plan leaves the
// repeats out too. That a fit depends on its options and motions, not on its name, is checked
// by fitting the same motions under two names.
TEST(Protocol, ALopoRunFitsEachInnerFoldsPeopleOnce) {
  ScratchDir dir("inner_once");
  const dataset::DatasetInfo& info = FourPeople();
  RunOptions o = ShortAutoRun(Protocol::kLopo);
  o.dataset = info.dir;
  o.train.threads = 1;
  auto validation_checkpoints = [](const std::string& run) {
    size_t n = 0;
    for (const auto& e : std::filesystem::directory_iterator(run)) {
      const std::string name = e.path().filename().string();
      if (name.find(".val") != std::string::npos && e.path().extension() == ".ckpt") ++n;
    }
    return n;
  };
  size_t repeats = 0;
  RunProtocol(o, dir / "one", [&](const std::string& line) {
    if (line.find("one fit for both") != std::string::npos) ++repeats;
  });
  EXPECT_EQ(validation_checkpoints(dir / "one"), 6u);
  EXPECT_EQ(repeats, 6u);
  o.jobs = 2;
  o.job_executable = std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast-nn";
  const LogFn quiet = [](const std::string&) {};
  RunProtocol(o, dir / "two", quiet);
  EXPECT_EQ(validation_checkpoints(dir / "two"), 6u);
  for (const char* f : {"metrics.json", "lopo.csv"}) {
    EXPECT_EQ(testing_util::ReadFileBytes(dir / (std::string("one/") + f)),
              testing_util::ReadFileBytes(dir / (std::string("two/") + f)))
        << f;
  }

  model::ModelConfig c = model::ModelConfig::For(o.preset);
  c.SetModalities(o.modalities);
  FitToDataset(&c, info);
  std::vector<size_t> pair;  // people 3 and 4
  for (size_t i = 0; i < info.motions.size(); ++i) {
    if (info.motions[i].participant >= 3) pair.push_back(i);
  }
  const Observation limit = ObserveSeconds(info, o.observe_s);
  o.jobs = 1;
  Recipe recipe;
  TrainResult a = FitWithRecipe(info, c, o, pair, dir / "a.ckpt", quiet, "a", limit, &recipe);
  TrainResult b = FitWithRecipe(info, c, o, pair, dir / "b.ckpt", quiet, "b", limit, &recipe);
  const TensorSet all = LoadTensors(info, pair, c, limit);
  EXPECT_TRUE(torch::equal(PredictProbabilities(a.net, all), PredictProbabilities(b.net, all)));
}

// The options a fit job hands to its child (run.json's hyperparameters) read back as they were
// written, and a missing or mistyped one is an error naming the file and the field.
TEST(Protocol, TheHyperparametersReadBackAsWritten) {
  RunOptions o;
  o.preset = model::Preset::kPaper;
  o.modalities = model::ParseModalities("face,depth");
  o.protocol = Protocol::kLopo;
  o.folds = 4;
  o.validation = Validation::kParticipantFolds;
  o.model = ModelChoice::kBlend;
  o.observe_s = 0.3;
  o.recipe_search = o.face_relative = o.face_per_frame = true;
  o.recipe_for = RecipeFor::kNewPeople;
  o.depth_input_pool = 3;
  o.with_baseline = false;
  o.train.epochs = 7, o.train.batch_size = 5, o.train.learning_rate = 2e-3, o.train.cosine_schedule = true;
  o.train.weight_decay = 0.01, o.train.modality_dropout = 0.2, o.train.augment = true;
  o.train.augmentation = {0.2, 0.05, 0.15, 0.1};
  o.train.patience = 3, o.train.min_epochs = 2, o.train.plateau_restarts = 1, o.train.val_fraction = 0.2;
  o.train.seed = 1234567890123ULL, o.train.threads = 3, o.train.anytime = true, o.train.anytime_min_s = 0.2;
  o.validation_epochs = 4;
  const nlohmann::ordered_json j = HyperparametersJson(o);
  EXPECT_EQ(HyperparametersJson(RunOptionsFromHyperparameters(j, "jobs.json")).dump(), j.dump());
  EXPECT_NE(j.dump(), HyperparametersJson(RunOptions{}).dump());
  nlohmann::json missing = j;
  missing.erase("patience");
  try {
    RunOptionsFromHyperparameters(missing, "jobs.json");
    ADD_FAILURE() << "a missing field was read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("jobs.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("hyperparameters.patience"), std::string::npos) << e.what();
  }
  // A run from before the recipe for new people started from the recipe for seen people.
  missing = j;
  missing.erase("recipe_for");
  EXPECT_EQ(RunOptionsFromHyperparameters(missing, "jobs.json").recipe_for, RecipeFor::kSeenPeople);
  // One from before the validation fits' own epochs fitted them for the deployed fit's (0).
  missing = j;
  missing.erase("validation_epochs");
  EXPECT_EQ(RunOptionsFromHyperparameters(missing, "jobs.json").validation_epochs, 0);
  // The deployed fit's epochs by default; fewer on request, the minimum scaled alike.
  RunOptions half;
  half.train.epochs = 40;
  half.train.min_epochs = 20;
  EXPECT_EQ(ValidationTrainOptions(half).epochs, 40);
  EXPECT_EQ(ValidationTrainOptions(half).min_epochs, 20);
  half.validation_epochs = 20;
  EXPECT_EQ(ValidationTrainOptions(half).epochs, 20);
  EXPECT_EQ(ValidationTrainOptions(half).min_epochs, 10);
  nlohmann::json wrong = j;
  wrong["recipe_for"] = "everyone";
  EXPECT_THROW(RunOptionsFromHyperparameters(wrong, "jobs.json"), InputError);
  wrong = j;
  wrong["augmentation"]["noise"] = "loud";
  EXPECT_THROW(RunOptionsFromHyperparameters(wrong, "jobs.json"), InputError);
  wrong = j;
  wrong["protocol"] = "kfold";
  EXPECT_THROW(RunOptionsFromHyperparameters(wrong, "jobs.json"), InputError);
}

TEST(Protocol, CrossValidationThenTestWritesTheRun) {
  ScratchDir dir("run");
  RunOptions o = ShortRun("imu", 2);
  const RunSummary s = RunProtocol(o, dir / "run");
  EXPECT_EQ(s.folds.size(), 2u);
  EXPECT_GT(s.test.n, 0);
  EXPECT_NEAR(s.test.ovr_accuracy, 1.0 - 2.0 * (1.0 - s.test.top1) / 9.0, 1e-12);
  for (const char* f : {"metrics.json", "predictions.csv", "cv_folds.csv", "model.pt", "run.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string("run/") + f))) << f;
  }
  nlohmann::json j;
  std::ifstream(dir / "run/metrics.json") >> j;
  EXPECT_EQ(j["test"]["n"].get<int>(), s.test.n);
  EXPECT_TRUE(j["test"].contains("ovr_accuracy_paper"));
  std::ifstream p(dir / "run/predictions.csv");
  std::string header;
  std::getline(p, header);
  EXPECT_EQ(header, "motion_id,participant,true,predicted,p_TL,p_TC,p_TR,p_CL,p_C,p_CR,p_BL,p_BC,p_BR");
  // The saved run evaluates to the same test metrics.
  const Metrics again = EvaluateRun(dir / "run", "", "test", dir / "eval");
  EXPECT_EQ(again.confusion, s.test.confusion);
  EXPECT_DOUBLE_EQ(again.macro_f1, s.test.macro_f1);
  EXPECT_EQ(testing_util::ReadFileBytes(dir / "eval/predictions.csv"),
            testing_util::ReadFileBytes(dir / "run/predictions.csv"));
  EXPECT_THROW(EvaluateRun(dir / "nothing", "", "test", dir / "e2"), InputError);
}

// The run's records: the deployed fit's epochs in history.csv (and every fit's under
// history/), its learning curves, and run.json's hyperparameters, software and command line.
TEST(Protocol, ARunRecordsItsEpochsHyperparametersAndSoftware) {
  ScratchDir dir("records");
  RunOptions o = ShortRun("imu", 2);
  o.train.batch_size = 12;
  RunProtocol(o, dir / "run");
  std::ifstream h(dir / "run/history.csv");
  std::string line;
  std::getline(h, line);
  EXPECT_EQ(line, "epoch,train_loss,val_loss,val_macro_f1,learning_rate,seconds");
  int rows = 0;
  while (std::getline(h, line)) {
    ++rows;
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string x; std::getline(ss, x, ',');) v.push_back(std::stod(x));
    ASSERT_EQ(v.size(), 6u) << line;
    EXPECT_EQ(v[0], rows);
    EXPECT_GT(v[1], 0);
    EXPECT_GT(v[2], 0);  // the validation part's cross-entropy
    EXPECT_GE(v[3], 0);
    EXPECT_LE(v[3], 1);
    EXPECT_DOUBLE_EQ(v[4], PresetLearningRate(model::ModelConfig::For(o.preset)));
  }
  const auto run = nlohmann::json::parse(std::ifstream(dir / "run/run.json"));
  EXPECT_EQ(rows, run.at("epochs_run").get<int>());
  EXPECT_GE(rows, 1);
  for (const char* f : {"history/final.csv", "history/fold1.csv", "history/fold2.csv", "learning_curve.png"}) {
    EXPECT_TRUE(std::filesystem::exists(std::filesystem::path(dir / "run") / f)) << f;
  }
  EXPECT_EQ(run.at("hyperparameters").at("batch_size").get<int>(), 12);
  EXPECT_EQ(run.at("hyperparameters").at("epochs").get<int>(), o.train.epochs);
  EXPECT_EQ(run.at("hyperparameters").at("modalities").get<std::string>(), "imu");
  EXPECT_EQ(run.at("seed").get<uint64_t>(), o.train.seed);
  EXPECT_EQ(run.at("software").at("version").get<std::string>(), SoftwareVersion());
  EXPECT_FALSE(run.at("software").at("git_revision").get<std::string>().empty());
  EXPECT_TRUE(run.contains("command_line"));
}

TEST(Protocol, DepthPoolingOutOfRangeIsNamed) {
  ScratchDir dir("pool");
  for (int pool : {-1, 17}) {
    RunOptions o = ShortRun("imu", 2);
    o.depth_input_pool = pool;
    try {
      RunProtocol(o, dir / "run");
      ADD_FAILURE() << "--depth-pool " << pool << " was accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), "--depth-pool");
      EXPECT_EQ(e.value(), std::to_string(pool));
    }
  }
}

// Two epochs of the imu network on the fixture, leaving one participant out.
RunOptions ShortLopoRun() {
  RunOptions o = ShortRun("imu", 10);
  o.protocol = Protocol::kLopo;
  return o;
}

TEST(Protocol, LeaveOneParticipantOut) {
  ScratchDir dir("lopo");
  const RunOptions o = ShortLopoRun();
  const RunSummary s = RunProtocol(o, dir / "run");
  ASSERT_EQ(s.folds.size(), 2u);  // the fixture's two participants
  EXPECT_EQ(s.fold_participants, (std::vector<int>{1, 2}));
  EXPECT_EQ(s.folds[0].n + s.folds[1].n, static_cast<int>(Data().motions.size()));
  EXPECT_TRUE(std::filesystem::exists(dir / "run/lopo.csv"));
  // Every left-out person's motions with the probabilities of the model fitted without them:
  // one row each, by the deployed model and (here the network alone) by each candidate.
  auto lines = [](const std::string& file) {
    std::ifstream in(file);
    std::vector<std::string> v;
    for (std::string l; std::getline(in, l);) v.push_back(l);
    return v;
  };
  const auto pred = lines(dir / "run/predictions.csv"), cand = lines(dir / "run/candidate_predictions.csv");
  ASSERT_EQ(pred.size(), Data().motions.size() + 1);
  ASSERT_EQ(cand.size(), pred.size());
  EXPECT_EQ(cand[0], "candidate," + pred[0]);
  for (size_t i = 1; i < pred.size(); ++i) EXPECT_EQ(cand[i], "network," + pred[i]);
  EXPECT_THROW(ParseProtocol("bogus", "train", "--protocol"), InputError);
  // A comparison's table names the folds as people and shows no test split (there is none).
  ComparisonRow row;
  row.name = "imu";
  row.summary = s;
  const std::string table = ComparisonTable({row});
  EXPECT_NE(table.find("LOPO top-1"), std::string::npos) << table;
  EXPECT_NE(table.find("| -      -       -      -"), std::string::npos) << table;
}

// The network's starting recipe follows whom the model is for: leaving one participant out
// (new people) a face's landmarks are displacements from the window's first row, trained at a
// third of the learning rate with a cosine schedule; the paper's split (people seen in
// training) keeps positions at the preset's rate. --recipe-for overrides the protocol's, an
// explicit rate is divided as the recipe search's slow schedule divides it, and a model
// without a face is the same for both.
TEST(Protocol, TheRecipeForNewPeopleTakesTheFacesDisplacementsAndTheSlowSchedule) {
  auto recipe = [](const std::string& modalities, Protocol p, RecipeFor f = RecipeFor::kAuto, double lr = 0) {
    RunOptions o = ShortRun(modalities, 0);
    o.protocol = p;
    o.recipe_for = f;
    o.train.learning_rate = lr;
    model::ModelConfig c = model::ModelConfig::For(o.preset);
    c.SetModalities(o.modalities);
    return Recipe::From(o, c);
  };
  const double preset = PresetLearningRate(model::ModelConfig::For(model::Preset::kCompact));
  const Recipe lopo = recipe("face", Protocol::kLopo);
  EXPECT_EQ(lopo.made_for, RecipeFor::kNewPeople);
  EXPECT_TRUE(lopo.face_relative);
  EXPECT_TRUE(lopo.cosine);
  EXPECT_DOUBLE_EQ(lopo.learning_rate, preset / 3);
  EXPECT_EQ(lopo.Json().at("for"), "new-people");
  const Recipe paper = recipe("face", Protocol::kPaper);
  EXPECT_EQ(paper.made_for, RecipeFor::kSeenPeople);
  EXPECT_FALSE(paper.face_relative);
  EXPECT_FALSE(paper.cosine);
  EXPECT_EQ(paper.learning_rate, 0);
  EXPECT_EQ(paper.Json().at("for"), "seen-people");
  EXPECT_FALSE(recipe("face", Protocol::kLopo, RecipeFor::kSeenPeople).face_relative);
  EXPECT_TRUE(recipe("face", Protocol::kPaper, RecipeFor::kNewPeople).face_relative);
  EXPECT_DOUBLE_EQ(recipe("face", Protocol::kLopo, RecipeFor::kAuto, 6e-3).learning_rate, 2e-3);
  const Recipe imu = recipe("imu", Protocol::kLopo);
  EXPECT_FALSE(imu.face_relative);
  EXPECT_FALSE(imu.cosine);
  EXPECT_EQ(imu.learning_rate, 0);
  EXPECT_THROW(ParseRecipeFor("everyone", "train", "--recipe-for"), InputError);
  // A run leaving one participant out records and trains each fit with it.
  ScratchDir dir("new_people");
  RunOptions o = ShortRun("face", 0);
  o.protocol = Protocol::kLopo;
  RunProtocol(o, dir / "run");
  nlohmann::json m;
  std::ifstream(dir / "run/metrics.json") >> m;
  for (const auto& person : m.at("participants")) {
    EXPECT_EQ(person.at("recipe").at("for"), "new-people") << person.dump();
    EXPECT_TRUE(person.at("recipe").at("face_relative").get<bool>()) << person.dump();
    EXPECT_TRUE(person.at("recipe").at("cosine_schedule").get<bool>()) << person.dump();
  }
  EXPECT_EQ(m.at("hyperparameters").at("recipe_for"), "auto");
}

// --seeds: the run once per seed into its own folder, the same run as --seed gives, and each
// model's scores per seed with their mean and SD.
TEST(Protocol, SeedsRunOncePerSeedAndSummariseEachModel) {
  ScratchDir dir("seeds");
  RunOptions o = ShortLopoRun();
  const SeedRuns r = RunSeeds(o, {3, 1}, dir / "runs");
  ASSERT_EQ(r.runs.size(), 2u);
  o.train.seed = 1;
  const RunSummary one = RunProtocol(o, dir / "one");
  std::ifstream a(dir / "runs/seed1/lopo.csv"), b(dir / "one/lopo.csv");
  const std::string sa((std::istreambuf_iterator<char>(a)), {}), sb((std::istreambuf_iterator<char>(b)), {});
  EXPECT_FALSE(sa.empty());
  EXPECT_EQ(sa, sb);
  EXPECT_TRUE(std::filesystem::exists(dir / "runs/seed3/lopo.csv"));
  nlohmann::json j;
  std::ifstream(dir / "runs/seeds.json") >> j;
  EXPECT_EQ(j.at("seeds"), (std::vector<uint64_t>{3, 1}));
  ASSERT_EQ(j.at("models").size(), 2u) << j.dump();  // the deployed model and the network
  const auto& deployed = j.at("models").at(0);
  EXPECT_EQ(deployed.at("model"), "deployed");
  EXPECT_EQ(deployed.at("scored_on"), "lopo");
  EXPECT_NEAR(deployed.at("macro_f1").at(1).get<double>(), one.cv_macro_f1.mean, 1e-12);
  const double m = (r.runs[0].cv_macro_f1.mean + r.runs[1].cv_macro_f1.mean) / 2;
  EXPECT_NEAR(deployed.at("mean").at("macro_f1").get<double>(), m, 1e-12);
  std::ifstream csv(dir / "runs/seeds.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "seed,model,scored_on,top1,macro_f1");
  int rows = 0;
  for (std::string l; std::getline(csv, l);) ++rows;
  EXPECT_EQ(rows, 4);
  EXPECT_NE(r.Table().find("mean"), std::string::npos) << r.Table();
  EXPECT_THROW(ParseSeedList("1", "--seeds"), InputError);
  EXPECT_THROW(ParseSeedList("1,1", "--seeds"), InputError);
  EXPECT_THROW(ParseSeedList("1,x", "--seeds"), InputError);
  EXPECT_THROW(ParseSeedList("1,-2", "--seeds"), InputError);
  EXPECT_EQ(ParseSeedList("2,7", "--seeds"), (std::vector<uint64_t>{2, 7}));
}

// The recipe search tries each stage's alternatives on the fit's own validation part, keeps
// the best only when it raises the validation macro-F1, and records every step; the
// exported model is the chosen recipe's.
TEST(Protocol, RecipeSearchChoosesOnValidationAndRecordsIt) {
  ScratchDir dir("recipe");
  RunOptions o = ShortRun("face,imu", 0);
  o.train.min_epochs = 0;
  o.recipe_search = true;
  const RunSummary s = RunProtocol(o, dir / "run");
  EXPECT_GT(s.test.n, 0);
  nlohmann::json m, run;
  std::ifstream(dir / "run/metrics.json") >> m;
  std::ifstream(dir / "run/run.json") >> run;
  const auto& r = m.at("recipe");
  EXPECT_EQ(r.at("chosen_by"), "inner validation macro-F1");
  const auto& trials = r.at("trials");
  ASSERT_EQ(trials.size(), 7u) << r.dump();
  std::vector<std::string> changes;
  for (const auto& t : trials) changes.push_back(t.at("change"));
  // Stage 1: the schedule and the representation together; then augmentation; then (fusion)
  // modality dropout.
  EXPECT_EQ(changes,
            (std::vector<std::string>{"none", "slow_cosine_lr", "face_relative", "slow_cosine_lr+face_relative",
                                      "face_per_frame", "augment", "modality_dropout"}));
  // Per stage, the best alternative is kept when it beats the best before the stage.
  double best = trials[0].at("val_macro_f1");
  bool relative = false, per_frame = false, augment = false, cosine = false;
  double dropout = 0;
  for (const std::vector<size_t>& stage : {std::vector<size_t>{1, 2, 3, 4}, {5}, {6}}) {
    size_t top = stage[0];
    for (size_t i : stage) {
      if (trials[i].at("val_macro_f1").get<double>() > trials[top].at("val_macro_f1").get<double>()) top = i;
    }
    const bool beat = trials[top].at("val_macro_f1").get<double>() > best;
    for (size_t i : stage) EXPECT_EQ(trials[i].at("kept").get<bool>(), beat && i == top) << r.dump();
    if (!beat) continue;
    best = trials[top].at("val_macro_f1");
    const std::string& c = changes[top];
    if (c.find("face_relative") != std::string::npos) relative = true;
    if (c == "face_per_frame") per_frame = true;
    if (c.find("slow_cosine_lr") != std::string::npos) cosine = true;
    if (c == "augment") augment = true;
    if (c == "modality_dropout") dropout = 0.3;
  }
  EXPECT_EQ(r.at("face_relative").get<bool>(), relative);
  EXPECT_EQ(r.at("face_per_frame").get<bool>(), per_frame);
  EXPECT_EQ(r.at("cosine_schedule").get<bool>(), cosine);
  EXPECT_DOUBLE_EQ(r.at("learning_rate").get<double>(), cosine ? 1e-3 : 0.0);
  EXPECT_EQ(r.at("augment").get<bool>(), augment);
  EXPECT_DOUBLE_EQ(r.at("modality_dropout").get<double>(), dropout);
  EXPECT_EQ(run.at("model").at("face_relative").get<bool>(), relative);
  EXPECT_EQ(run.at("recipe"), r);
  // The saved run is the chosen recipe's model: it evaluates to the same test metrics.
  const Metrics again = EvaluateRun(dir / "run", "", "test", dir / "eval");
  EXPECT_EQ(again.confusion, s.test.confusion);
}

// With participant folds the search scores each recipe on inner folds of whole people (the
// fixture's motions dealt to four people here), fits only the chosen recipe on the whole
// training part, and records what judged it; the exported model is that fit.
TEST(Protocol, RecipeSearchOnParticipantFoldsJudgesOnUnseenPeople) {
  ScratchDir dir("recipe_people");
  CopyOfDataWithMotions(dir / "ds", [](nlohmann::json* motions) {
    for (auto& m : *motions) {
      m["participant"] = (m.at("participant").get<int>() - 1) * 2 + m.at("trial").get<int>() % 2 + 1;
    }
  });
  RunOptions o = ShortRun("imu", 0);
  o.dataset = dir / "ds";
  o.train.min_epochs = 0;
  o.recipe_search = true;
  o.validation = Validation::kParticipantFolds;
  const RunSummary s = RunProtocol(o, dir / "run");
  nlohmann::json m, run;
  std::ifstream(dir / "run/metrics.json") >> m;
  std::ifstream(dir / "run/run.json") >> run;
  const auto& r = m.at("recipe");
  EXPECT_EQ(r.at("chosen_by"), "mean macro-F1 on the held-out people of 3 inner folds of whole participants")
      << r.dump();
  std::vector<std::string> changes;
  for (const auto& t : r.at("trials")) changes.push_back(t.at("change"));
  EXPECT_EQ(changes, (std::vector<std::string>{"none", "slow_cosine_lr", "augment"}));
  // A recipe's score is what its fits do for the people they did not see: each inner fold's fit
  // (stopped early on its own motions) predicts the fold's people, and their macro-F1 is
  // averaged over the folds; not the best epoch's score on the motions that chose the epoch.
  {
    const dataset::DatasetInfo info = dataset::LoadDatasetInfo(dir / "ds");
    const ProtocolPlan plan = PlanProtocol(info, Protocol::kPaper, o.folds, o.train.seed);
    const InnerFolds people = ParticipantFolds(info, plan.train, kInnerParticipantFolds, o.train.seed);
    ASSERT_EQ(people.size(), 3u);
    double sum = 0;
    for (size_t g = 0; g < people.size(); ++g) {
      const std::filesystem::path ckpt =
          std::filesystem::path(dir / "run") / ("final.people" + std::to_string(g + 1) + ".ckpt") / "best.pt";
      ASSERT_TRUE(std::filesystem::exists(ckpt)) << ckpt;
      model::ScriptedReachNet net(ckpt.string());
      const TensorSet held = LoadTensors(info, people[g].second, net.config(), Observation{});
      const torch::Tensor probs = torch::softmax(net.Logits(held.data), 1);
      sum += EvaluateProbabilities(info, people[g].second, probs).macro_f1;
      // The fit stopped on motions of its own people: its best epoch's validation loss is not
      // the loss on the held-out people (it was, when they chose the epoch).
      nlohmann::json st;
      std::ifstream(ckpt.parent_path() / "state.json") >> st;
      const int best = st.at("best_epoch");
      ASSERT_GE(best, 1);
      const double stop_loss = st.at("log").at(best - 1).at(4);
      const double held_loss = -probs.gather(1, held.data.labels.to(torch::kLong).reshape({-1, 1}))
                                    .clamp_min(1e-12)
                                    .log()
                                    .mean()
                                    .item<double>();
      EXPECT_GT(std::fabs(stop_loss - held_loss), 1e-4) << "fold " << g + 1 << " stopped on the people it is scored on";
    }
    EXPECT_NEAR(r.at("trials").at(0).at("val_macro_f1").get<double>(), sum / 3, 1e-6);
  }
  EXPECT_EQ(m.at("validation"), "participant-folds");
  EXPECT_EQ(run.at("recipe"), r);
  const Metrics again = EvaluateRun(dir / "run", "", "test", dir / "eval");
  EXPECT_EQ(again.confusion, s.test.confusion);
  EXPECT_EQ(ParseValidation("participant-folds", "train", "--validation"), Validation::kParticipantFolds);
  EXPECT_THROW(ParseValidation("people", "train", "--validation"), InputError);
}

// Augmented training is seeded as the rest: the same run twice gives the same model, and
// not the model of unaugmented training.
TEST(Trainer, AugmentedTrainingIsReproducible) {
  const auto c = Compact("face,imu");
  const Split sp = MakeSplit(c);
  TrainOptions o;
  o.epochs = 2;
  o.min_epochs = 0;
  o.augment = true;
  auto weights = [&](const TrainOptions& t) {
    TrainResult r = Train(c, t, sp.train, sp.val, Data().normalization);
    return r.net->module().attr("classifier_0_weight").toTensor().clone();
  };
  const torch::Tensor a = weights(o), b = weights(o);
  EXPECT_TRUE(torch::equal(a, b));
  o.augment = false;
  EXPECT_FALSE(torch::equal(a, weights(o)));
}

// Seven participants with `each` motions apiece (labels 0, 1, 2 in turn), and all of them as
// the fitting motions.
dataset::DatasetInfo SevenPeople(int each, std::vector<size_t>* fit) {
  dataset::DatasetInfo info;
  for (int p = 1; p <= 7; ++p) {
    for (int k = 0; k < each; ++k) {
      dataset::MotionEntry m;
      m.participant = p;
      m.label = k % 3;
      info.motions.push_back(m);
    }
  }
  for (size_t i = 0; i < info.motions.size(); ++i) fit->push_back(i);
  return info;
}

// Validation by participant holds out whole people (15 % of them, at least one); with fewer
// than three participants it falls back to a stratified share of the motions.
TEST(Trainer, ValidationByParticipantHoldsOutWholePeople) {
  std::vector<size_t> fit;
  const dataset::DatasetInfo info = SevenPeople(12, &fit);
  TrainOptions o;
  std::vector<size_t> tr, va;
  InnerSplit(info, fit, o, true, &tr, &va);
  EXPECT_EQ(tr.size() + va.size(), fit.size());
  std::set<int> held;
  for (size_t i : va) held.insert(info.motions[i].participant);
  EXPECT_EQ(held.size(), 1u);
  EXPECT_EQ(va.size(), 12u);
  for (size_t i : tr) EXPECT_EQ(held.count(info.motions[i].participant), 0u);
  // Two participants: motions, stratified.
  std::vector<size_t> two(fit.begin(), fit.begin() + 24), tr2, va2;
  InnerSplit(info, two, o, true, &tr2, &va2);
  EXPECT_EQ(va2.size(), 4u);  // 24 motions round-robin over 7 stratified folds: the first holds 4
  EXPECT_EQ(tr2.size() + va2.size(), 24u);
}

// Participant folds: every person's motions in exactly one validation part, never in that
// fold's training part; seven people in groups of 3, 2 and 2; fewer than three: none.
TEST(Trainer, ParticipantFoldsHoldEachPersonOutOnce) {
  std::vector<size_t> fit;
  const dataset::DatasetInfo info = SevenPeople(6, &fit);
  const InnerFolds folds = ParticipantFolds(info, fit, 3, 1);
  ASSERT_EQ(folds.size(), 3u);
  std::map<int, int> held_in;
  std::multiset<size_t> group_sizes;
  for (const auto& [tr, va] : folds) {
    EXPECT_EQ(tr.size() + va.size(), fit.size());
    std::set<int> people;
    for (size_t i : va) people.insert(info.motions[i].participant);
    for (size_t i : tr) EXPECT_EQ(people.count(info.motions[i].participant), 0u);
    for (int p : people) ++held_in[p];
    group_sizes.insert(people.size());
  }
  EXPECT_EQ(held_in.size(), 7u);
  for (const auto& [p, n] : held_in) EXPECT_EQ(n, 1) << "participant " << p;
  EXPECT_EQ(group_sizes, (std::multiset<size_t>{2, 2, 3}));
  EXPECT_EQ(ParticipantFolds(info, fit, 3, 1), folds);  // seeded
  const std::vector<size_t> two(fit.begin(), fit.begin() + 12);
  EXPECT_TRUE(ParticipantFolds(info, two, 3, 1).empty());
}

TEST(Trainer, FoldsAreStratified) {
  std::vector<int> labels;
  for (int i = 0; i < 90; ++i) labels.push_back(i % 9);
  const auto f = StratifiedFolds(labels, 10, 1);
  std::vector<std::vector<int>> count(10, std::vector<int>(9, 0));
  for (size_t i = 0; i < labels.size(); ++i) ++count[f[i]][labels[i]];
  for (int k = 0; k < 10; ++k)
    for (int c = 0; c < 9; ++c) EXPECT_EQ(count[k][c], 1);
}

TEST(Trainer, MissingModalityIsAClearError) {
  const auto c = Compact("depth");  // the fixture has no depth
  EXPECT_THROW(LoadTensors(Data(), {0, 1}, c), InputError);
}

// Offline evaluation refuses a depth model on frames cropped by another rule, naming the
// dataset's file and field, as the streaming predictor does; without depth nothing is checked.
TEST(Trainer, ADepthModelOnFramesOfAnotherCropRuleIsRefused) {
  dataset::DatasetInfo info;
  info.depth_crop = "nearest layer 0.45 m, 20 %, width 1.00";
  model::ModelConfig c = Compact("depth");
  c.depth_crop = info.depth_crop;
  EXPECT_NO_THROW(CheckDepthCrop(c, info, "DS"));
  for (const std::string other : {std::string("nearest layer 0.30 m, 20 %, width 1.00"), std::string()}) {
    c.depth_crop = other;
    try {
      CheckDepthCrop(c, info, "DS");
      ADD_FAILURE() << "a model of crop '" << other << "' was accepted";
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find("DS/dataset.json"), std::string::npos) << what;
      EXPECT_NE(what.find("depth_image.crop"), std::string::npos) << what;
      EXPECT_NE(what.find(other.empty() ? "not recorded" : other), std::string::npos) << what;
    }
  }
  info.depth_crop.clear();  // a dataset from before the rule was recorded, and a model of the rule
  c.depth_crop = "nearest layer 0.45 m, 20 %, width 1.00";
  EXPECT_THROW(CheckDepthCrop(c, info, "DS"), InputError);
  const model::ModelConfig face = Compact("face");  // no depth branch: nothing to check
  EXPECT_NO_THROW(CheckDepthCrop(face, info, "DS"));
}

// A run whose model configuration holds a wrong value is refused naming run.json, the key
// and the value, not with the JSON library's words.
TEST(Trainer, AMalformedModelFlagInARunIsNamed) {
  ScratchDir dir("badflag");
  RunOptions o = ShortRun("face", 0);
  RunProtocol(o, dir / "run");
  nlohmann::json j;
  std::ifstream(dir / "run/run.json") >> j;
  for (const std::string key : {"face_per_frame", "face_relative", "depth_relative"}) {
    nlohmann::json bad = j;
    bad["model"][key] = "yes";
    std::ofstream(dir / "run/run.json") << bad.dump(1);
    try {
      LoadRun(dir / "run", "");
      ADD_FAILURE() << key << " = \"yes\" was accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.file(), dir / "run/run.json");
      EXPECT_EQ(e.field(), "model." + key);
      EXPECT_EQ(e.value(), "\"yes\"");
    }
  }
  std::ofstream(dir / "run/run.json") << j.dump(1);
  EXPECT_NO_THROW(LoadRun(dir / "run", ""));
}

// The first 0.5 s of a long window are exactly the 0.5 s window (so one long extraction
// serves the paper's window, early prediction and anytime training).
TEST(Early, PrefixOfALongWindowIsTheShortWindow) {
  const model::ModelConfig c = Compact("face,imu");
  ASSERT_EQ(LongData().motions.size(), Data().motions.size());
  std::vector<size_t> idx = {0, 3, 7};
  const TensorSet shortw = LoadTensors(Data(), idx, c);
  const TensorSet longw = LoadTensors(LongData(), idx, c);
  EXPECT_EQ(longw.camera_rows(), 39);
  EXPECT_EQ(longw.imu_rows(), 260);
  const TensorSet cut = LoadTensors(LongData(), idx, c, ObserveSeconds(LongData(), 0.5));
  EXPECT_TRUE(torch::equal(cut.data.imu, shortw.data.imu));
  EXPECT_TRUE(torch::equal(cut.data.face, shortw.data.face));
  EXPECT_TRUE(torch::equal(longw.Prefix(ObserveSeconds(LongData(), 0.5)).data.imu, shortw.data.imu));
  // Asking for more than is stored is an error naming the rows.
  EXPECT_THROW(LoadTensors(Data(), idx, c, ObserveSeconds(Data(), 1.0)), InputError);
}

// The curves and the stopping rule agree with each other: a threshold nothing reaches
// decides every motion at its end (the full-motion point), a threshold everything reaches
// decides at the first step (the first point of the time axis).
TEST(Early, CurvesAndStoppingRuleAreConsistent) {
  const model::ModelConfig c = Compact("imu");
  std::vector<size_t> tr, te;
  for (size_t i = 0; i < LongData().motions.size(); ++i) (i % 4 == 0 ? te : tr).push_back(i);
  TrainOptions o;
  o.epochs = 3;
  o.min_epochs = 0;
  o.anytime = true;
  const TensorSet train = LoadTensors(LongData(), tr, c);
  TrainResult r = Train(c, o, train, TensorSet{}, LongData().normalization);
  EarlyOptions eo;
  eo.thresholds = {1e-6, 1.0};
  const EarlyResult e = EvaluateEarly(r.net, LongData(), te, eo);
  ASSERT_GE(e.by_time.size(), 3u);
  EXPECT_DOUBLE_EQ(e.by_time.front().at, 0.1);
  EXPECT_EQ(e.by_time.back().at, -1);  // the full motion
  EXPECT_EQ(e.cut, 0);
  for (const EarlyPoint& p : e.by_time) EXPECT_EQ(p.n, static_cast<int>(te.size()));
  ASSERT_EQ(e.by_fraction.size(), 10u);
  EXPECT_DOUBLE_EQ(e.by_fraction.back().top1, e.by_time.back().top1);  // 100 % of the motion = the full motion
  double first_earliness = 0, mean_duration = 0;
  for (size_t i : te) {
    first_earliness += 0.1 / LongData().motions[i].duration_s;
    mean_duration += LongData().motions[i].duration_s;
  }
  first_earliness /= static_cast<double>(te.size());
  mean_duration /= static_cast<double>(te.size());
  const StoppingPoint& eager = e.stopping[0];
  const StoppingPoint& never = e.stopping[1];
  EXPECT_DOUBLE_EQ(eager.accuracy, e.by_time.front().top1);
  EXPECT_NEAR(eager.earliness, first_earliness, 1e-12);
  EXPECT_EQ(eager.at_full, 0);
  EXPECT_EQ(never.at_full, static_cast<int>(te.size()));
  EXPECT_DOUBLE_EQ(never.accuracy, e.by_time.back().top1);
  EXPECT_NEAR(never.earliness, 1.0, 1e-12);
  EXPECT_NEAR(never.mean_decision_s, mean_duration, 1e-9);
  EXPECT_NEAR(never.harmonic_mean, 0.0, 1e-12);
  ScratchDir dir("early");
  e.Write(dir / "out");
  for (const char* f : {"early_time.csv", "early_fraction.csv", "early_stopping.csv", "early.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / (std::string("out/") + f))) << f;
  }
}

// The protocol with an anytime model evaluated at the paper's 0.5 s, then its early curves
// from the saved run.
TEST(Early, AnytimeRunAtThePapersWindowThenItsCurves) {
  ScratchDir dir("anytime");
  RunOptions o;
  o.dataset = LongData().dir;
  o.modalities = model::ParseModalities("imu");
  o.folds = 0;
  o.observe_s = 0.5;
  o.train.epochs = 2;
  o.train.anytime = true;
  const RunSummary s = RunProtocol(o, dir / "run");
  const Metrics again = EvaluateRun(dir / "run", "", "test", dir / "eval");
  EXPECT_EQ(again.confusion, s.test.confusion);  // evaluated at 0.5 s again, from run.json
  const EarlyResult e = EarlyRun(dir / "run", "", dir / "run/early");
  EXPECT_TRUE(std::filesystem::exists(dir / "run/early/early.png"));
  // The 0.5 s point of the curve is the protocol's test result.
  bool found = false;
  for (const EarlyPoint& p : e.by_time) {
    if (std::abs(p.at - 0.5) < 1e-9) {
      found = true;
      EXPECT_DOUBLE_EQ(p.top1, s.test.top1);
    }
  }
  EXPECT_TRUE(found);
}

// Data-parallel training: two processes on loopback, gradients all-reduced by Gloo. Each
// rank trains on half of every batch; only the all-reduce can keep their weights equal,
// and a single process trained alike ends elsewhere.
TEST(Distributed, TwoProcessesOnLoopbackStayIdentical) {
  ScratchDir dir("ddp");
  const std::string bin = std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast";
  const int port = 20000 + static_cast<int>(getpid() % 20000);
  auto cmd = [&](int world, int rank, const std::string& out) {
    return bin + " train --dataset " + Data().dir + " --modalities imu --folds 0 --epochs 3 --min-epochs 0" +
           " --threads 1 --world-size " + std::to_string(world) + " --rank " + std::to_string(rank) +
           " --master 127.0.0.1:" + std::to_string(port) + " --out " + out + " 2>&1";
  };
  std::string out0, out1, single;
  int rc0 = -1, rc1 = -1;
  std::thread a([&] { rc0 = testing_util::RunCommand(cmd(2, 0, dir / "run"), &out0); });
  std::thread b([&] { rc1 = testing_util::RunCommand(cmd(2, 1, dir / "run"), &out1); });
  a.join();
  b.join();
  ASSERT_EQ(rc0, 0) << out0;
  ASSERT_EQ(rc1, 0) << out1;
  ASSERT_EQ(testing_util::RunCommand(cmd(1, 0, dir / "single"), &single), 0) << single;
  model::ModelConfig c = Compact("imu");
  auto load = [&](const std::string& path) { return model::ReachNetImpl::Load(path); };
  const auto r0 = load(dir / "run/model.pt"), r1 = load(dir / "run_rank1/model.pt"),
             one = load(dir / "single/model.pt");
  EXPECT_EQ(r0->config.ToJson(), c.ToJson());
  double max_rank_gap = 0, max_single_gap = 0;
  for (const auto& p : r0->module().named_parameters()) {
    const auto gap = [&](const model::ReachNetImpl& other) {
      return (p.value - other.module().attr(p.name).toTensor()).abs().max().item<double>();
    };
    max_rank_gap = std::max(max_rank_gap, gap(*r1));
    max_single_gap = std::max(max_single_gap, gap(*one));
  }
  EXPECT_EQ(max_rank_gap, 0.0);
  EXPECT_GT(max_single_gap, 1e-6);
  // Started by torchrun itself (Debian's python3-torch): its workers get WORLD_SIZE, RANK,
  // MASTER_ADDR, MASTER_PORT and the store its agent hosts (env://, no flags): the same two
  // ranks, the same weights as with the flags.
  std::string launched;
  // (--redirects/--tee 2: Debian's torch 1.13 on Python 3.11 fails on its default 0, an
  // IntFlag change: `Std.from_str` finds no member for 0.)
  const std::string torchrun = "torchrun --nnodes 1 --nproc_per_node 2 --redirects 2 --tee 2 --log_dir " +
                               (dir / "torchrun_logs") + " --no_python --master_addr 127.0.0.1 --master_port " +
                               std::to_string(port + 1) + " " + bin + " train --dataset " + Data().dir +
                               " --modalities imu --folds 0 --epochs 3 --min-epochs 0 --threads 1 --out " +
                               (dir / "env") + " 2>&1";
  ASSERT_EQ(testing_util::RunCommand("timeout 300 " + torchrun, &launched), 0) << launched;
  EXPECT_NE(launched.find("rank 1 of 2"), std::string::npos) << launched;
  EXPECT_NE(launched.find("torchrun"), std::string::npos) << launched;
  const auto e0 = load(dir / "env/model.pt"), e1 = load(dir / "env_rank1/model.pt");
  for (const auto& p : r0->module().named_parameters()) {
    EXPECT_TRUE(torch::equal(p.value, e0->module().attr(p.name).toTensor())) << p.name;
    EXPECT_TRUE(torch::equal(p.value, e1->module().attr(p.name).toTensor())) << p.name;
  }
  // A rank that cannot reach the others stops with the address named.
  std::string lone;
  const std::string bad = bin + " train --dataset " + Data().dir + " --modalities imu --folds 0 --epochs 1" +
                          " --world-size 2 --rank 1 --master 127.0.0.1:1 --dist-timeout 3 --out " + (dir / "lone");
  EXPECT_NE(testing_util::RunCommand("timeout 100 " + bad + " 2>&1", &lone), 0);
  EXPECT_NE(lone.find("--master"), std::string::npos) << lone;
}

// The launchers' environments: torchrun's variables, SLURM's, neither; malformed values
// and several ranks without an address are named.
TEST(Distributed, TheRanksFromTorchrunsOrSlurmsEnvironment) {
  auto from = [](std::map<std::string, std::string> env, DistributedOptions* o, std::string* source) {
    return FromLauncherEnvironment(
        [&env](const char* n) { return env.count(n) ? env.at(n).c_str() : static_cast<const char*>(nullptr); }, o,
        source);
  };
  DistributedOptions o;
  std::string source;
  EXPECT_FALSE(from({}, &o, &source));
  EXPECT_EQ(o.world_size, 1);
  ASSERT_TRUE(from({{"WORLD_SIZE", "4"},
                    {"RANK", "3"},
                    {"MASTER_ADDR", "node7"},
                    {"MASTER_PORT", "29600"},
                    {"TORCHELASTIC_USE_AGENT_STORE", "True"}},
                   &o, &source));
  EXPECT_TRUE(o.store_hosted);  // torchrun's agent hosts the store
  EXPECT_EQ(o.world_size, 4);
  EXPECT_EQ(o.rank, 3);
  EXPECT_EQ(o.master, "node7:29600");
  EXPECT_NE(source.find("torchrun"), std::string::npos);
  DistributedOptions s;
  ASSERT_TRUE(from({{"SLURM_NTASKS", "2"}, {"SLURM_PROCID", "1"}, {"MASTER_ADDR", "gpu01"}}, &s, &source));
  EXPECT_EQ(s.world_size, 2);
  EXPECT_EQ(s.rank, 1);
  EXPECT_EQ(s.master, "gpu01:29500");
  EXPECT_FALSE(s.store_hosted);
  EXPECT_NE(source.find("SLURM"), std::string::npos);
  auto message = [&](std::map<std::string, std::string> env) {
    DistributedOptions d;
    try {
      from(env, &d, &source);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message({{"WORLD_SIZE", "two"}, {"RANK", "0"}, {"MASTER_ADDR", "h"}}).find("WORLD_SIZE"),
            std::string::npos);
  EXPECT_NE(message({{"WORLD_SIZE", "2"}, {"RANK", "2"}, {"MASTER_ADDR", "h"}}).find("RANK"), std::string::npos);
  EXPECT_NE(message({{"WORLD_SIZE", "2"}, {"RANK", "0"}}).find("MASTER_ADDR"), std::string::npos);
  EXPECT_NE(
      message({{"WORLD_SIZE", "2"}, {"RANK", "0"}, {"MASTER_ADDR", "h"}, {"MASTER_PORT", "0"}}).find("MASTER_PORT"),
      std::string::npos);
}

// A cross-validation fold run as an independent job leaves its checkpoint; the full run
// then reuses it (no further writes to it) and completes the protocol.
TEST(Protocol, FoldsAsIndependentJobs) {
  ScratchDir dir("folds");
  RunOptions o;
  o.dataset = Data().dir;
  o.modalities = model::ParseModalities("imu");
  o.folds = 2;
  o.train.epochs = 2;
  o.only_fold = 2;
  const RunSummary one = RunProtocol(o, dir / "run");
  EXPECT_EQ(one.folds.size(), 1u);
  EXPECT_TRUE(std::filesystem::exists(dir / "run/fold2.ckpt/model.pt"));
  EXPECT_FALSE(std::filesystem::exists(dir / "run/fold1.ckpt/model.pt"));
  EXPECT_FALSE(std::filesystem::exists(dir / "run/model.pt"));
  const auto stamp = std::filesystem::last_write_time(dir / "run/fold2.ckpt/model.pt");
  o.only_fold = 0;
  const RunSummary all = RunProtocol(o, dir / "run");
  EXPECT_EQ(all.folds.size(), 2u);
  EXPECT_EQ(std::filesystem::last_write_time(dir / "run/fold2.ckpt/model.pt"), stamp);  // reused, not retrained
  EXPECT_EQ(all.folds[1].confusion, one.folds[0].confusion);
  EXPECT_TRUE(std::filesystem::exists(dir / "run/model.pt"));
  o.only_fold = 3;
  EXPECT_THROW(RunProtocol(o, dir / "run"), InputError);
}

}  // namespace
}  // namespace reachcast::train
