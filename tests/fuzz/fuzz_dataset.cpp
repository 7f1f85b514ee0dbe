// A dataset folder's manifests: the input is dataset.json, beside a valid normalization.json
// and empty feature files; then, the other way round, a valid dataset.json beside the input as
// normalization.json. Every motion the manifest lists is read back.
#include <fstream>

#include "dataset_seed.h"
#include "fuzz_util.h"
#include "reachcast/dataset/dataset.h"

namespace {

void Write(const std::filesystem::path& p, const std::string& s) { std::ofstream(p, std::ios::binary) << s; }

void Load(const std::filesystem::path& dir) {
  using namespace reachcast;
  const dataset::DatasetInfo info = dataset::LoadDatasetInfo(dir.string());
  for (const dataset::MotionEntry& m : info.motions) {
    for (dataset::Modality k : dataset::kModalities) dataset::ReadRows(info, m, k);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::filesystem::path dir = fuzz::ScratchFolder() / "dataset";
  std::filesystem::create_directories(dir);
  Write(dir / "face.f32", std::string(4 * 4, '\0'));
  Write(dir / "imu.f32", std::string(2 * 3 * 4, '\0'));
  Write(dir / "depth.f32", "");
  Write(dir / "dataset.json", input);
  Write(dir / "normalization.json", fuzz::kNormalizationJson);
  fuzz::ExpectCleanOrInputError([&] { Load(dir); });
  Write(dir / "dataset.json", fuzz::kDatasetJson);
  Write(dir / "normalization.json", input);
  fuzz::ExpectCleanOrInputError([&] { Load(dir); });
  return 0;
}
