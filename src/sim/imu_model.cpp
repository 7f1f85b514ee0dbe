// The wrist IMU (imu_model.h): specific force, angular rate, field and pressure in the sensor's
// frame, with its noise and biases.
#include "reachcast/sim/imu_model.h"

#include <cmath>

namespace reachcast::sim {

SensorPose ImuPose(const BodyState& b, const Participant& p) {
  SensorPose s;
  s.rotation = b.forearm * p.imu_misalignment;
  s.position = b.wrist + 0.02 * b.forearm.col(2);
  return s;
}

ImuModel::ImuModel(const BodyModel& body, const Lab& lab, const ImuNoise& noise, uint64_t seed, TimeNs set_begin)
    : body_(body), lab_(lab), noise_(noise), rng_(seed), begin_(set_begin) {
  clock_scale_ = 1.0 + 1e-6 * rng_.Normal(0, noise_.clock_drift_ppm_sd);
  weather_slope_pa_s_ = rng_.Normal(0, noise_.weather_pa_per_hour_sd) / 3600.0;
  phase_ns_ = static_cast<TimeNs>(rng_.Uniform(0, 10e6));
}

TimeNs ImuModel::SampleTime(int64_t n) const {
  return begin_ + phase_ns_ + static_cast<TimeNs>(std::llround(static_cast<double>(n) * 1e7 * clock_scale_));
}

void ImuModel::Ideal(TimeNs t, Eigen::Vector3d* f, Eigen::Vector3d* w, Eigen::Vector3d* m, double* pressure) const {
  const Participant& p = body_.participant();
  const TimeNs h = 2 * kNsPerMillisecond;
  const SensorPose s0 = ImuPose(body_.At(t - h), p);
  const SensorPose s1 = ImuPose(body_.At(t), p);
  const SensorPose s2 = ImuPose(body_.At(t + h), p);
  const double hs = ToSeconds(h);
  const Eigen::Vector3d accel = (s2.position - 2.0 * s1.position + s0.position) / (hs * hs);
  const Eigen::Vector3d g(0, 0, -lab_.gravity);
  *f = s1.rotation.transpose() * (accel - g);
  // Body-frame angular rate from the relative rotation over 2h.
  const Eigen::AngleAxisd rel(s0.rotation.transpose() * s2.rotation);
  *w = rel.axis() * rel.angle() / (2.0 * hs);
  *m = s1.rotation.transpose() * lab_.FieldAt(s1.position);
  const double dt = ToSeconds(t - begin_);
  *pressure = lab_.pressure_site_pa + weather_slope_pa_s_ * dt - lab_.air_density * lab_.gravity * s1.position.z();
}

void ImuModel::Sample(int64_t n, ImuReading* imu, MagReading* mag, PressureReading* pressure) {
  const TimeNs t = SampleTime(n);
  Eigen::Vector3d f, w, m;
  double pa = 0;
  Ideal(t, &f, &w, &m, &pa);
  const Participant& p = body_.participant();
  const TimeNs stamp = t + static_cast<TimeNs>(std::llround(rng_.Normal(0, noise_.stamp_jitter_ns)));
  imu->stamp = mag->stamp = pressure->stamp = stamp;
  for (int k = 0; k < 3; ++k) {
    imu->accel[k] = f[k] + p.accel_bias[k] + rng_.Normal(0, noise_.accel_sd);
    imu->gyro[k] = w[k] + p.gyro_bias[k] + rng_.Normal(0, noise_.gyro_sd);
    mag->field_t[k] = m[k] + p.hard_iron[k] + rng_.Normal(0, noise_.mag_sd);
  }
  pressure->pascal = pa + rng_.Normal(0, noise_.pressure_sd);
}

}  // namespace reachcast::sim
