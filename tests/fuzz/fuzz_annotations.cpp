// An annotations.csv.
#include "fuzz_util.h"
#include "reachcast/io/annotations.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const std::string path = reachcast::fuzz::WriteInput(data, size, "annotations.csv");
  fuzz::ExpectCleanOrInputError([&] { ReadAnnotations(path); });
  return 0;
}
