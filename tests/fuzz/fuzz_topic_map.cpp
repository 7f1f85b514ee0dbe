// A topic map file (--topic-map).
#include "fuzz_util.h"
#include "reachcast/io/topic_map.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace reachcast;
  const std::string path = fuzz::WriteInput(data, size, "topics.json");
  fuzz::ExpectCleanOrInputError([&] { TopicMap::FromJsonFile(path); });
  return 0;
}
