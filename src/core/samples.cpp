// The study's typed samples (samples.h): IMU, field, pressure, depth, face mesh and cue events
// in SI units, with the IMU's channel groups and the joining of its streams.
#include "reachcast/core/samples.h"

#include <algorithm>

namespace reachcast {

std::vector<ImuSample> MergeImu(const std::vector<ImuReading>& imu, const std::vector<MagReading>& mag,
                                const std::vector<PressureReading>& pressure) {
  std::vector<ImuSample> out;
  if (imu.empty()) return out;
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
      s.channels[6 + k] = mag.empty() ? 0.0 : mag[im].field_t[k];
    }
    s.channels[9] = pressure.empty() ? 0.0 : pressure[ip].pascal;
    out.push_back(s);
  }
  return out;
}

namespace {
const std::pair<unsigned, const char*> kGroupNames[] = {
    {kImuAccel, "accel"}, {kImuGyro, "gyro"}, {kImuMag, "mag"}, {kImuPressure, "pressure"}};
}

std::string ImuGroupsToString(unsigned groups) {
  std::string s;
  for (const auto& [g, name] : kGroupNames) {
    if (groups & g) s += (s.empty() ? "" : ",") + std::string(name);
  }
  return s;
}

std::optional<unsigned> ImuGroupsFromString(const std::string& text) {
  unsigned groups = 0;
  size_t start = 0;
  while (start <= text.size()) {
    size_t comma = text.find(',', start);
    if (comma == std::string::npos) comma = text.size();
    const std::string name = text.substr(start, comma - start);
    bool known = false;
    for (const auto& [g, n] : kGroupNames) {
      if (name == n) {
        groups |= g;
        known = true;
      }
    }
    if (!known) return std::nullopt;
    start = comma + 1;
  }
  if ((groups & kImuSixAxis) != kImuSixAxis) return std::nullopt;
  return groups;
}

void KeepImuGroups(ImuSample* s, unsigned groups) {
  if (!(groups & kImuAccel)) s->channels[0] = s->channels[1] = s->channels[2] = 0;
  if (!(groups & kImuGyro)) s->channels[3] = s->channels[4] = s->channels[5] = 0;
  if (!(groups & kImuMag)) s->channels[6] = s->channels[7] = s->channels[8] = 0;
  if (!(groups & kImuPressure)) s->channels[9] = 0;
}

namespace {
// Streams can arrive a little out of order: each list is kept in stamp order (a message in
// order is appended, as before).
template <typename T>
void InsertByStamp(std::vector<T>* v, const T& x) {
  auto at = std::upper_bound(v->begin(), v->end(), x, [](const T& a, const T& b) { return a.stamp < b.stamp; });
  v->insert(at, x);
}
}  // namespace

void ImuJoiner::AddImu(const ImuReading& r) { InsertByStamp(&pending_, r); }

void ImuJoiner::AddMag(const MagReading& m) {
  if (!have_mag_) first_mag_ = m;
  have_mag_ = true;
  InsertByStamp(&mags_, m);
}

void ImuJoiner::AddPressure(const PressureReading& p) {
  if (!have_press_) first_press_ = p;
  have_press_ = true;
  InsertByStamp(&press_, p);
}

bool ImuJoiner::Ready(bool flushing) const {
  if (pending_.empty() || (want_mag_ && !have_mag_) || (want_press_ && !have_press_)) return false;
  const TimeNs t = pending_.front().stamp;
  if (flushing || pending_.size() > max_pending_) return true;
  return (!want_mag_ || mags_.back().stamp >= t) && (!want_press_ || press_.back().stamp >= t);
}

ImuSample ImuJoiner::Complete(const ImuReading& r) const {
  // Latest at or before the stamp, else the first one ever seen (as MergeImu).
  const MagReading* m = &first_mag_;
  for (const MagReading& x : mags_) {
    if (x.stamp <= r.stamp) m = &x;
  }
  const PressureReading* p = &first_press_;
  for (const PressureReading& x : press_) {
    if (x.stamp <= r.stamp) p = &x;
  }
  ImuSample s;
  s.stamp = r.stamp;
  for (int k = 0; k < 3; ++k) {
    s.channels[k] = r.accel[k];
    s.channels[3 + k] = r.gyro[k];
    s.channels[6 + k] = want_mag_ ? m->field_t[k] : 0.0;
  }
  s.channels[9] = want_press_ ? p->pascal : 0.0;
  return s;
}

bool ImuJoiner::Pop(ImuSample* out, bool* held) {
  while (Ready(flushing_)) {
    // At the streams' end nothing more can come: what is at hand is MergeImu's.
    const TimeNs t = pending_.front().stamp;
    done_held_.push_back(!flushing_ &&
                         ((want_mag_ && mags_.back().stamp < t) || (want_press_ && press_.back().stamp < t)));
    done_.push_back(Complete(pending_.front()));
    pending_.erase(pending_.begin());
    // Keep one held value at or before the next pending stamp.
    const TimeNs next = pending_.empty() ? done_.back().stamp : pending_.front().stamp;
    while (mags_.size() > 1 && mags_[1].stamp <= next) mags_.erase(mags_.begin());
    while (press_.size() > 1 && press_[1].stamp <= next) press_.erase(press_.begin());
  }
  if (done_.empty()) return false;
  *out = done_.front();
  if (held) *held = done_held_.front();
  done_.erase(done_.begin());
  done_held_.erase(done_held_.begin());
  return true;
}

void ImuJoiner::Flush() { flushing_ = true; }

}  // namespace reachcast
