// From a session to a dataset (docs/dataset.md, "Your own recordings"): the annotation file
// `reachcast protocol` writes has each trial's cue and leaves onset_s and end_s empty.
// Annotate fills them from the recording's wrist IMU: the onset by the online onset detector
// (features/onset.h, the first detection from 0.3 s before the cue to the next cue), the end
// by DetectEnd (the hand at rest at the cell, and leaving it). Each filled row is marked in the
// column `detected` for a person to review; a value a person entered is never overwritten
// (and a person's onset is the one the end is looked for after).
#pragma once

#include <string>
#include <vector>

#include "reachcast/core/error.h"
#include "reachcast/features/onset.h"
#include "reachcast/io/topic_map.h"

namespace reachcast::dataset {

struct AnnotateOptions {
  std::string recordings;   // folder of the recordings and annotations.csv
  std::string annotations;  // default: RECORDINGS/annotations.csv
  std::string out;          // default: the annotation file itself (written whole, atomically)
  TopicMap topics;
  features::OnsetOptions onset;
  bool IsValid(SettingProblem* error) const;
};

struct AnnotateSummary {
  std::string out;
  size_t rows = 0;
  size_t onsets_filled = 0, ends_filled = 0;
  size_t kept = 0;                    // rows a person had annotated whole: left as they were
  std::vector<std::string> unfilled;  // "p01_s1_t03: onset" where nothing was detected
  std::string Report() const;
};

AnnotateSummary Annotate(const AnnotateOptions& o);

}  // namespace reachcast::dataset
