// A run folder's run.json (reachcast evaluate, early, replay --model RUN read it), beside a
// valid two-class dataset and no weights: the manifest, the model configuration it holds and
// the network it describes are checked up to loading the weights.
#include <fstream>

#include "dataset_seed.h"
#include "fuzz_util.h"
#include "reachcast/train/run_artefacts.h"
#include "reachcast/train/run.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  namespace fs = std::filesystem;
  const fs::path ds = fuzz::ScratchFolder() / "dataset";
  if (!fs::exists(ds / "dataset.json")) {
    fs::create_directories(ds);
    std::ofstream(ds / "dataset.json") << fuzz::kDatasetJson;
    std::ofstream(ds / "normalization.json") << fuzz::kNormalizationJson;
  }
  fuzz::WriteInput(data, size, "run.json");
  fuzz::ExpectCleanOrInputError([&] { train::LoadRun(fuzz::ScratchFolder().string(), ds.string()); });
  return 0;
}
