// The laboratory: a fixed room in which every virtual participant sits. World frame: x to the
// participant's right, y forward (towards the shelf), z up; origin on the floor below the
// midpoint of the hip joints. Metres, seconds, radians. Constants and their sources are in
// docs/simulator.md.
#pragma once

#include <Eigen/Geometry>

#include "reachcast/core/region.h"

namespace reachcast::sim {

struct Lab {
  // Shelf: 3 x 3 open cells in front of the participant (docs/study.md §1). The wrist's
  // target is the centre of the cell's entry plane, the palm then reaches into the cell.
  double shelf_column_x[3] = {-0.20, 0.0, 0.20};  // left, centre, right (participant's view)
  double shelf_row_z[3] = {1.30, 1.07, 0.84};     // top, centre, bottom
  double shelf_entry_y = 0.38;                    // wrist target plane
  double shelf_front_y = 0.45;
  double shelf_depth = 0.30;
  double shelf_cell_w = 0.22, shelf_cell_h = 0.23;
  double seat_height = 0.45;

  // Azure Kinect (depth and colour co-located; the 32 mm baseline between the two cameras is
  // neglected), in front of the participant at about face height, behind the open shelf
  // (which it sees through), looking at the chest. Near face height because MediaPipe needs a
  // roughly frontal face; far enough back that the hand in the cells stays beyond the depth
  // camera's 0.5 m minimum range.
  Eigen::Vector3d camera_position{0.0, 1.20, 1.45};
  Eigen::Vector3d camera_look_at{0.05, 0.0, 0.95};
  // The display showing countdown and target, in front of the participant.
  Eigen::Vector3d display_position{0.0, 0.90, 1.07};

  // Site: Nagano, Japan (36.65 N, 138.19 E, 360 m), IGRF-13 main field around 2023.
  double mag_total_t = 47.0e-6;
  double mag_inclination_rad = 49.5 * M_PI / 180.0;
  double mag_declination_rad = -8.0 * M_PI / 180.0;
  double facing_azimuth_rad = 20.0 * M_PI / 180.0;  // the participant faces 20 deg east of true north
  double gravity = 9.7976;                          // international gravity formula, 36.65 N, 360 m
  double pressure_site_pa = 97100.0;                // mean sea-level pressure reduced to 360 m
  double air_density = 1.18;                        // kg/m^3, 20 degC at 360 m
  // Indoor distortion: the steel shelf as an induced dipole (moment along the Earth field).
  Eigen::Vector3d shelf_dipole_position{0.0, 0.60, 1.05};
  double shelf_dipole_moment = 1.9;  // A m^2: about 3 uT at 0.4 m

  Eigen::Vector3d CellTarget(Region r) const {
    return {shelf_column_x[RegionColumn(r)], shelf_entry_y, shelf_row_z[RegionRow(r)]};
  }
  // Rotation camera <- world (camera frame: x right, y down, z along the optical axis).
  Eigen::Matrix3d CameraFromWorld() const;
  // Earth's field in the world frame, tesla.
  Eigen::Vector3d EarthField() const;
  // Earth's field plus the shelf's induced dipole at a point.
  Eigen::Vector3d FieldAt(const Eigen::Vector3d& p) const;
};

}  // namespace reachcast::sim
