// `reachcast model info|export`: the networks' sizes and FLOPs beside the paper's, and the
// TorchScript artefact of a run written again.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.h"
#include "train_flags.h"
#include "reachcast/train/run_artefacts.h"
#include "reachcast/core/error.h"
#include "reachcast/model/config.h"
#include "reachcast/model/deploy.h"
#include "reachcast/model/export.h"
#include "reachcast/core/atomic_file.h"
#include "reachcast/io/files.h"
#include "reachcast/train/run.h"

namespace reachcast::app {

void AddModelCommand(CLI::App& app) {
  auto preset = std::make_shared<model::Preset>(model::Preset::kPaper);
  auto modalities = std::make_shared<model::ModalitySet>();
  CLI::App* cmd = app.add_subcommand("model", CommandDescription("model"));
  CLI::App* info = cmd->add_subcommand("info", "parameter counts next to the paper's, FLOPs per prediction");
  CLI::App* exp = cmd->add_subcommand("export", "a trained run as TorchScript (LibTorch and Python torch load it)");
  auto run = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  exp->add_option("--run", *run, "run folder (reachcast train)")->required();
  exp->add_option("--out", *out, "output file (default: RUN/reachnet.ts.pt)");
  exp->callback([run, out] {
    const std::string path = out->empty() ? *run + "/reachnet.ts.pt" : *out;
    const std::string deployed = *run + "/reachnet.ts.pt";
    // The run's deployed artefact (network, trees or blend, with its window), checked by
    // loading it, then written where asked. One from before artefacts described what they
    // deploy is exported again below, from the weights, with the window run.json gives.
    std::unique_ptr<model::DeployedModel> m;
    if (std::filesystem::exists(deployed)) m = std::make_unique<model::DeployedModel>(deployed);
    if (m && m->described()) {
      if (std::filesystem::absolute(path).lexically_normal() !=
          std::filesystem::absolute(deployed).lexically_normal()) {
        WriteFileAtomic(path, ReadWholeFile(deployed));
      }
      std::printf(
          "wrote %s: the run's deployed model (%s, trained on %.2f s windows), classes and configuration "
          "attached\n",
          path.c_str(), std::string(model::DeployKindName(m->info().kind)).c_str(), m->info().window_s);
      if (m->info().HasNetwork()) {
        std::printf("  python: m = torch.jit.load('%s'); m(face, imu, depth) -> logits [B, %zu]%s\n", path.c_str(),
                    m->classes().size(), m->info().HasTrees() ? " (the network's part of the blend)" : "");
      }
      return;
    }
    // A run from before the artefact described itself: its network, with the window from
    // run.json (--observe; 0, not recorded, when the run took the dataset's).
    train::LoadedRun r = train::LoadRun(*run, "");
    if (!r.net) throw InputError(*run + "/run.json", "deployed", "trees", "the run has no network and no artefact");
    model::DeployInfo info;
    info.window_s = r.observe_s;
    model::ExportTorchScript(r.net, r.info.classes, path, info);
    std::printf(
        "wrote %s: forward(face, imu, depth) -> logits [B, %zu]; classes and configuration attached\n"
        "  python: m = torch.jit.load('%s'); m(face, imu, depth)\n",
        path.c_str(), r.info.classes.size(), path.c_str());
  });
  cmd->require_subcommand(1);
  AddPresetFlag(info, preset.get());
  AddModalitiesFlag(info, modalities.get(), "face,imu,depth or a subset (a unimodal baseline)");
  info->callback([preset, modalities] {
    model::ModelConfig c = model::ModelConfig::For(*preset);
    c.SetModalities(*modalities);
    const model::ModelInfo m = model::DescribeModel(c);
    std::printf("preset %s, modalities %s, window 7 camera frames + 50 IMU samples\n%s",
                std::string(model::PresetName(*preset)).c_str(), c.Modalities().Text().c_str(), m.Report().c_str());
    if (*preset == model::Preset::kPaper) {
      std::printf("  (the paper's counts cannot all hold at once: see docs/model.md)\n");
    }
  });
}

}  // namespace reachcast::app
