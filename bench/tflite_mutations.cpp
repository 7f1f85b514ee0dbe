// Hostile model files against `reachcast facemesh`: N mutated copies of each of MediaPipe's
// two face models (a fixed seed: 1-16 bytes overwritten at random places, as a fuzzer's
// byte mutations do), each run by the command on a real-size camera frame (a golden face
// image placed in a 1280 x 720 frame) in its own process, timed and measured (its peak
// resident memory from wait4); a case still running after --timeout seconds is killed and
// counted. Prints one line per case that did not load cleanly or refuse cleanly, and the
// worst time and memory over all cases; exits 1 when any case crashed, timed out or passed
// --max-seconds or --max-mb.
//
//   tflite_mutations --reachcast build/bin/reachcast --models DIR --image FACE.jpg
//                    [--cases 100] [--seed 1] [--timeout 60] [--max-seconds 10] [--max-mb 1024]
//                    [--keep DIR] [--only detector:N|landmarks:N]
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <thread>
#include <vector>

#include "reachcast/core/rng.h"

namespace fs = std::filesystem;

namespace {

struct Outcome {
  int status = 0;  // exit status, or 128 + signal
  bool timed_out = false;
  double seconds = 0;
  double peak_mb = 0;
};

// Runs argv in a child process with stdout and stderr to LOG; kills it after timeout_s.
Outcome RunCase(const std::vector<std::string>& argv, const std::string& log, double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    std::FILE* f = std::fopen(log.c_str(), "w");
    if (f) {
      dup2(fileno(f), 1);
      dup2(fileno(f), 2);
    }
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  Outcome o;
  int status = 0;
  rusage u{};
  for (;;) {
    const pid_t r = wait4(pid, &status, WNOHANG, &u);
    if (r == pid) break;
    if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > timeout_s && !o.timed_out) {
      o.timed_out = true;
      kill(pid, SIGKILL);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  o.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  o.peak_mb = u.ru_maxrss / 1024.0;
  o.status = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  return o;
}

std::string ReadFile(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

std::string LastLine(const std::string& log) {
  std::string s = ReadFile(log);
  while (!s.empty() && s.back() == '\n') s.pop_back();
  const size_t nl = s.rfind('\n');
  return nl == std::string::npos ? s : s.substr(nl + 1);
}

}  // namespace

int main(int argc, char** argv) {
  std::string reachcast, models, image, keep, only;
  int cases = 100;
  uint64_t seed = 1;
  double timeout = 60, max_seconds = 10, max_mb = 1024;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--reachcast")
      reachcast = v;
    else if (k == "--models")
      models = v;
    else if (k == "--image")
      image = v;
    else if (k == "--cases")
      cases = std::stoi(v);
    else if (k == "--seed")
      seed = std::stoull(v);
    else if (k == "--timeout")
      timeout = std::stod(v);
    else if (k == "--max-seconds")
      max_seconds = std::stod(v);
    else if (k == "--max-mb")
      max_mb = std::stod(v);
    else if (k == "--keep")
      keep = v;  // a folder: each failing case's model is copied there
    else if (k == "--only")
      only = v;  // one case, "detector:21" or "landmarks:7"
  }
  if (reachcast.empty() || models.empty() || image.empty() || cases < 1) {
    std::fprintf(stderr,
                 "usage: tflite_mutations --reachcast BIN --models DIR --image FACE [--cases N] [--seed S] "
                 "[--timeout S] [--max-seconds S] [--max-mb MB]\n");
    return 2;
  }
  const fs::path work = fs::temp_directory_path() / ("tflite_mutations_" + std::to_string(getpid()));
  fs::create_directories(work);
  // A real-size frame: the face, at its own size, in a grey 1280 x 720 image.
  const cv::Mat face = cv::imread(image, cv::IMREAD_COLOR);
  if (face.empty() || face.cols > 1280 || face.rows > 720) {
    std::fprintf(stderr, "%s: not an image of at most 1280 x 720\n", image.c_str());
    return 2;
  }
  cv::Mat frame(720, 1280, CV_8UC3, cv::Scalar(110, 110, 110));
  face.copyTo(frame(cv::Rect((1280 - face.cols) / 2, (720 - face.rows) / 2, face.cols, face.rows)));
  const std::string frame_path = (work / "frame.png").string();
  cv::imwrite(frame_path, frame);

  struct Model {
    const char* file;
    const char* flag;
  };
  const Model kModels[] = {{"face_detection_short_range.tflite", "--detector"},
                           {"face_landmark.tflite", "--landmarks"}};
  int failures = 0, refused = 0, ran = 0;
  double worst_s = 0, worst_mb = 0;
  std::string worst_s_case, worst_mb_case;
  for (const Model& m : kModels) {
    const std::string original = ReadFile((fs::path(models) / m.file).string());
    if (original.size() < 64) {
      std::fprintf(stderr, "%s/%s: missing\n", models.c_str(), m.file);
      return 2;
    }
    for (int c = 0; c < cases; ++c) {
      if (!only.empty() && only != std::string(m.flag + 2) + ":" + std::to_string(c)) continue;
      reachcast::Rng rng(reachcast::SeedStep(seed, static_cast<uint64_t>(c) * 2 + (&m == kModels ? 0 : 1)));
      std::string bytes = original;
      const int n = 1 + static_cast<int>(rng.Below(16));
      for (int k = 0; k < n; ++k) bytes[rng.Below(bytes.size())] = static_cast<char>(rng.Below(256));
      const std::string path = (work / ("case.tflite")).string(), log = (work / "case.log").string();
      std::ofstream(path, std::ios::binary) << bytes;
      const Outcome o = RunCase({reachcast, "facemesh", "--image", frame_path, m.flag, path}, log, timeout);
      const std::string name = std::string(m.file) + " #" + std::to_string(c);
      const bool bad = o.timed_out || (o.status != 0 && o.status != 2) || o.seconds > max_seconds || o.peak_mb > max_mb;
      if (o.status == 2) ++refused;
      if (o.status == 0) ++ran;
      if (bad) {
        ++failures;
        if (!keep.empty()) {
          fs::create_directories(keep);
          fs::copy_file(path, fs::path(keep) / (std::string(m.flag + 2) + "_" + std::to_string(c) + ".tflite"),
                        fs::copy_options::overwrite_existing);
        }
        std::printf("%s: %s, %.1f s, %.0f MB: %s\n", name.c_str(),
                    o.timed_out ? "TIMED OUT" : ("exit " + std::to_string(o.status)).c_str(), o.seconds, o.peak_mb,
                    LastLine(log).c_str());
      }
      if (o.seconds > worst_s) worst_s = o.seconds, worst_s_case = name;
      if (o.peak_mb > worst_mb) worst_mb = o.peak_mb, worst_mb_case = name;
    }
  }
  std::printf(
      "%d mutated models (%d of each, seed %llu) on a 1280 x 720 frame: %d ran, %d refused with an error (exit 2), "
      "%d beyond %.0f s or %.0f MB, crashed or killed\n"
      "slowest %.2f s (%s), largest %.0f MB resident (%s)\n",
      2 * cases, cases, static_cast<unsigned long long>(seed), ran, refused, failures, max_seconds, max_mb, worst_s,
      worst_s_case.c_str(), worst_mb, worst_mb_case.c_str());
  fs::remove_all(work);
  return failures ? 1 : 0;
}
