// Simulator throughput: the per-frame and per-sample costs behind the real-time factor that
// `reachcast simulate` prints. Real time needs 66.7 ms per camera frame (15 Hz) and 10 ms per
// IMU sample (100 Hz); the target is 10x faster on one core at full resolution.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "reachcast/io/recording.h"
#include "reachcast/sim/simulator.h"

namespace reachcast::sim {
namespace {

struct Fixture {
  SimConfig config;
  StudyPlan plan;
  std::unique_ptr<BodyModel> body;
  Fixture() {
    config.participants = 1;
    config.sets = 1;
    plan = PlanStudy(config);
    body = std::make_unique<BodyModel>(plan.cohort[0], plan.sets[0], plan.lab, config.seed);
  }
  TimeNs Mid(size_t k) const {
    const Trial& t = plan.sets[0].trials[k % plan.sets[0].trials.size()];
    return (t.onset + t.arrive) / 2;
  }
};

void BM_RenderDepthFrame(benchmark::State& state) {
  Fixture f;
  const auto mode = state.range(0) ? DepthMode::kNfovUnbinned : DepthMode::kNfovBinned;
  DepthRenderer r(PinholeCamera::Depth(mode), f.plan.lab, DepthArtefacts{}, 1);
  r.SetStaticScene(StaticScene(f.plan.cohort[0], f.plan.lab));
  DepthFrame frame;
  size_t k = 0;
  for (auto _ : state) {
    r.Render(BodyCapsules(f.plan.cohort[0], f.body->At(f.Mid(k++))), 0, &frame);
    benchmark::DoNotOptimize(frame.depth_mm.data());
  }
  state.SetLabel(DepthModeToString(mode));
}
BENCHMARK(BM_RenderDepthFrame)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_WriteDepthFrame(benchmark::State& state) {
  Fixture f;
  DepthRenderer r(PinholeCamera::Depth(DepthMode::kNfovUnbinned), f.plan.lab, DepthArtefacts{}, 1);
  r.SetStaticScene(StaticScene(f.plan.cohort[0], f.plan.lab));
  DepthFrame frame;
  r.Render(BodyCapsules(f.plan.cohort[0], f.body->At(f.Mid(0))), 0, &frame);
  const std::string path = (std::filesystem::temp_directory_path() / "reachcast_bench.bag").string();
  RecordingWriterOptions o;
  o.compression = state.range(0) ? RecordingCompression::kLZ4 : RecordingCompression::kNone;
  RecordingWriter w(path, o);
  TimeNs t = 1'700'000'000LL * kNsPerSecond;
  for (auto _ : state) {
    frame.stamp = t += 66'666'667;
    w.Write(frame);
  }
  w.Close();
  std::filesystem::remove(path);
  state.SetLabel(RecordingCompressionToString(o.compression));
}
BENCHMARK(BM_WriteDepthFrame)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_FaceMeshFrame(benchmark::State& state) {
  Fixture f;
  FaceMeshModel face(LoadMediaPipeFaceGeometry(DefaultMediaPipeDir()), PinholeCamera::Colour(), f.plan.lab,
                     FaceOptions{}, 1);
  size_t k = 0;
  for (auto _ : state) benchmark::DoNotOptimize(face.Observe(f.plan.cohort[0], f.body->At(f.Mid(k++)), 0));
}
BENCHMARK(BM_FaceMeshFrame)->Unit(benchmark::kMicrosecond);

void BM_ImuSample(benchmark::State& state) {
  Fixture f;
  ImuModel imu(*f.body, f.plan.lab, ImuNoise{}, 1, f.plan.sets[0].begin);
  ImuReading r;
  MagReading m;
  PressureReading p;
  int64_t n = 0;
  for (auto _ : state) {
    imu.Sample(n++ % 20000, &r, &m, &p);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_ImuSample)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace reachcast::sim

BENCHMARK_MAIN();
