// Face mesh speed: one face in a 1280 x 720 colour frame, one CPU core (LibTorch 1 thread).
//   facemesh_bench [--frames N] [--image FACE.jpg]
// The frame is a grey 1280 x 720 canvas with the face image (opencv-doc's face_swapped.jpg by
// default) scaled to 360 x 360 in it. Prints, as JSON and a line each: detection + landmarks
// (a frame without a track: MediaPipe's static mode), landmarks from the previous frame's
// region (a tracked frame), their rates in frames per second against the 15 Hz face stream,
// the image preparation share, and each graph's arithmetic (MFLOP) beside its time and the
// floor one thread's matrix-product rate sets.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "reachcast/core/allocator.h"
#include "reachcast/facemesh/face_mesh.h"
#include "reachcast/facemesh/tflite.h"

namespace {
double MedianMs(int n, const std::function<void()>& f) {
  std::vector<double> t;
  for (int i = 0; i < n; ++i) {
    const auto a = std::chrono::steady_clock::now();
    f();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
  }
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}
}  // namespace

int main(int argc, char** argv) {
  reachcast::KeepLargeAllocationsOnTheHeap();
  int frames = 30;
  std::string image = "/usr/share/doc/opencv-doc/opencv4/html/face_swapped.jpg";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--frames")) frames = std::max(3, std::atoi(argv[i + 1]));
    if (!std::strcmp(argv[i], "--image")) image = argv[i + 1];
  }
  torch::set_num_threads(1);
  const cv::Mat face = cv::imread(image, cv::IMREAD_COLOR);
  if (face.empty()) {
    std::fprintf(stderr, "facemesh_bench: cannot read %s (opencv-doc)\n", image.c_str());
    return 1;
  }
  cv::Mat frame(720, 1280, CV_8UC3, cv::Scalar(110, 110, 110)), rgb, scaled;
  cv::resize(face, scaled, cv::Size(360, 360), 0, 0, cv::INTER_AREA);
  scaled.copyTo(frame(cv::Rect(560, 180, 360, 360)));
  cv::cvtColor(frame, rgb, cv::COLOR_BGR2RGB);

  reachcast::facemesh::FaceMeshOptions o = reachcast::facemesh::DefaultFaceMeshOptions();
  o.tracking = false;
  reachcast::facemesh::FaceMesher still(o);
  o.tracking = true;
  reachcast::facemesh::FaceMesher tracked(o);
  for (int i = 0; i < 3; ++i) {
    still.Process(rgb);
    tracked.Process(rgb);
  }
  bool found = true;
  const double detect_ms = MedianMs(frames, [&] { found &= still.Process(rgb).found; });
  const double track_ms = MedianMs(frames, [&] { found &= tracked.Process(rgb).tracked; });
  const double convert_ms = MedianMs(frames, [&] {
    cv::Mat f;
    rgb.convertTo(f, CV_32FC3, 1.0 / 255.0);
  });
  // Each graph alone on a zero input of its shape: its arithmetic beside its time, and the
  // floor that arithmetic sets at one thread's matrix-product rate (float32 GEMM, 512^3).
  const torch::Tensor ga = torch::rand({512, 512}), gb = torch::rand({512, 512});
  const double gemm_ms = MedianMs(frames, [&] { torch::mm(ga, gb); });
  const double gflops = 2.0 * 512 * 512 * 512 / (gemm_ms * 1e6);
  nlohmann::ordered_json graphs;
  for (const std::string& path : {o.detector, o.landmarks}) {
    const reachcast::facemesh::TfliteModel m(path);
    std::vector<int64_t> shape(m.inputs()[0].shape.begin(), m.inputs()[0].shape.end());
    const torch::Tensor x = torch::zeros(shape);
    m.Run({x});
    const double ms = MedianMs(frames, [&] { m.Run({x}); });
    const double floor_ms = m.Flops() / (gflops * 1e6);
    const std::string name = std::filesystem::path(path).stem().string();
    graphs[name] = {{"mflop", m.Flops() / 1e6}, {"ms", ms}, {"floor_ms", floor_ms}, {"times_floor", ms / floor_ms}};
    std::printf("%s: %.1f MFLOP, %.2f ms (%.1f GFLOP/s), floor %.2f ms at %.0f GFLOP/s: %.1fx the floor\n",
                name.c_str(), m.Flops() / 1e6, ms, m.Flops() / (ms * 1e6), floor_ms, gflops, ms / floor_ms);
  }
  nlohmann::ordered_json j;
  j["frame"] = "1280x720, one face (360x360)";
  j["gemm_gflops_1_thread"] = gflops;
  j["graphs"] = graphs;
  j["threads"] = 1;
  j["found_every_frame"] = found;
  j["detect_and_landmarks_ms"] = detect_ms;
  j["tracked_landmarks_ms"] = track_ms;
  j["frame_to_float_ms"] = convert_ms;
  j["detect_fps"] = 1000.0 / detect_ms;
  j["tracked_fps"] = 1000.0 / track_ms;
  std::printf("%s\n", j.dump().c_str());
  std::printf(
      "face mesh, 1280x720, one face, one core: detection + landmarks %.1f ms (%.0f frames/s), "
      "tracked %.1f ms (%.0f frames/s); the face stream is 15 Hz (66.7 ms): %s\n",
      detect_ms, 1000.0 / detect_ms, track_ms, 1000.0 / track_ms, detect_ms < 66.7 ? "keeps up" : "falls behind");
  return found ? 0 : 1;
}
