// Training-time augmentation (augment.h): time warp, onset shift, excursion scaling and noise,
// the same for every modality of a motion so that they stay in step.
#include "augment.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace reachcast::train {

bool AugmentOptions::IsValid(SettingProblem* error) const {
  auto fail = [&](const std::string& f, double v, const std::string& why) {
    if (error) *error = {"augment." + f, std::to_string(v), why};
    return false;
  };
  if (!(stretch >= 0 && stretch < 0.5)) return fail("stretch", stretch, "must be in [0, 0.5)");
  if (!(shift_s >= 0 && shift_s <= 1)) return fail("shift_s", shift_s, "must be in [0, 1] seconds");
  if (!(scale >= 0 && scale < 1)) return fail("scale", scale, "must be in [0, 1)");
  if (!(noise >= 0 && noise <= 1)) return fail("noise", noise, "must be in [0, 1]");
  return true;
}

namespace {

struct Draw {
  double speed = 1, shift_s = 0, gain = 1;
};

// Rows with a reading: any coordinate or channel (the elapsed time excluded) non-zero.
torch::Tensor Present(const torch::Tensor& x) { return x.narrow(2, 0, x.size(2) - 1).abs().sum(2) > 0; }

// Resamples one modality [B, T, F] (last column the elapsed time) on each motion's new
// timeline: output row t shows the motion at row shift + t x speed of the original, linearly
// between its two neighbours (the nearer one when either lacks a reading, or everywhere
// when `nearest`). The elapsed column keeps the output row's own clock.
torch::Tensor Resample(const torch::Tensor& x, torch::Tensor* lengths, const std::vector<Draw>& d, double hz,
                       bool nearest) {
  const int64_t B = x.size(0), T = x.size(1), F = x.size(2);
  const torch::Tensor len = lengths->defined() ? *lengths : torch::full({B}, T, torch::kLong);
  std::vector<float> src(static_cast<size_t>(B * T));
  std::vector<int64_t> n(static_cast<size_t>(B));
  for (int64_t b = 0; b < B; ++b) {
    const double last = static_cast<double>(len[b].item<int64_t>() - 1);
    const Draw& e = d[static_cast<size_t>(b)];
    const double start = e.shift_s * hz;
    const int64_t rows = static_cast<int64_t>(std::floor((last - start) / e.speed + 1e-9)) + 1;
    n[static_cast<size_t>(b)] = std::clamp<int64_t>(rows, 1, T);
    for (int64_t t = 0; t < T; ++t) {
      src[static_cast<size_t>(b * T + t)] = static_cast<float>(std::clamp(start + t * e.speed, 0.0, last));
    }
  }
  const torch::Tensor s = torch::from_blob(src.data(), {B, T}, torch::kFloat).clone();
  torch::Tensor i0 = s.floor().to(torch::kLong);
  torch::Tensor i1 = torch::minimum(i0 + 1, (len - 1).unsqueeze(1));
  torch::Tensor w = s - i0.to(torch::kFloat);
  auto rows = [&](const torch::Tensor& idx) { return x.gather(1, idx.unsqueeze(2).expand({B, T, F})); };
  const torch::Tensor a = rows(i0), c = rows(i1);
  if (nearest) {
    w = (w >= 0.5).to(torch::kFloat);
  } else {
    const torch::Tensor both = Present(a).logical_and(Present(c));
    w = torch::where(both, w, (w >= 0.5).to(torch::kFloat));
  }
  torch::Tensor y = a + (c - a) * w.unsqueeze(2);
  // The elapsed time of output row t: the original row t's, continued at the nominal rate
  // past the original window's end.
  const torch::Tensor steps = torch::arange(T).unsqueeze(0).expand({B, T});
  const torch::Tensor upto = torch::minimum(steps, (len - 1).unsqueeze(1));
  const torch::Tensor elapsed =
      x.narrow(2, F - 1, 1).squeeze(2).gather(1, upto) + (steps - upto).to(torch::kFloat) / static_cast<float>(hz);
  y.narrow(2, F - 1, 1).copy_(elapsed.unsqueeze(2));
  const torch::Tensor nl = torch::tensor(n, torch::kLong);
  y = y * (steps < nl.unsqueeze(1)).unsqueeze(2).to(y.dtype());
  *lengths = model::NormalizeLengths(nl, T);
  return y;
}

// Excursions from each window's first row with a reading scaled by the motion's gain, and
// noise of `noise` x sd per channel on rows with a reading (elapsed time untouched).
void ScaleAndNoise(torch::Tensor& y, const std::vector<Draw>& d, const std::vector<double>& sd_per_channel,
                   double noise) {
  const int64_t B = y.size(0), T = y.size(1), F = y.size(2), C = F - 1;
  torch::Tensor v = y.narrow(2, 0, C);
  const torch::Tensor present = Present(y);
  const torch::Tensor first = model::FirstRowWithReading(v);
  std::vector<float> g;
  for (const Draw& e : d) g.push_back(static_cast<float>(e.gain));
  const torch::Tensor gain = torch::from_blob(g.data(), {B, 1, 1}, torch::kFloat).clone();
  torch::Tensor out = first + (v - first) * gain;
  if (noise > 0) {
    std::vector<float> sd(static_cast<size_t>(C), 1.0f);
    if (!sd_per_channel.empty()) {
      for (int64_t k = 0; k < C; ++k) {
        sd[static_cast<size_t>(k)] = static_cast<float>(sd_per_channel[static_cast<size_t>(k) % sd_per_channel.size()]);
      }
    }
    const torch::Tensor s = torch::from_blob(sd.data(), {1, 1, C}, torch::kFloat).clone();
    out = out + torch::randn({B, T, C}) * s * static_cast<float>(noise);
  }
  v.copy_(out * present.unsqueeze(2).to(out.dtype()));
}

}  // namespace

model::Batch Augment(const model::Batch& b, const AugmentOptions& o, const dataset::Normalization& norm,
                     double camera_hz, double imu_hz, Rng* rng) {
  model::Batch out = b;
  const int64_t B = b.labels.size(0);
  std::vector<Draw> d(static_cast<size_t>(B));
  for (Draw& e : d) {
    e.speed = rng->Uniform(1 - o.stretch, 1 + o.stretch);
    e.shift_s = rng->Uniform(-o.shift_s, o.shift_s);
    e.gain = rng->Uniform(1 - o.scale, 1 + o.scale);
  }
  torch::NoGradGuard guard;
  if (b.face.defined() && b.face.numel() > 0) {
    out.face = Resample(b.face, &out.face_lengths, d, camera_hz, false);
    ScaleAndNoise(out.face, d, norm.face_sd, o.noise);  // the network's: per landmark coordinate, or per axis
  }
  if (b.imu.defined() && b.imu.numel() > 0) {
    out.imu = Resample(b.imu, &out.imu_lengths, d, imu_hz, false);
    ScaleAndNoise(out.imu, d, norm.imu_sd, o.noise);
  }
  if (b.depth.defined() && b.depth.numel() > 0) {
    out.depth = Resample(b.depth, &out.depth_lengths, d, camera_hz, true);  // frames: the nearest, not a blend
  }
  return out;
}

}  // namespace reachcast::train
