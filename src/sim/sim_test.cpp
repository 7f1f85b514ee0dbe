// Tests of the simulator: physics of the IMU, kinematics, depth and face geometry, variability,
// the configuration, and byte-identical studies from the same seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>

#include "reachcast/core/error.h"
#include "reachcast/io/recording.h"
#include "reachcast/sim/body.h"
#include "reachcast/sim/depth_renderer.h"
#include "reachcast/sim/duration_model.h"
#include "reachcast/sim/face_model.h"
#include "reachcast/sim/imu_model.h"
#include "reachcast/sim/simulator.h"
#include "test_util.h"

namespace reachcast::sim {
namespace {

using testing_util::ScratchDir;

double Mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }
double Sd(const std::vector<double>& v) {
  const double m = Mean(v);
  double q = 0;
  for (double x : v) q += (x - m) * (x - m);
  return std::sqrt(q / (v.size() - 1));
}

const FaceGeometry& Face() {
  static const FaceGeometry g = LoadMediaPipeFaceGeometry(DefaultMediaPipeDir());
  return g;
}

TEST(FaceGeometry, CanonicalMeshFromTheNpmPackage) {
  const FaceGeometry& g = Face();
  ASSERT_EQ(g.vertices_cm.size(), 468u);
  // Nose tip (1) is the most forward point; the eye corners 33 and 263 are mirror images.
  double zmax = -1e9;
  int arg = -1;
  for (int i = 0; i < 468; ++i) {
    if (g.vertices_cm[i].z() > zmax) {
      zmax = g.vertices_cm[i].z();
      arg = i;
    }
  }
  EXPECT_TRUE(arg == 1 || arg == 4) << arg;
  EXPECT_NEAR(g.vertices_cm[33].x(), -g.vertices_cm[263].x(), 1e-4);
  EXPECT_LT(g.vertices_cm[33].x(), 0.0);  // landmark 33: the subject's right eye, image left
  const double width = g.vertices_cm[454].x() - g.vertices_cm[234].x();
  EXPECT_GT(width, 13.0);  // cm, face width
  EXPECT_LT(width, 17.0);
}

TEST(FaceGeometry, MissingPackageNamesThePathAndTheFix) {
  try {
    LoadMediaPipeFaceGeometry("/nonexistent/mediapipe");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(e.file().find("/nonexistent/mediapipe"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("npm"), std::string::npos);
  }
  EXPECT_THROW(ParseFaceGeometryProto(std::string("\x0a\x05\x01\x02", 4), "x"), InputError);
}

TEST(DurationModel, MomentsMatchTable1) {
  DurationModel m(0.06);
  Rng rng(42);
  for (Region r : AllRegions()) {
    std::vector<double> d;
    for (int i = 0; i < 200000; ++i) d.push_back(m.Sample(r, std::exp(0.06 * rng.Normal()), rng));
    const study::RegionTiming& t = study::PaperTable1()[RegionIndex(r)];
    EXPECT_NEAR(Mean(d), t.mean, 0.01) << RegionToString(r);
    // Bounding to [0.9 min, 1.1 max] trims BR's exponential tail: its SD falls about 0.011 short.
    EXPECT_NEAR(Sd(d), t.sd, 0.015) << RegionToString(r);
  }
}

// Durations as annotated over the paper's full default study (6 participants x 7 sets).
std::map<Region, std::vector<double>> AnnotatedDurations(const SimConfig& c) {
  const StudyPlan plan = PlanStudy(c);
  std::map<Region, std::vector<double>> d;
  for (const SetSchedule& s : plan.sets) {
    for (const Trial& t : s.trials)
      d[t.target].push_back(Annotate(t, s, s.begin + 12345678, "x.bag").DurationSeconds());
  }
  return d;
}

TEST(Calibration, ReachingTimesMatchTable1OnTheDefaultStudy) {
  SimConfig c;  // 6 x 7, seed 1
  auto d = AnnotatedDurations(c);
  size_t total = 0;
  for (Region r : AllRegions()) {
    const auto& v = d[r];
    const study::RegionTiming& t = study::PaperTable1()[RegionIndex(r)];
    total += v.size();
    EXPECT_EQ(v.size(), 6u * 7u * 4u);
    EXPECT_NEAR(Mean(v), t.mean, 0.05) << RegionToString(r);
    EXPECT_NEAR(Sd(v), t.sd, 0.05) << RegionToString(r);
    const double mn = *std::min_element(v.begin(), v.end()), mx = *std::max_element(v.begin(), v.end());
    // Plausible: about as fast as the fastest observed (bounded at 0.9 min, less one camera frame).
    EXPECT_GE(mn, 0.9 * t.min - 0.067) << RegionToString(r);
    EXPECT_LE(mx, 1.15 * t.max) << RegionToString(r);
    EXPECT_GT(mx, t.mean + 1.5 * t.sd) << RegionToString(r);
  }
  EXPECT_EQ(total, 1512u);
  // BR's long tail (Table 1: max = mean + 4.2 SD): slow trials beyond mean + 3 SD.
  const auto& br = d[Region::BR];
  EXPECT_GT((*std::max_element(br.begin(), br.end()) - Mean(br)) / Sd(br), 3.0);
  const auto slow = std::count_if(br.begin(), br.end(), [&](double x) { return x > Mean(br) + 2.0 * Sd(br); });
  EXPECT_GE(slow, 4);
}

TEST(Protocol, SetsHave36ShuffledTrialsWithTheDocumentedTiming) {
  SimConfig c;
  c.participants = 2;
  c.sets = 2;
  const StudyPlan plan = PlanStudy(c);
  ASSERT_EQ(plan.sets.size(), 4u);
  EXPECT_NE(plan.sets[0].trials[0].target == plan.sets[1].trials[0].target &&
                plan.sets[0].trials[1].target == plan.sets[1].trials[1].target &&
                plan.sets[0].trials[2].target == plan.sets[1].trials[2].target,
            true);  // different orders
  for (const SetSchedule& s : plan.sets) {
    ASSERT_EQ(s.trials.size(), 36u);
    std::map<Region, int> n;
    for (size_t i = 0; i < s.trials.size(); ++i) {
      const Trial& t = s.trials[i];
      ++n[t.target];
      EXPECT_EQ(t.cue - t.countdown_start, 3 * kNsPerSecond);
      const double rt = ToSeconds(t.onset - t.cue);
      if (t.anticipated) {  // left on the countdown's beat, before the eyes went to the cell
        EXPECT_GE(rt, c.variability.anticipation_s_min - 1e-9);
        EXPECT_LE(rt, c.variability.anticipation_s_max + 1e-9);
      } else {
        EXPECT_GT(rt, 0.2);
        EXPECT_LT(rt, 0.9);
        const double lead = ToSeconds(t.onset - t.gaze_on);  // gaze leads the hand by 100-300 ms
        EXPECT_GE(lead, 0.079);
        EXPECT_LE(lead, 0.301);
        EXPECT_LT(t.head_on, t.onset);
      }
      EXPECT_LT(t.arrive, t.end);
      EXPECT_LT(t.end, t.back);
      if (i > 0) EXPECT_GT(t.countdown_start, s.trials[i - 1].back);
    }
    for (Region r : AllRegions()) EXPECT_EQ(n[r], 4);
  }
}

TEST(Kinematics, ElbowKeepsSegmentLengths) {
  const Eigen::Vector3d s(0.2, 0.0, 1.0);
  for (double sw : {0.0, 0.3, 0.8}) {
    Eigen::Vector3d w(-0.1, 0.4, 1.2);
    const Eigen::Vector3d e = SolveElbow(s, &w, 0.3, 0.25, sw);
    EXPECT_NEAR((e - s).norm(), 0.3, 1e-9);
    EXPECT_NEAR((w - e).norm(), 0.25, 1e-9);
  }
  Eigen::Vector3d far(2.0, 2.0, 2.0);  // out of reach: pulled in
  SolveElbow(s, &far, 0.3, 0.25, 0.2);
  EXPECT_LE((far - s).norm(), 0.55);
}

TEST(Kinematics, HandPathIsSmoothAndStartsByLifting) {
  for (Difficulty d : {Difficulty::kEasy, Difficulty::kPaper}) {
    SCOPED_TRACE(DifficultyToString(d));
    SimConfig c;
    c.participants = 1;
    c.sets = 1;
    c.SetDifficulty(d);
    const StudyPlan plan = PlanStudy(c);
    BodyModel body(plan.SeatedIn(0), plan.sets[0], plan.lab, c.seed);
    double lifting = 0;  // mean share of the first 150 ms that goes upwards
    for (const Trial& t : plan.sets[0].trials) {
      const BodyState b0 = body.At(t.onset);
      const BodyState b1 = body.At(t.onset + 150 * kNsPerMillisecond);
      const Eigen::Vector3d early = b1.wrist - b0.wrist;
      const Eigen::Vector3d chord = t.wrist_target - t.wrist_start;
      lifting += early.z() / early.norm() / 36.0;
      // The hand first lifts off the knee: the first 150 ms go mostly upwards (in the tidy
      // study every time; real people lift some reaches less, and correct some in flight).
      if (d == Difficulty::kEasy) {
        EXPECT_GT(early.z() / early.norm(), 0.5) << RegionToString(t.target);
        EXPECT_GT(early.z() / early.norm(), chord.z() / chord.norm() - 0.05) << RegionToString(t.target);
      }
      // Bell-shaped speed: peak in the middle third of the movement, near zero at its ends.
      const TimeNs dur = t.arrive - t.onset;
      double vmax = 0, tmax = 0;
      for (int k = 1; k < 100; ++k) {
        const TimeNs tk = t.onset + dur * k / 100;
        const double v = (body.At(tk + 1000000).wrist - body.At(tk - 1000000).wrist).norm() / 0.002;
        if (v > vmax) {
          vmax = v;
          tmax = k / 100.0;
        }
      }
      EXPECT_GT(vmax, 0.3);
      EXPECT_LT(vmax, 3.0);
      if (!t.slow_final_approach && t.hand_switch_s == 0) {  // one sub-movement
        // (earlier in some paper trials: peak speed at 35-60 % of the time, and a high lift)
        EXPECT_GT(tmax, d == Difficulty::kEasy ? 0.3 : 0.25);
        EXPECT_LT(tmax, 0.7);
      }
      EXPECT_NEAR((body.At(t.arrive).wrist - t.wrist_target).norm(), 0.0, 0.01);
    }
    EXPECT_GT(lifting, 0.6);
  }
}

// A study plan of one participant and set with the sensor models built.
struct OneSet {
  SimConfig config;
  StudyPlan plan;
  std::unique_ptr<BodyModel> body;
  explicit OneSet(Difficulty d = Difficulty::kPaper) {
    config.participants = 1;
    config.sets = 1;
    config.SetDifficulty(d);
    plan = PlanStudy(config);
    body = std::make_unique<BodyModel>(plan.SeatedIn(0), plan.sets[0], plan.lab, config.seed);
  }
  const Trial& trial(int i) const { return plan.sets[0].trials[static_cast<size_t>(i)]; }
};

TEST(ImuPhysics, AtRestSpecificForceIsGravityAndRateIsZero) {
  OneSet s;
  ImuModel imu(*s.body, s.plan.lab, ImuNoise{}, 7, s.plan.sets[0].begin);
  std::vector<double> norms, rates;
  for (int64_t n = 0; n < 200; ++n) {  // the first 2 s: before the first cue
    ImuReading r;
    MagReading m;
    PressureReading p;
    imu.Sample(n, &r, &m, &p);
    ASSERT_LT(r.stamp, s.trial(0).onset);
    norms.push_back(std::sqrt(r.accel[0] * r.accel[0] + r.accel[1] * r.accel[1] + r.accel[2] * r.accel[2]));
    rates.push_back(std::sqrt(r.gyro[0] * r.gyro[0] + r.gyro[1] * r.gyro[1] + r.gyro[2] * r.gyro[2]));
    const double field =
        std::sqrt(m.field_t[0] * m.field_t[0] + m.field_t[1] * m.field_t[1] + m.field_t[2] * m.field_t[2]);
    EXPECT_NEAR(field, 47e-6, 8e-6);  // Earth's field plus distortion and hard iron
    EXPECT_NEAR(p.pascal, 97100.0 - 1.18 * 9.7976 * 0.6, 40.0);
  }
  EXPECT_NEAR(Mean(norms), s.plan.lab.gravity, 0.06);  // biases of a few hundredths of m/s^2
  EXPECT_LT(Sd(norms), 0.02);
  EXPECT_LT(Mean(rates), 0.01);  // rad/s: bias and noise only
}

TEST(ImuPhysics, IntegratedRateMatchesTheWristsOrientationChange) {
  OneSet s;
  ImuModel imu(*s.body, s.plan.lab, ImuNoise{}, 7, s.plan.sets[0].begin);
  for (int i = 0; i < 6; ++i) {
    const Trial& t = s.trial(i);
    const TimeNs dt = 1'000'000;  // integrate the ideal rate at 1 kHz
    Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
    for (TimeNs k = t.onset; k < t.arrive; k += dt) {
      Eigen::Vector3d f, w, m;
      double p;
      imu.Ideal(k + dt / 2, &f, &w, &m, &p);
      const double a = w.norm() * ToSeconds(dt);
      if (a > 0) r = r * Eigen::AngleAxisd(a, w.normalized()).toRotationMatrix();
    }
    const Participant& pp = s.plan.SeatedIn(0);
    const Eigen::Matrix3d truth =
        ImuPose(s.body->At(t.onset), pp).rotation.transpose() * ImuPose(s.body->At(t.arrive), pp).rotation;
    const double err = Eigen::AngleAxisd(r.transpose() * truth).angle();
    const double total = Eigen::AngleAxisd(truth).angle();
    EXPECT_GT(total, 0.3) << "the wrist turns during a reach";
    EXPECT_LT(err, 1.0 * M_PI / 180.0) << RegionToString(t.target);
  }
}

TEST(ImuPhysics, PressureFallsAsTheHandRises) {
  OneSet s;
  ImuModel imu(*s.body, s.plan.lab, ImuNoise{}, 7, s.plan.sets[0].begin);
  for (int i = 0; i < 36; ++i) {
    const Trial& t = s.trial(i);
    if (RegionRow(t.target) != 0) continue;
    Eigen::Vector3d f, w, m;
    double p0, p1;
    imu.Ideal(t.onset, &f, &w, &m, &p0);
    imu.Ideal(t.end, &f, &w, &m, &p1);
    const double dz = s.body->At(t.end).wrist.z() - s.body->At(t.onset).wrist.z();
    EXPECT_NEAR(p1 - p0, -11.56 * dz, 0.5);
  }
}

TEST(DepthGeometry, HandPixelDepthMatchesItsPosition) {
  OneSet s(Difficulty::kEasy);  // the renderer's geometry (the same for both difficulties)
  const Participant& p = s.plan.SeatedIn(0);
  const PinholeCamera cam = PinholeCamera::Depth(DepthMode::kNfovUnbinned);
  DepthRenderer r(cam, s.plan.lab, DepthArtefacts{}, 3);
  r.SetStaticScene(StaticScene(p, s.plan.lab));
  int checked = 0;
  for (int i = 0; i < 36; ++i) {
    const Trial& t = s.trial(i);
    const TimeNs at = (t.arrive + t.end) / 2;  // holding at the cell
    const BodyState b = s.body->At(at);
    DepthFrame f;
    r.Render(BodyCapsules(p, b), at, &f);
    // The fingertips' end of the hand, the part nearest the camera (the reach points at it).
    const Eigen::Vector3d c = r.ToCamera(b.hand_tip);
    const int u = static_cast<int>(std::lround(cam.fx * c.x() / c.z() + cam.cx));
    const int v = static_cast<int>(std::lround(cam.fy * c.y() / c.z() + cam.cy));
    ASSERT_TRUE(u >= 0 && u < cam.width && v >= 0 && v < cam.height);
    const float clean = r.clean_z()[static_cast<size_t>(v) * cam.width + u];
    // The nearest surface along this pixel's ray (every capsule of the scene), independently
    // of the renderer's ray tables and bounding boxes.
    const Eigen::Vector3d ray = Eigen::Vector3d((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0).normalized();
    double t_hit = 1e9, t_arm = 1e9;
    for (const Capsule& a : RightArmCapsules(p, b)) {
      const double t = RayCapsule(ray, {r.ToCamera(a.a), r.ToCamera(a.b), a.r});
      if (t > 0) t_arm = std::min(t_arm, t);
    }
    std::vector<Capsule> scene = StaticScene(p, s.plan.lab);
    for (const Capsule& a : BodyCapsules(p, b)) scene.push_back(a);
    for (const Capsule& a : scene) {
      const double t = RayCapsule(ray, {r.ToCamera(a.a), r.ToCamera(a.b), a.r});
      if (t > 0) t_hit = std::min(t_hit, t);
    }
    ASSERT_LT(t_hit, 1e8);
    const double expected = t_hit * ray.z();
    EXPECT_NEAR(clean, expected, 1e-4);
    if (t_hit < t_arm - 1e-9) continue;  // a shelf rail happens to cross this pixel
    // The surface lies within a hand radius (3 cm, plus the hand's slant) of the tip's centre.
    EXPECT_LE(clean, c.z() + 0.002);
    EXPECT_GE(clean, c.z() - 0.045);
    // The published millimetres: the clean depth plus a few millimetres of noise.
    std::vector<int> nb;
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du)
        if (uint16_t d = f.at(u + du, v + dv)) nb.push_back(d);
    ASSERT_FALSE(nb.empty());
    std::nth_element(nb.begin(), nb.begin() + nb.size() / 2, nb.end());
    EXPECT_NEAR(nb[nb.size() / 2], clean * 1000.0, 15.0);
    ++checked;
  }
  EXPECT_GT(checked, 25);
}

TEST(DepthGeometry, OutOfRangeAndEdgesReadZero) {
  OneSet s;
  const PinholeCamera cam = PinholeCamera::Depth(DepthMode::kNfovBinned);
  DepthRenderer r(cam, s.plan.lab, DepthArtefacts{}, 3);
  // Only a sphere 0.3 m in front of the camera: closer than the 0.5 m minimum range.
  Lab lab = s.plan.lab;
  const Eigen::Vector3d near = lab.camera_position + 0.3 * (lab.camera_look_at - lab.camera_position).normalized();
  DepthFrame f;
  r.Render({{near, near, 0.05}}, 0, &f);
  EXPECT_EQ(f.at(cam.width / 2, cam.height / 2), 0);
  // The frame's invalid pixels are few but present (edges, random).
  size_t zeros = std::count(f.depth_mm.begin(), f.depth_mm.end(), 0);
  EXPECT_GT(zeros, 0u);
  EXPECT_EQ(f.width, 320);
  EXPECT_EQ(f.height, 288);
}

TEST(FaceMesh, LandmarksInsideTheImageAndTurningTowardsTheCuedSide) {
  OneSet s(Difficulty::kEasy);  // every tidy participant turns the head (some paper ones hardly do)
  const Participant& p = s.plan.SeatedIn(0);
  FaceMeshModel face(Face(), PinholeCamera::Colour(), s.plan.lab, FaceOptions{}, 11);
  double left_turn = 0, right_turn = 0;
  int nl = 0, nr = 0, detected = 0;
  auto nose_offset = [](const FaceMesh& m) {  // nose tip relative to the face's horizontal centre
    return m.xyz[3 * 1] - 0.5f * (m.xyz[3 * 234] + m.xyz[3 * 454]);
  };
  for (int i = 0; i < 36; ++i) {
    const Trial& t = s.trial(i);
    FaceMesh rest = face.Observe(p, s.body->At(t.cue), t.cue);
    FaceMesh turned = face.Observe(p, s.body->At(t.onset + 100 * kNsPerMillisecond), t.onset);
    for (const FaceMesh* m : {&rest, &turned}) {
      if (!m->detected()) continue;
      ++detected;
      ASSERT_EQ(m->xyz.size(), 468u * 3);
      for (int k = 0; k < 468; ++k) {
        EXPECT_GT(m->xyz[3 * k], 0.0f);
        EXPECT_LT(m->xyz[3 * k], 1.0f);
        EXPECT_GT(m->xyz[3 * k + 1], 0.0f);
        EXPECT_LT(m->xyz[3 * k + 1], 1.0f);
      }
    }
    if (!rest.detected() || !turned.detected()) continue;
    const double d = nose_offset(turned) - nose_offset(rest);
    // Participant's left is the image's right: turning left moves the nose to larger x.
    if (RegionColumn(t.target) == 0) {
      left_turn += d;
      ++nl;
    } else if (RegionColumn(t.target) == 2) {
      right_turn += d;
      ++nr;
    }
  }
  EXPECT_GT(detected, 60);
  ASSERT_GT(nl, 5);
  ASSERT_GT(nr, 5);
  EXPECT_GT(left_turn / nl, 0.002);
  EXPECT_LT(right_turn / nr, -0.002);
}

TEST(FaceMesh, ArmInFrontOfTheFaceMeansNoDetection) {
  OneSet s;
  const Participant& p = s.plan.SeatedIn(0);
  FaceMeshModel face(Face(), PinholeCamera::Colour(), s.plan.lab, FaceOptions{}, 11);
  BodyState b = s.body->At(s.trial(0).cue);
  // Put the forearm right between the camera and the face.
  const Eigen::Vector3d mid = 0.5 * (b.head_centre + s.plan.lab.camera_position);
  b.elbow = mid + Eigen::Vector3d(0.15, 0, 0);
  b.wrist = mid - Eigen::Vector3d(0.15, 0, 0);
  b.hand_tip = b.wrist - Eigen::Vector3d(0.1, 0, 0);
  b.shoulder = b.elbow + Eigen::Vector3d(0.2, 0, 0);
  double occluded = 0;
  EXPECT_FALSE(face.Observe(p, b, 0, &occluded).detected());
  EXPECT_GT(occluded, 0.3);
}

TEST(Simulator, SameSeedSameBytesWhateverTheThreads) {
  ScratchDir dir("det");
  SimConfig c;
  c.participants = 2;
  c.sets = 1;
  c.protocol.repeats_per_region = 1;
  c.depth_mode = DepthMode::kNfovBinned;
  c.threads = 1;
  RunStudy(c, dir / "a");
  c.threads = 2;
  RunStudy(c, dir / "b");
  for (const char* f : {"p01_s1.bag", "p02_s1.bag", "annotations.csv", "study.json"}) {
    const std::string a = testing_util::ReadFileBytes(dir / (std::string("a/") + f));
    const std::string b = testing_util::ReadFileBytes(dir / (std::string("b/") + f));
    EXPECT_FALSE(a.empty()) << f;
    EXPECT_TRUE(a == b) << f;
  }
  c.seed = 2;
  RunStudy(c, dir / "c");
  EXPECT_NE(testing_util::ReadFileBytes(dir / "a/p01_s1.bag"), testing_util::ReadFileBytes(dir / "c/p01_s1.bag"));
}

TEST(Simulator, BagsHoldEveryStreamAtItsRateAndTheAnnotationsFit) {
  ScratchDir dir("bags");
  SimConfig c;
  c.participants = 1;
  c.sets = 1;
  c.protocol.repeats_per_region = 1;
  c.depth_mode = DepthMode::kNfovBinned;
  const SimSummary s = RunStudy(c, dir.path().string());
  ASSERT_EQ(s.bags.size(), 1u);
  ASSERT_EQ(s.annotations.size(), 9u);
  Recording r = ReadRecording(dir / "p01_s1.bag");
  EXPECT_EQ(r.depth.size(), s.bags[0].depth_frames);
  EXPECT_EQ(r.face.size(), s.bags[0].face_frames);
  EXPECT_EQ(r.imu.size(), s.bags[0].imu_samples);
  ASSERT_EQ(r.cues.size(), 9u);
  // 100 Hz IMU and 15 Hz camera on their own, unaligned clocks.
  const double imu_hz = (r.imu.size() - 1) / ToSeconds(r.imu.back().stamp - r.imu.front().stamp);
  EXPECT_NEAR(imu_hz, 100.0, 0.05);
  const double face_hz = (r.face.size() - 1) / ToSeconds(r.face.back().stamp - r.face.front().stamp);
  EXPECT_NEAR(face_hz, 15.0, 0.01);
  EXPECT_NE((r.imu.front().stamp - r.face.front().stamp) % 10'000'000, 0);
  for (size_t i = 0; i < 9; ++i) {
    const Annotation& a = s.annotations[i];
    EXPECT_EQ(r.cues[i].target, a.target);
    EXPECT_EQ(r.cues[i].cue_time, a.cue);
    EXPECT_GT(a.onset, a.cue);
    // Onset and end fall on camera frames.
    EXPECT_TRUE(std::any_of(r.face.begin(), r.face.end(), [&](const FaceMesh& m) { return m.stamp == a.onset; }));
    // Depth around each trial only: frames exist from before the cue to after the end.
    EXPECT_TRUE(std::any_of(r.depth.begin(), r.depth.end(), [&](const DepthFrame& d) { return d.stamp == a.end; }));
  }
  EXPECT_LT(r.depth.size(), r.face.size());
  EXPECT_EQ(ReadAnnotations(dir / "annotations.csv").size(), 9u);
}

TEST(Simulator, ScheduleOnlyGivesTheSameAnnotationsAsAFullRun) {
  ScratchDir dir("sched");
  SimConfig c;
  c.participants = 1;
  c.sets = 1;
  c.protocol.repeats_per_region = 1;
  c.depth_mode = DepthMode::kNfovBinned;
  RunStudy(c, dir / "full");
  c.schedule_only = true;
  const SimSummary s = RunStudy(c, dir / "plan");
  EXPECT_TRUE(s.bags.empty());
  EXPECT_FALSE(std::filesystem::exists(dir / "plan/p01_s1.bag"));
  EXPECT_EQ(testing_util::ReadFileBytes(dir / "full/annotations.csv"),
            testing_util::ReadFileBytes(dir / "plan/annotations.csv"));
}

TEST(SimConfig, BadValuesNameTheField) {
  SimConfig c;
  c.participants = 0;
  SettingProblem err;
  EXPECT_FALSE(c.IsValid(&err));
  EXPECT_NE(err.Text().find("participants"), std::string::npos);
  c = SimConfig{};
  c.depth_before_cue_s = -1;
  EXPECT_FALSE(c.IsValid(&err));
  EXPECT_NE(err.Text().find("depth_before_cue_s"), std::string::npos);
  EXPECT_THROW(RunStudy(c, "/tmp/never"), InputError);
  c = SimConfig{};
  c.variability.head_gain_max = 2.0;
  EXPECT_FALSE(c.IsValid(&err));
  EXPECT_NE(err.Text().find("variability.head_gain_max = '2.0"), std::string::npos) << err.Text();
  c = SimConfig{};
  c.variability.annotation_sd_s = -0.01;
  EXPECT_FALSE(c.IsValid(&err));
  EXPECT_NE(err.Text().find("variability.annotation_sd_s"), std::string::npos) << err.Text();
}

TEST(Variability, TheEasyStudyIsTheTidyModelAndThePaperOneVaries) {
  SimConfig easy;
  easy.SetDifficulty(Difficulty::kEasy);
  const StudyPlan e = PlanStudy(easy);
  for (const Participant& p : e.cohort) EXPECT_FALSE(p.eye_head_model);
  for (size_t k = 0; k < e.sets.size(); ++k) {
    const Participant& p = e.cohort[static_cast<size_t>(e.sets[k].participant - 1)];
    EXPECT_EQ(e.SeatedIn(k).wrist_rest, p.wrist_rest);
    EXPECT_EQ(e.SeatedIn(k).head_centre, p.head_centre);
    for (const Trial& t : e.sets[k].trials) {
      EXPECT_EQ(t.first_look, t.target);
      EXPECT_EQ(t.first_yaw, t.head_yaw);
      EXPECT_EQ(t.head_correct, t.head_on);
      EXPECT_EQ(t.hand_switch_s, 0.0);
      EXPECT_FALSE(t.anticipated);
      EXPECT_EQ(t.speed_skew, 0.0);
      EXPECT_EQ(t.annotation_onset_error_s, 0.0);
    }
  }

  SimConfig paper;  // the default
  EXPECT_EQ(paper.difficulty(), Difficulty::kPaper);
  const StudyPlan q = PlanStudy(paper);
  // The same people and the same targets: only the variability differs.
  ASSERT_EQ(q.sets.size(), e.sets.size());
  EXPECT_EQ(q.cohort[0].stature, e.cohort[0].stature);
  EXPECT_EQ(q.sets[3].trials[7].target, e.sets[3].trials[7].target);
  int wrong = 0, hand_corrected = 0, still_head = 0, trials = 0, anticipated = 0;
  std::vector<double> onset_err;
  for (size_t k = 0; k < q.sets.size(); ++k) {
    const Participant& p = q.SeatedIn(k);
    EXPECT_TRUE(p.eye_head_model);
    EXPECT_GE(p.eye_only_range_rad, paper.variability.eye_only_range_deg_min * M_PI / 180.0 - 1e-12);
    EXPECT_LE(p.eye_only_range_rad, paper.variability.eye_only_range_deg_max * M_PI / 180.0 + 1e-12);
    double yaw0 = 0, pitch0 = 0;
    LookAngles(p.head_centre, q.lab.display_position, &yaw0, &pitch0);
    for (const Trial& t : q.sets[k].trials) {
      ++trials;
      wrong += t.first_look != t.target;
      if (t.first_look == t.target) EXPECT_EQ(t.first_yaw, t.head_yaw);
      hand_corrected += t.hand_switch_s > 0 && !t.anticipated;
      if (t.anticipated) {
        // Left on the countdown's beat, before a choice reaction could have begun, towards the
        // middle cell; it turns to the cell later in the motion.
        ++anticipated;
        const double after_cue = ToSeconds(t.onset - t.cue);
        EXPECT_GE(after_cue, paper.variability.anticipation_s_min - 1e-9);
        EXPECT_LE(after_cue, paper.variability.anticipation_s_max + 1e-9);
        if (t.target != Region::C) {
          EXPECT_GT(t.hand_switch_s, 0.0);
          EXPECT_NEAR(
              (t.wrist_first - q.lab.CellTarget(Region::C) - (t.wrist_target - q.lab.CellTarget(t.target))).norm(), 0.0,
              1e-12);
        }
        // Earlier than the choice reaction would have left; Table 1's duration runs from the
        // earlier onset, so the motion keeps its length.
        const Trial& tidy = e.sets[k].trials[static_cast<size_t>(t.index - 1)];
        EXPECT_LT(t.onset, tidy.onset);
        EXPECT_EQ(t.end - t.onset, tidy.end - tidy.onset);
      }
      still_head += t.head_yaw == yaw0 && t.head_pitch == pitch0;  // the eyes alone
      onset_err.push_back(t.annotation_onset_error_s);
      EXPECT_GT(t.head_on, t.cue);
      EXPECT_LT(t.hand_switch_s, ToSeconds(t.arrive - t.onset));
    }
  }
  EXPECT_EQ(trials, 1512);
  // Each participant looks first at a neighbouring cell in up to wrong_first_p_max of the trials.
  EXPECT_GT(wrong, 15);
  EXPECT_LT(wrong, paper.variability.wrong_first_p_max * trials);
  EXPECT_GT(hand_corrected, 0);
  EXPECT_LE(hand_corrected, wrong);
  // Each participant starts on the beat in up to anticipation_p_max of the trials.
  EXPECT_GT(anticipated, 30);
  EXPECT_LT(anticipated, paper.variability.anticipation_p_max * trials);
  EXPECT_GT(still_head, 0);  // small gaze shifts inside someone's eye-only range
  EXPECT_NEAR(Mean(onset_err), 0.0, 0.005);
  EXPECT_NEAR(Sd(onset_err), paper.variability.annotation_sd_s, 0.005);
  // People sit differently in each set.
  EXPECT_NE(q.SeatedIn(0).wrist_rest, q.SeatedIn(1).wrist_rest);
  EXPECT_NE(q.SeatedIn(0).head_centre, q.SeatedIn(1).head_centre);
}

}  // namespace
}  // namespace reachcast::sim
