// Recordings -> dataset: cuts each annotated motion out of its bag (onset from the
// annotation, the paper's way, or detected online from the IMU) and writes its features.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/dataset/dataset.h"
#include "reachcast/features/features.h"
#include "reachcast/features/onset.h"
#include "reachcast/io/annotations.h"
#include "reachcast/io/topic_map.h"

namespace reachcast::dataset {

struct ExtractOptions {
  std::string recordings;   // folder of the bags
  std::string annotations;  // default: RECORDINGS/annotations.csv
  features::FeatureOptions features;
  OnsetSource onset = OnsetSource::kAnnotated;
  features::OnsetOptions onset_options;
  TopicMap topics;
  bool depth = true;           // extract the depth modality (the largest)
  bool allow_missing = false;  // a recording without a modality's topic: mark it missing instead of an error
  uint64_t split_seed = 1;
  int threads = 2;
  bool IsValid(SettingProblem* error) const;
};

struct ExtractSummary {
  std::string out;
  size_t motions = 0, annotated = 0, bags = 0;
  size_t train = 0, test = 0;
  std::vector<std::string> missing;  // "bag: modality" for modalities marked missing
  bool detected = false;
  features::OnsetEvaluation onsets;  // when detected: against the annotations
  double seconds = 0;
  double recording_seconds = 0;  // span of the bags read
  std::string BriefReport() const;
};

using ExtractProgress = std::function<void(size_t done, size_t total, const std::string& bag)>;
ExtractSummary ExtractDataset(const ExtractOptions& options, const std::string& out,
                              const ExtractProgress& progress = {});

// The IMU channel groups a recording has (core/samples.h): acceleration and angular rate when
// its IMU topic is there, the field and pressure where their topics are; 0 without an IMU.
unsigned RecordingImuGroups(const std::string& path, const TopicMap& topics);
// A recording's IMU stream, joined into 10-channel samples (groups: those to join; 0: the
// recording's own), the channels of the other groups zero.
std::vector<ImuSample> ReadImuStream(const std::string& path, const TopicMap& topics, unsigned groups = 0);

// Online onset detection over each bag's IMU stream, evaluated against the annotations
// (no dataset written).
features::OnsetEvaluation EvaluateOnsetDetector(const std::string& recordings, const std::string& annotations,
                                                const features::OnsetOptions& o, const TopicMap& topics);

}  // namespace reachcast::dataset
