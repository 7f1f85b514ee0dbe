// Annotating a recorded session (annotate.h): onsets and ends filled from the wrist IMU, each
// marked `detected` for a person to review, never overwriting what a person entered.
#include "reachcast/dataset/annotate.h"

#include <algorithm>
#include <filesystem>
#include <map>
#include <sstream>

#include "reachcast/core/error.h"
#include "reachcast/dataset/extract.h"
#include "reachcast/io/annotations.h"

namespace reachcast::dataset {

namespace fs = std::filesystem;

bool AnnotateOptions::IsValid(SettingProblem* error) const {
  if (recordings.empty()) {
    if (error) *error = {"recordings", "", "the session\'s folder is required"};
    return false;
  }
  return onset.IsValid(error) && topics.IsValid(error);
}

std::string AnnotateSummary::Report() const {
  std::ostringstream s;
  s << "annotated " << out << ": " << rows << " motions; filled " << onsets_filled << " onsets and " << ends_filled
    << " ends (marked detected: review them), " << kept << " rows a person annotated left as they were";
  if (!unfilled.empty()) {
    s << "; nothing detected for " << unfilled.size() << ":";
    for (const auto& u : unfilled) s << ' ' << u;
  }
  return s.str();
}

AnnotateSummary Annotate(const AnnotateOptions& o) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting("annotate", err);
  const std::string path =
      o.annotations.empty() ? (fs::path(o.recordings) / "annotations.csv").string() : o.annotations;
  std::vector<Annotation> rows = ReadAnnotations(path, true);
  AnnotateSummary s;
  s.out = o.out.empty() ? path : o.out;
  s.rows = rows.size();
  std::map<std::string, std::vector<size_t>> by_bag;
  for (size_t i = 0; i < rows.size(); ++i) by_bag[rows[i].bag].push_back(i);
  for (auto& [bag, idx] : by_bag) {
    std::sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return rows[a].cue < rows[b].cue; });
    const bool needed =
        std::any_of(idx.begin(), idx.end(), [&](size_t i) { return !rows[i].has_onset || !rows[i].has_end; });
    if (!needed) {
      s.kept += idx.size();
      continue;
    }
    const std::string rec = SessionRecordingPath(o.recordings, bag);
    const std::vector<ImuSample> imu = ReadImuStream(rec, o.topics);
    if (imu.empty())
      throw InputError(rec, "topics.imu", o.topics.imu,
                       "no IMU readings: onsets and ends are found from the wrist IMU");
    const std::vector<TimeNs> onsets = features::DetectOnsets(imu, o.onset);
    for (size_t k = 0; k < idx.size(); ++k) {
      Annotation& a = rows[idx[k]];
      if (a.has_onset && a.has_end) {
        ++s.kept;
        continue;
      }
      const TimeNs next = k + 1 < idx.size() ? rows[idx[k + 1]].cue : imu.back().stamp + 1;
      const std::string id = MotionId(a.participant, a.set, a.trial);
      std::string marks;
      if (!a.has_onset) {
        const auto it = std::find_if(onsets.begin(), onsets.end(),
                                     [&](TimeNs t) { return t >= a.cue - SecondsToNs(0.3) && t < next; });
        if (it == onsets.end()) {
          s.unfilled.push_back(id + ": onset");
        } else {
          a.onset = *it;
          a.has_onset = true;
          marks = "onset";
          ++s.onsets_filled;
        }
      }
      if (a.has_onset && !a.has_end) {
        if (const auto end = features::DetectEnd(imu, a.onset, next, o.onset)) {
          a.end = *end;
          a.has_end = true;
          marks += marks.empty() ? "end" : "+end";
          ++s.ends_filled;
        } else {
          s.unfilled.push_back(id + ": end");
        }
      }
      if (!marks.empty()) {
        // A row a person had half annotated keeps their value unmarked; the mark names what
        // was filled now, with what was filled before.
        if (!a.detected.empty() && a.detected != marks) marks = "onset+end";
        a.detected = marks;
      }
    }
  }
  WriteAnnotations(s.out, rows);
  return s;
}

}  // namespace reachcast::dataset
