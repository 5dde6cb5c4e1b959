// Subcommands register a callback here; main parses, then runs the one chosen.
#pragma once

#include <functional>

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

void RegisterCommands(CLI::App& app, CommandRegistry* registry);

// One file per command group.
void RegisterInfoCommand(CLI::App& app, CommandRegistry* registry);
void RegisterSimCommands(CLI::App& app, CommandRegistry* registry);
void RegisterStageCommands(CLI::App& app, CommandRegistry* registry);

}  // namespace scanmerge::app
