// A comparison's fits made in several processes side by side (RunOptions::jobs): each network
// fit on train.threads threads, the processes taking the fits one at a time until none is
// left. A fit of these small networks gains little from a second thread (small matrices,
// the LSTM's steps one after another): two one-thread fits side by side finished 1.5-2.0x
// sooner than the same two one after the other on two threads. Threads cannot share one process (dropout and
// initialisation draw from LibTorch's one generator per process). The runs then find every fit done: a network fit's
// checkpoint (resumed as finished), a trees fit's booster in fit_cache. What the runs report
// is the same as without jobs, fit for fit (the test Protocol.FitsInTwoProcessesGiveTheSameRuns).
#pragma once

#include <string>
#include <vector>

#include "reachcast/train/run.h"

namespace reachcast::train {

struct JobRun {
  RunOptions options;
  std::string out;
};

// Makes every fit of `runs` in `jobs` processes: this one and jobs - 1 children of
// `executable`, started as `EXECUTABLE --fit-worker JOB_DIR PID`: a reachcast-nn (never a
// program that does not answer --fit-worker: it would run as itself). Each
// process takes the largest fit no process has taken yet (a claim file in JOB_DIR/claims).
// Sets each run's fit_cache (JOB_DIR/<run>/). A child that fails leaves the fits it did not
// finish to the runs, which make them as they would have (its log, fit_worker<k>.log beside
// JOB_DIR, is named in a warning). The caller removes JOB_DIR after the runs.
void FitSideBySide(std::vector<JobRun>* runs, int jobs, const std::string& job_dir, const std::string& executable,
                   const LogFn& log);

// A child's side (`reachcast-nn --fit-worker JOB_DIR PID`): the fits JOB_DIR/jobs.json lists,
// until none is left or the process PID is gone. Returns the exit status: 0, or 2 after an
// error (printed).
int FitWorkerMain(const std::string& job_dir, long parent);

}  // namespace reachcast::train
