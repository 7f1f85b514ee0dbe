// The reachcast command's subcommands. Each Add* declares its flags once (with help and
// defaults) and binds them to the component's Options struct; the callback does the work.
#pragma once

#include <CLI/CLI.hpp>

namespace reachcast::app {

void AddSimulateCommand(CLI::App& app);
void AddDemoCommand(CLI::App& app);
void AddBagInfoCommand(CLI::App& app);
void AddConvertCommand(CLI::App& app);
void AddExtractCommand(CLI::App& app);
void AddOnsetsCommand(CLI::App& app);
void AddAnalyzeCommand(CLI::App& app);
void AddImportCommand(CLI::App& app);
void AddModelCommand(CLI::App& app);
void AddTrainCommand(CLI::App& app);
void AddEvaluateCommand(CLI::App& app);
void AddCompareCommand(CLI::App& app);
void AddEarlyCommand(CLI::App& app);
void AddReportCommand(CLI::App& app);
void AddReplayCommand(CLI::App& app);
void AddNodeCommand(CLI::App& app);
void AddProtocolCommand(CLI::App& app);
void AddFacemeshCommand(CLI::App& app);

}  // namespace reachcast::app
