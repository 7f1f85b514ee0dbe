#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>

#include "commands.h"
#include "reachcast/analysis/analysis.h"
#include "reachcast/train/run.h"

namespace reachcast::app {

void AddTrainCommand(CLI::App& app) {
  auto o = std::make_shared<train::RunOptions>();
  auto out = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("train", "cross-validation on the training split, then the test split (the paper's protocol)");
  cmd->add_option("--dataset", o->dataset, "dataset folder (reachcast extract or import)")->required();
  cmd->add_option("--out", *out, "run folder")->required();
  cmd->add_option("--preset", o->preset, "paper or compact")->capture_default_str();
  cmd->add_option("--modalities", o->modalities, "face,imu,depth or a subset (a unimodal baseline)")->capture_default_str();
  cmd->add_option("--protocol", o->protocol, "paper (test split + k-fold CV) or lopo (leave one participant out)")
      ->capture_default_str();
  cmd->add_option("--folds", o->folds, "cross-validation folds on the training split (0: none)")->capture_default_str();
  cmd->add_option("--epochs", o->train.epochs, "maximum epochs")->capture_default_str();
  cmd->add_option("--batch-size", o->train.batch_size, "motions per step")->capture_default_str();
  cmd->add_option("--lr", o->train.learning_rate, "Adam learning rate")->capture_default_str();
  cmd->add_option("--patience", o->train.patience, "early stopping: epochs without a better validation macro-F1")
      ->capture_default_str();
  cmd->add_option("--seed", o->train.seed, "seed (deterministic on CPU)")->capture_default_str();
  cmd->add_option("--threads", o->train.threads, "LibTorch threads")->capture_default_str();
  cmd->callback([o, out] {
    const auto s = train::RunProtocol(*o, *out, [](const std::string& line) { spdlog::info("{}", line); });
    if (s.protocol == "paper") {
      std::vector<std::string> names;
      for (const auto& c : s.test.classes) names.push_back(c.name);
      analysis::WriteConfusionFigure(names, s.test.confusion, s.test.precision_pct, *out + "/confusion.png");
    }
    std::printf("%s\nwrote %s/metrics.json and %s (%.0f s)\n", s.Report().c_str(), out->c_str(),
                s.protocol == "lopo" ? "lopo.csv" : "predictions.csv, cv_folds.csv, model.pt", s.seconds);
  });
}

}  // namespace reachcast::app
