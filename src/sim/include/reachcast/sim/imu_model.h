// The wrist IMU (MicroStrain 3DM-GX5-45 class) at 100 Hz: specific force and angular rate in
// the sensor's own frame from the wrist's trajectory, the local magnetic field, and ambient
// pressure from the sensor's height. Noise and bias figures: docs/simulator.md "IMU".
#pragma once

#include <Eigen/Geometry>

#include "reachcast/core/samples.h"
#include "reachcast/sim/body.h"
#include "reachcast/sim/lab.h"
#include "reachcast/sim/rng.h"

namespace reachcast::sim {

struct ImuNoise {
  double accel_sd = 0.0020;          // m/s^2 per sample (25 ug/sqrt(Hz) x sqrt(50 Hz), plus quantisation)
  double gyro_sd = 0.00065;          // rad/s per sample (0.005 deg/s/sqrt(Hz) x sqrt(50 Hz))
  double mag_sd = 0.3e-6;            // tesla per sample
  double pressure_sd = 1.2;          // Pa per sample
  double stamp_jitter_ns = 150'000;  // host receive-time jitter, SD
  double clock_drift_ppm_sd = 20.0;
  double weather_pa_per_hour_sd = 30.0;
};

// Sensor pose: world <- sensor rotation and the sensor's position (2 cm over the wrist axis
// on the dorsal side).
struct SensorPose {
  Eigen::Matrix3d rotation;
  Eigen::Vector3d position;
};
SensorPose ImuPose(const BodyState& b, const Participant& p);

class ImuModel {
 public:
  ImuModel(const BodyModel& body, const Lab& lab, const ImuNoise& noise, uint64_t seed, TimeNs set_begin);
  // The ideal (noise-free) readings at true time t.
  void Ideal(TimeNs t, Eigen::Vector3d* specific_force, Eigen::Vector3d* rate, Eigen::Vector3d* field,
             double* pressure) const;
  // Sample n of the stream: true sampling instant from the sensor's drifting clock, stamp with
  // transport jitter, noisy readings.
  void Sample(int64_t n, ImuReading* imu, MagReading* mag, PressureReading* pressure);
  TimeNs SampleTime(int64_t n) const;

 private:
  const BodyModel& body_;
  const Lab& lab_;
  ImuNoise noise_;
  Rng rng_;
  TimeNs begin_;
  double clock_scale_;
  double weather_slope_pa_s_;
  TimeNs phase_ns_;
};

}  // namespace reachcast::sim
