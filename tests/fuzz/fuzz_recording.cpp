// A recording file of either format (the bytes as a file; the format by its content, as every
// command decides it): ReadBag, SummarizeBag and BagTimeRange.
#include "fuzz_util.h"
#include "reachcast/io/bag.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const std::string path = fuzz::WriteInput(data, size, "recording");
  fuzz::ExpectCleanOrInputError([&] { ReadBag(path); });
  fuzz::ExpectCleanOrInputError([&] { SummarizeBag(path); });
  fuzz::ExpectCleanOrInputError([&] { BagTimeRange(path); });
  return 0;
}
