// The intra-op team's threads reached one by one (threads.h): a file of its own because it must
// be compiled with OpenMP, as LibTorch's team is libgomp's.
#include "reachcast/model/threads.h"

#include <ATen/Parallel.h>
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <mutex>
#include <string>
#include <thread>

namespace reachcast::model {

void OnEveryIntraOpThread(const std::function<void()>& f) {
  const int n = at::get_num_threads();
#if defined(__SANITIZE_THREAD__)
  // ThreadSanitizer does not see libgomp's fork and join (direct.cpp runs its regions on
  // std::threads there): the calling thread alone.
  (void)n;
  f();
#else
  if (n <= 1) {
    f();
    return;
  }
#pragma omp parallel num_threads(n)
  { f(); }
#endif
}

SchedulingResult ScheduleDecisionThreads(const SchedulingOptions& o) {
  const SchedulingResult caller = ApplyScheduling(o);
  if (at::get_num_threads() <= 1) return caller;
  // The others take what the calling thread got (never more), so the team stays in step.
  SchedulingOptions same = o;
  same.policy = caller.got;
  std::mutex m;
  int others = 0, short_of = 0;
  std::string why;
  OnEveryIntraOpThread([&] {
    if (omp_get_thread_num() == 0) return;  // the calling thread
    const SchedulingResult r = ApplyScheduling(same);
    std::lock_guard<std::mutex> lock(m);
    ++others;
    if (r.got != caller.got) {
      ++short_of;
      why = r.text;
    }
  });
  SchedulingResult r = caller;
  r.text += "; " + std::to_string(others) + " intra-op thread" + (others == 1 ? "" : "s") +
            (short_of ? " (" + std::to_string(short_of) + " not: " + why + ")" : " the same");
  return r;
}

int StartDecisionThreads(int threads, const SchedulingOptions& o, std::string* text) {
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int team = threads > 0 ? threads : std::min(2, cores);
  at::set_num_threads(team);
  const SchedulingResult r = ScheduleDecisionThreads(o);
  int in_effect = team;
  if (threads == 0 && !r.realtime() && team > 1) {
    in_effect = 1;
    at::set_num_threads(1);
  }
  *text = r.text;
  return in_effect;
}

}  // namespace reachcast::model
