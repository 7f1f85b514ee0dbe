// `reachcast simulate`: the virtual study written as a real session would be (one recording per
// participant and set, annotations.csv, study.json).
#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>

#include "commands.h"
#include "sim_options.h"

namespace reachcast::app {

void AddSimulateCommand(CLI::App& app) {
  auto flags = std::make_shared<SimFlags>();
  auto out = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("simulate", CommandDescription("simulate"));
  cmd->add_option("--out", *out, "output folder")->required();
  AddSimFlags(cmd, flags.get());
  cmd->callback([flags, out] {
    ResolveSimFlags(flags.get());
    const sim::SimSummary s = RunStudyWithProgress(flags->config, *out);
    if (!flags->config.schedule_only) std::printf("%s\n", s.BriefReport().c_str());
    std::printf("wrote %s/annotations.csv (%zu motions) and %s/study.json\n", out->c_str(), s.annotations.size(),
                out->c_str());
  });
}

}  // namespace reachcast::app
