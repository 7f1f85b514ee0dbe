// A recording file of either format (the bytes as a file; the format by its content, as every
// command decides it): ReadRecording, SummarizeRecording and RecordingTimeRange.
#include "fuzz_util.h"
#include "reachcast/io/recording.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const std::string path = fuzz::WriteInput(data, size, "recording");
  fuzz::ExpectCleanOrInputError([&] { ReadRecording(path); });
  fuzz::ExpectCleanOrInputError([&] { SummarizeRecording(path); });
  fuzz::ExpectCleanOrInputError([&] { RecordingTimeRange(path); });
  return 0;
}
