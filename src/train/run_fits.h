// A run's fits one by one, outside the protocol's order (run.cpp): what a fit job (jobs.h)
// makes, so that the run itself then finds every fit done. A network fit leaves its
// checkpoint (RUN/NAME.ckpt, which the run resumes as finished), a trees fit its booster in
// RunOptions::fit_cache (CachedTreesPath, which the run reads instead of fitting again).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "reachcast/train/run.h"

namespace reachcast::train {

struct PlannedFit {
  std::string name;  // the fit's checkpoint name: "fold3", "final.val2", "lopo_p4", ...
  std::string tag;   // its log lines' prefix
  bool trees = false;
  std::vector<size_t> motions;  // what it is fitted on
  bool validation = false;      // a validation fold's fit (the run's recipe, no search)
};

// Where a fit job leaves the trees of the fit `name`.
std::string CachedTreesPath(const std::string& cache, const std::string& name);

class RunFits {
 public:
  // The run's options checked and its fits planned (the trees' features are prepared when a
  // trees fit is made).
  RunFits(const RunOptions& o, const std::string& out, const LogFn& log);
  ~RunFits();
  RunFits(const RunFits&) = delete;
  RunFits& operator=(const RunFits&) = delete;
  // Every fit the run makes, in its order.
  const std::vector<PlannedFit>& fits() const { return fits_; }
  // Makes fits()[i].
  void Fit(size_t i);

 private:
  struct State;
  std::unique_ptr<State> state_;
  std::vector<PlannedFit> fits_;
};

}  // namespace reachcast::train
