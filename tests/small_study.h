// A small simulated study with a trained model, for the tests of the layers that consume
// models (realtime, ros): one participant's set (36 motions, binned depth) in DIR/rec, its
// dataset (0.5 s windows) in DIR/ds and a compact fusion run in DIR/run (with
// reachnet.ts.pt). The tests check plumbing, not accuracy: a few epochs suffice. `model`: what
// the run deploys (the network by default: the streaming network path is what most tests check).
#pragma once

#include <string>

#include "reachcast/dataset/extract.h"
#include "reachcast/sim/simulator.h"
#include "reachcast/train/run.h"

namespace reachcast::testing_util {

inline sim::SimSummary SmallStudyWithModel(const std::string& dir, uint64_t seed, int epochs,
                                           train::ModelChoice model = train::ModelChoice::kNetwork) {
  sim::SimConfig c;
  c.participants = 1;
  c.sets = 1;
  c.seed = seed;
  c.depth_mode = sim::DepthMode::kNfovBinned;
  sim::SimSummary study = sim::RunStudy(c, dir + "/rec");
  dataset::ExtractOptions eo;
  eo.recordings = dir + "/rec";
  dataset::ExtractDataset(eo, dir + "/ds");
  train::RunOptions ro;
  ro.dataset = dir + "/ds";
  ro.folds = 0;
  ro.train.epochs = epochs;
  ro.train.min_epochs = 0;
  ro.model = model;
  train::RunProtocol(ro, dir + "/run");
  return study;
}

}  // namespace reachcast::testing_util
