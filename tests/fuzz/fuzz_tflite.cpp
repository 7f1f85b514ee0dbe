// A TensorFlow Lite model file (as facemesh --detector/--landmarks takes one): loaded (every
// operator's shapes and the graph's work checked against the limits), run once on zero inputs
// of its declared shapes, and, when its input is a face model's, run as that model in the face
// mesh pipeline (MediaPipe's other model beside it) on a real-size camera frame: a 1280 x 720
// image with a face in it (opencv-doc's, where installed), as `reachcast facemesh` would. A
// slow or huge case is a finding (libFuzzer's -timeout and -rss_limit_mb in scripts/fuzz.sh).
#include <torch/torch.h>

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "fuzz_util.h"
#include "reachcast/facemesh/face_mesh.h"
#include "reachcast/facemesh/tflite.h"

namespace {

// The frame: opencv-doc's face image (the golden tests' own) in a grey 1280 x 720 frame, or
// a gradient where opencv-doc is not installed.
const cv::Mat& Frame() {
  static const cv::Mat frame = [] {
    cv::Mat f(720, 1280, CV_8UC3, cv::Scalar(110, 110, 110));
    const cv::Mat face = cv::imread("/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg", cv::IMREAD_COLOR);
    if (!face.empty() && face.cols <= f.cols && face.rows <= f.rows) {
      cv::Mat rgb;
      cv::cvtColor(face, rgb, cv::COLOR_BGR2RGB);
      rgb.copyTo(f(cv::Rect((f.cols - face.cols) / 2, (f.rows - face.rows) / 2, face.cols, face.rows)));
    } else {
      for (int y = 0; y < f.rows; ++y) f.row(y).setTo(cv::Scalar(y % 256, (2 * y) % 256, 255 - y % 256));
    }
    return f;
  }();
  return frame;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const std::string path = fuzz::WriteInput(data, size, "model.tflite");
  fuzz::ExpectCleanOrInputError([&] {
    facemesh::TfliteModel m(path);
    m.OperatorCounts();
    std::vector<torch::Tensor> inputs;
    for (const facemesh::TfliteTensorInfo& t : m.inputs()) {
      std::vector<int64_t> shape(t.shape.begin(), t.shape.end());
      inputs.push_back(torch::zeros(shape));  // the load's checks bound every shape
    }
    m.Run(inputs);
    if (m.inputs().size() != 1) return;
    const std::vector<int>& in = m.inputs()[0].shape;
    facemesh::FaceMeshOptions o = facemesh::DefaultFaceMeshOptions();
    if (in == std::vector<int>{1, 128, 128, 3}) {
      o.detector = path;
    } else if (in == std::vector<int>{1, 192, 192, 3}) {
      o.landmarks = path;
    } else {
      return;
    }
    facemesh::FaceMesher mesher(o);
    mesher.Process(Frame());
    mesher.Process(Frame());  // tracking from the first frame's landmarks, where it found a face
  });
  return 0;
}
