// reachcast: predicts, early in a seated reach, which of nine shelf cells the hand goes to.
#include <spdlog/spdlog.h>

#include <cstdio>
#include <filesystem>
#include <new>

#include "commands.h"
#include "reachcast/core/allocator.h"
#include "reachcast/core/error.h"

int main(int argc, char** argv) {
  reachcast::KeepLargeAllocationsOnTheHeap();  // tensor-heavy commands: see allocator.h
  CLI::App app{"reachcast: early prediction of reaching targets (Takase & Yamazaki), end to end"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("reachcast ") + REACHCAST_VERSION);
  reachcast::app::AddDemoCommand(app);
  reachcast::app::AddSimulateCommand(app);
  reachcast::app::AddBagInfoCommand(app);
  reachcast::app::AddConvertCommand(app);
  reachcast::app::AddExtractCommand(app);
  reachcast::app::AddOnsetsCommand(app);
  reachcast::app::AddAnalyzeCommand(app);
  reachcast::app::AddImportCommand(app);
  reachcast::app::AddModelCommand(app);
  reachcast::app::AddTrainCommand(app);
  reachcast::app::AddEvaluateCommand(app);
  reachcast::app::AddCompareCommand(app);
  reachcast::app::AddEarlyCommand(app);
  reachcast::app::AddReportCommand(app);
  reachcast::app::AddReplayCommand(app);
  reachcast::app::AddNodeCommand(app);
  reachcast::app::AddProtocolCommand(app);
  reachcast::app::AddFacemeshCommand(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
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
