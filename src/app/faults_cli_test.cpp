// Every writing command on a full disk and on a read-only folder, as a user meets them: exit
// status 2 (never a signal), one last line "reachcast: error: ..." naming the output, and
// nothing left behind on the filesystem it could not write; and the same in a folder the user
// may not write (run as nobody). Needs root (mount -t tmpfs, setpriv): on a
// machine where that is refused the test is skipped and says so.
#include <gtest/gtest.h>
#include <sys/mount.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using reachcast::testing_util::RunCommand;
using reachcast::testing_util::ScratchDir;

std::string Bin() { return std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast "; }

// Files and folders under dir other than the filler.
std::vector<std::string> LeftBehind(const fs::path& dir) {
  std::vector<std::string> v;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.path().filename() != "filler") v.push_back(e.path().string());
  }
  return v;
}

std::string LastLine(const std::string& s) {
  std::string t = s;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  const size_t nl = t.rfind('\n');
  return nl == std::string::npos ? t : t.substr(nl + 1);
}

class Mounts {
 public:
  ~Mounts() {
    for (auto it = points_.rbegin(); it != points_.rend(); ++it) {
      ::umount2(it->c_str(), MNT_DETACH);
      std::error_code ec;
      fs::remove(*it, ec);
      fs::remove(fs::path(*it).parent_path(), ec);
    }
  }
  bool Tmpfs(const std::string& at, const std::string& options) {
    fs::create_directories(at);
    if (::mount("tmpfs", at.c_str(), "tmpfs", 0, options.c_str()) != 0) return false;
    points_.push_back(at);
    return true;
  }
  bool ReadOnly(const std::string& at) {
    return ::mount("tmpfs", at.c_str(), "tmpfs", MS_REMOUNT | MS_RDONLY, "size=1m") == 0;
  }

 private:
  std::vector<std::string> points_;
};

TEST(FaultsCli, FullDiskAndReadOnlyFolderExitTwoAndLeaveNothing) {
  ScratchDir dir("faults");
  const std::string d = dir.path().string();
  // The small filesystems live outside the scratch folder, so that a test killed with its
  // mounts in place cannot block the next run's clean-up.
  const std::string m = "/tmp/reachcast_faults_" + std::to_string(::getpid());
  Mounts mounts;
  if (!mounts.Tmpfs(m + "/full", "size=256k") || !mounts.Tmpfs(m + "/ro", "size=1m") || !mounts.ReadOnly(m + "/ro")) {
    GTEST_SKIP() << "cannot mount a tmpfs here (needs root): the full-disk and read-only checks did not run";
  }
  {  // Fill the small filesystem to the last byte.
    std::ofstream filler(m + "/full/filler", std::ios::binary);
    const std::string block(4096, 'x');
    while (filler.write(block.data(), static_cast<std::streamsize>(block.size()))) {
    }
  }
  // Inputs on the ordinary disk: a small study, its dataset, a run, plain files to import and
  // a bag with a colour stream.
  std::string out;
  const std::string sim = " --participants 1 --sets 1 --seed 2 --depth-mode nfov_binned";
  ASSERT_EQ(RunCommand(Bin() + "simulate --out " + d + "/rec" + sim + " 2>&1", &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + "extract --recordings " + d + "/rec --out " + d + "/ds 2>&1", &out), 0) << out;
  ASSERT_EQ(RunCommand(Bin() + "train --dataset " + d + "/ds --out " + d +
                           "/run --folds 0 --epochs 1 --modalities imu"
                           " 2>&1",
                       &out),
            0)
      << out;
  fs::create_directories(d + "/lab/imu");
  std::ofstream(d + "/lab/labels.csv") << "motion_id,participant,class,onset\nm0,1,a,10\nm1,2,b,20\n";
  for (const char* id : {"m0", "m1"}) {
    std::ofstream imu(d + "/lab/imu/" + id + ".csv");
    imu << "timestamp,ax\n";
    for (int k = 0; k < 80; ++k) imu << (id[1] == '0' ? 10.0 : 20.0) + k * 0.01 << "," << k << "\n";
  }
  const std::string py = d + "/colour.py";
  std::ofstream(py) << "import rosbag, rospy, sys\nfrom sensor_msgs.msg import Image\n"
                       "b = rosbag.Bag(sys.argv[1], 'w')\n"
                       "for k in range(2):\n"
                       "    m = Image(height=8, width=8, encoding='bgra8', step=32, data=bytes(256))\n"
                       "    m.header.stamp = rospy.Time(1700000000, k * 66666667)\n"
                       "    b.write('/rgb/image_raw', m, m.header.stamp)\n"
                       "b.close()\n";
  ASSERT_EQ(RunCommand("/usr/bin/python3 " + py + " " + d + "/colour.bag 2>&1", &out), 0) << out;

  const std::vector<std::pair<std::string, std::string>> commands = {
      {"simulate", "simulate --out OUT/study" + sim},
      {"extract", "extract --recordings " + d + "/rec --out OUT/ds"},
      {"import", "import --from " + d + "/lab --out OUT/imported"},
      {"train", "train --dataset " + d + "/ds --out OUT/run --folds 0 --epochs 1 --modalities imu"},
      {"evaluate", "evaluate --run " + d + "/run --out OUT/eval"},
      {"report", "report --run " + d + "/run --out OUT/report.html"},
      {"model export", "model export --run " + d + "/run --out OUT/model.ts.pt"},
      {"replay", "replay --recordings " + d + "/rec --model " + d + "/run --out OUT/replay"},
      {"facemesh --bag", "facemesh --bag " + d + "/colour.bag --out OUT/faces.bag"},
      {"convert", "convert " + d + "/rec OUT/converted"},
      {"analyze", "analyze --no-sad --recordings " + d + "/rec --out OUT/analysis"},
  };
  // "denied": a folder the user may not write (root's, mode 0755), the commands run as
  // nobody (EACCES; root itself is never refused by permissions).
  const std::string denied = m + "/denied";
  fs::create_directories(denied);
  fs::permissions(denied, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                              fs::perms::others_read | fs::perms::others_exec);
  struct Cleanup {
    std::string dir;
    ~Cleanup() {
      std::error_code ec;
      fs::remove_all(dir, ec);
    }
  } cleanup{denied};
  const std::string as_nobody = "setpriv --reuid=65534 --regid=65534 --clear-groups ";
  for (const std::string where : {"full", "ro", "denied"}) {
    const std::string target = m + "/" + where;
    for (const auto& [name, args] : commands) {
      std::string cmd = args;
      for (size_t at = cmd.find("OUT"); at != std::string::npos; at = cmd.find("OUT")) cmd.replace(at, 3, target);
      const int rc = RunCommand((where == "denied" ? as_nobody : "") + Bin() + cmd + " 2>&1", &out);
      EXPECT_EQ(rc, 2) << name << " on " << where << ":\n" << out;
      const std::string last = LastLine(out);
      std::printf("%-15s on %-4s -> exit %d: %s\n", name.c_str(), where.c_str(), rc, last.c_str());
      EXPECT_EQ(last.rfind("reachcast: error: ", 0), 0u) << name << " on " << where << ":\n" << out;
      EXPECT_NE(last.find(target), std::string::npos) << name << " on " << where << ": the error names the output\n"
                                                      << out;
      EXPECT_EQ(out.find("terminate called"), std::string::npos) << name << ":\n" << out;
      const std::vector<std::string> left = LeftBehind(target);
      EXPECT_TRUE(left.empty()) << name << " on " << where << " left " << left.size() << " entries, e.g. "
                                << (left.empty() ? "" : left[0]);
      for (const std::string& p : left) fs::remove_all(p);
    }
  }

  // An input gone between the study's listing and its reading (a bag the annotations name,
  // deleted or moved away): exit 2, the error names the bag, no output is left.
  fs::copy(d + "/rec", d + "/gone", fs::copy_options::recursive);
  for (const auto& e : fs::directory_iterator(d + "/gone")) {
    if (e.path().extension() == ".bag") fs::remove(e.path());
  }
  fs::create_directories(d + "/gone_out");
  for (const std::string args : {"extract --recordings " + d + "/gone --out " + d + "/gone_out/ds",
                                 "replay --recordings " + d + "/gone --model " + d + "/run --out " + d + "/gone_out/rp",
                                 "convert " + d + "/gone " + d + "/gone_out/conv"}) {
    const int rc = RunCommand(Bin() + args + " 2>&1", &out);
    EXPECT_EQ(rc, 2) << args << ":\n" << out;
    EXPECT_NE(LastLine(out).find(d + "/gone/p01_s1.bag"), std::string::npos) << args << ":\n" << out;
    EXPECT_TRUE(LeftBehind(d + "/gone_out").empty()) << args;
  }
}

}  // namespace
