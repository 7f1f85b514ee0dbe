// A depth frame of an import as a PNG file (the input), in an otherwise valid import folder.
#include <fstream>

#include "fuzz_util.h"
#include "reachcast/dataset/import.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  namespace fs = std::filesystem;
  const fs::path dir = fuzz::ScratchFolder() / "lab";
  if (!fs::exists(dir / "labels.csv")) {
    fs::create_directories(dir / "imu");
    fs::create_directories(dir / "depth" / "m0");
    std::ofstream(dir / "classes.txt") << "a\nb\n";
    std::ofstream(dir / "labels.csv") << "motion_id,participant,class,onset\nm0,1,a,10\nm1,2,b,20\n";
    for (const char* id : {"m0", "m1"}) {
      std::ofstream imu(dir / "imu" / (std::string(id) + ".csv"));
      imu << "timestamp,ax\n";
      const double onset = id[1] == '0' ? 10.0 : 20.0;
      for (int k = 0; k < 60; ++k) imu << onset + k * 0.01 << "," << k << "\n";
    }
  }
  fuzz::WriteInput(data, size, "lab/depth/m0/10.100.png");
  dataset::ImportOptions o;
  o.from = dir.string();
  fuzz::ExpectCleanOrInputError([&] { dataset::ImportDataset(o, (fuzz::ScratchFolder() / "ds").string()); });
  return 0;
}
