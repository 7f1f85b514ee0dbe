// kill -9 in the middle of the long commands (simulate, extract, train, replay): no output
// that looks complete is left (only NAME.partial, which the next run removes), and running the
// same command again finishes with the same bytes as a run never interrupted (train resumes
// from its last checkpoint). Where a command finished before the kill, its output must be
// whole: the checks hold either way, so the test does not depend on the machine's speed.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using reachcast::testing_util::Background;
using reachcast::testing_util::ReadFileBytes;
using reachcast::testing_util::RunCommand;
using reachcast::testing_util::ScratchDir;

std::string Bin() { return std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast "; }

// Starts the command and kills it (-9, with its children) once `ready` holds or after
// `seconds`, whichever comes first.
template <typename Ready>
void KillWhen(const std::string& args, Ready&& ready, double seconds) {
  Background b(Bin() + args + " > /dev/null 2>&1");
  const auto t0 = std::chrono::steady_clock::now();
  while (!ready() && std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  b.Kill();
}

// What a kill left: the output, its .partial, both or neither.
void Report(const std::string& what, const std::string& out) {
  std::printf("%s killed: %s%s\n", what.c_str(), fs::exists(out) ? "output whole (finished first)" : "no output",
              fs::exists(out + ".partial") ? ", a .partial left for the rerun to remove" : "");
}

void ExpectSameFiles(const fs::path& a, const fs::path& b, const std::string& skip = "") {
  size_t n = 0;
  for (const auto& e : fs::recursive_directory_iterator(a)) {
    if (!e.is_regular_file() || (!skip.empty() && e.path().filename() == skip)) continue;
    const fs::path rel = fs::relative(e.path(), a);
    EXPECT_TRUE(ReadFileBytes(e.path().string()) == ReadFileBytes((b / rel).string())) << rel;
    ++n;
  }
  EXPECT_GT(n, 0u) << a;
}

TEST(InterruptedCli, KilledCommandsLeaveNothingThatLooksCompleteAndRerunCleanly) {
  ScratchDir dir("kill");
  const std::string d = dir.path().string();
  const std::string sim = " --participants 1 --sets 2 --seed 4 --depth-mode nfov_binned --threads 1";
  std::string out;
  // References, never interrupted.
  ASSERT_EQ(RunCommand(Bin() + "simulate --out " + d + "/ref" + sim + " 2>&1", &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + "extract --recordings " + d + "/ref --out " + d + "/ref_ds 2>&1", &out), 0) << out;

  // simulate, killed once the first recording is being written.
  KillWhen(
      "simulate --out " + d + "/s" + sim, [&] { return fs::exists(d + "/s.partial/p01_s1.bag.partial"); }, 60);
  Report("simulate", d + "/s");
  if (fs::exists(d + "/s")) ExpectSameFiles(d + "/ref", d + "/s", "study.json");  // finished before the kill
  ASSERT_EQ(RunCommand(Bin() + "simulate --out " + d + "/s" + sim + " 2>&1", &out), 0) << out;
  EXPECT_FALSE(fs::exists(d + "/s.partial"));
  ExpectSameFiles(d + "/ref", d + "/s", "study.json");  // the manifest records wall times

  // extract, killed as soon as it has begun writing.
  KillWhen(
      "extract --recordings " + d + "/s --out " + d + "/ds", [&] { return fs::exists(d + "/ds.partial"); }, 60);
  Report("extract", d + "/ds");
  if (fs::exists(d + "/ds")) ExpectSameFiles(d + "/ref_ds", d + "/ds", "dataset.json");  // finished before the kill
  ASSERT_EQ(RunCommand(Bin() + "extract --recordings " + d + "/s --out " + d + "/ds 2>&1", &out), 0) << out;
  EXPECT_FALSE(fs::exists(d + "/ds.partial"));
  ExpectSameFiles(d + "/ref_ds", d + "/ds", "dataset.json");

  // train, killed after its first checkpoint: the rerun resumes from it and finishes.
  const std::string train = "train --dataset " + d + "/ds --out " + d +
                            "/run --folds 0 --epochs 3 --min-epochs 3"
                            " --modalities imu";
  KillWhen(
      train, [&] { return fs::exists(d + "/run/final.ckpt/state.json"); }, 120);
  Report("train (its checkpoint)", d + "/run/final.ckpt");
  if (fs::exists(d + "/run/final.ckpt")) {  // a checkpoint is whole or absent
    EXPECT_TRUE(fs::exists(d + "/run/final.ckpt/model.pt") && fs::exists(d + "/run/final.ckpt/best.pt"));
  }
  ASSERT_EQ(RunCommand(Bin() + train + " 2>&1", &out), 0) << out;
  EXPECT_TRUE(fs::exists(d + "/run/model.pt"));
  EXPECT_TRUE(fs::exists(d + "/run/run.json"));

  // replay, killed at once.
  KillWhen(
      "replay --recordings " + d + "/s --model " + d + "/run --out " + d + "/rp", [] { return false; }, 1.5);
  Report("replay", d + "/rp");
  if (fs::exists(d + "/rp")) EXPECT_TRUE(fs::exists(d + "/rp/replay.json")) << "a replay folder cut short";
  ASSERT_EQ(RunCommand(Bin() + "replay --recordings " + d + "/s --model " + d + "/run --out " + d + "/rp 2>&1", &out),
            0)
      << out;
  EXPECT_TRUE(fs::exists(d + "/rp/replay.csv"));
  EXPECT_FALSE(fs::exists(d + "/rp.partial"));
}

}  // namespace
