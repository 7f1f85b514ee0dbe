// Other labs' setups: a plain-file import of already-segmented motions into a dataset, for
// any shelf (any number of named classes) and any sensors (any number of IMU channels, any
// number of landmarks). Layout of FROM (docs/formats.md "Plain-file import"):
//
//   labels.csv                 motion_id,participant,class,onset[,end]  (seconds, decimal)
//   classes.txt                optional: class names in class order, one a line
//   imu/<motion_id>.csv        timestamp,<channel>,<channel>,...      (header names channels)
//   landmarks/<motion_id>.csv  optional: timestamp,x0,y0,z0,x1,...    (a row of only a
//                              timestamp = no detection)
//   depth/<motion_id>/<timestamp>.png  optional: 16-bit PNG, millimetres, 0 = no reading
//
// The window, crop and feature rules are those of extraction (features.h); every row ends
// with the elapsed time since onset.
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
  size_t motions = 0;
  std::vector<std::string> classes;
  int imu_channels = 0, landmarks = 0;
  bool depth = false;
  std::string BriefReport() const;
};

ImportSummary ImportDataset(const ImportOptions& options, const std::string& out);

}  // namespace reachcast::dataset
