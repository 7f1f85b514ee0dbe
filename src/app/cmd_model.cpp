#include <cstdio>
#include <memory>

#include "commands.h"
#include "reachcast/core/error.h"
#include "reachcast/model/config.h"
#include "reachcast/model/export.h"
#include "reachcast/train/run.h"

namespace reachcast::app {

void AddModelCommand(CLI::App& app) {
  auto preset = std::make_shared<std::string>("paper");
  auto modalities = std::make_shared<std::string>("face,imu,depth");
  CLI::App* cmd = app.add_subcommand("model", NetworkCommandDescription("model"));
  CLI::App* info = cmd->add_subcommand("info", "parameter counts next to the paper's, FLOPs per prediction");
  CLI::App* exp = cmd->add_subcommand("export", "a trained run as TorchScript (LibTorch and Python torch load it)");
  auto run = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  exp->add_option("--run", *run, "run folder (reachcast train)")->required();
  exp->add_option("--out", *out, "output file (default: RUN/reachnet.ts.pt)");
  exp->callback([run, out] {
    train::LoadedRun r = train::LoadRun(*run, "");
    const std::string path = out->empty() ? *run + "/reachnet.ts.pt" : *out;
    model::ExportTorchScript(r.net, r.info.classes, path);
    std::printf("wrote %s: forward(face, imu, depth) -> logits [B, %zu]; classes and configuration attached\n"
                "  python: m = torch.jit.load('%s'); m(face, imu, depth)\n",
                path.c_str(), r.info.classes.size(), path.c_str());
  });
  cmd->require_subcommand(1);
  info->add_option("--preset", *preset, "paper or compact")->capture_default_str();
  info->add_option("--modalities", *modalities, "face,imu,depth or a subset (a unimodal baseline)")->capture_default_str();
  info->callback([preset, modalities] {
    if (!model::ModelConfig::IsPreset(*preset)) throw InputError("command line", "--preset", *preset, "expected paper or compact");
    model::ModelConfig c = model::ModelConfig::Preset(*preset);
    std::string err;
    if (!c.SetModalities(*modalities, &err)) throw InputError("command line", "--modalities", *modalities, err);
    const model::ModelInfo m = model::DescribeModel(c);
    std::printf("preset %s, modalities %s, window 7 camera frames + 50 IMU samples\n%s", preset->c_str(),
                c.Modalities().c_str(), m.Report().c_str());
    if (*preset == "paper") {
      std::printf("  (the paper's counts cannot all hold at once: see docs/model.md)\n");
    }
  });
}

}  // namespace reachcast::app
