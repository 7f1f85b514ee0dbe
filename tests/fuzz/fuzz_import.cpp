// Another lab's plain files (reachcast import): the input is split at lines "====" into
// classes.txt, labels.csv, imu/m0.csv and landmarks/m0.csv; a depth frame of the motion is a
// valid 16-bit PNG. The import runs into a dataset folder.
#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "fuzz_util.h"
#include "reachcast/dataset/import.h"

namespace {
std::vector<std::string> Parts(const std::string& s, size_t n) {
  std::vector<std::string> parts;
  size_t at = 0;
  while (parts.size() + 1 < n) {
    const size_t sep = s.find("\n====\n", at);
    if (sep == std::string::npos) break;
    parts.push_back(s.substr(at, sep - at + 1));
    at = sep + 6;
  }
  parts.push_back(s.substr(std::min(at, s.size())));
  parts.resize(n);
  return parts;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  namespace fs = std::filesystem;
  const std::vector<std::string> p = Parts(std::string(reinterpret_cast<const char*>(data), size), 4);
  const fs::path dir = fuzz::ScratchFolder() / "lab";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir / "imu");
  fs::create_directories(dir / "landmarks");
  fs::create_directories(dir / "depth" / "m0");
  std::ofstream(dir / "classes.txt", std::ios::binary) << p[0];
  std::ofstream(dir / "labels.csv", std::ios::binary) << p[1];
  std::ofstream(dir / "imu" / "m0.csv", std::ios::binary) << p[2];
  std::ofstream(dir / "landmarks" / "m0.csv", std::ios::binary) << p[3];
  static const std::vector<uchar> png = [] {
    std::vector<uchar> b;
    cv::imencode(".png", cv::Mat(24, 32, CV_16UC1, cv::Scalar(1200)), b);
    return b;
  }();
  std::ofstream(dir / "depth" / "m0" / "10.000.png", std::ios::binary)
      .write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  dataset::ImportOptions o;
  o.from = dir.string();
  fuzz::ExpectCleanOrInputError([&] { dataset::ImportDataset(o, (fuzz::ScratchFolder() / "ds").string()); });
  return 0;
}
