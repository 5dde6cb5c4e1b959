// Subcommands register a callback here; main parses, then runs the one chosen.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

#include <CLI/CLI.hpp>

namespace scanmerge::app {

class CommandRegistry {
 public:
  // Registers `callback` to run when `command` was given on the command line.
  void Add(CLI::App* command, std::function<int()> callback);
  int Run() const;

 private:
  std::vector<std::pair<CLI::App*, std::function<int()>>> commands_;
};

using RegisterFunction = void (*)(CLI::App& app, CommandRegistry* registry);

// One file per command group; each registers itself at static initialization, so a new stage
// needs no edit elsewhere:
//   static const CommandGroup kGroup("30-synth", RegisterSynthCommand);
// Groups register in the order of their keys, which is the order `--help` lists them.
struct CommandGroup {
  CommandGroup(const char* key, RegisterFunction function);
};

// Registers every group, in the order of their keys.
void RegisterCommands(CLI::App& app, CommandRegistry* registry);

// Where the scene recipes live: `flag` (--assets) when given, else $SCANMERGE_ASSETS, else the
// source tree the executable was built from.
std::filesystem::path AssetsDir(const std::string& flag);

}  // namespace scanmerge::app
