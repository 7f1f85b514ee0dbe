// Training-time augmentation of a batch of windows (TrainOptions::augment): each motion
// replayed a little faster or slower and from a slightly shifted onset (the same for all its
// modalities, so they stay in step), its landmark and IMU excursions from the window's first
// row scaled, and sensor noise added. Padding stays zero and lengths follow the new windows.
#pragma once

#include <torch/torch.h>

#include "reachcast/core/rng.h"
#include "reachcast/dataset/dataset.h"
#include "reachcast/model/networks.h"
#include "reachcast/train/trainer.h"

namespace reachcast::train {

// A new batch; `b` is not changed. Rates convert the shift into rows; `norm` scales the noise
// (the network's own: RunNormalization).
model::Batch Augment(const model::Batch& b, const AugmentOptions& o, const dataset::Normalization& norm,
                     double camera_hz, double imu_hz, Rng* rng);

}  // namespace reachcast::train
