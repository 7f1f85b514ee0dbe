// Writes the seed corpus of every fuzz target into tests/fuzz/corpus/<target>/seed-*: small
// valid inputs of each reader (recordings of both formats in every compression, CDR and ROS 1
// payloads of each type, CSV and JSON files), from which libFuzzer mutates. Run by
// scripts/fuzz.sh --seeds; the files are committed so the CTest replay has them everywhere.
#include <ros/serialization.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "cdr.h"
#include "dataset_seed.h"
#include "reachcast/io/msg_conversion.h"
#include "reachcast/model/config.h"
#include "recording_test_data.h"

namespace fs = std::filesystem;
using namespace reachcast;

namespace {

fs::path root;

void Put(const std::string& target, const std::string& name, const std::string& bytes) {
  fs::create_directories(root / target);
  std::ofstream(root / target / ("seed-" + name), std::ios::binary) << bytes;
}
void PutFile(const std::string& target, const std::string& name, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  Put(target, name, std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()));
}
template <typename M>
std::string Ros1(const M& m) {
  std::string b(ros::serialization::serializationLength(m), '\0');
  ros::serialization::OStream s(reinterpret_cast<uint8_t*>(b.data()), static_cast<uint32_t>(b.size()));
  ros::serialization::serialize(s, m);
  return b;
}
template <typename M>
std::string Cdr(const M& m) {
  const std::vector<uint8_t> b = cdr::Encode(m);
  return std::string(b.begin(), b.end());
}

}  // namespace

// gtest's helpers (recording_test_data.h) report through ADD_FAILURE: none is expected here.
int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_seeds CORPUS_DIR\n");
    return 2;
  }
  root = argv[1];
  const fs::path tmp = fs::temp_directory_path() / ("reachcast_seeds_" + std::to_string(::getpid()));
  fs::create_directories(tmp);
  Recording r = testing_util::MakeTestRecording();
  // Recordings: one depth frame, face, a few IMU samples and the cue keep the seeds small.
  r.depth.resize(1);
  r.depth_info.resize(1);
  r.face.resize(1);
  r.imu.resize(3);
  r.mag.resize(3);
  r.pressure.resize(3);
  testing_util::WriteTestRecording((tmp / "r.bag").string(), r, RecordingFormat::kRos1, RecordingCompression::kLZ4);
  PutFile("recording", "ros1_lz4.bag", (tmp / "r.bag").string());
  testing_util::WriteTestRecording((tmp / "n.bag").string(), r, RecordingFormat::kRos1, RecordingCompression::kNone);
  PutFile("recording", "ros1_none.bag", (tmp / "n.bag").string());
  for (RecordingCompression c :
       {RecordingCompression::kLZ4, RecordingCompression::kZstd, RecordingCompression::kNone}) {
    const std::string p = (tmp / ("r_" + RecordingCompressionToString(c) + ".mcap")).string();
    testing_util::WriteTestRecording(p, r, RecordingFormat::kMcap, c);
    PutFile("recording", "mcap_" + RecordingCompressionToString(c) + ".mcap", p);
  }
  // Payloads.
  Put("cdr", "image", Cdr(ToRosImage(r.depth[0])));
  Put("cdr", "camera_info", Cdr(ToRosCameraInfo(r.depth_info[0])));
  Put("cdr", "imu", Cdr(ToRosImu(r.imu[0])));
  Put("cdr", "mag", Cdr(ToRosMag(r.mag[0])));
  Put("cdr", "pressure", Cdr(ToRosPressure(r.pressure[0])));
  Put("cdr", "cloud", Cdr(ToRosFaceCloud(r.face[0])));
  std_msgs::String cue;
  cue.data = CueToJson(r.cues[0]);
  Put("cdr", "cue", Cdr(cue));
  Put("ros1_payload", "image", Ros1(ToRosImage(r.depth[0])));
  Put("ros1_payload", "cloud", Ros1(ToRosFaceCloud(r.face[0])));
  // Text inputs.
  Put("annotations", "seconds.csv",
      "bag,participant,set,trial,target,cue_s,onset_s,end_s\n"
      "p01_s1.bag,1,1,1,TL,1700000006.000000000,1700000006.412345678,1700000007.987654321\n");
  Put("annotations", "nanoseconds.csv",
      "bag,participant,set,trial,target,cue_ns,onset_ns,end_ns\np01_s1,1,1,2,BR,1700000006000000000,"
      "1700000006412345678,1700000007987654321\n");
  Put("topic_map", "map.json", R"({"imu": "/microstrain/imu", "depth": "/k4a/depth/image_raw"})");
  Put("import", "lab.txt",
      "a\nb\n\n====\nmotion_id,participant,class,onset\nm0,7,a,10\n\n====\ntimestamp,ax,ay\n10.00,1,2\n10.01,1,2\n"
      "10.02,1,2\n\n====\ntimestamp,x0,y0,z0\n10.0,0.1,0.2,0.3\n10.1,0.1,0.2,0.3\n");
  std::vector<uchar> png;
  cv::imencode(".png", cv::Mat(24, 32, CV_16UC1, cv::Scalar(1200)), png);
  Put("depth_png", "frame.png", std::string(png.begin(), png.end()));
  Put("dataset", "dataset.json", fuzz::kDatasetJson);
  Put("dataset", "normalization.json", fuzz::kNormalizationJson);
  // A compact network for the dataset target's two-class dataset (face 4, IMU 3, depth 2 x 2).
  model::ModelConfig c = model::ModelConfig::For(model::Preset::kCompact);
  c.num_classes = 2;
  c.face_in = 4;
  c.imu_in = 3;
  c.depth = false;
  c.depth_width = c.depth_height = 2;
  Put("run_manifest", "run.json",
      std::string(R"({"model": )") + c.ToJson().dump(2) +
          R"(, "classes": ["a","b"], "dataset": "", "observe_s": 0.5, "anytime": false, "best_epoch": 3,
 "weights": "model.pt", "torchscript": "reachnet.ts.pt"})");
  fs::remove_all(tmp);
  std::printf("seeds written into %s\n", root.c_str());
  return 0;
}
