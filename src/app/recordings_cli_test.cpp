// The recording commands as a user runs them, on a ROS 1 study and the same study recorded
// as ROS 2 (rosbag2 MCAP): simulate --format, bag-info, convert, extract, onsets, analyze,
// and the errors of a truncated MCAP file and of bad flags.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <unistd.h>
#include <fstream>
#include <string>

#include "reachcast/io/annotations.h"
#include "reachcast/io/recording.h"
#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using reachcast::testing_util::ReadFileBytes;
using reachcast::testing_util::RunCommand;
using reachcast::testing_util::ScratchDir;

std::string Reachcast(const std::string& args) { return std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast " + args; }

int Cli(const std::string& args, std::string* out) { return RunCommand(Reachcast(args) + " 2>&1", out); }

// bag-info's topic lines (after the first line, which names the file and its size), spaces
// squeezed, ROS 2 type names ("sensor_msgs/msg/Image") written as ROS 1's when ros2.
// The table of topics bag-info prints: between its first line (the file) and its last (what it
// read, naming the file again).
std::string TopicTable(const std::string& info, bool ros2) {
  std::string t = info.substr(info.find('\n'));
  const size_t read_from = t.find("read from the recording's ");
  EXPECT_NE(read_from, std::string::npos) << info;  // bag-info says it read the summary only
  t = t.substr(0, read_from);
  if (ros2) {
    for (size_t at = t.find("/msg/"); at != std::string::npos; at = t.find("/msg/", at)) t.replace(at, 5, "/");
  }
  std::string r;
  for (char c : t) {
    if (c == ' ' && !r.empty() && r.back() == ' ') continue;
    r += c;
  }
  return r;
}

TEST(RecordingsCli, Ros2StudyWorksLikeARos1Study) {
  ScratchDir dir("cli");
  const std::string d = dir.path().string();
  const std::string sim = " --participants 1 --sets 1 --seed 3 --depth-mode nfov_binned";
  std::string out;
  ASSERT_EQ(Cli("simulate --out " + d + "/ros1" + sim, &out), 0) << out;
  ASSERT_EQ(Cli("simulate --out " + d + "/mcap --format mcap --compression zstd" + sim, &out), 0) << out;
  ASSERT_TRUE(fs::exists(d + "/mcap/p01_s1/metadata.yaml"));
  ASSERT_TRUE(fs::exists(d + "/mcap/p01_s1/p01_s1_0.mcap"));
  EXPECT_NE(ReadFileBytes(d + "/mcap/annotations.csv").find("\np01_s1,1,1,"), std::string::npos);
  // The same annotations but for the recordings' names.
  std::string ann = ReadFileBytes(d + "/ros1/annotations.csv");
  for (size_t at = ann.find("p01_s1.bag"); at != std::string::npos; at = ann.find("p01_s1.bag"))
    ann.replace(at, 10, "p01_s1");
  EXPECT_EQ(ann, ReadFileBytes(d + "/mcap/annotations.csv"));

  ASSERT_EQ(Cli("bag-info " + d + "/mcap/p01_s1", &out), 0) << out;
  EXPECT_NE(out.find("sensor_msgs/msg/Image"), std::string::npos) << out;
  EXPECT_NE(out.find("15.00 Hz"), std::string::npos) << out;
  std::string ros1_info;
  ASSERT_EQ(Cli("bag-info " + d + "/ros1/p01_s1.bag", &ros1_info), 0) << ros1_info;
  // The same topics, counts and rates as the bag, under ROS 2's type names.
  EXPECT_EQ(TopicTable(out, true), TopicTable(ros1_info, false));

  // convert: a study folder to MCAP (LZ4), and back.
  ASSERT_EQ(Cli("convert " + d + "/ros1 " + d + "/conv", &out), 0) << out;
  EXPECT_TRUE(fs::is_directory(d + "/conv/p01_s1"));
  EXPECT_EQ(ann, ReadFileBytes(d + "/conv/annotations.csv"));
  ASSERT_EQ(Cli("convert " + d + "/conv " + d + "/back --to ros1", &out), 0) << out;
  EXPECT_EQ(ReadFileBytes(d + "/ros1/annotations.csv"), ReadFileBytes(d + "/back/annotations.csv"));
  std::string back_info;
  ASSERT_EQ(Cli("bag-info " + d + "/back/p01_s1.bag", &back_info), 0) << back_info;
  EXPECT_EQ(TopicTable(back_info, false), TopicTable(ros1_info, false));

  // extract, onsets and analyze give the same results on both formats.
  for (const std::string f : {"ros1", "mcap"}) {
    ASSERT_EQ(Cli("extract --recordings " + d + "/" + f + " --out " + d + "/ds_" + f, &out), 0) << out;
    ASSERT_EQ(Cli("analyze --no-sad --recordings " + d + "/" + f + " --out " + d + "/an_" + f, &out), 0) << out;
  }
  for (const auto& e : fs::directory_iterator(d + "/ds_ros1")) {
    if (e.path().filename() == "dataset.json") continue;
    EXPECT_TRUE(ReadFileBytes(e.path().string()) == ReadFileBytes(d + "/ds_mcap/" + e.path().filename().string()))
        << e.path();
  }
  std::string on1, on2;
  ASSERT_EQ(Cli("onsets --recordings " + d + "/ros1", &on1), 0) << on1;
  ASSERT_EQ(Cli("onsets --recordings " + d + "/mcap", &on2), 0) << on2;
  EXPECT_NE(on2.find("median"), std::string::npos) << on2;
  for (const auto& e : fs::directory_iterator(d + "/an_ros1")) {
    if (e.path().extension() != ".csv") continue;
    EXPECT_EQ(ReadFileBytes(e.path().string()), ReadFileBytes(d + "/an_mcap/" + e.path().filename().string()))
        << e.path();
  }

  // A truncated MCAP file: exit status 2, one message naming the file and the footer.
  const std::string cut = d + "/cut.mcap";
  {
    const std::string bytes = ReadFileBytes(d + "/mcap/p01_s1/p01_s1_0.mcap");
    std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 3);
  }
  EXPECT_EQ(Cli("bag-info " + cut, &out), 2) << out;
  EXPECT_NE(out.find(cut), std::string::npos) << out;
  EXPECT_NE(out.find("footer"), std::string::npos) << out;
  EXPECT_NE(out.find("truncated"), std::string::npos) << out;
  // Bad flags.
  EXPECT_EQ(Cli("simulate --out " + d + "/z --compression zstd" + sim, &out), 2) << out;
  EXPECT_NE(out.find("zstd"), std::string::npos) << out;
  EXPECT_EQ(Cli("simulate --out " + d + "/z --format ros3" + sim, &out), 2) << out;
  EXPECT_NE(out.find("--format"), std::string::npos) << out;
  EXPECT_EQ(Cli("convert " + d + "/ros1/p01_s1.bag " + d + "/x.bag --to ros1", &out), 2) << out;
  EXPECT_FALSE(fs::exists(d + "/z"));
}

}  // namespace

// reachcast lists the network commands and hands them to reachcast-nn with their arguments,
// exit status included; a missing reachcast-nn is one clear line, status 2.
TEST(RecordingsCli, NetworkCommandsRunInReachcastNn) {
  std::string out;
  ASSERT_EQ(Cli("--help", &out), 0) << out;
  for (const char* c : {"demo", "train", "replay", "node", "facemesh", "simulate", "bag-info"}) {
    EXPECT_NE(out.find(std::string("  ") + c), std::string::npos) << c << " missing from:\n" << out;
  }
  ASSERT_EQ(Cli("train --help", &out), 0) << out;
  EXPECT_NE(out.find("--dataset"), std::string::npos) << out;
  EXPECT_NE(out.find("--preset"), std::string::npos) << out;
  ASSERT_EQ(Cli("model info --preset compact", &out), 0) << out;
  EXPECT_NE(out.find("param"), std::string::npos) << out;
  // Typed flags: a bad value is status 2 and one line naming the flag and the value.
  // (--device cuda: Debian's LibTorch has no CUDA, so it is refused here, with the reason.)
  for (const char* bad : {"--preset bogus", "--modalities face,sound", "--protocol loso", "--validation people",
                          "--device tpu", "--device cuda"}) {
    EXPECT_EQ(Cli(std::string("train --dataset d --out r ") + bad, &out), 2) << bad << ": " << out;
    const std::string flag(bad, std::string(bad).find(' '));
    const std::string value(std::string(bad).substr(flag.size() + 1));
    EXPECT_NE(out.find(flag + " = '" + value + "'"), std::string::npos) << out;
  }
  // A bad flag of a network command: CLI11's own status from reachcast-nn, passed through.
  EXPECT_NE(Cli("train --dataset d --out r --no-such-flag", &out), 0);
  EXPECT_NE(out.find("--no-such-flag"), std::string::npos) << out;

  // No arguments: every command, one line each, status 1 (as git).
  EXPECT_EQ(Cli("", &out), 1) << out;
  for (const char* c : {"simulate", "bag-info", "import", "demo", "train", "compare", "baseline", "replay", "node"}) {
    EXPECT_NE(out.find(std::string("   ") + c + " "), std::string::npos) << c << " missing from:\n" << out;
  }
  EXPECT_EQ(out.find("Parameters as ROS"), std::string::npos) << out;  // the first sentence only

  // reachcast alone in a folder: its own commands run, the network ones say what is missing.
  ScratchDir dir("cli-alone");
  const fs::path alone = dir.path() / "reachcast";
  fs::copy_file(std::string(REACHCAST_BINARY_DIR) + "/bin/reachcast", alone);
  ASSERT_EQ(RunCommand(alone.string() + " --version 2>&1", &out), 0) << out;
  EXPECT_EQ(RunCommand(alone.string() + " train --help 2>&1", &out), 2) << out;
  EXPECT_NE(out.find("reachcast-nn"), std::string::npos) << out;
  EXPECT_NE(out.find("No such file"), std::string::npos) << out;
}

namespace {

// A lab's own session, as `reachcast protocol` leaves it: the annotation file has each cue and
// empty onsets and ends, and the wrist IMU is 6-axis (no magnetometer, no barometer). Extract
// refuses it naming annotate; annotate fills the onsets and ends (marked detected) and keeps
// what a person entered; extract and train then work, and the dataset and the model record
// the IMU channels they hold.
TEST(RecordingsCli, AProtocolSessionOfASixAxisImuGoesThroughAnnotateExtractAndTrain) {
  ScratchDir dir("session");
  const std::string d = dir.path().string();
  std::string out;
  ASSERT_EQ(Cli("simulate --out " + d + "/sim --participants 2 --sets 1 --seed 5 --depth-mode nfov_binned", &out), 0)
      << out;
  fs::create_directories(d + "/session");
  // The recordings without depth and without the field and pressure topics, as a 6-axis IMU
  // records them.
  for (const char* bag : {"p01_s1.bag", "p02_s1.bag"}) {
    const reachcast::Recording r = reachcast::ReadRecording(d + "/sim/" + bag);
    reachcast::RecordingWriter w(d + "/session/" + bag, {});
    for (const auto& x : r.face) w.Write(x);
    for (const auto& x : r.imu) w.Write(x);
    for (const auto& x : r.cues) w.Write(x);
    w.Close();
  }
  // The annotation file as the protocol writes it: cues, onset and end empty; one onset a
  // person entered (the simulator's own) is kept.
  std::vector<reachcast::Annotation> rows = reachcast::ReadAnnotations(d + "/sim/annotations.csv");
  const reachcast::TimeNs person_onset = rows[3].onset;
  for (size_t i = 0; i < rows.size(); ++i) {
    rows[i].has_onset = i == 3;
    rows[i].has_end = false;
  }
  reachcast::WriteAnnotations(d + "/session/annotations.csv", rows);
  EXPECT_EQ(ReadFileBytes(d + "/session/annotations.csv").find("detected"), std::string::npos);
  ASSERT_EQ(Cli("extract --recordings " + d + "/session --out " + d + "/ds0 --no-depth", &out), 2) << out;
  EXPECT_NE(out.find("reachcast annotate"), std::string::npos) << out;
  EXPECT_NE(out.find("onset_s"), std::string::npos) << out;

  ASSERT_EQ(Cli("annotate --recordings " + d + "/session", &out), 0) << out;
  std::printf("%s", out.c_str());
  const std::vector<reachcast::Annotation> filled = reachcast::ReadAnnotations(d + "/session/annotations.csv");
  ASSERT_EQ(filled.size(), rows.size());
  EXPECT_EQ(filled[3].onset, person_onset);
  EXPECT_EQ(filled[3].detected, "end");
  int both = 0;
  for (const auto& a : filled) both += a.detected == "onset+end";
  EXPECT_GE(both, static_cast<int>(rows.size()) - 6);  // a few may stay empty (nothing detected)

  // Against the simulator's annotations (the medians over the motions filled whole).
  const std::vector<reachcast::Annotation> truth = reachcast::ReadAnnotations(d + "/sim/annotations.csv");
  std::vector<double> onset_err, end_err;
  for (size_t i = 0; i < filled.size(); ++i) {
    if (filled[i].detected == "onset+end") {
      onset_err.push_back(std::abs(reachcast::ToSeconds(filled[i].onset - truth[i].onset)));
      end_err.push_back(std::abs(reachcast::ToSeconds(filled[i].end - truth[i].end)));
    }
  }
  std::sort(onset_err.begin(), onset_err.end());
  std::sort(end_err.begin(), end_err.end());
  ASSERT_FALSE(onset_err.empty());
  std::printf("annotate against the simulator: onset median |error| %.0f ms, end %.0f ms (%zu motions)\n",
              1000 * onset_err[onset_err.size() / 2], 1000 * end_err[end_err.size() / 2], onset_err.size());
  EXPECT_LT(onset_err[onset_err.size() / 2], 0.1);
  EXPECT_LT(end_err[end_err.size() / 2], 0.25);

  ASSERT_EQ(Cli("extract --recordings " + d + "/session --out " + d + "/ds --no-depth", &out), 0) << out;
  EXPECT_NE(ReadFileBytes(d + "/ds/dataset.json").find("\"imu_groups\": \"accel,gyro\""), std::string::npos);
  ASSERT_EQ(Cli("train --dataset " + d + "/ds --out " + d +
                    "/run --modalities imu --folds 0 --epochs 2 --min-epochs 0 "
                    "--model network --threads 1",
                &out),
            0)
      << out;
  ASSERT_TRUE(fs::exists(d + "/run/reachnet.ts.pt")) << out;
  // The 6-axis model on 9-axis recordings: the field and pressure are left out, as in training.
  ASSERT_EQ(Cli("replay --recordings " + d + "/sim --model " + d + "/run --out " + d + "/replay_sim --fast", &out), 0)
      << out;
  // A model of a 9-axis IMU refuses the 6-axis recordings, naming the channels they lack.
  ASSERT_EQ(Cli("extract --recordings " + d + "/sim --out " + d + "/ds9 --no-depth", &out), 0) << out;
  EXPECT_NE(ReadFileBytes(d + "/ds9/dataset.json").find("\"imu_groups\": \"accel,gyro,mag,pressure\""),
            std::string::npos);
  ASSERT_EQ(Cli("train --dataset " + d + "/ds9 --out " + d +
                    "/run9 --modalities imu --folds 0 --epochs 1 --min-epochs 0 "
                    "--model network --threads 1",
                &out),
            0)
      << out;
  EXPECT_EQ(Cli("replay --recordings " + d + "/session --model " + d + "/run9 --out " + d + "/replay9 --fast", &out), 2)
      << out;
  EXPECT_NE(out.find("mag (/imu/mag), pressure (/imu/pressure)"), std::string::npos) << out;
}

// `reachcast completion bash` is generated from the command table: sourced in bash, it
// completes commands, a command's flags (a network command's too, which only reachcast-nn
// knows), subcommands, --log-level's values, and file names for a flag's value.
TEST(RecordingsCli, BashCompletionFromTheCommandTable) {
  ScratchDir dir("completion");
  std::string script;
  ASSERT_EQ(RunCommand(Reachcast("completion bash"), &script), 0) << script;
  const std::string path = dir.path().string() + "/reachcast.bash";
  std::ofstream(path) << script;
  const std::string probe = dir.path().string() + "/probe.sh";
  std::ofstream(probe)
      << "source " << path << "\n"
      << "c() { COMP_WORDS=(\"$@\"); COMP_CWORD=$(( ${#COMP_WORDS[@]} - 1 )); COMPREPLY=(); _reachcast;"
         " echo \"${COMPREPLY[*]}\"; }\n"
      << "c reachcast extr\nc reachcast train --epo\nc reachcast --log-level debug repl\n"
      << "c reachcast --log-level de\nc reachcast model exp\nc reachcast simulate --partic\n"
      << "c reachcast train --dataset " << dir.path().string() << "/reachcast.ba\n";
  std::string out;
  ASSERT_EQ(RunCommand("bash " + probe + " 2>&1", &out), 0) << out;
  EXPECT_EQ(out, "extract\n--epochs\nreplay\ndebug\nexport\n--participants\n" + path + "\n");
}

// Usage errors as argparse reports them: one line naming the flag, exit status 2 (CLI11's own
// codes, 104-109, are not what the README promises); --help and --version exit 0. The log's
// level from --log-level (before or after the command) or SPDLOG_LEVEL.
TEST(RecordingsCli, UsageErrorsExitTwoNamingTheFlag) {
  std::string out;
  EXPECT_EQ(Cli("simulate --participants abc --out /nonexistent/x", &out), 2);
  EXPECT_NE(out.find("--participants"), std::string::npos) << out;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
  EXPECT_EQ(Cli("extract", &out), 2);
  EXPECT_NE(out.find("--recordings is required"), std::string::npos) << out;
  EXPECT_EQ(Cli("train --dataset d --out r --no-such-flag", &out), 2);  // a network command, in reachcast-nn
  EXPECT_NE(out.find("--no-such-flag"), std::string::npos) << out;
  EXPECT_NE(out.find("reachcast train --help"), std::string::npos) << out;
  EXPECT_EQ(Cli("simulate --help", &out), 0);
  EXPECT_EQ(Cli("--version", &out), 0);
  EXPECT_EQ(Cli("--log-level loud bag-info x", &out), 2);
  EXPECT_NE(out.find("--log-level"), std::string::npos) << out;
  // record logs its start at info: shown by default, not at warn (flag or environment).
  ScratchDir dir("loglevel");
  const std::string env = "ROS_LOCALHOST_ONLY=1 ROS_DOMAIN_ID=" + std::to_string(201 + getpid() % 30) + " ";
  const std::string rec = "record --duration 0.5 --out " + dir.path().string() + "/r";
  ASSERT_EQ(RunCommand(env + Reachcast(rec) + " 2>&1", &out), 0) << out;
  EXPECT_NE(out.find("[info] record into"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(env + Reachcast(rec + " --log-level warn") + " 2>&1", &out), 0) << out;
  EXPECT_EQ(out.find("[info]"), std::string::npos) << out;
  EXPECT_NE(out.find("[warning] nothing arrived"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(env + "SPDLOG_LEVEL=warn " + Reachcast("--log-level warn " + rec) + " 2>&1", &out), 0) << out;
  EXPECT_EQ(out.find("[info]"), std::string::npos) << out;
  ASSERT_EQ(RunCommand(env + "SPDLOG_LEVEL=error " + Reachcast(rec) + " 2>&1", &out), 0) << out;
  EXPECT_EQ(out.find("[warning]"), std::string::npos) << out;

  // --print-config writes a command line as a TOML file (defaults included) without running
  // it; --config runs from it, the command line's flags over the file's.
  const std::string d = dir.path().string();
  ASSERT_EQ(RunCommand(Reachcast("simulate --participants 1 --sets 1 --seed 3 --out " + d + "/sim --print-config") +
                           " > " + d + "/sim.toml 2>&1",
                       &out),
            0);
  EXPECT_FALSE(fs::exists(d + "/sim"));
  const std::string toml = ReadFileBytes(d + "/sim.toml");
  EXPECT_EQ(toml.rfind("[simulate]\n", 0), 0u) << toml;
  EXPECT_NE(toml.find("participants=1"), std::string::npos) << toml;
  EXPECT_NE(toml.find("depth-mode="), std::string::npos) << toml;  // a default, written too
  ASSERT_EQ(Cli("simulate --config " + d + "/sim.toml --seed 4 --print-config", &out), 0) << out;
  EXPECT_NE(out.find("seed=4"), std::string::npos) << out;
  EXPECT_NE(out.find("participants=1"), std::string::npos) << out;
  EXPECT_EQ(Cli("simulate --config " + d + "/none.toml", &out), 2);
  EXPECT_NE(out.find("none.toml"), std::string::npos) << out;
  std::ofstream(d + "/bad.toml") << "[simulate]\nparticipants=\"many\"\nout=\"x\"\n";
  EXPECT_EQ(Cli("simulate --config " + d + "/bad.toml", &out), 2);
  EXPECT_NE(out.find("participants"), std::string::npos) << out;
  EXPECT_NE(out.find("in the config file " + d + "/bad.toml"), std::string::npos) << out;  // the file named
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << out;
}

}  // namespace
