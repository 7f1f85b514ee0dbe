// reachcast: predicts, early in a seated reach, which of nine shelf cells the hand goes to.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <filesystem>
#include <new>

#include "commands.h"
#include "reachcast/core/allocator.h"
#include "reachcast/core/error.h"

namespace {

// `reachcast` with no arguments: its commands, one line each (the first sentence of each
// description), as git lists its own; exit status 1.
int ListCommands(const CLI::App& cli) {
  std::printf("usage: reachcast <command> [options]   (reachcast <command> --help: its options)\n\n");
  const auto commands = cli.get_subcommands([](const CLI::App*) { return true; });
  size_t width = 0;
  for (const CLI::App* c : commands) width = std::max(width, c->get_name().size());
  for (const CLI::App* c : commands) {
    std::string d = c->get_description();
    const size_t stop = d.find(". ");
    if (stop != std::string::npos) d.resize(stop);
    std::printf("   %-*s  %s\n", static_cast<int>(width), c->get_name().c_str(), d.c_str());
  }
  std::printf("\nStart with `reachcast demo --out demo_out` (a simulated study, end to end; README.md).\n");
  return 1;
}

}  // namespace

// Built twice: as reachcast, which runs the commands that need no network and hands the
// others to reachcast-nn (commands.h), and as reachcast-nn, which runs all of them.
int main(int argc, char** argv) {
  namespace app = reachcast::app;
  CLI::App cli{"reachcast: early prediction of reaching targets (Takase & Yamazaki), end to end"};
  cli.require_subcommand(1);
  cli.set_version_flag("--version", std::string("reachcast ") + REACHCAST_VERSION);
  reachcast::KeepLargeAllocationsOnTheHeap();  // tensor- and image-heavy commands: see allocator.h
  // The commands that need no network, then the network commands (or, in reachcast, their
  // names, for the help: their own flags and help come from reachcast-nn).
  app::AddSimulateCommand(cli);
  app::AddBagInfoCommand(cli);
  app::AddConvertCommand(cli);
  app::AddExtractCommand(cli);
  app::AddAnnotateCommand(cli);
  app::AddOnsetsCommand(cli);
  app::AddAnalyzeCommand(cli);
  app::AddImportCommand(cli);
  app::AddReportCommand(cli);
#if REACHCAST_NETWORKS
  app::AddDemoCommand(cli);
  app::AddCalibrateCommand(cli);
  app::AddModelCommand(cli);
  app::AddTrainCommand(cli);
  app::AddEvaluateCommand(cli);
  app::AddCompareCommand(cli);
  app::AddBaselineCommand(cli);
  app::AddEarlyCommand(cli);
  app::AddReplayCommand(cli);
  app::AddNodeCommand(cli);
  app::AddProtocolCommand(cli);
  app::AddPlayCommand(cli);
  app::AddRecordCommand(cli);
  app::AddFacemeshCommand(cli);
#else
  for (int i = 0; i < app::kNetworkCommandCount; ++i) {
    cli.add_subcommand(app::kNetworkCommands[i].name, app::kNetworkCommands[i].description);
  }
#endif
  if (argc == 1) return ListCommands(cli);
  try {
#if !REACHCAST_NETWORKS
    if (argc > 1 && app::IsNetworkCommand(argv[1])) app::ExecNetworkCommands(argv);
#endif
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return cli.exit(e);
  } catch (const reachcast::InputError& e) {
    std::fprintf(stderr, "reachcast: error: %s\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "reachcast: error: out of memory (an input claims an impossible size, or the job needs more "
                         "memory than this machine has)\n");
    return 2;
  } catch (const std::filesystem::filesystem_error& e) {
    std::fprintf(stderr, "reachcast: error: %s: %s (%s)\n", e.path1().string().c_str(), e.code().message().c_str(),
                 e.what());
    return 2;
  } catch (const std::exception& e) {
    // Anything a library throws that was not turned into an InputError where it happened
    // (LibTorch, OpenCV, the standard library): still one line and status 2, never a signal.
    std::fprintf(stderr, "reachcast: error: %s\n", e.what());
    return 2;
  }
  return 0;
}
