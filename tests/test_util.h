// Shared helpers for reachcast's tests: scratch folders, running tools, tolerances.
#pragma once

#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace reachcast::testing_util {

// A fresh folder under the build tree, removed when the test passes. Its name holds the
// process id: a test's variants (reachcast_add_test_variant: the same test under another
// environment) run at the same time in other processes and must not share it.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name) {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    path_ = std::filesystem::path(REACHCAST_BINARY_DIR) / "test_scratch" /
            (std::string(info ? info->test_suite_name() : "t") + "." + (info ? info->name() : "t") + "." + name + "_" +
             std::to_string(::getpid()));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    if (!::testing::Test::HasFailure()) std::filesystem::remove_all(path_);
  }
  std::string operator/(const std::string& file) const { return (path_ / file).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// A folder for a fixture shared by the tests of one process (CTest runs the tests of a file
// in parallel processes), removed when the process ends.
inline std::string ProcessFixtureDir(const std::string& name) {
  const std::string d = std::string(REACHCAST_BINARY_DIR) + "/test_scratch/" + name + "_" + std::to_string(::getpid());
  static struct Cleanup {
    std::vector<std::string> paths;
    ~Cleanup() {
      for (const auto& p : paths) std::filesystem::remove_all(p);
    }
  } cleanup;
  cleanup.paths.push_back(d);
  return d;
}

// Runs a shell command; returns its exit status and captures stdout.
inline int RunCommand(const std::string& cmd, std::string* out) {
  std::array<char, 4096> buf{};
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  std::string s;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) s.append(buf.data(), n);
  int status = pclose(p);
  if (out) *out = s;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::string SourcePath(const std::string& rel) { return std::string(REACHCAST_SOURCE_DIR) + "/" + rel; }

inline std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A command run in the background (sh -c) in its own process group; interrupted, then
// killed with its children, when the object goes.
class Background {
 public:
  explicit Background(const std::string& cmd) {
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  ~Background() { Stop(); }
  Background(const Background&) = delete;
  Background& operator=(const Background&) = delete;
  // Waits for the command to end by itself; its exit status, or -1.
  int Wait() {
    int status = 0;
    if (pid_ <= 0 || waitpid(pid_, &status, 0) != pid_) return -1;
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // Whether the command is still running (it has not ended by itself or by a signal).
  bool Running() {
    if (pid_ <= 0) return false;
    int status = 0;
    return waitpid(pid_, &status, WNOHANG) == 0;
  }
  pid_t pid() const { return pid_; }
  // Ctrl-C to the command (SIGINT to its group), as a user ends a recording; its exit status
  // once it has ended, or -1 when it had not within `tenths` of a second (then it is killed).
  int Interrupt(int tenths = 100) {
    if (pid_ <= 0) return -1;
    kill(-pid_, SIGINT);
    int status = 0;
    for (int i = 0; i < tenths; ++i) {
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
      }
      usleep(100000);
    }
    Kill();
    return -1;
  }
  // kill -9 of the command and its children, as a power cut or the OOM killer would.
  void Kill() {
    if (pid_ <= 0) return;
    kill(-pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }
  // Ctrl-C, then kill -9 after 5 s.
  void Stop() { Interrupt(50); }

 private:
  pid_t pid_ = -1;
};

}  // namespace reachcast::testing_util
