// The laboratory (lab.h): the room, the chair, the shelf and the camera, fixed for every
// participant.
#include "reachcast/sim/lab.h"

#include <cmath>

namespace reachcast::sim {

Eigen::Matrix3d Lab::CameraFromWorld() const {
  const Eigen::Vector3d z = (camera_look_at - camera_position).normalized();
  const Eigen::Vector3d up(0, 0, 1);
  const Eigen::Vector3d x = z.cross(up).normalized();  // image right
  const Eigen::Vector3d y = z.cross(x);                // image down
  Eigen::Matrix3d r;
  r.row(0) = x.transpose();
  r.row(1) = y.transpose();
  r.row(2) = z.transpose();
  return r;
}

Eigen::Vector3d Lab::EarthField() const {
  // Azimuth of magnetic north measured from the participant's forward direction (+y),
  // positive towards +x (clockwise seen from above, like compass bearings).
  const double north_bearing = mag_declination_rad - facing_azimuth_rad;
  const double h = mag_total_t * std::cos(mag_inclination_rad);
  return {h * std::sin(north_bearing), h * std::cos(north_bearing), -mag_total_t * std::sin(mag_inclination_rad)};
}

Eigen::Vector3d Lab::FieldAt(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d b0 = EarthField();
  const Eigen::Vector3d m = shelf_dipole_moment * b0.normalized();
  const Eigen::Vector3d r = p - shelf_dipole_position;
  const double d = std::max(r.norm(), 0.05);
  const Eigen::Vector3d u = r / d;
  return b0 + 1e-7 * (3.0 * u.dot(m) * u - m) / (d * d * d);
}

}  // namespace reachcast::sim
