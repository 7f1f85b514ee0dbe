// Fits in processes side by side (jobs.h): the job folder, the children, and the loop every
// process runs, claiming one fit at a time.
#include "reachcast/train/jobs.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "options_json.h"
#include "reachcast/core/error.h"
#include "reachcast/core/json_text.h"
#include "reachcast/io/files.h"
#include "run_fits.h"

extern char** environ;

namespace fs = std::filesystem;

namespace reachcast::train {

namespace {

constexpr const char* kJobsFile = "jobs.json";

struct Job {
  size_t run = 0, fit = 0;
  double cost = 0;
  std::string key;  // the claim's file name
};

// Every fit of every run, the largest first, so that the last ones are short and no process
// waits long for another at the end. The cost is a guess for the order only: the motions a
// fit sees, times its inputs (depth frames are most of a window), a network's several times
// a trees fit's.
std::vector<Job> AllJobs(const std::vector<std::unique_ptr<RunFits>>& fits, const std::vector<JobRun>& runs) {
  std::vector<Job> jobs;
  for (size_t r = 0; r < fits.size(); ++r) {
    const model::ModalitySet& m = runs[r].options.modalities;
    const double inputs = (m.depth ? 4.0 : 0.0) + m.Count();
    for (size_t f = 0; f < fits[r]->fits().size(); ++f) {
      const PlannedFit& p = fits[r]->fits()[f];
      const double cost = static_cast<double>(p.motions.size()) * inputs * (p.trees ? 0.25 : 1.0);
      jobs.push_back({r, f, cost, std::to_string(r) + "-" + p.name + (p.trees ? ".trees" : ".network")});
    }
  }
  std::stable_sort(jobs.begin(), jobs.end(), [](const Job& a, const Job& b) { return a.cost > b.cost; });
  return jobs;
}

// Takes the job for this process: false when another process has.
bool Claim(const std::string& job_dir, const Job& job) {
  const std::string path = (fs::path(job_dir) / "claims" / job.key).string();
  const int fd = ::open(path.c_str(), O_CREAT | O_EXCL | O_WRONLY, 0644);
  if (fd >= 0) {
    ::close(fd);
    return true;
  }
  if (errno == EEXIST) return false;
  throw InputError(path, "claim", "", std::string("cannot create the fit's claim: ") + std::strerror(errno));
}

// The loop every process runs. parent > 0: a child, which stops once its parent is gone.
void Work(const std::vector<JobRun>& runs, const std::string& job_dir, long parent, const LogFn& log) {
  std::vector<std::unique_ptr<RunFits>> fits;
  for (const JobRun& r : runs) fits.push_back(std::make_unique<RunFits>(r.options, r.out, log));
  for (const Job& job : AllJobs(fits, runs)) {
    if (parent > 0 && ::getppid() != parent) return;
    if (Claim(job_dir, job)) fits[job.run]->Fit(job.fit);
  }
}

// The children, ended and waited for if the parent leaves early (an error, an interrupt).
class Children {
 public:
  ~Children() {
    for (pid_t pid : pids_) ::kill(pid, SIGTERM);
    for (pid_t pid : pids_) ::waitpid(pid, nullptr, 0);
  }
  // Starts one; a failure to start is a warning, the fits are then made without it.
  void Start(const std::string& executable, const std::string& job_dir, const std::string& log) {
    const std::string parent = std::to_string(::getpid());
    std::vector<std::string> args = {executable, "--fit-worker", job_dir, parent};
    std::vector<char*> argv;
    for (std::string& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
    pid_t pid = 0;
    const int err = posix_spawn(&pid, executable.c_str(), &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (err != 0) {
      spdlog::warn("cannot start a fit worker ({}: {}); the fits are made in this process", executable,
                   std::strerror(err));
      return;
    }
    pids_.push_back(pid);
    logs_.push_back(log);
  }
  // Waits for every child; a child that failed is a warning (its fits are left to the runs).
  void Wait() {
    for (size_t i = 0; i < pids_.size(); ++i) {
      int status = 0;
      ::waitpid(pids_[i], &status, 0);
      if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        spdlog::warn("a fit worker ended with {} {} (its log: {}); the runs make the fits it left",
                     WIFEXITED(status) ? "status" : "signal",
                     WIFEXITED(status) ? WEXITSTATUS(status) : WTERMSIG(status), logs_[i]);
      }
    }
    pids_.clear();
  }

 private:
  std::vector<pid_t> pids_;
  std::vector<std::string> logs_;
};

}  // namespace

void FitSideBySide(std::vector<JobRun>* runs, int jobs, const std::string& job_dir, const std::string& executable,
                   const LogFn& log) {
  if (jobs < 1) throw InputError("train", "--jobs", std::to_string(jobs), "must be at least 1");
  fs::remove_all(job_dir);
  fs::create_directories(fs::path(job_dir) / "claims");
  nlohmann::ordered_json j;
  j["runs"] = nlohmann::json::array();
  for (size_t i = 0; i < runs->size(); ++i) {
    RunOptions& o = (*runs)[i].options;
    if (o.only_fold != 0 || o.train.distributed.enabled()) {
      throw InputError("train", "--jobs", std::to_string(jobs), "not with --only-fold or distributed training");
    }
    o.fit_cache = (fs::path(job_dir) / std::to_string(i)).string();
    j["runs"].push_back({{"out", (*runs)[i].out},
                         {"dataset", o.dataset},
                         {"fit_cache", o.fit_cache},
                         {"camera_hz", o.train.camera_hz},
                         {"imu_hz", o.train.imu_hz},
                         {"hyperparameters", HyperparametersJson(o)}});
  }
  const std::string file = (fs::path(job_dir) / kJobsFile).string();
  WriteFileAtomic(file, JsonText(j, file, 1) + "\n");
  if (executable.empty()) throw std::logic_error("FitSideBySide: no fit worker program");
  const std::string& exe = executable;
  Children children;
  for (int k = 1; k < jobs; ++k) {
    const fs::path log_file = fs::path(job_dir).parent_path() / ("fit_worker" + std::to_string(k) + ".log");
    children.Start(exe, job_dir, log_file.string());
  }
  if (log) log("fitting in " + std::to_string(jobs) + " processes side by side");
  Work(*runs, job_dir, 0, log);
  children.Wait();
}

int FitWorkerMain(const std::string& job_dir, long parent) {
  // Ended with its parent, whichever way the parent ends (an interrupt, a kill).
  ::prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (::getppid() != parent) return 2;
  try {
    const std::string file = (fs::path(job_dir) / kJobsFile).string();
    const nlohmann::json j = ReadJsonFile(file, "cannot read the fit jobs");
    std::vector<JobRun> runs;
    for (const nlohmann::json& r : j.at("runs")) {
      RunOptions base;
      base.dataset = r.at("dataset").get<std::string>();
      base.fit_cache = r.at("fit_cache").get<std::string>();
      base.train.camera_hz = r.at("camera_hz").get<double>();
      base.train.imu_hz = r.at("imu_hz").get<double>();
      runs.push_back({RunOptionsFromHyperparameters(r.at("hyperparameters"), file, base), r.at("out")});
    }
    Work(runs, job_dir, parent, [](const std::string& line) { spdlog::info("{}", line); });
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reachcast fit worker: error: %s\n", e.what());
    return 2;
  }
}

}  // namespace reachcast::train
