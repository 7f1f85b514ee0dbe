// reachcast: predicts, early in a seated reach, which of nine shelf cells the hand goes to.
#include <spdlog/cfg/env.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <filesystem>
#include <functional>
#include <new>

#include "commands.h"
#include "reachcast/core/allocator.h"
#include "reachcast/core/build_info.h"
#include "reachcast/core/error.h"
#include "reachcast/core/install_paths.h"
#if REACHCAST_NETWORKS
#include "reachcast/train/jobs.h"
#endif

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

// " in the config file F" when the usage error names an option the command line does not
// give (so the value came from --config's file), " (options from the config file F too)"
// when the file was read but the option is on the command line too; "" without --config.
std::string ConfigFileOfError(const CLI::App& cli, const std::string& what, int argc, char** argv) {
  const CLI::Option* config = cli.get_config_ptr();
  if (config == nullptr || config->count() == 0) return "";
  const std::string file = config->as<std::string>();
  // The options the message names: --name tokens.
  bool on_command_line = false, named = false;
  for (size_t at = what.find("--"); at != std::string::npos; at = what.find("--", at + 2)) {
    size_t end = at + 2;
    while (end < what.size() && (std::isalnum(static_cast<unsigned char>(what[end])) || what[end] == '-')) ++end;
    const std::string flag = what.substr(at, end - at);
    if (flag.size() <= 2) continue;
    named = true;
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      on_command_line |= a == flag || a.rfind(flag + "=", 0) == 0;
    }
  }
  if (named && !on_command_line) return " in the config file " + file;
  return " (options from the config file " + file + " too)";
}

}  // namespace

// Built twice: as reachcast, which runs the commands that need no network and hands the
// others to reachcast-nn (commands.h), and as reachcast-nn, which runs all of them.
int main(int argc, char** argv) {
  namespace app = reachcast::app;
#if REACHCAST_NETWORKS
  // A child that makes a comparison's fits beside its parent (reachcast/train/jobs.h): not a
  // command (a user never types it), the job folder and the parent's process id.
  if (argc == 4 && std::string(argv[1]) == "--fit-worker") {
    reachcast::KeepLargeAllocationsOnTheHeap();
    return reachcast::train::FitWorkerMain(argv[2], std::atol(argv[3]));
  }
#endif
  reachcast::SetCommandLine(argc, argv);  // run.json's command_line
  CLI::App cli{"reachcast: early prediction of reaching targets (Takase & Yamazaki), end to end"};
  cli.require_subcommand(1);
  // The log's level: SPDLOG_LEVEL (spdlog's own variable, e.g. SPDLOG_LEVEL=debug), or
  // --log-level before or after the command, which wins.
  spdlog::cfg::load_env_levels();
  cli.add_option_function<std::string>(
         "--log-level", [](const std::string& v) { spdlog::set_level(spdlog::level::from_str(v)); },
         "log level: trace, debug, info, warn, error, critical or off (default info; or SPDLOG_LEVEL)")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "critical", "off"}))
      ->trigger_on_parse();
  cli.fallthrough();
  // Options from a file (TOML: a [command] section per command, e.g. [train] epochs = 60), and
  // --print-config: the options a command line gives, as such a file, without running it.
  cli.set_config("--config", "", "read options from this TOML file ([command] sections; --print-config writes one)");
  CLI::Option* print_config = cli.add_flag(
      "--print-config", "print the options as a --config file (defaults included) and exit without running");
  // After parsing and before any command runs: print and stop (CLI::Success: exit status 0).
  cli.parse_complete_callback([&cli, print_config] {
    if (print_config->count() == 0) return;
    std::string text;
    for (const CLI::App* c : cli.get_subcommands()) text += "[" + c->get_name() + "]\n" + c->config_to_str(true, true);
    std::printf("%s", text.c_str());
    throw CLI::Success();
  });
  // The version, the revision it was built from, and where an installation's data are (looked
  // up only when asked, not at every start).
  cli.set_version_flag("--version", std::function<std::string()>([] {
                         const std::string data_dir = reachcast::InstalledDataDir();
                         return std::string("reachcast ") + REACHCAST_VERSION + " (git " + reachcast::GitRevision() +
                                ")\ndata: " + (data_dir.empty() ? "the build tree's" : data_dir);
                       }));
  reachcast::KeepLargeAllocationsOnTheHeap();  // tensor- and image-heavy commands: see allocator.h
  // Every command of the table (commands.h); in reachcast a network command is its name and
  // description, for the help: its own flags and help come from reachcast-nn.
  for (int i = 0; i < app::kCommandCount; ++i) {
    const app::Command& c = app::kCommands[i];
    if (c.add) {
      c.add(cli);
    } else {
      cli.add_subcommand(c.name, c.description);
    }
  }
  if (argc == 1) return ListCommands(cli);
  try {
#if !REACHCAST_NETWORKS
    // The command is the first argument that is not a top-level option (and its value).
    int first = 1;
    while (first < argc) {
      const std::string a = argv[first];
      if ((a == "--log-level" || a == "--config") && first + 1 < argc) {
        first += 2;
      } else if (a == "--print-config") {
        first += 1;
      } else {
        break;
      }
    }
    if (first < argc && app::IsNetworkCommand(argv[first])) app::ExecNetworkCommands(argv);
#endif
    cli.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version print and exit 0; a usage error is one line naming the flag and
    // exit status 2, as for every other error (and as argparse does).
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return cli.exit(e);
    std::string command;
    for (const CLI::App* c : cli.get_subcommands()) command = " " + c->get_name();
    std::fprintf(stderr, "reachcast: error: %s%s (reachcast%s --help lists the options)\n", e.what(),
                 ConfigFileOfError(cli, e.what(), argc, argv).c_str(), command.c_str());
    return 2;
  } catch (const reachcast::InputError& e) {
    std::fprintf(stderr, "reachcast: error: %s\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "reachcast: error: out of memory (an input claims an impossible size, or the job needs more "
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
