// Tests of the TFLite interpreter and the face mesh: operators against reference values,
// malformed models refused, landmarks within MediaPipe's own by a golden file.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "reachcast/core/error.h"
#include "reachcast/facemesh/face_mesh.h"
#include "reachcast/facemesh/tflite.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/image_codecs.h"
#include "test_util.h"
#include "tflite_subset_generated.h"

namespace reachcast::facemesh {
namespace {

std::string ModelPath(const std::string& name) { return std::string(REACHCAST_FACEMESH_MODELS_DIR) + "/" + name; }

TEST(Tflite, ReadsTheLandmarkModelWithItsInputsOutputsAndOperators) {
  TfliteModel m(ModelPath("face_landmark.tflite"));
  ASSERT_EQ(m.inputs().size(), 1u);
  EXPECT_EQ(m.inputs()[0].name, "input_1");
  EXPECT_EQ(m.inputs()[0].shape, (std::vector<int>{1, 192, 192, 3}));
  std::map<std::string, std::vector<int>> outs;
  for (const auto& o : m.outputs()) outs[o.name] = o.shape;
  EXPECT_EQ(outs["conv2d_21"], (std::vector<int>{1, 1, 1, 1404}));
  EXPECT_EQ(outs["conv2d_31"], (std::vector<int>{1, 1, 1, 1}));
  for (const auto& [op, n] : m.OperatorCounts()) std::printf("  %s x %d\n", op.c_str(), n);
  const auto r = m.Run({torch::zeros({1, 192, 192, 3})});
  EXPECT_EQ(r.at("conv2d_21").sizes().vec(), (std::vector<int64_t>{1, 1, 1, 1404}));
}

TEST(Tflite, ReadsTheDetector) {
  TfliteModel m(ModelPath("face_detection_short_range.tflite"));
  ASSERT_EQ(m.inputs().size(), 1u);
  EXPECT_EQ(m.inputs()[0].shape, (std::vector<int>{1, 128, 128, 3}));
  std::map<std::string, std::vector<int>> outs;
  for (const auto& o : m.outputs()) outs[o.name] = o.shape;
  EXPECT_EQ(outs["regressors"], (std::vector<int>{1, 896, 16}));
  EXPECT_EQ(outs["classificators"], (std::vector<int>{1, 896, 1}));
  for (const auto& [op, n] : m.OperatorCounts()) std::printf("  %s x %d\n", op.c_str(), n);
  const auto r = m.Run({torch::zeros({1, 128, 128, 3})});
  EXPECT_EQ(r.at("regressors").sizes().vec(), (std::vector<int64_t>{1, 896, 16}));
}

cv::Mat ReadRgb(const std::string& path) {
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  cv::Mat rgb;
  if (!bgr.empty()) cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  return rgb;
}

FaceMeshOptions Options() {
  FaceMeshOptions o;
  o.detector = ModelPath("face_detection_short_range.tflite");
  o.landmarks = ModelPath("face_landmark.tflite");
  o.tracking = false;
  return o;
}

// MediaPipe's own landmarks for images that Debian's opencv-doc ships, produced once by
// tools/mediapipe-reference (MediaPipe in headless Chromium): ours match them to a mean
// error under 0.5 px and a maximum under 2 px.
TEST(FaceMesh, MatchesMediaPipeOnTheGoldenImages) {
  std::ifstream f(testing_util::SourcePath("tests/data/facemesh/mediapipe_landmarks.json"));
  ASSERT_TRUE(f) << "golden file missing";
  const auto golden = nlohmann::json::parse(f);
  ASSERT_GE(golden["images"].size(), 3u);
  FaceMesher mesher(Options());
  for (const auto& im : golden["images"]) {
    const std::string file = im["file"];
    const cv::Mat rgb = ReadRgb(file);
    ASSERT_FALSE(rgb.empty()) << file << " (installed by opencv-doc)";
    ASSERT_EQ(rgb.cols, im["width"].get<int>());
    ASSERT_EQ(rgb.rows, im["height"].get<int>());
    ASSERT_EQ(im["faces"].size(), 1u);
    const auto& ref = im["faces"][0];
    const FaceMeshResult r = mesher.Process(rgb);
    ASSERT_TRUE(r.found) << file;
    ASSERT_EQ(r.xyz.size(), 468u * 3);
    double sum = 0, worst = 0;
    for (size_t i = 0; i < 468; ++i) {
      const double dx = (r.xyz[3 * i] - ref[i][0].get<double>()) * rgb.cols;
      const double dy = (r.xyz[3 * i + 1] - ref[i][1].get<double>()) * rgb.rows;
      const double e = std::hypot(dx, dy);
      sum += e;
      worst = std::max(worst, e);
    }
    const double mean = sum / 468;
    std::printf("  %s: mean %.3f px, max %.3f px\n", file.c_str(), mean, worst);
    EXPECT_LT(mean, 0.5) << file;
    EXPECT_LT(worst, 2.0) << file;
  }
}

// A frame of the tracked stream: the second frame's region comes from the first frame's
// landmarks and gives nearly the same mesh; an image without a face gives "no face" and
// resets tracking.
TEST(FaceMesh, TracksFromThePreviousLandmarksAndReportsNoFace) {
  const cv::Mat rgb = ReadRgb("/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg");
  ASSERT_FALSE(rgb.empty());
  FaceMeshOptions o = Options();
  o.tracking = true;
  FaceMesher mesher(o);
  const FaceMeshResult first = mesher.Process(rgb);
  ASSERT_TRUE(first.found);
  EXPECT_FALSE(first.tracked);
  const FaceMeshResult second = mesher.Process(rgb);
  ASSERT_TRUE(second.found);
  EXPECT_TRUE(second.tracked);
  double mean = 0;
  for (size_t i = 0; i < 468; ++i) {
    mean += std::hypot((first.xyz[3 * i] - second.xyz[3 * i]) * rgb.cols,
                       (first.xyz[3 * i + 1] - second.xyz[3 * i + 1]) * rgb.rows) /
            468;
  }
  EXPECT_LT(mean, 3.0);
  const cv::Mat blank(360, 640, CV_8UC3, cv::Scalar(90, 90, 90));
  const FaceMeshResult none = mesher.Process(blank);
  EXPECT_FALSE(none.found);
  EXPECT_TRUE(none.xyz.empty());
  EXPECT_FALSE(mesher.Process(rgb).tracked);  // detected again, not tracked
}

// A recording with a colour stream (bgra8, as the Azure Kinect driver publishes it) and no
// face mesh: `facemesh --bag`'s function writes a copy with the face mesh stream, one mesh per
// colour frame with its stamp, every other message kept.
TEST(FaceMesh, AddsTheFaceStreamToACopyOfARecording) {
  testing_util::ScratchDir dir("facemesh_bag");
  const cv::Mat face = ReadRgb("/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg");
  ASSERT_FALSE(face.empty());
  cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(100, 100, 100));
  face.copyTo(frame(cv::Rect(160, 80, face.cols, face.rows)));
  const TopicMap topics;
  const std::string in = dir / "colour.bag", out = dir / "with_faces.bag";
  {
    RecordingWriterOptions wo;
    RecordingWriter w(in, wo);
    for (int k = 0; k < 4; ++k) {
      ColourImage c;
      c.stamp = SecondsToNs(10.0 + k / 15.0);
      c.width = frame.cols;
      c.height = frame.rows;
      c.rgb.assign(frame.data, frame.data + frame.total() * 3);
      w.Write(topics.colour, c, "bgra8");
      ImuReading r;
      r.stamp = c.stamp + SecondsToNs(0.001);
      r.accel = {0, 0, 9.81};
      w.Write(r);
    }
    w.Close();
  }
  FaceMeshOptions o = Options();
  o.tracking = true;
  FaceMesher mesher(o);
  const AddFacesSummary s = AddFaceMeshes(in, out, topics.colour, topics, [&](const ColourImage& c) {
    const cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.rgb.data()));
    FaceMesh f;
    f.xyz = mesher.Process(rgb).xyz;
    return f;
  });
  EXPECT_EQ(s.colour_frames, 4);
  EXPECT_EQ(s.faces, 4);
  EXPECT_EQ(s.messages, 8);
  RecordingReadOptions ro;
  ro.depth = ro.cues = false;
  ro.tolerate_missing = true;
  const Recording r = ReadRecording(out, ro);
  ASSERT_EQ(r.face.size(), 4u);
  EXPECT_EQ(r.imu.size(), 4u);
  FaceMesher still(Options());
  const FaceMeshResult first = still.Process(frame);
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(r.face[k].stamp, SecondsToNs(10.0 + k / 15.0));
    ASSERT_TRUE(r.face[k].detected());
  }
  for (size_t i = 0; i < 468 * 3; ++i) ASSERT_NEAR(r.face[0].xyz[i], first.xyz[i], 1e-6);
  // The output already has faces: a second pass is refused.
  EXPECT_THROW(
      AddFaceMeshes(out, dir / "again.bag", topics.colour, topics, [](const ColourImage&) { return FaceMesh(); }),
      InputError);
}

// A camera recorded as image_transport's compressed stream (sensor_msgs/CompressedImage): PNG
// gives the raw stream's landmarks exactly, JPEG within its compression error (measured
// here and printed); in a ROS 1 bag and in a rosbag2 recording alike.
TEST(FaceMesh, ACompressedColourStreamGivesTheRawStreamsLandmarks) {
  testing_util::ScratchDir dir("facemesh_compressed");
  const cv::Mat face = ReadRgb("/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg");
  ASSERT_FALSE(face.empty());
  const TopicMap topics;
  auto record = [&](const std::string& path, const std::string& how, RecordingFormat format) {
    RecordingWriterOptions wo;
    wo.format = format;
    RecordingWriter w(path, wo);
    for (int k = 0; k < 3; ++k) {
      cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(100, 100, 100));
      face.copyTo(frame(cv::Rect(150 + 10 * k, 80, face.cols, face.rows)));  // the head moves a little
      ColourImage c;
      c.stamp = SecondsToNs(10.0 + k / 15.0);
      c.width = frame.cols;
      c.height = frame.rows;
      c.rgb.assign(frame.data, frame.data + frame.total() * 3);
      if (how == "raw") {
        w.Write(topics.colour, c);
      } else {
        w.Write(topics.colour, EncodeCompressedColour(c, how, 80));  // 80: image_transport's default JPEG quality
      }
    }
    w.Close();
  };
  auto meshes = [&](const std::string& in) {
    FaceMesher mesher(Options());
    const bool bag = in.size() > 4 && in.compare(in.size() - 4, 4, ".bag") == 0;
    const std::string out = bag ? in.substr(0, in.size() - 4) + "_faces.bag" : in + "_faces";
    AddFaceMeshes(
        in, out, topics.colour, topics,
        [&](const ColourImage& c) {
          const cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.rgb.data()));
          FaceMesh f;
          f.xyz = mesher.Process(rgb).xyz;
          return f;
        },
        DecodeCompressedColour);
    RecordingReadOptions ro;
    ro.depth = ro.cues = ro.imu = false;
    return ReadRecording(out, ro).face;
  };
  record(dir / "raw.bag", "raw", RecordingFormat::kRos1);
  record(dir / "png.bag", "png", RecordingFormat::kRos1);
  record(dir / "jpeg.bag", "jpeg", RecordingFormat::kRos1);
  record(dir / "jpeg_mcap", "jpeg", RecordingFormat::kMcap);
  const auto raw = meshes(dir / "raw.bag"), png = meshes(dir / "png.bag"), jpeg = meshes(dir / "jpeg.bag"),
             jpeg2 = meshes(dir / "jpeg_mcap");
  ASSERT_EQ(raw.size(), 3u);
  ASSERT_EQ(png.size(), 3u);
  ASSERT_EQ(jpeg.size(), 3u);
  ASSERT_EQ(jpeg2.size(), 3u);
  double max_err = 0, sum = 0;
  int n = 0;
  for (size_t k = 0; k < 3; ++k) {
    ASSERT_TRUE(raw[k].detected() && png[k].detected() && jpeg[k].detected());
    EXPECT_EQ(jpeg[k].stamp, raw[k].stamp);
    for (size_t i = 0; i < raw[k].xyz.size(); ++i) {
      ASSERT_NEAR(png[k].xyz[i], raw[k].xyz[i], 1e-6);
      ASSERT_EQ(jpeg2[k].xyz[i], jpeg[k].xyz[i]);
      if (i % 3 == 2) continue;  // x and y in pixels; z is relative depth
      const double e = std::abs(jpeg[k].xyz[i] - raw[k].xyz[i]);
      max_err = std::max(max_err, e);
      sum += e;
      ++n;
    }
  }
  // How lossy the JPEG frames are: their pixels against the raw ones.
  cv::Mat frame(480, 640, CV_8UC3, cv::Scalar(100, 100, 100));
  face.copyTo(frame(cv::Rect(150, 80, face.cols, face.rows)));
  ColourImage c{0, frame.cols, frame.rows, std::vector<uint8_t>(frame.data, frame.data + frame.total() * 3)};
  const ColourImage back = DecodeCompressedColour(EncodeCompressedColour(c, "jpeg", 80), "f", "/rgb");
  double pixel_err = 0;
  for (size_t i = 0; i < c.rgb.size(); ++i)
    pixel_err += std::abs(static_cast<int>(back.rgb[i]) - static_cast<int>(c.rgb[i]));
  pixel_err /= static_cast<double>(c.rgb.size());
  std::printf(
      "JPEG (quality 80, %.2f grey levels from the raw pixels on average): landmark x, y differ from the raw "
      "frames' by %.3f px on average, %.3f px at most\n",
      pixel_err, sum / n, max_err);
  EXPECT_GT(pixel_err, 0.1);  // the JPEG frames are not the raw ones
  EXPECT_LT(sum / n, 1.5);
  EXPECT_LT(max_err, 6.0);
  // Formats other than JPEG and PNG, and data that do not decode, are named.
  CompressedColour bad = EncodeCompressedColour(ColourImage{1, 8, 8, std::vector<uint8_t>(192, 7)}, "png");
  bad.format = "tiff";
  auto field_of = [&] {
    try {
      DecodeCompressedColour(bad, "f.bag", "/rgb");
    } catch (const InputError& x) {
      return x.field();
    }
    return std::string("no error");
  };
  EXPECT_EQ(field_of(), "/rgb format");
  bad.format = "jpeg";
  bad.data.resize(10);
  EXPECT_EQ(field_of(), "/rgb data");
}

TEST(FaceMesh, AnchorsAndWeightedSuppression) {
  const auto a = FaceDetectorAnchors();
  ASSERT_EQ(a.size(), 896u);
  EXPECT_FLOAT_EQ(a[0][0], 0.5f / 16);
  EXPECT_FLOAT_EQ(a[1][0], 0.5f / 16);   // two anchors per cell at stride 8
  EXPECT_FLOAT_EQ(a[512][0], 0.5f / 8);  // then stride 16: six per cell
  EXPECT_FLOAT_EQ(a[895][1], 7.5f / 8);
  FaceDetection d1, d2, d3;
  d1.xmin = 0.1f, d1.ymin = 0.1f, d1.width = d1.height = 0.2f, d1.score = 0.9f;
  d2 = d1;
  d2.xmin = 0.12f, d2.score = 0.6f;
  d3 = d1;
  d3.xmin = 0.7f, d3.score = 0.8f;
  const auto out = WeightedNms({d2, d3, d1}, 0.3f);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FLOAT_EQ(out[0].score, 0.9f);
  EXPECT_NEAR(out[0].xmin, (0.9 * 0.1 + 0.6 * 0.12) / 1.5, 1e-6);  // score-weighted
  EXPECT_FLOAT_EQ(out[1].xmin, 0.7f);
}

// Boxes of no area or of NaN (what a corrupt detector gives) overlap nothing, not even
// themselves: each still leaves the list, so the suppression ends (it looped, growing its
// output, on a mutated detector model).
TEST(FaceMesh, SuppressionEndsOnBoxesOfNoAreaOrNaN) {
  FaceDetection empty, nan;
  empty.score = 0.9f;
  nan.xmin = std::nanf("");
  nan.width = nan.height = 0.2f;
  nan.score = 0.8f;
  const auto out = WeightedNms({empty, nan, empty}, 0.3f);
  EXPECT_EQ(out.size(), 3u);
}

namespace fb = reachcast::tflite_schema;

// A one-operator model written with flatbuffers' builder: input tensor 0 [1, 4, 4, 1], weights
// tensor 1 (buffer 1) when given, output tensor 2.
std::string OneOperatorModel(const std::string& path, int code, const std::string& custom,
                             const std::vector<float>& weights, const std::vector<int>& weight_shape,
                             const std::vector<int>& out_shape, int stride = 1, int dilation = 1) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<flatbuffers::Offset<fb::Tensor>> tensors;
  const std::vector<int> in_shape = {1, 4, 4, 1};
  tensors.push_back(fb::CreateTensorDirect(b, &in_shape, 0, 0, "input"));
  tensors.push_back(fb::CreateTensorDirect(b, &weight_shape, 0, weights.empty() ? 0 : 1, "weights"));
  tensors.push_back(fb::CreateTensorDirect(b, &out_shape, 0, 0, "output"));
  const std::vector<int> op_in = weights.empty() ? std::vector<int>{0} : std::vector<int>{0, 1, -1};
  const std::vector<int> op_out = {2};
  flatbuffers::Offset<void> options = 0;
  auto type = fb::BuiltinOptions_NONE;
  if (code == 3) {
    options = fb::CreateConv2DOptions(b, 0 /* SAME */, stride, stride, 0, dilation, dilation).Union();
    type = fb::BuiltinOptions_Conv2DOptions;
  }
  std::vector<flatbuffers::Offset<fb::Operator>> ops = {
      fb::CreateOperator(b, 0, b.CreateVector(op_in), b.CreateVector(op_out), type, options)};
  const std::vector<int> g_in = {0}, g_out = {2};
  std::vector<flatbuffers::Offset<fb::SubGraph>> graphs = {fb::CreateSubGraphDirect(b, &tensors, &g_in, &g_out, &ops)};
  std::vector<flatbuffers::Offset<fb::OperatorCode>> codes = {
      fb::CreateOperatorCode(b, static_cast<int8_t>(code), custom.empty() ? 0 : b.CreateString(custom), 1, code)};
  const auto* bytes = reinterpret_cast<const uint8_t*>(weights.data());
  std::vector<flatbuffers::Offset<fb::Buffer>> buffers = {
      fb::CreateBuffer(b), fb::CreateBuffer(b, b.CreateVector(bytes, weights.size() * 4))};
  fb::FinishModelBuffer(
      b, fb::CreateModel(b, 3, b.CreateVector(codes), b.CreateVector(graphs), 0, b.CreateVector(buffers)));
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.GetBufferPointer()), b.GetSize());
  return path;
}

// TensorFlow's SAME padding for a 3 x 3 kernel at stride 2 on 4 x 4: 0 rows and columns
// before, 1 after, so output (0, 0) covers input rows and columns 0..2.
TEST(Tflite, SamePaddingIsAsymmetricAsInTensorFlow) {
  testing_util::ScratchDir dir("tflite_same");
  std::vector<float> w(9);
  for (int k = 0; k < 9; ++k) w[static_cast<size_t>(k)] = static_cast<float>(k + 1);
  TfliteModel m(OneOperatorModel(dir / "conv.tflite", 3, "", w, {1, 3, 3, 1}, {1, 2, 2, 1}, 2));
  torch::Tensor x = torch::arange(16, torch::kFloat).reshape({1, 4, 4, 1});
  const torch::Tensor y = m.Run({x}).at("output");
  ASSERT_EQ(y.sizes().vec(), (std::vector<int64_t>{1, 2, 2, 1}));
  auto at = [&](int r, int c) { return (r < 4 && c < 4) ? static_cast<float>(4 * r + c) : 0.0f; };
  for (int oy = 0; oy < 2; ++oy) {
    for (int ox = 0; ox < 2; ++ox) {
      float want = 0;
      for (int ky = 0; ky < 3; ++ky)
        for (int kx = 0; kx < 3; ++kx) want += w[static_cast<size_t>(3 * ky + kx)] * at(2 * oy + ky, 2 * ox + kx);
      EXPECT_FLOAT_EQ(y[0][oy][ox][0].item<float>(), want) << oy << "," << ox;
    }
  }
}

// The arithmetic of a graph from its declared shapes: a 3 x 3 convolution at stride 2 on
// 4 x 4 x 1 has 2 x 2 outputs of 9 multiply-adds each (no bias): 72 operations. The face
// models are almost all convolutions.
TEST(Tflite, CountsTheArithmeticOfEachOperator) {
  testing_util::ScratchDir dir("tflite_flops");
  TfliteModel conv(
      OneOperatorModel(dir / "conv.tflite", 3, "", std::vector<float>(9, 1.0f), {1, 3, 3, 1}, {1, 2, 2, 1}, 2));
  EXPECT_DOUBLE_EQ(conv.Flops(), 72.0);
  EXPECT_DOUBLE_EQ(conv.FlopsByOperator().at("CONV_2D"), 72.0);
  for (const char* name : {"face_landmark.tflite", "face_detection_short_range.tflite"}) {
    TfliteModel m(ModelPath(name));
    const auto by = m.FlopsByOperator();
    const double convs = by.at("CONV_2D") + by.at("DEPTHWISE_CONV_2D");
    std::printf("  %s: %.1f MFLOP per run, %.1f %% in convolutions\n", name, m.Flops() / 1e6, 100 * convs / m.Flops());
    EXPECT_GT(m.Flops(), 1e7) << name;
    EXPECT_GT(convs / m.Flops(), 0.9) << name;
  }
}

// The residual blocks' ADD and PRELU (and the channel PAD before them) run as one step:
// the outputs are those of the operators one by one, bit for bit, and fewer steps run.
TEST(Tflite, FusedAddAndPreluGiveTheOperatorsOwnValues) {
  const std::string path = ModelPath("face_landmark.tflite");
  const TfliteModel fused(path);
  setenv("RC_TFLITE_NO_FUSION", "1", 1);
  const TfliteModel plain(path);
  unsetenv("RC_TFLITE_NO_FUSION");
  EXPECT_EQ(fused.OperatorCounts(), plain.OperatorCounts());  // the file's operators, counted as the file has them
  EXPECT_DOUBLE_EQ(fused.Flops(), plain.Flops());
  EXPECT_GT(fused.FlopsByOperator().count("ADD+PRELU"), 0u);
  torch::manual_seed(4);
  const torch::Tensor x = torch::rand({1, 192, 192, 3}) * 2 - 1;
  const auto a = fused.Run({x}), b = plain.Run({x});
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, value] : b) {
    EXPECT_TRUE(torch::equal(a.at(name), value)) << name;
    EXPECT_GT(value.abs().max().item<float>(), 0.0f) << name;
  }
}

// A one-convolution model: input [1, h, w, cin], weights [o, kh, kw, i] (OHWI, or 1HWC for
// DEPTHWISE_CONV_2D, code 4), a bias, SAME (0) or VALID (1) padding, a stride, a dilation;
// or (MAX_POOL_2D, code 17) a kh x kw pooling window on the input alone.
std::string ConvolutionModel(const std::string& path, int code, const std::vector<int>& in_shape,
                             const std::vector<int>& weight_shape, int padding, int stride, int dilation,
                             const std::vector<int>& out_shape, uint64_t seed) {
  flatbuffers::FlatBufferBuilder b;
  const int cout = code == 4 || code == 17 ? weight_shape[3] : weight_shape[0];
  std::vector<float> w(static_cast<size_t>(weight_shape[0] * weight_shape[1] * weight_shape[2] * weight_shape[3]));
  std::vector<float> bias(static_cast<size_t>(cout));
  uint64_t r = seed;
  auto next = [&] {
    r = r * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<float>((r >> 40) % 2001) / 1000.0f - 1.0f;
  };
  for (float& x : w) x = next();
  for (float& x : bias) x = next();
  const std::vector<int> bias_shape = {cout};
  std::vector<flatbuffers::Offset<fb::Tensor>> tensors = {
      fb::CreateTensorDirect(b, &in_shape, 0, 0, "input"), fb::CreateTensorDirect(b, &weight_shape, 0, 1, "weights"),
      fb::CreateTensorDirect(b, &bias_shape, 0, 2, "bias"), fb::CreateTensorDirect(b, &out_shape, 0, 0, "output")};
  const std::vector<int> op_in = code == 17 ? std::vector<int>{0} : std::vector<int>{0, 1, 2}, op_out = {3};
  flatbuffers::Offset<void> options;
  fb::BuiltinOptions type;
  if (code == 17) {
    options = fb::CreatePool2DOptions(b, static_cast<int8_t>(padding), stride, stride, weight_shape[2], weight_shape[1])
                  .Union();
    type = fb::BuiltinOptions_Pool2DOptions;
  } else if (code == 4) {
    options =
        fb::CreateDepthwiseConv2DOptions(b, static_cast<int8_t>(padding), stride, stride, 1, 0, dilation, dilation)
            .Union();
    type = fb::BuiltinOptions_DepthwiseConv2DOptions;
  } else {
    options = fb::CreateConv2DOptions(b, static_cast<int8_t>(padding), stride, stride, 0, dilation, dilation).Union();
    type = fb::BuiltinOptions_Conv2DOptions;
  }
  std::vector<flatbuffers::Offset<fb::Operator>> ops = {
      fb::CreateOperator(b, 0, b.CreateVector(op_in), b.CreateVector(op_out), type, options)};
  const std::vector<int> g_in = {0}, g_out = {3};
  std::vector<flatbuffers::Offset<fb::SubGraph>> graphs = {fb::CreateSubGraphDirect(b, &tensors, &g_in, &g_out, &ops)};
  std::vector<flatbuffers::Offset<fb::OperatorCode>> codes = {
      fb::CreateOperatorCode(b, static_cast<int8_t>(code), 0, 1, code)};
  std::vector<flatbuffers::Offset<fb::Buffer>> buffers = {
      fb::CreateBuffer(b),
      fb::CreateBuffer(b, b.CreateVector(reinterpret_cast<const uint8_t*>(w.data()), w.size() * 4)),
      fb::CreateBuffer(b, b.CreateVector(reinterpret_cast<const uint8_t*>(bias.data()), bias.size() * 4))};
  fb::FinishModelBuffer(
      b, fb::CreateModel(b, 3, b.CreateVector(codes), b.CreateVector(graphs), 0, b.CreateVector(buffers)));
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(b.GetBufferPointer()), b.GetSize());
  return path;
}

// The operators run direct (3x3 depthwise convolutions and max pooling on AVX2 and FMA, 1x1
// convolutions as one matrix product) give ATen's values (RC_TFLITE_ATEN=1) to float
// rounding (max pooling exactly): channel counts that leave a partial vector, odd sizes,
// SAME padding that is asymmetric at stride 2, VALID, a dilation; then both face models on
// a random input, every output.
TEST(Tflite, DirectConvolutionsGiveATensValues) {
  testing_util::ScratchDir dir("tflite_direct");
  struct Case {
    int code, h, w, cin, cout, k, padding, stride, dilation;
  };
  const Case cases[] = {{4, 7, 9, 13, 13, 3, 0, 1, 1}, {4, 8, 10, 21, 21, 3, 0, 2, 1}, {4, 9, 7, 8, 8, 3, 1, 2, 1},
                        {4, 11, 12, 5, 5, 3, 0, 1, 2}, {4, 6, 6, 32, 32, 3, 0, 2, 1},  {3, 5, 7, 13, 5, 1, 0, 1, 1},
                        {3, 4, 4, 24, 40, 1, 1, 1, 1}, {17, 8, 8, 20, 20, 2, 0, 2, 1}, {17, 7, 9, 11, 11, 3, 0, 2, 1},
                        {17, 7, 9, 11, 11, 2, 1, 2, 1}};
  auto out_size = [](int in, const Case& c) {
    return c.padding == 0 ? (in + c.stride - 1) / c.stride : (in - (c.k - 1) * c.dilation - 1) / c.stride + 1;
  };
  int n = 0;
  for (const Case& c : cases) {
    const std::vector<int> weights =
        c.code == 3 ? std::vector<int>{c.cout, c.k, c.k, c.cin} : std::vector<int>{1, c.k, c.k, c.cin};
    const std::string path =
        ConvolutionModel(dir / ("conv" + std::to_string(n++) + ".tflite"), c.code, {1, c.h, c.w, c.cin}, weights,
                         c.padding, c.stride, c.dilation, {1, out_size(c.h, c), out_size(c.w, c), c.cout}, 7 + n);
    const TfliteModel direct(path);
    setenv("RC_TFLITE_ATEN", "1", 1);
    const TfliteModel aten(path);
    unsetenv("RC_TFLITE_ATEN");
    torch::manual_seed(n);
    const torch::Tensor x = torch::rand({1, c.h, c.w, c.cin}) * 2 - 1;
    const torch::Tensor a = direct.Run({x}).at("output"), b = aten.Run({x}).at("output");
    ASSERT_EQ(a.sizes(), b.sizes()) << path;
    EXPECT_LE((a - b).abs().max().item<float>(), c.code == 17 ? 0.0f : 1e-5f) << path;
  }
  for (const char* name : {"face_landmark.tflite", "face_detection_short_range.tflite"}) {
    const TfliteModel direct(ModelPath(name));
    setenv("RC_TFLITE_ATEN", "1", 1);
    const TfliteModel aten(ModelPath(name));
    unsetenv("RC_TFLITE_ATEN");
    const auto& input = direct.inputs()[0];
    torch::manual_seed(5);
    const torch::Tensor x = torch::rand(std::vector<int64_t>(input.shape.begin(), input.shape.end())) * 2 - 1;
    const auto a = direct.Run({x}), b = aten.Run({x});
    for (const auto& [out, value] : b) {
      const float scale = std::max(1.0f, value.abs().max().item<float>());
      EXPECT_LE((a.at(out) - value).abs().max().item<float>(), 1e-5f * scale) << name << " " << out;
    }
  }
}

// A tracked frame converts only the pixels its crop reads: the landmarks are those of the
// whole frame's conversion, bit for bit, with the face in the middle of the frame and with
// its crop running past the frame's top edge (the replicated border is the frame's).
TEST(FaceMesh, TheCropsPixelsGiveTheWholeFramesLandmarks) {
  const cv::Mat face = ReadRgb("/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg");
  ASSERT_FALSE(face.empty());
  cv::Mat scaled;
  cv::resize(face, scaled, cv::Size(360, 360), 0, 0, cv::INTER_AREA);
  FaceMeshOptions o = Options();
  o.tracking = false;
  FaceMesher mesher(o);
  for (const cv::Point at : {cv::Point(460, 180), cv::Point(10, 0)}) {
    cv::Mat frame(720, 1280, CV_8UC3, cv::Scalar(110, 120, 130));
    scaled.copyTo(frame(cv::Rect(at.x, at.y, 360, 360)));
    const FaceMeshResult whole = mesher.Process(frame);  // detection, then the whole frame's pixels
    ASSERT_TRUE(whole.found) << at;
    if (at.y == 0) EXPECT_LT(whole.roi.y_center - whole.roi.height / 2, 0.0f);  // the crop runs past the top
    const FaceMeshResult crop = mesher.Landmarks(frame, whole.roi);
    ASSERT_TRUE(crop.found) << at;
    EXPECT_EQ(crop.xyz, whole.xyz) << at;
  }
}

TEST(Tflite, UnsupportedOperatorsAreNamed) {
  testing_util::ScratchDir dir("tflite_ops");
  try {
    TfliteModel m(OneOperatorModel(dir / "softmax.tflite", 25, "", {}, {1}, {1, 4, 4, 1}));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.value(), "SOFTMAX");
    EXPECT_NE(std::string(e.what()).find("operators[0]"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("not supported"), std::string::npos) << e.what();
  }
  try {
    TfliteModel m(OneOperatorModel(dir / "custom.tflite", 32, "Landmarks2TransformMatrix", {}, {1}, {1, 4, 4, 1}));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.value(), "Landmarks2TransformMatrix");
  }
}

TEST(Tflite, BadFilesAndInputsAreNamed) {
  testing_util::ScratchDir dir("tflite_bad");
  auto expect = [](const std::function<void()>& f, const std::string& what) {
    try {
      f();
      ADD_FAILURE() << "no error for " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  std::ofstream(dir / "junk.tflite") << "not a model at all";
  expect([&] { TfliteModel m(dir / "junk.tflite"); }, "TFL3");
  // A truncated model: the identifier is there, the flatbuffer is not whole.
  {
    std::ifstream in(ModelPath("face_detection_short_range.tflite"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(dir / "cut.tflite", std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  }
  expect([&] { TfliteModel m(dir / "cut.tflite"); }, "cut.tflite");
  expect([&] { TfliteModel m(dir / "missing.tflite"); }, "missing.tflite");
  TfliteModel m(ModelPath("face_detection_short_range.tflite"));
  expect([&] { m.Run({torch::zeros({1, 64, 64, 3})}); }, "inputs[input].shape");
  // The landmark model in the detector's place.
  FaceMeshOptions o = Options();
  o.detector = ModelPath("face_landmark.tflite");
  expect([&] { FaceMesher f(o); }, "face_landmark.tflite");
}

// The limits on what a model may make the interpreter do are ten times what MediaPipe's own
// face models need, so that no face model meets them.
TEST(Tflite, MediaPipesModelsNeedATenthOfTheLimits) {
  const TfliteLimits limits;
  for (const char* name : {"face_landmark.tflite", "face_detection_short_range.tflite"}) {
    const TfliteModel m(ModelPath(name));
    const TfliteWork& w = m.work();
    std::printf("  %s: tensors %.2f MB, largest temporary %.2f MB, %.1f M operations\n", name, w.tensor_bytes / 1e6,
                w.scratch_bytes / 1e6, w.operations / 1e6);
    EXPECT_LE(w.tensor_bytes, limits.max_tensor_bytes / 10) << name;
    EXPECT_LE(w.scratch_bytes, limits.max_scratch_bytes / 10) << name;
    EXPECT_LE(w.operations, limits.max_operations / 10) << name;
    EXPECT_GE(w.operations, m.Flops()) << name;  // arithmetic, and the values moved
  }
}

// Every operator's output shape is computed from its inputs when the model loads, and a file
// that declares another is refused, naming the operator, the tensor and both shapes.
TEST(Tflite, ADeclaredShapeTheOperatorDoesNotComputeIsRefused) {
  testing_util::ScratchDir dir("tflite_shapes");
  try {
    TfliteModel m(
        OneOperatorModel(dir / "conv.tflite", 3, "", std::vector<float>(9, 1.0f), {1, 3, 3, 1}, {1, 3, 3, 1}, 2));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("operators[0] (CONV_2D).outputs[0] tensors[2] (output)"), std::string::npos)
        << e.what();
    EXPECT_EQ(e.value(), "[1, 3, 3, 1]");
    EXPECT_NE(std::string(e.what()).find("computes [1, 2, 2, 1]"), std::string::npos) << e.what();
  }
  // Weights for two input channels on a one-channel input.
  try {
    TfliteModel m(
        OneOperatorModel(dir / "channels.tflite", 3, "", std::vector<float>(18, 1.0f), {1, 3, 3, 2}, {1, 4, 4, 1}));
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("operators[0] (CONV_2D).inputs[1]"), std::string::npos) << e.what();
  }
}

// Work beyond the limits is refused at load, before anything runs: a dilation that makes the
// SAME padding's copy 256 MB (what mutated face models did: minutes and gigabytes), and any
// graph past lowered limits, each naming what passes them.
TEST(Tflite, WorkBeyondTheLimitsIsRefusedBeforeItRuns) {
  testing_util::ScratchDir dir("tflite_limits");
  const std::string conv =
      OneOperatorModel(dir / "conv.tflite", 3, "", std::vector<float>(9, 1.0f), {1, 3, 3, 1}, {1, 4, 4, 1});
  EXPECT_NO_THROW(TfliteModel{conv});
  auto refused = [](const std::function<void()>& f, const std::string& what) {
    try {
      f();
      ADD_FAILURE() << "no error for " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  const std::string dilated =
      OneOperatorModel(dir / "dilated.tflite", 3, "", std::vector<float>(9, 1.0f), {1, 3, 3, 1}, {1, 4, 4, 1}, 1, 4000);
  refused([&] { TfliteModel m(dilated); }, "operators[0] (CONV_2D).inputs[0]");
  refused([&] { TfliteModel m(dilated); }, "its temporary");
  TfliteLimits few;
  few.max_operations = 100;  // the convolution is 16 x (2 x 9 + 1) = 304
  refused([&] { TfliteModel m(conv, few); }, "the graph's operations reach");
  TfliteLimits small;
  small.max_tensor_bytes = 100;  // weights 36 bytes, input 64, output 64
  refused([&] { TfliteModel m(conv, small); }, "beyond the limit of");
}

}  // namespace
}  // namespace reachcast::facemesh
