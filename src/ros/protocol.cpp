// The protocol window for a real session (protocol.h): the seeded schedule shown full screen and
// each cue published, so that recording it gives the simulator's layout.
#include "reachcast/ros/protocol.h"

#include <ros/ros.h>

#include "cdr.h"
#include "reachcast/ros/dds.h"
#include <std_msgs/String.h>

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <opencv2/highgui.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <thread>

#include "reachcast/io/msg_conversion.h"
#include "reachcast/io/recording.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/core/error.h"
#include "reachcast/io/files.h"
#include "reachcast/study/facts.h"

namespace reachcast::rosnode {

bool ProtocolSessionOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {f, std::to_string(v), why};
    return false;
  };
  if (participant < 1 || participant > 999) return fail("participant", participant, "must be 1..999");
  if (set < 1 || set > 99) return fail("set", set, "must be 1..99");
  if (repeats_per_region < 1) return fail("repeats_per_region", repeats_per_region, "at least 1");
  if (max_trials < 0) return fail("max_trials", max_trials, "must be >= 0");
  if (!(countdown_s >= 0 && countdown_s <= 30)) return fail("countdown_s", countdown_s, "must be 0..30 s");
  if (!(show_s > 0 && show_s <= 60)) return fail("show_s", show_s, "must be in (0, 60] s");
  if (width < 320 || height < 240) return fail("width/height", width, "at least 320 x 240");
  return true;
}

cv::Mat ProtocolScreen(int width, int height, Region target, bool target_shown, const std::string& caption) {
  cv::Mat m(height, width, CV_8UC3, cv::Scalar(25, 25, 25));
  const int side = std::min(width, height) * 3 / 4 / 3;
  const int x0 = (width - 3 * side) / 2, y0 = (height - 3 * side) / 2 + height / 20;
  const int t = RegionIndex(target);
  for (int k = 0; k < 9; ++k) {
    const cv::Rect cell(x0 + (k % 3) * side + 4, y0 + (k / 3) * side + 4, side - 8, side - 8);
    if (target_shown && k == t) cv::rectangle(m, cell, cv::Scalar(40, 200, 255), cv::FILLED);
    cv::rectangle(m, cell, cv::Scalar(200, 200, 200), 2);
  }
  int base = 0;
  const double scale = height / 600.0;
  const cv::Size sz = cv::getTextSize(caption, cv::FONT_HERSHEY_SIMPLEX, scale, 2, &base);
  cv::putText(m, caption, {(width - sz.width) / 2, y0 - side / 6}, cv::FONT_HERSHEY_SIMPLEX, scale,
              cv::Scalar(255, 255, 255), 2, cv::LINE_AA);
  return m;
}

std::string SessionRecordingName(int participant, int set, bool ros2) {
  char stem[32];
  std::snprintf(stem, sizeof(stem), "p%02d_s%d", participant, set);
  return RecordingFileName(stem, ros2 ? RecordingFormat::kMcap : RecordingFormat::kRos1);
}

namespace {

// Whether something listens on the Unix socket at `path` (abstract: Linux's abstract namespace).
bool Listens(const std::string& path, bool abstract) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  const size_t off = abstract ? 1 : 0;
  const size_t n = std::min(path.size(), sizeof(a.sun_path) - 1 - off);
  std::memcpy(a.sun_path + off, path.data(), n);
  const socklen_t len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + off + n + (abstract ? 0 : 1));
  const bool ok = ::connect(fd, reinterpret_cast<const sockaddr*>(&a), len) == 0;
  ::close(fd);
  return ok;
}

}  // namespace

std::string NoDisplayReason() {
  const char* wayland = std::getenv("WAYLAND_DISPLAY");
  if (wayland && *wayland) return "";
  const char* qpa = std::getenv("QT_QPA_PLATFORM");
  if (qpa && (std::string(qpa) == "offscreen" || std::string(qpa) == "minimal")) return "";
  const char* display = std::getenv("DISPLAY");
  if (!display || !*display) return "DISPLAY is not set";
  const std::string d(display);
  // ":N", ":N.S" and "unix:N" are the local server's socket /tmp/.X11-unix/XN; a remote
  // "host:N" is left to the X library.
  const size_t colon = d.rfind(':');
  const std::string host = colon == std::string::npos ? d : d.substr(0, colon);
  if (colon == std::string::npos || !(host.empty() || host == "unix")) return "";
  const size_t dot = d.find('.', colon);  // ":N.S": the screen
  const std::string number = d.substr(colon + 1, dot == std::string::npos ? std::string::npos : dot - colon - 1);
  const std::string socket = "/tmp/.X11-unix/X" + number;
  if (Listens(socket, false) || Listens(socket, true)) return "";
  return "no X server answers on DISPLAY " + d + " (" + socket + ")";
}

namespace {

// Ctrl-C in a session without a window (ROS 1 has its own handler, ros::ok()): the session
// stops as `q` stops it in the window, and the cues shown so far are written.
volatile std::sig_atomic_t g_interrupted = 0;
void OnInterrupt(int) { g_interrupted = 1; }

TimeNs Now(bool ros) {
  if (ros) return static_cast<TimeNs>(::ros::Time::now().toNSec());
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

ProtocolSessionResult RunProtocolSession(const ProtocolSessionOptions& o) {
  SettingProblem err;
  if (!o.IsValid(&err)) throw InvalidSetting("protocol", err);
  // No display: said before anything is advertised or shown.
  if (o.window) {
    const std::string why = NoDisplayReason();
    if (!why.empty())
      throw InputError("environment", "DISPLAY", std::getenv("DISPLAY") ? std::getenv("DISPLAY") : "",
                       "no display to show the cues on (" + why +
                           "): run it on the lab's screen or under Xvfb, or give --no-window to cue by sound "
                           "or a second screen");
  }
  Rng rng = study::SetRng(o.seed, o.participant, o.set);
  const std::vector<Region> order = study::TargetOrder(&rng, o.repeats_per_region);
  const int n =
      o.max_trials > 0 ? std::min<int>(o.max_trials, static_cast<int>(order.size())) : static_cast<int>(order.size());
  std::unique_ptr<::ros::NodeHandle> nh;
  ::ros::Publisher pub;
  if (o.ros) {
    nh = std::make_unique<::ros::NodeHandle>();
    pub = nh->advertise<std_msgs::String>(o.cue_topic, 50, true);
  }
  // ROS 2: the cues on the DDS wire, reliable and transient local (a recorder started late
  // still gets the session's cues, as ROS 1's latched topic gives the last).
  std::unique_ptr<ros2::Participant> dds;
  std::shared_ptr<ros2::Participant::Writer> cue_writer;
  if (o.ros2) {
    ros2::DomainOptions d = o.domain;
    if (d.node_name == "reachcast") d.node_name = "reachcast_protocol";
    dds = std::make_unique<ros2::Participant>(d);
    cue_writer = dds->Advertise(o.cue_topic, cdr::Type<std_msgs::String>::kRos2, ros2::Qos{true, true, false, 50});
  }
  const std::string win = "reachcast protocol";
  if (o.window) {
    cv::namedWindow(win, cv::WINDOW_NORMAL);
    cv::resizeWindow(win, o.width, o.height);
    if (o.fullscreen) cv::setWindowProperty(win, cv::WND_PROP_FULLSCREEN, cv::WINDOW_FULLSCREEN);
  }
  const std::string bag = SessionRecordingName(o.participant, o.set, o.ros2);
  g_interrupted = 0;
  struct sigaction interrupt {
  }, previous_int{}, previous_term{};
  if (!o.window && !o.ros) {
    interrupt.sa_handler = OnInterrupt;
    sigemptyset(&interrupt.sa_mask);
    sigaction(SIGINT, &interrupt, &previous_int);
    sigaction(SIGTERM, &interrupt, &previous_term);
  }
  std::ostringstream csv;
  csv << "bag,participant,set,trial,target,cue_s,onset_s,end_s\n";
  ProtocolSessionResult r;
  bool paused = false, shot = false;
  using Clock = std::chrono::steady_clock;
  // Shows `screen` for `seconds` (longer while paused); false when aborted.
  auto show = [&](const cv::Mat& screen, double seconds) {
    const auto until =
        Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
    auto deadline = until;
    if (!o.window) {  // on the clock alone; Ctrl-C (or the ROS master going) aborts
      while (Clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        if (g_interrupted || (o.ros && !::ros::ok())) return false;
      }
      return true;
    }
    while (Clock::now() < deadline || paused) {
      cv::Mat frame = screen;
      if (paused) {
        frame = screen.clone();
        cv::putText(frame, "paused (space to resume)", {20, 40}, cv::FONT_HERSHEY_SIMPLEX, 1.0, cv::Scalar(0, 0, 255),
                    2);
      }
      cv::imshow(win, frame);
      const auto before = Clock::now();
      const int key = cv::waitKey(20);
      if (key == 'q' || key == 27) return false;
      if (key == ' ') paused = !paused;
      if (paused) deadline += Clock::now() - before;  // the pause does not eat the trial's time
      if (o.ros && !::ros::ok()) return false;
    }
    return true;
  };
  for (int i = 0; i < n && !r.aborted; ++i) {
    const Region target = order[static_cast<size_t>(i)];
    const TimeNs countdown_start = Now(o.ros);
    for (int c = static_cast<int>(std::ceil(o.countdown_s)); c >= 1 && !r.aborted; --c) {
      const double step = std::min(1.0, o.countdown_s - (std::ceil(o.countdown_s) - c));
      r.aborted = !show(ProtocolScreen(o.width, o.height, target, false, std::to_string(c)), step);
    }
    if (r.aborted) break;
    CueEvent cue;
    cue.stamp = cue.cue_time = Now(o.ros);
    cue.participant = o.participant;
    cue.set = o.set;
    cue.trial = i + 1;
    cue.target = target;
    cue.countdown_start = countdown_start;
    if (o.ros || o.ros2) {
      std_msgs::String m;
      m.data = CueToJson(cue);
      if (o.ros) pub.publish(m);
      if (cue_writer) cue_writer->Write(cdr::Encode(m));
    }
    if (!o.window) {
      std::printf("trial %d: reach %s\n", cue.trial, std::string(RegionToString(target)).c_str());
      std::fflush(stdout);
    }
    csv << bag << ',' << o.participant << ',' << o.set << ',' << cue.trial << ',' << RegionToString(target) << ','
        << FormatSecondsExact(cue.cue_time) << ",,\n";
    const cv::Mat screen =
        ProtocolScreen(o.width, o.height, target, true, "reach: " + std::string(RegionToString(target)));
    if (!shot && !o.screenshot.empty()) {
      std::vector<uchar> png;
      if (!cv::imencode(".png", screen, png))
        throw InputError(o.screenshot, "encode", "png", "cannot encode the screenshot");
      WriteFileAtomic(o.screenshot, std::string(png.begin(), png.end()));
      shot = true;
    }
    ++r.shown;
    r.aborted = !show(screen, o.show_s);
  }
  if (o.window) cv::destroyWindow(win);
  if (!o.window && !o.ros) {
    sigaction(SIGINT, &previous_int, nullptr);
    sigaction(SIGTERM, &previous_term, nullptr);
  }
  if (!o.out.empty()) WriteFileAtomic(o.out, csv.str());
  return r;
}

}  // namespace reachcast::rosnode
