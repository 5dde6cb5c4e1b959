#include "app/commands.h"

#include <cstdlib>
#include <map>
#include <stdexcept>
#include <string>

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

namespace {

std::map<std::string, RegisterFunction>& Groups() {
  static std::map<std::string, RegisterFunction> groups;  // built before main, read in main
  return groups;
}

}  // namespace

std::filesystem::path AssetsDir(const std::string& flag) {
  if (!flag.empty()) return flag;
  if (const char* env = std::getenv("SCANMERGE_ASSETS")) return env;
  return SCANMERGE_ASSETS_DIR;
}

CommandGroup::CommandGroup(const char* key, RegisterFunction function) {
  if (!Groups().emplace(key, function).second) {
    throw std::logic_error(std::string("two command groups named ") + key);
  }
}

void RegisterCommands(CLI::App& app, CommandRegistry* registry) {
  for (const auto& [key, function] : Groups()) function(app, registry);
}

}  // namespace scanmerge::app
