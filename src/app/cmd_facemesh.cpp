// `reachcast facemesh`: MediaPipe's 468 face landmarks from a colour image, or added as a stream
// to a copy of a recording that has colour but no landmarks.
#include <chrono>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/core/json_text.h"
#include "reachcast/facemesh/face_mesh.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/image_codecs.h"
#include "reachcast/io/files.h"
#include "reachcast/io/topic_map.h"

namespace reachcast::app {

void AddFacemeshCommand(CLI::App& app) {
  struct Args {
    std::string image, bag, out, topics_file, colour_topic;
    facemesh::FaceMeshOptions o = facemesh::DefaultFaceMeshOptions();
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd = app.add_subcommand("facemesh", CommandDescription("facemesh"));
  auto* image = cmd->add_option("--image", a->image, "image file (PNG, JPEG, ...)");
  auto* bag = cmd->add_option(
      "--bag", a->bag,
      "a recording (ROS 1 bag or rosbag2) with a colour stream: writes --out, a copy with the face mesh stream");
  image->excludes(bag);
  cmd->add_option(
      "--out", a->out,
      "landmarks JSON (default: print it); with --bag the output recording, in the input's format (required)");
  cmd->add_option("--topic-map", a->topics_file, "JSON file with other topic names (colour, face)");
  cmd->add_option("--colour-topic", a->colour_topic, "colour image topic (default: the topic map's, /rgb/image_raw)");
  cmd->add_option("--detector", a->o.detector, "face_detection_short_range.tflite")->capture_default_str();
  cmd->add_option("--landmarks", a->o.landmarks, "face_landmark.tflite")->capture_default_str();
  cmd->add_option("--min-detection", a->o.min_detection_confidence, "detection score threshold")->capture_default_str();
  cmd->add_option("--min-presence", a->o.min_presence, "face-present probability threshold")->capture_default_str();
  cmd->callback([a] {
    if (a->image.empty() == a->bag.empty()) throw InputError("command line", "--image/--bag", "", "give one of them");
    if (!a->bag.empty()) {
      if (a->out.empty()) throw InputError("command line", "--out", "", "--bag needs the output bag");
      const TopicMap topics = a->topics_file.empty() ? TopicMap() : TopicMap::FromJsonFile(a->topics_file);
      const std::string colour = a->colour_topic.empty() ? topics.colour : a->colour_topic;
      a->o.tracking = true;
      facemesh::FaceMesher mesher(a->o);
      double ms = 0;
      const AddFacesSummary s = AddFaceMeshes(
          a->bag, a->out, colour, topics,
          [&](const ColourImage& c) {
            const cv::Mat rgb(c.height, c.width, CV_8UC3, const_cast<uint8_t*>(c.rgb.data()));
            const auto t0 = std::chrono::steady_clock::now();
            const facemesh::FaceMeshResult r = mesher.Process(rgb);
            ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
            FaceMesh f;
            f.stamp = c.stamp;
            f.xyz = r.xyz;
            return f;
          },
          DecodeCompressedColour);
      std::printf("%s: %ld colour frames, %ld with a face, %.1f ms per frame; %ld messages copied; wrote %s (%s)\n",
                  a->bag.c_str(), s.colour_frames, s.faces, s.colour_frames ? ms / s.colour_frames : 0.0, s.messages,
                  a->out.c_str(), topics.face.c_str());
      return;
    }
    const cv::Mat bgr = cv::imread(a->image, cv::IMREAD_COLOR);
    if (bgr.empty()) throw InputError(a->image, "image", "unreadable", "missing, or not an image OpenCV decodes");
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    a->o.tracking = false;
    facemesh::FaceMesher mesher(a->o);
    const auto t0 = std::chrono::steady_clock::now();
    const facemesh::FaceMeshResult r = mesher.Process(rgb);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    nlohmann::ordered_json j;
    j["image"] = a->image;
    j["width"] = rgb.cols;
    j["height"] = rgb.rows;
    j["found"] = r.found;
    j["detection_score"] = r.detection_score;
    j["presence"] = r.presence;
    j["roi"] = {{"x_center", r.roi.x_center},
                {"y_center", r.roi.y_center},
                {"width", r.roi.width},
                {"height", r.roi.height},
                {"rotation", r.roi.rotation}};
    nlohmann::json pts = nlohmann::json::array();
    for (size_t i = 0; i + 2 < r.xyz.size(); i += 3) pts.push_back({r.xyz[i], r.xyz[i + 1], r.xyz[i + 2]});
    j["landmarks"] = pts;  // normalised: x by width, y by height, z on the scale of x
    j["milliseconds"] = ms;
    if (a->out.empty()) {
      std::printf("%s\n", JsonText(j, "standard output").c_str());
    } else {
      WriteFileAtomic(a->out, JsonText(j, a->out, 1) + "\n");
      std::printf("%s: %s (presence %.3f) in %.1f ms; wrote %s\n", a->image.c_str(), r.found ? "face" : "no face",
                  r.presence, ms, a->out.c_str());
    }
  });
}

}  // namespace reachcast::app
