#include "reachcast/core/samples.h"

namespace reachcast {

std::vector<ImuSample> MergeImu(const std::vector<ImuReading>& imu, const std::vector<MagReading>& mag,
                                const std::vector<PressureReading>& pressure) {
  std::vector<ImuSample> out;
  if (imu.empty() || mag.empty() || pressure.empty()) return out;
  out.reserve(imu.size());
  size_t im = 0, ip = 0;
  for (const ImuReading& r : imu) {
    while (im + 1 < mag.size() && mag[im + 1].stamp <= r.stamp) ++im;
    while (ip + 1 < pressure.size() && pressure[ip + 1].stamp <= r.stamp) ++ip;
    ImuSample s;
    s.stamp = r.stamp;
    for (int k = 0; k < 3; ++k) {
      s.channels[k] = r.accel[k];
      s.channels[3 + k] = r.gyro[k];
      s.channels[6 + k] = mag[im].field_t[k];
    }
    s.channels[9] = pressure[ip].pascal;
    out.push_back(s);
  }
  return out;
}

}  // namespace reachcast
