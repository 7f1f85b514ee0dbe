// Links the installed streaming predictor's layer and uses its headers: the IMU channels a
// six-axis recording lacks for a model that reads all ten.
#include <cstdio>

#include "reachcast/core/build_info.h"
#include "reachcast/model/config.h"
#include "reachcast/realtime/predictor.h"

int main() {
  reachcast::model::ModelConfig c = reachcast::model::ModelConfig::For(reachcast::model::Preset::kCompact);
  const std::string lacking = reachcast::realtime::LackingImuChannels(c, false, false, reachcast::TopicMap{});
  std::printf("reachcast %s: a 6-axis recording lacks %s\n", reachcast::SoftwareVersion(), lacking.c_str());
  return lacking.empty() ? 1 : 0;
}
