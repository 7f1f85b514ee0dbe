// `reachcast bag-info`, `check` and `convert`: a recording's topics, counts and rates (and a
// depth frame as a PNG), every record of it read and checked, and the conversion of a recording
// or a whole study between ROS 1 and MCAP.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgproc.hpp>

#include "enum_flag.h"
#include "commands.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/recording.h"
#include "reachcast/io/png.h"

namespace reachcast::app {
namespace {

// Writes the depth frame nearest to `at` (seconds after the bag's start) as a colour PNG,
// with the face landmarks of the nearest face frame drawn on it when there are any.
void ExportDepthPng(const std::string& bag, double at, const std::string& png) {
  const RecordingSummary s = SummarizeRecording(bag);
  RecordingReadOptions o;
  o.imu = o.cues = false;
  o.begin = s.begin + SecondsToNs(at) - SecondsToNs(0.5);
  o.end = s.begin + SecondsToNs(at) + SecondsToNs(0.5);
  Recording r = ReadRecording(bag, o);
  if (r.depth.empty()) throw InputError(bag, "--at", std::to_string(at), "no depth frame within 0.5 s of this time");
  const TimeNs want = s.begin + SecondsToNs(at);
  auto nearest = [&](const auto& v) {
    size_t best = 0;
    for (size_t i = 0; i < v.size(); ++i) {
      if (std::llabs(v[i].stamp - want) < std::llabs(v[best].stamp - want)) best = i;
    }
    return best;
  };
  const DepthFrame& f = r.depth[nearest(r.depth)];
  cv::Mat mm(f.height, f.width, CV_16UC1, const_cast<uint16_t*>(f.depth_mm.data()));
  cv::Mat scaled, colour;
  mm.convertTo(scaled, CV_8UC1, 255.0 / 3000.0);
  cv::applyColorMap(scaled, colour, cv::COLORMAP_TURBO);
  colour.setTo(cv::Scalar(0, 0, 0), mm == 0);
  if (!r.face.empty()) {
    const FaceMesh& m = r.face[nearest(r.face)];
    // Landmarks are in colour-camera coordinates; the demo rig's cameras share a centre, so
    // scale by the two cameras' focal lengths (documented approximation for a quick look).
    if (m.detected() && !r.depth_info.empty()) {
      const CameraIntrinsics& d = r.depth_info.front();
      const double cfx = 640.0, cfy = 636.3, ccx = 639.5, ccy = 359.5;  // colour camera of the simulator
      for (int i = 0; i < kFaceLandmarks; ++i) {
        const double px = m.xyz[3 * i] * 1280.0 - 0.5, py = m.xyz[3 * i + 1] * 720.0 - 0.5;
        const double u = (px - ccx) / cfx * d.fx + d.cx, v = (py - ccy) / cfy * d.fy + d.cy;
        cv::circle(colour, cv::Point(static_cast<int>(u), static_cast<int>(v)), 0, cv::Scalar(255, 255, 255), -1);
      }
    }
  }
  PngImage image;
  image.width = colour.cols;
  image.height = colour.rows;
  image.channels = 3;
  image.pixels.assign(colour.data, colour.data + colour.total() * colour.elemSize());  // CV_8UC3, continuous
  WriteFileAtomic(png, EncodePng(image, png));
  std::printf("wrote %s (depth frame at %.3f s)\n", png.c_str(), ToSeconds(f.stamp - s.begin));
}

}  // namespace

void AddBagInfoCommand(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  auto png = std::make_shared<std::string>();
  auto at = std::make_shared<double>(0.0);
  CLI::App* cmd = app.add_subcommand("bag-info", CommandDescription("bag-info"));
  cmd->add_option("bag", *path, "a ROS 1 bag, or a rosbag2 folder or .mcap file")->required();
  cmd->add_option("--depth-png", *png, "also write the depth frame nearest to --at as a colour PNG");
  cmd->add_option("--at", *at, "seconds after the bag's first message, for --depth-png")->capture_default_str();
  cmd->callback([path, png, at] {
    const RecordingSummary s = SummarizeRecording(*path);
    const double span = ToSeconds(s.end - s.begin);
    std::printf("%s: %.1f MB, %.2f s (%s .. %s)\n", s.path.c_str(), s.file_bytes / 1e6, span,
                FormatSecondsExact(s.begin).c_str(), FormatSecondsExact(s.end).c_str());
    std::printf("%s  (rates from the median interval between messages)\n", s.TopicTable().c_str());
    std::printf("read from the recording's %s, not every record: `reachcast check %s` reads them all\n",
                DetectRecordingFormat(*path) == RecordingFormat::kMcap ? "summary and message indexes" : "index",
                path->c_str());
    if (!png->empty()) ExportDepthPng(*path, *at, *png);
  });
}

void AddCheckCommand(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("check", CommandDescription("check"));
  cmd->add_option("recording", *path, "a ROS 1 bag, or a rosbag2 folder or .mcap file")->required();
  cmd->callback([path] { std::printf("%s\n", CheckRecording(*path).Report().c_str()); });
}

}  // namespace reachcast::app

namespace reachcast::app {
namespace {

void PrintConversion(const std::string& in, const std::string& out, const ConvertSummary& s) {
  std::printf("%s (%s) -> %s: %llu messages, %.1f MB -> %.1f MB in %.1f s\n", in.c_str(),
              RecordingFormatToString(s.from).c_str(), out.c_str(), static_cast<unsigned long long>(s.messages),
              s.in_bytes / 1e6, s.out_bytes / 1e6, s.seconds);
  for (const std::string& k : s.skipped) std::printf("  skipped %s\n", k.c_str());
}

}  // namespace

void AddConvertCommand(CLI::App& app) {
  struct Flags {
    std::string in, out;
    RecordingFormat to = RecordingFormat::kMcap;
    RecordingCompression compression = RecordingCompression::kLZ4;
    bool skip_unknown = false;
  };
  auto f = std::make_shared<Flags>();
  CLI::App* cmd = app.add_subcommand("convert", CommandDescription("convert"));
  cmd->add_option("in", f->in, "a ROS 1 bag, a rosbag2 folder or .mcap file, or a study folder (annotations.csv)")
      ->required();
  cmd->add_option("out", f->out, "where to write: a .bag, a rosbag2 folder (or NAME.mcap), or a study folder")
      ->required();
  CLI::Option* to =
      AddEnumFlag(cmd, "--to", &f->to, FormatChoices(), "ros1 or mcap (default: the other format than the input's)");
  to->default_str("");
  AddEnumFlag(cmd, "--compression", &f->compression, CompressionChoices(),
              "chunk compression: lz4 or none (zstd too for mcap)");
  cmd->add_flag("--skip-unknown", f->skip_unknown, "leave out topics whose types are not the study's (listed)");
  cmd->callback([f, to] {
    namespace fs = std::filesystem;
    ConvertOptions o;
    o.compression = f->compression;
    o.skip_unknown = f->skip_unknown;
    const bool study = fs::is_directory(f->in) && fs::exists(fs::path(f->in) / "annotations.csv");
    if (to->count() > 0) {
      o.to = f->to;
    } else if (study) {
      const std::vector<Annotation> rows = ReadAnnotations((fs::path(f->in) / "annotations.csv").string());
      if (rows.empty()) throw InputError(f->in + "/annotations.csv", "rows", "0", "no motions listed");
      o.to = DetectRecordingFormat(SessionRecordingPath(f->in, rows.front().bag)) == RecordingFormat::kRos1
                 ? RecordingFormat::kMcap
                 : RecordingFormat::kRos1;
    } else {
      o.to = DetectRecordingFormat(f->in) == RecordingFormat::kRos1 ? RecordingFormat::kMcap : RecordingFormat::kRos1;
    }
    if (study) {
      const auto done = ConvertStudy(
          f->in, f->out, o,
          [](const std::string& in, const std::string& out, const ConvertSummary& s) { PrintConversion(in, out, s); });
      std::printf("wrote %zu recordings and annotations.csv into %s\n", done.size(), f->out.c_str());
      return;
    }
    PrintConversion(f->in, f->out, ConvertRecording(f->in, f->out, o));
  });
}

}  // namespace reachcast::app
