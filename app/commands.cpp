#include "app/commands.h"

#include <stdexcept>

namespace scanmerge::app {

void CommandRegistry::Add(CLI::App* command, std::function<int()> callback) {
  commands_.emplace_back(command, std::move(callback));
}

int CommandRegistry::Run() const {
  for (const auto& [command, callback] : commands_) {
    if (command->parsed()) return callback();
  }
  throw std::logic_error("no subcommand was parsed");
}

void RegisterCommands(CLI::App& app, CommandRegistry* registry) {
  RegisterInfoCommand(app, registry);
  RegisterSimCommands(app, registry);
  RegisterStageCommands(app, registry);
}

}  // namespace scanmerge::app
