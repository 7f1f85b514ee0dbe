// The reachcast command's subcommands. Each Add* declares its flags once (with help and
// defaults) and binds them to the component's Options struct; the callback does the work.
#pragma once

#include <CLI/CLI.hpp>

#include <algorithm>
#include <string>
#include <string_view>

#include "reachcast/core/scheduling.h"

namespace reachcast::app {

// The command table: every command once, with its description, whether it runs networks,
// and the function that declares it (command_table.cpp). The commands that run networks
// (LibTorch) live in a second executable, reachcast-nn, beside reachcast: loading LibTorch
// takes most of a second, and the commands that read, simulate and analyse recordings
// should start at once. reachcast lists those commands in its help with their descriptions
// and hands them, arguments as given, to reachcast-nn (exec: same process, same pid, same
// exit status). The table is compiled into each executable (command_table.cpp, with
// REACHCAST_NETWORKS 0 or 1): in reachcast the network commands have no add function.
using AddCommandFn = void (*)(CLI::App&);
struct Command {
  const char* name;
  const char* description;
  bool network;      // runs in reachcast-nn
  AddCommandFn add;  // declares its flags and callback; null in reachcast for network commands
};
extern const Command kCommands[];
extern const int kCommandCount;

// The command NAME's entry (nullptr if there is none).
const Command* FindCommand(std::string_view name);
// The description of the command NAME (std::logic_error if NAME is not one).
const char* CommandDescription(std::string_view name);
// Whether NAME is a network command.
bool IsNetworkCommand(std::string_view name);
// Replaces this process by reachcast-nn from this executable's folder with ARGV as given;
// returns only by throwing InputError (reachcast-nn missing or not executable).
[[noreturn]] void ExecNetworkCommands(char** argv);

// The default of a command's --threads: the CPUs this process may use (AvailableCores, as
// PyTorch and XGBoost default to the machine's cores), at most `cap` (bags processed in
// parallel each hold a bag's buffers).
inline int DefaultThreads(int cap = 64) { return std::max(1, std::min(cap, AvailableCores())); }

void AddSimulateCommand(CLI::App& app);
void AddDemoCommand(CLI::App& app);
void AddCalibrateCommand(CLI::App& app);
void AddBagInfoCommand(CLI::App& app);
void AddCheckCommand(CLI::App& app);
void AddConvertCommand(CLI::App& app);
void AddExtractCommand(CLI::App& app);
void AddAnnotateCommand(CLI::App& app);
void AddOnsetsCommand(CLI::App& app);
void AddAnalyzeCommand(CLI::App& app);
void AddImportCommand(CLI::App& app);
void AddModelCommand(CLI::App& app);
void AddTrainCommand(CLI::App& app);
void AddEvaluateCommand(CLI::App& app);
void AddCompareCommand(CLI::App& app);
void AddBaselineCommand(CLI::App& app);
void AddEarlyCommand(CLI::App& app);
void AddReportCommand(CLI::App& app);
void AddReplayCommand(CLI::App& app);
void AddNodeCommand(CLI::App& app);
void AddProtocolCommand(CLI::App& app);
void AddPlayCommand(CLI::App& app);
void AddRecordCommand(CLI::App& app);
void AddFacemeshCommand(CLI::App& app);
// `completion bash`: the script of BashCompletion, from every command the app has (so it
// runs in reachcast-nn, which has them all).
void AddCompletionCommand(CLI::App& app);
std::string BashCompletion(const CLI::App& root);

}  // namespace reachcast::app
