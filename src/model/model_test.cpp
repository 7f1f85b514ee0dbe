// Tests of the networks: sizes beside the paper's, the TorchScript module against the eager
// network and an independent Python implementation, the artefact's metadata.
#include <gtest/gtest.h>
#include <torch/script.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>

#include "reachcast/core/error.h"
#include "reachcast/model/export.h"
#include "reachcast/model/networks.h"
#include "reachcast/model/parameters.h"
#include "reachcast/model/trees.h"
#include "test_util.h"

namespace reachcast::model {
namespace {

// tests/python/reachnet.py (the independent Python implementation) with these arguments.
int RunReachnetPy(const std::string& args, std::string* out) {
  return testing_util::RunCommand(
      "/usr/bin/python3 " + testing_util::SourcePath("tests/python/reachnet.py") + " " + args, out);
}

TEST(Model, PaperFaceBranchHasTheStatedLayerSizes) {
  ModelConfig c = ModelConfig::For(Preset::kPaper);
  c.SetModalities(ParseModalities("face"));
  ReachNet net(c);
  // BiLSTM 1405 -> 2 x 1024 and 8-head attention over 2048: 19,914,752 + 16,785,408.
  EXPECT_EQ(net->CountParameters(Block::kFace), 36700160);
  EXPECT_EQ(ParameterCount(c, Block::kFace), 36700160);
  EXPECT_EQ(c.DepthFlatten(), 1296);  // the stated CNN on 256 x 188: 16 x 9 x 9, not 25,088
}

TEST(Model, CompactFusionForwardAndBackward) {
  torch::manual_seed(1);
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  ReachNet net(c);
  Batch b;
  b.face = torch::rand({2, 7, c.face_in});
  b.imu = torch::rand({2, 50, c.imu_in});
  b.depth = torch::rand({2, 7, c.depth_width * c.depth_height + 1});
  b.labels = torch::tensor({1, 7}, torch::kLong);
  auto logits = net->forward(b);
  ASSERT_EQ(logits.sizes(), (std::vector<int64_t>{2, 9}));
  auto loss = torch::nn::functional::cross_entropy(logits, b.labels);
  loss.backward();
  for (const auto& p : net->parameters()) EXPECT_TRUE(p.grad().defined());
}

// Modality dropout acts in training only, and never drops every branch of a sample.
TEST(Model, ModalityDropoutTrainsOnlyAndKeepsABranch) {
  torch::manual_seed(2);
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  std::string err;
  c.SetModalities(ParseModalities("face,imu"));
  c.classifier_dropout = {0.0, 0.0, 0.0};
  ReachNet net(c);
  Batch b;
  b.face = torch::rand({64, 7, c.face_in});
  b.imu = torch::rand({64, 50, c.imu_in});
  net->eval();
  const torch::Tensor plain = net->forward(b).detach();
  net->modality_dropout = 0.99;
  EXPECT_TRUE(torch::equal(net->forward(b).detach(), plain));  // eval: no dropout
  net->train();
  const torch::Tensor dropped = net->forward(b).detach();
  // With both branches dropped the classifier would see zeros: its output for zeros.
  const torch::Tensor zeros =
      net->module().get_method("classify")({torch::zeros({1, c.FusionWidth()})}).toTensor().detach();
  EXPECT_GT((dropped - plain).abs().max().item<float>(), 1e-4);
  for (int64_t i = 0; i < 64; ++i) EXPECT_GT((dropped[i] - zeros[0]).abs().max().item<float>(), 1e-6) << i;
}

TEST(Model, UnimodalBaselinesHaveOnlyTheirBranch) {
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  std::string err;
  c.SetModalities(ParseModalities("imu"));
  ReachNet net(c);
  EXPECT_EQ(net->CountParameters(Block::kFace), 0);
  EXPECT_EQ(net->CountParameters(Block::kDepth), 0);
  EXPECT_GT(net->CountParameters(Block::kImu), 0);
  // The definition for this configuration: no method of the other branches.
  EXPECT_EQ(TorchScriptSource(c).find("face_prepare"), std::string::npos);
  EXPECT_EQ(TorchScriptSource(c).find("depth_cnn"), std::string::npos);
  EXPECT_NE(TorchScriptSource(c).find("def imu_fwd"), std::string::npos);
  Batch b;
  b.imu = torch::rand({3, 50, c.imu_in});
  EXPECT_EQ(net->forward(b).size(0), 3);
  ModalitySet bad;
  EXPECT_FALSE(ModalitySet::Parse("imu,sound", &bad, &err));
  EXPECT_NE(err.find("sound"), std::string::npos);
}

TEST(Model, ConfigRoundTripsThroughJson) {
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  std::string err;
  c.SetModalities(ParseModalities("face,depth"));
  const ModelConfig back = ModelConfig::FromJson(c.ToJson().dump());
  EXPECT_EQ(back.ToJson(), c.ToJson());
}

// The weights the C++ code saves load in Python's torch, and an independent Python
// implementation of the same network gives the same logits.
TEST(Model, PythonTorchReadsTheWeightsAndAgreesOnTheLogits) {
  testing_util::ScratchDir dir("py");
  torch::manual_seed(3);
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  ReachNet net(c);
  net->SetNormalization(std::vector<double>(10, 0.5), std::vector<double>(10, 2.0), {0.5, 0.5, 0.0}, {0.1, 0.1, 0.05},
                        1.2, 0.4);
  net->eval();
  Batch b;
  b.face = torch::rand({3, 7, c.face_in});
  b.face[1][2].zero_();  // a frame without a face
  b.imu = torch::randn({3, 50, c.imu_in});
  b.depth = torch::rand({3, 7, c.depth_width * c.depth_height + 1}) * 3.0;
  torch::Tensor logits;
  {
    torch::NoGradGuard g;
    logits = net->forward(b);
  }
  std::ofstream(dir / "model.pt", std::ios::binary) << net->Serialized();
  std::ofstream(dir / "config.json") << c.ToJson();
  WriteBatchFiles(b, dir.path().string());
  std::string out;
  ASSERT_EQ(
      RunReachnetPy("logits " + (dir / "config.json") + " " + (dir / "model.pt") + " " + dir.path().string(), &out), 0)
      << out;
  const auto ref = nlohmann::json::parse(out);
  ASSERT_EQ(ref.size(), 3u);
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 9; ++k) EXPECT_NEAR(logits[i][k].item<float>(), ref[i][k].get<float>(), 1e-4) << i << "," << k;
}

// A row's landmarks in their own reference: centred on their mean, unit RMS spread, the same
// wherever the person sits and however large they appear; rows without landmarks stay zero;
// the network's face_in_frame (reachnet.ts.in) computes what LandmarksInOwnFrame does.
TEST(Model, LandmarksInTheirOwnFrameLoseWhereAndHowLargeThePersonIs) {
  torch::manual_seed(4);
  const int64_t L = 24;
  auto xyz = torch::rand({2, 5, 3 * L}) * 300;
  xyz[1][2].zero_();  // a row without landmarks
  const auto out = LandmarksInOwnFrame(xyz);
  ASSERT_EQ(out.sizes(), xyz.sizes());
  EXPECT_EQ(out[1][2].abs().max().item<float>(), 0.0f);
  const auto p = out.reshape({2, 5, L, 3});
  const auto full = torch::tensor(std::vector<int64_t>{0, 1, 3, 4});
  EXPECT_LT(p.mean(2).abs().max().item<float>(), 1e-5);
  const auto rms = p.pow(2).sum(3).mean(2).sqrt();
  EXPECT_LT((rms[0] - 1).abs().max().item<float>(), 1e-5);
  EXPECT_LT((rms[1].index({full}) - 1).abs().max().item<float>(), 1e-5);
  // Moved and scaled (rows with landmarks only): the same rows.
  const auto shift = torch::tensor({40.0f, -25.0f, 3.0f}).repeat({L});
  const auto present = (xyz.abs().sum(2, true) > 0).to(torch::kFloat);
  const auto moved = (xyz * 1.7 + shift) * present;
  EXPECT_LT((LandmarksInOwnFrame(moved) - out).abs().max().item<float>(), 1e-4);
  // The network's own computation of it (positions, mean 0, SD 1).
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  c.SetModalities(ParseModalities("face"));
  c.face_in = 3 * L + 1;
  c.face_per_frame = true;
  ReachNet net(c);
  net->SetNormalization({}, {}, {0, 0, 0}, {1, 1, 1}, 0, 1);
  const auto rows = torch::cat({xyz, torch::rand({2, 5, 1})}, 2);
  const auto prepared = net->module().get_method("face_prepare")({rows}).toTensor();
  EXPECT_LT((prepared.narrow(2, 0, 3 * L) - out).abs().max().item<float>(), 1e-5);
}

// The landmark inputs a network may take: positions or displacements from the first row,
// each as recorded or in each row's own reference.
struct FaceInput {
  const char* name;
  bool relative, per_frame;
};
const FaceInput kFaceInputs[] = {{"face positions", false, false},
                                 {"face_relative", true, false},
                                 {"face_per_frame positions", false, true},
                                 {"face_per_frame face_relative", true, true}};

void PaddedWindowsAlone(const FaceInput& in);

// Windows of different lengths, padded at the end: each gets the logits it gets alone, in
// the C++ network, in the exported TorchScript (LibTorch and Python's torch.jit.load) and in
// the independent Python implementation (torch's packed sequences and key padding mask);
// the padding gets no gradient.
TEST(Model, PaddedWindowsGetTheLogitsTheyGetAlone) {
  for (const FaceInput& in : kFaceInputs) {
    SCOPED_TRACE(in.name);
    PaddedWindowsAlone(in);
  }
}

void PaddedWindowsAlone(const FaceInput& in) {
  testing_util::ScratchDir dir("pad");
  torch::manual_seed(11);
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  c.face_relative = in.relative;
  c.face_per_frame = in.per_frame;
  ReachNet net(c);
  net->SetNormalization(std::vector<double>(10, 0.2), std::vector<double>(10, 1.5), {0.5, 0.4, 0.0}, {0.1, 0.1, 0.05},
                        1.1, 0.5);
  net->eval();
  const std::vector<int64_t> cam = {7, 4, 1}, imu = {50, 31, 12};
  Batch b;
  b.face = torch::rand({3, 7, c.face_in});
  b.face[1][0].narrow(0, 0, c.face_in - 1).zero_();  // no landmarks in the first frame: the reference is the next
  b.imu = torch::randn({3, 50, c.imu_in});
  b.depth = torch::rand({3, 7, c.depth_width * c.depth_height + 1}) * 3.0;
  b.face_lengths = torch::tensor(cam, torch::kLong);
  b.depth_lengths = torch::tensor(std::vector<int64_t>{7, 3, 2}, torch::kLong);
  b.imu_lengths = torch::tensor(imu, torch::kLong);
  torch::Tensor padded, alone = torch::zeros({3, 9});
  {
    torch::NoGradGuard g;
    padded = net->forward(b);
    for (int64_t i = 0; i < 3; ++i) {
      Batch one;
      one.face = b.face.narrow(0, i, 1).narrow(1, 0, cam[static_cast<size_t>(i)]);
      one.imu = b.imu.narrow(0, i, 1).narrow(1, 0, imu[static_cast<size_t>(i)]);
      one.depth = b.depth.narrow(0, i, 1).narrow(1, 0, b.depth_lengths[i].item<int64_t>());
      alone[i] = net->forward(one)[0];
    }
  }
  EXPECT_LT((padded - alone).abs().max().item<float>(), 1e-5);
  // The padding does not reach the loss.
  net->train();
  Batch g = b;
  g.imu = b.imu.clone().set_requires_grad(true);
  g.face = b.face.clone().set_requires_grad(true);
  torch::manual_seed(1);
  net->forward(g).sum().backward();
  net->eval();
  EXPECT_EQ(g.imu.grad()[1].narrow(0, 31, 19).abs().max().item<float>(), 0.0f);
  EXPECT_EQ(g.face.grad()[2].narrow(0, 1, 6).abs().max().item<float>(), 0.0f);
  EXPECT_GT(g.imu.grad()[1].narrow(0, 0, 31).abs().max().item<float>(), 0.0f);

  const std::vector<std::string> classes = {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"};
  const std::string path = dir / "reachnet.ts.pt";
  ExportTorchScript(net, classes, path);
  ScriptedReachNet loaded(path);
  EXPECT_LT((loaded.Logits(b) - alone).abs().max().item<float>(), 1e-5);

  std::ofstream(dir / "model.pt", std::ios::binary) << net->Serialized();
  std::ofstream(dir / "config.json") << c.ToJson();
  WriteBatchFiles(b, dir.path().string());
  for (const std::string mode : {"logits", "scripted"}) {
    std::string out;
    const std::string args = mode == "logits" ? (dir / "config.json") + " " + (dir / "model.pt") : path;
    ASSERT_EQ(RunReachnetPy(mode + " " + args + " " + dir.path().string(), &out), 0) << out;
    auto ref = nlohmann::json::parse(out);
    if (mode == "scripted") ref = ref["logits"];
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 9; ++k) EXPECT_NEAR(alone[i][k].item<float>(), ref[i][k].get<float>(), 1e-4) << mode << i;
  }
}

// The TorchScript artefact gives the C++ network's logits in LibTorch (torch::jit::load) and
// in Python's torch (torch.jit.load, none of our code), for the fusion model and a unimodal one.
TEST(Model, ExportedTorchScriptAgreesInLibTorchAndPython) {
  for (const std::string mods : {"face,imu,depth", "imu"}) {
    testing_util::ScratchDir dir("ts");
    torch::manual_seed(5);
    ModelConfig c = ModelConfig::For(Preset::kCompact);
    std::string err;
    c.SetModalities(ParseModalities(mods));
    ReachNet net(c);
    net->SetNormalization(std::vector<double>(10, 0.3), std::vector<double>(10, 1.5), {0.5, 0.4, 0.0}, {0.1, 0.1, 0.05},
                          1.1, 0.5);
    net->eval();
    Batch b;
    if (c.face) b.face = torch::rand({2, 5, c.face_in});
    b.imu = torch::randn({2, 37, c.imu_in});
    if (c.depth) b.depth = torch::rand({2, 5, c.depth_width * c.depth_height + 1}) * 3.0;
    torch::Tensor logits;
    {
      torch::NoGradGuard g;
      logits = net->forward(b);
    }
    const std::vector<std::string> classes = {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"};
    const std::string path = dir / "reachnet.ts.pt";
    ExportTorchScript(net, classes, path);
    ScriptedReachNet loaded(path);
    EXPECT_EQ(loaded.classes(), classes);
    EXPECT_EQ(loaded.config().ToJson(), c.ToJson());
    const torch::Tensor scripted = loaded.Logits(b);
    EXPECT_LT((scripted - logits).abs().max().item<float>(), 1e-4) << mods;

    WriteBatchFiles(b, dir.path().string());
    std::string out;
    ASSERT_EQ(RunReachnetPy("scripted " + path + " " + dir.path().string(), &out), 0) << out;
    const auto ref = nlohmann::json::parse(out);
    EXPECT_EQ(ref["classes"].get<std::vector<std::string>>(), classes);
    for (int i = 0; i < 2; ++i)
      for (int k = 0; k < 9; ++k)
        EXPECT_NEAR(logits[i][k].item<float>(), ref["logits"][i][k].get<float>(), 1e-4) << mods;
  }
}

// The streaming predictor's pieces (each depth frame's latent on its own and the depth LSTM
// resumed frame by frame, the forward LSTM direction of the sequence branches resumed over
// chunks of rows, then forward_streamed) give forward()'s logits.
void StreamedPiecesWhole(const FaceInput& in);

TEST(Model, StreamedPiecesGiveTheWholeWindowLogits) {
  for (const FaceInput& in : kFaceInputs) {
    SCOPED_TRACE(in.name);
    StreamedPiecesWhole(in);
  }
}

void StreamedPiecesWhole(const FaceInput& in) {
  testing_util::ScratchDir dir("ts_stream");
  torch::manual_seed(8);
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  c.face_relative = in.relative;
  c.face_per_frame = in.per_frame;
  c.depth_relative = !in.relative;  // both depth inputs, each with each landmark reference
  ReachNet net(c);
  net->SetNormalization(std::vector<double>(10, 0.2), std::vector<double>(10, 1.3), {0.5, 0.4, 0.0}, {0.1, 0.1, 0.05},
                        1.1, 0.5);
  net->eval();
  const std::string path = dir / "reachnet.ts.pt";
  ExportTorchScript(net, {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"}, path);
  ScriptedReachNet m(path);
  const int hw = c.depth_width * c.depth_height;
  Batch b;
  b.face = torch::rand({1, 7, c.face_in});
  b.face[0][3].zero_();                              // a frame without a face
  b.face[0][0].narrow(0, 0, c.face_in - 1).zero_();  // nor in the first: a face_relative model's reference is row 1
  b.imu = torch::randn({1, 50, c.imu_in});
  b.depth = torch::rand({1, 7, hw + 1}) * 3.0;
  const torch::Tensor whole = m.Logits(b);
  EXPECT_LT((whole - net->forward(b)).abs().max().item<float>(), 1e-5);
  ScriptedReachNet::Streamed s;
  for (auto [branch, rows] : {std::pair<Branch, torch::Tensor>{Branch::kFace, b.face}, {Branch::kImu, b.imu}}) {
    std::vector<torch::Tensor> xs, outs;
    torch::Tensor h, cc;
    // Chunks of 1, 2, 3, ... rows, as arrivals and bursts give them.
    for (int64_t at = 0, n = 1; at < rows.size(1); at += n, ++n) {
      const int64_t k = std::min<int64_t>(n, rows.size(1) - at);
      const torch::Tensor x = m.Prepare(branch, rows.narrow(1, at, k), rows.narrow(1, 1, 1));
      auto r = m.Forward(branch, x, h, cc);
      xs.push_back(x);
      outs.push_back(r.out);
      h = r.h;
      cc = r.c;
    }
    (branch == Branch::kFace ? s.face_x : s.imu_x) = torch::cat(xs, 1);
    (branch == Branch::kFace ? s.face_fwd : s.imu_fwd) = torch::cat(outs, 1);
    // The direct decision's arrival work, chunk by chunk as well.
    std::vector<torch::Tensor> rev_in, qkv;
    for (size_t i = 0; i < xs.size(); ++i) {
      const auto p = m.Project(branch, xs[i], outs[i]);
      rev_in.push_back(p.rev_in);
      qkv.push_back(p.qkv);
    }
    (branch == Branch::kFace ? s.face_rev_in : s.imu_rev_in) = torch::cat(rev_in, 0);
    (branch == Branch::kFace ? s.face_qkv : s.imu_qkv) = torch::cat(qkv, 0);
  }
  torch::Tensor h, cc;
  for (int t = 0; t < 7; ++t) {
    const torch::Tensor latent =
        m.DepthFrames(b.depth[0][t].narrow(0, 0, hw).unsqueeze(0), b.depth[0][0].narrow(0, 0, hw).unsqueeze(0));
    const torch::Tensor row = torch::cat({latent, b.depth[0][t].narrow(0, hw, 1).unsqueeze(0)}, 1).unsqueeze(0);
    auto r = m.Forward(Branch::kDepth, row, h, cc);
    h = r.h;
    cc = r.c;
  }
  s.depth_h = h;
  const torch::Tensor streamed = m.LogitsStreamed(s);
  EXPECT_LT((streamed - whole).abs().max().item<float>(), 1e-5);
  const torch::Tensor direct = m.LogitsDirect(s);
  ASSERT_EQ(direct.sizes(), whole.sizes());
  EXPECT_LT((direct - whole).abs().max().item<float>(), 1e-5);
  EXPECT_GT(whole.abs().max().item<float>(), 1e-3);  // not trivially zero
}

// A recurrence of 128 to 256 units over many rows (the paper preset's IMU reverse pass at
// the decision) runs in two halves on two threads: the same values as one thread, bit for
// bit (RC_NO_RECUR_HALVES=1), and the whole window's logits.
TEST(Model, ARecurrenceInHalvesGivesOneThreadsValues) {
  testing_util::ScratchDir dir("ts_halves");
  const int threads = torch::get_num_threads();
  torch::set_num_threads(2);
  torch::manual_seed(11);
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  c.SetModalities(ParseModalities("imu"));
  c.imu_hidden = 128;
  ReachNet net(c);
  net->eval();
  const std::string path = dir / "reachnet.ts.pt";
  ExportTorchScript(net, {"TL", "TC", "TR", "CL", "C", "CR", "BL", "BC", "BR"}, path);
  ScriptedReachNet m(path);
  Batch b;
  b.imu = torch::randn({1, 50, c.imu_in});
  const torch::Tensor x = m.Prepare(Branch::kImu, b.imu, b.imu.narrow(1, 0, 1));
  const auto fwd = m.Forward(Branch::kImu, x, torch::Tensor(), torch::Tensor());
  const auto p = m.Project(Branch::kImu, x, fwd.out);
  const torch::Tensor halves = m.SequenceContribution(Branch::kImu, p.rev_in, p.qkv);
  setenv("RC_NO_RECUR_HALVES", "1", 1);
  const torch::Tensor one = m.SequenceContribution(Branch::kImu, p.rev_in, p.qkv);
  const auto fwd_one = m.Forward(Branch::kImu, x, torch::Tensor(), torch::Tensor());
  unsetenv("RC_NO_RECUR_HALVES");
  auto differs = [](const torch::Tensor& a, const torch::Tensor& b) { return (a - b).abs().max().item<float>(); };
  EXPECT_TRUE(torch::equal(halves, one)) << "largest difference " << differs(halves, one);
  // The forward pass over 50 rows too.
  EXPECT_TRUE(torch::equal(fwd.out, fwd_one.out)) << "largest difference " << differs(fwd.out, fwd_one.out);
  EXPECT_TRUE(torch::equal(fwd.h, fwd_one.h)) << "largest difference " << differs(fwd.h, fwd_one.h);
  ScriptedReachNet::Streamed s;
  s.imu_x = x;
  s.imu_fwd = fwd.out;
  s.imu_rev_in = p.rev_in;
  s.imu_qkv = p.qkv;
  EXPECT_LT((m.LogitsDirect(s) - m.Logits(b)).abs().max().item<float>(), 1e-5);
  torch::set_num_threads(threads);
}

// An artefact without the streaming methods (one exported before them) is refused with
// the remedy named.
TEST(Model, AnArtefactWithoutTheStreamingMethodsSaysToExportAgain) {
  testing_util::ScratchDir dir("ts_old");
  torch::jit::Module old("reachcast.ReachNet");
  old.register_attribute("reachcast_config", c10::StringType::get(),
                         ModelConfig::For(Preset::kCompact).ToJson().dump());
  old.register_attribute("reachcast_classes", c10::StringType::get(), std::string("[\"TL\"]"));
  old.define("def forward(self, face, imu, depth):\n    return imu\n");
  old.save(dir / "old.ts.pt");
  try {
    ScriptedReachNet m(dir / "old.ts.pt");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("old.ts.pt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("export it again"), std::string::npos) << e.what();
  }
}

// A new network's parameters are those LibTorch's own layers (nn::LSTM,
// nn::MultiheadAttention, nn::Conv2d, nn::Linear) get from the same seed, bit for bit, in the
// tensor table's order (parameters.h) layer by layer.
TEST(Model, ParametersStartAsLibTorchsLayersStartThem) {
  namespace nn = torch::nn;
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  c.SetModalities(ParseModalities("imu,depth"));
  torch::manual_seed(21);
  ReachNet net(c);
  torch::manual_seed(21);
  nn::LSTM lstm(nn::LSTMOptions(c.imu_in, c.imu_hidden).batch_first(true).bidirectional(true));
  nn::MultiheadAttention attention(nn::MultiheadAttentionOptions(2 * c.imu_hidden, c.imu_heads));
  nn::Conv2d conv1(nn::Conv2dOptions(1, c.conv1_filters, c.conv1_kernel));
  nn::Conv2d conv2(nn::Conv2dOptions(c.conv1_filters, c.conv2_filters, c.conv2_kernel));
  nn::Linear fc(c.DepthFlatten(), c.depth_latent);
  nn::LSTM depth_lstm(nn::LSTMOptions(c.depth_latent + 1, c.depth_lstm_hidden).batch_first(true));
  struct Part {
    Block block;
    Layer layer;
    int index;
    nn::Module* module;
  };
  std::vector<Part> layers = {
      {Block::kImu, Layer::kLstm, 0, lstm.ptr().get()},     {Block::kImu, Layer::kAttention, 0, attention.ptr().get()},
      {Block::kDepth, Layer::kConv1, 0, conv1.ptr().get()}, {Block::kDepth, Layer::kConv2, 0, conv2.ptr().get()},
      {Block::kDepth, Layer::kFc, 0, fc.ptr().get()},       {Block::kDepth, Layer::kLstm, 0, depth_lstm.ptr().get()}};
  std::vector<nn::Linear> head;
  int in = c.FusionWidth();
  for (size_t i = 0; i <= c.classifier_hidden.size(); ++i) {
    const bool hidden = i < c.classifier_hidden.size();
    const int out = hidden ? c.classifier_hidden[i] : c.num_classes;
    head.emplace_back(in, out);
    in = out;
    layers.push_back({Block::kClassifier, hidden ? Layer::kHidden : Layer::kOutput, hidden ? static_cast<int>(i) : 0,
                      head.back().ptr().get()});
  }
  const std::vector<TensorSpec> table = NetworkTensors(c);
  size_t compared = 0;
  for (const Part& part : layers) {
    std::vector<const TensorSpec*> specs;
    for (const TensorSpec& s : table) {
      if (s.key.block == part.block && s.key.layer == part.layer && s.key.index == part.index) specs.push_back(&s);
    }
    std::vector<torch::Tensor> theirs;
    for (const auto& p : part.module->named_parameters()) {
      if (p.value().defined()) theirs.push_back(p.value());
    }
    ASSERT_EQ(specs.size(), theirs.size()) << BlockName(part.block) << " layer " << static_cast<int>(part.layer);
    for (size_t k = 0; k < specs.size(); ++k) {
      const std::string& name = specs[k]->name;
      ASSERT_TRUE(net->module().hasattr(name)) << name;
      EXPECT_EQ(specs[k]->shape, theirs[k].sizes().vec()) << name;
      EXPECT_TRUE(torch::equal(net->module().attr(name).toTensor(), theirs[k])) << name;
      ++compared;
    }
  }
  EXPECT_EQ(static_cast<long long>(compared), static_cast<long long>(net->parameters().size()));
  EXPECT_EQ(net->CountParameters(), ParameterCount(c));
}

// The definition reads the table's tensors and attributes and nothing else: every `self.x` of
// the compiled source is a method, a tensor or an attribute of the table (or the module's
// own flags), and every parameter of the table is read, for each set of modalities.
TEST(Model, DefinitionReadsTheTensorTable) {
  for (const char* modalities : {"face", "imu", "depth", "face,imu", "face,imu,depth"}) {
    for (bool options : {false, true}) {
      ModelConfig c = ModelConfig::For(Preset::kCompact);
      c.SetModalities(ParseModalities(modalities));
      c.face_relative = c.face_per_frame = options;
      c.depth_relative = !options;
      const std::string source = TorchScriptSource(c);
      std::set<std::string> known = {"training", "modality_dropout"};
      for (const TensorSpec& s : NetworkTensors(c)) known.insert(s.name);
      for (const AttributeSpec& a : NetworkAttributes(c)) known.insert(a.name);
      const std::regex def("def ([a-z_0-9]+)\\("), self("self\\.([a-z_0-9]+)");
      for (auto it = std::sregex_iterator(source.begin(), source.end(), def); it != std::sregex_iterator(); ++it) {
        known.insert((*it)[1]);
      }
      std::set<std::string> read;
      for (auto it = std::sregex_iterator(source.begin(), source.end(), self); it != std::sregex_iterator(); ++it) {
        read.insert((*it)[1]);
        EXPECT_TRUE(known.count((*it)[1])) << modalities << ": the definition reads " << (*it)[1];
      }
      for (const TensorSpec& s : NetworkTensors(c)) {
        if (!s.buffer) EXPECT_TRUE(read.count(s.name)) << modalities << ": " << s.name << " is never read";
      }
      for (const AttributeSpec& a : NetworkAttributes(c)) {
        EXPECT_TRUE(read.count(a.name)) << modalities << ": " << a.name << " is never read";
      }
    }
  }
}

// Names are the table's, each once; an artefact written before the table named the
// classifier's layers as the nn::Sequential they had been, and those names still load.
TEST(Model, TensorNamesAreUniqueAndTheOldClassifierNamesMap) {
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  std::set<std::string> names;
  for (const TensorSpec& s : NetworkTensors(c)) EXPECT_TRUE(names.insert(s.name).second) << s.name;
  for (const AttributeSpec& a : NetworkAttributes(c)) EXPECT_TRUE(names.insert(a.name).second) << a.name;
  EXPECT_EQ(TensorName({Block::kFace, Layer::kLstm, Role::kWeightIh, 0, true}), "face_lstm_weight_ih_l0_reverse");
  EXPECT_EQ(TensorName({Block::kClassifier, Layer::kHidden, Role::kDropout, 1}), "classifier_1_dropout");
  ASSERT_EQ(c.classifier_hidden.size(), 3u);
  EXPECT_EQ(LegacyTensorName({Block::kClassifier, Layer::kHidden, Role::kWeight, 1}, c), "classifier_3_weight");
  EXPECT_EQ(LegacyTensorName({Block::kClassifier, Layer::kOutput, Role::kBias}, c), "classifier_9_bias");
  EXPECT_EQ(LegacyTensorName({Block::kImu, Layer::kLstm, Role::kWeightIh}, c), "");
  // A checkpoint of the old names copies into a network of the new ones.
  c.SetModalities(ParseModalities("imu"));
  ReachNet net(c), other(c);
  torch::jit::Module old("reachcast.Old");
  for (const TensorSpec& s : NetworkTensors(c)) {
    const std::string legacy = LegacyTensorName(s.key, c);
    const torch::Tensor t = other->module().attr(s.name).toTensor();
    if (s.buffer) {
      old.register_buffer(legacy.empty() ? s.name : legacy, t);
    } else {
      old.register_parameter(legacy.empty() ? s.name : legacy, t, false);
    }
  }
  old.register_attribute("modality_dropout", c10::FloatType::get(), 0.0);
  old.register_attribute("reachcast_config", c10::StringType::get(), c.ToJson().dump());
  old.define("def fuse(self, parts: List[Tensor]):\n    return torch.cat(parts, 1)\n");
  testing_util::ScratchDir dir("legacy_names");
  old.save(dir / "old.pt");
  const auto loaded = ReachNetImpl::Load(dir / "old.pt");
  ASSERT_TRUE(loaded->module().hasattr("classifier_9_weight"));
  EXPECT_EQ(loaded->CountParameters(), ParameterCount(c));
  net->CopyFrom(*loaded, "old.pt");
  for (const TensorSpec& s : NetworkTensors(c)) {
    EXPECT_TRUE(torch::equal(net->module().attr(s.name).toTensor(), other->module().attr(s.name).toTensor())) << s.name;
  }
}

// A checkpoint or model.pt that torch::save wrote from the C++ modules of earlier versions
// is refused with the remedy named; a saved network loads back equal.
TEST(Model, OldCheckpointsAreRefusedAndSavedNetworksLoadBack) {
  testing_util::ScratchDir dir("ckpt");
  torch::nn::Linear old(3, 2);
  torch::save(old, dir / "model.pt");
  try {
    ReachNetImpl::Load(dir / "model.pt");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("model.pt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("train again"), std::string::npos) << e.what();
  }
  ModelConfig c = ModelConfig::For(Preset::kCompact);
  c.SetModalities(ParseModalities("imu"));
  ReachNet net(c);
  std::ofstream(dir / "new.pt", std::ios::binary) << net->Serialized();
  const auto back = ReachNetImpl::Load(dir / "new.pt");
  EXPECT_EQ(back->config.ToJson(), c.ToJson());
  Batch b;
  b.imu = torch::randn({2, 20, c.imu_in});
  net->eval();
  back->eval();
  torch::NoGradGuard g;
  EXPECT_TRUE(torch::equal(net->forward(b), back->forward(b)));
  ModelConfig other = c;
  other.imu_hidden = c.imu_hidden / 2;
  ReachNet small(other);
  try {
    small->CopyFrom(*back, "new.pt");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("imu_lstm_weight_ih_l0"), std::string::npos) << e.what();
  }
}

TEST(Model, LoadingSomethingElseAsAnArtefactNamesTheFile) {
  testing_util::ScratchDir dir("ts_bad");
  std::ofstream(dir / "junk.pt") << "not a zip";
  try {
    ScriptedReachNet m(dir / "junk.pt");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("junk.pt"), std::string::npos) << e.what();
  }
}

// A trees spec of every stream with small inputs: 4 landmarks, 3 IMU channels, 32 x 24 depth.
TreeFeatureSpec SmallTreeSpec(bool per_frame) {
  TreeFeatureSpec s;
  s.face = s.imu = s.depth = true;
  s.face_per_frame = per_frame;
  s.face_rows = 5;
  s.imu_rows = 30;
  s.depth_rows = 5;
  s.face_in = 4 * 3 + 1;
  s.imu_in = 4;
  s.depth_width = 32;
  s.depth_height = 24;
  return s;
}

// Windows of the spec's rows with an elapsed column, some rows zero (gaps).
Batch SmallWindows(const TreeFeatureSpec& s, int64_t n, int face_rows, int imu_rows, int depth_rows) {
  Batch b;
  b.face = torch::randn({n, face_rows, s.face_in});
  b.imu = torch::randn({n, imu_rows, s.imu_in});
  b.depth = torch::rand({n, depth_rows, s.depth_width * s.depth_height + 1});
  b.face.index_put_({torch::indexing::Slice(), 1}, 0.0f);   // a face frame lost
  b.depth.index_put_({torch::indexing::Slice(), 2}, 0.0f);  // a depth gap
  return b;
}

// The trees' own walk (what every prediction uses) gives XGBoost's probabilities, on features
// with missing values, before and after the booster's bytes are read back.
TEST(Trees, TheirWalkPredictsAsXGBoostDoes) {
  torch::manual_seed(3);
  const TreeFeatureSpec spec = SmallTreeSpec(false);
  const Batch b = SmallWindows(spec, 120, spec.face_rows, spec.imu_rows, spec.depth_rows);
  FeatureMatrix x = TreeFeatures(b, spec);
  for (size_t i = 0; i < x.values.size(); i += 7) x.values[i] = std::numeric_limits<float>::quiet_NaN();
  std::vector<int> labels;
  for (size_t i = 0; i < x.rows; ++i) {
    // Classes from the features, so that the trees split.
    labels.push_back((x.values[i * x.cols + 3] > 0 ? 1 : 0) + (x.values[i * x.cols + 40] > 0 ? 2 : 0) +
                     static_cast<int>(i % 2) * 4);
  }
  TreeParams p;
  p.rounds = 30;
  p.threads = 1;
  const TreeModel m = TreeModel::Fit(x, labels, 9, p, spec);
  EXPECT_GT(m.NodeCount(), m.TreeCount());
  const torch::Tensor walk = m.Predict(x), xgb = m.PredictWithXGBoost(x);
  ASSERT_EQ(walk.sizes(), xgb.sizes());
  EXPECT_LT((walk - xgb).abs().max().item<float>(), 1e-6f);
  EXPECT_TRUE(walk.argmax(1).equal(xgb.argmax(1)));
  const TreeModel back = TreeModel::FromBytes(m.Bytes(), spec, 9, "trees.ubj");
  EXPECT_TRUE(back.Predict(x).equal(walk));
  EXPECT_EQ(back.TreeCount(), m.TreeCount());
  // A random forest (XGBoost's mode: one round of parallel trees) walks alike.
  p.forest = 20;
  p.max_depth = 6;
  const TreeModel f = TreeModel::Fit(x, labels, 9, p, spec);
  EXPECT_GT(f.TreeCount(), 20u);
  EXPECT_LT((f.Predict(x) - f.PredictWithXGBoost(x)).abs().max().item<float>(), 1e-6f);
}

// A live window's features kept as its rows arrive (some rows given before a gap among them
// was filled, then every slot at the decision) are the columns of the whole window as a batch,
// with landmarks as they are or in their own frame, and with fewer slots than the trees were
// fitted with.
TEST(Trees, AWindowsFeaturesKeptAsItsRowsArriveAreTheWholeWindows) {
  torch::manual_seed(4);
  for (const bool per_frame : {false, true}) {
    for (const int slots : {5, 4}) {
      const TreeFeatureSpec spec = SmallTreeSpec(per_frame);
      const int imu_slots = slots == 5 ? 30 : 24;
      const Batch b = SmallWindows(spec, 1, slots, imu_slots, slots);
      const FeatureMatrix whole = TreeFeatures(b, spec);
      auto rows = [](const torch::Tensor& t) {
        return std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
      };
      const std::vector<float> face = rows(b.face[0].contiguous()), imu = rows(b.imu[0].contiguous());
      TreeWindowFeatures w(spec);
      // Two face rows, then a third with the second changed (an out-of-order arrival).
      std::vector<float> early = face;
      std::fill(early.begin() + spec.face_in, early.begin() + 2 * spec.face_in, 0.5f);
      w.Face(early, 3);
      w.Imu(imu, imu_slots / 2);
      w.Prepare();  // columns made from the rows so far (depth not yet given): made again below
      w.Face(face, slots);
      w.Imu(imu, imu_slots);
      std::vector<std::vector<float>> blocks(static_cast<size_t>(slots), std::vector<float>(kTreeDepthBlocks));
      std::vector<const float*> depth;
      for (int k = 0; k < slots; ++k) {
        TreeDepthBlocks(b.depth[0][k].contiguous().data_ptr<float>(), spec.depth_width, spec.depth_height,
                        blocks[static_cast<size_t>(k)].data());
        depth.push_back(k == 2 ? nullptr : blocks[static_cast<size_t>(k)].data());  // slot 2: the gap, zeros
      }
      w.Depth(depth);
      const FeatureMatrix& kept = w.Features();
      ASSERT_EQ(kept.cols, whole.cols) << per_frame << " " << slots;
      for (size_t i = 0; i < whole.cols; ++i) {
        const float a = kept.values[i], c = whole.values[i];
        EXPECT_TRUE(a == c || (std::isnan(a) && std::isnan(c))) << whole.names[i] << ": " << a << " vs " << c;
      }
    }
  }
}

}  // namespace
}  // namespace reachcast::model
