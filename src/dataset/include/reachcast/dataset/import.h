// Other labs' setups: a plain-file import of already-segmented motions into a dataset, for
// any shelf (any number of named classes) and any sensors (any number of IMU channels, any
// number of landmarks). Layout of FROM (docs/formats.md "Plain-file import"):
//
//   labels.csv                 motion_id,participant,class,onset[,end]  (seconds, decimal;
//                              ids of motions and participants are text)
//   classes.txt                optional: class names in class order, one a line
//   imu/<motion_id>.csv        timestamp,<channel>,<channel>,...      (header names channels)
//   landmarks/<motion_id>.csv  timestamp,x0,y0,z0,x1,...    (a row of only a timestamp = no
//                              detection; a point at 0, 0, 0 = missed by the tracker)
//   depth/<motion_id>/<timestamp>.png  16-bit PNG, millimetres, 0 = no reading
//
// Any of imu/, landmarks/ and depth/ may be absent (at least one is there); where a folder
// is there, every motion needs its file. The window is seconds after onset or a share of
// the motion (then every motion needs its end); windows keep every sample they hold, so
// their row counts differ with the rate's jitter and the motion's length. The rates are
// measured from the stamps and recorded. The crop and feature rules are those of extraction
// (features.h); every row ends with the elapsed time since onset.
#pragma once

#include <string>

#include "reachcast/dataset/dataset.h"
#include "reachcast/features/features.h"

namespace reachcast::dataset {

struct ImportOptions {
  std::string from;
  features::FeatureOptions features;
  uint64_t split_seed = 1;
};

struct ImportSummary {
  size_t motions = 0, participants = 0;
  std::vector<std::string> classes;
  int imu_channels = 0, landmarks = 0;  // 0: the folder has no imu/ or landmarks/
  bool depth = false;
  double camera_hz = 0, imu_hz = 0;  // measured: the median spacing of the stamps in the windows
  size_t filled_points = 0;          // landmark points the tracker missed, filled from the nearest frame
  std::string BriefReport() const;
};

ImportSummary ImportDataset(const ImportOptions& options, const std::string& out);

}  // namespace reachcast::dataset
