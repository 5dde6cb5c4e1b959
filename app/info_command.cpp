// `scanmerge info FILE_OR_MODEL_DIR`: what a file holds, for every supported format.
#include <cstdio>
#include <string>

#include "app/commands.h"
#include "geom/error.h"

namespace scanmerge::app {

void RegisterInfoCommand(CLI::App& app, CommandRegistry* registry) {
  auto path = std::make_shared<std::string>();
  CLI::App* command = app.add_subcommand("info", "print what a PLY, PTX, OBJ file or COLMAP model holds");
  command->add_option("path", *path, "file or COLMAP model folder")->required();
  registry->Add(command, [path] {
    throw Error(*path, "", "no reader for this file yet");
    return 2;
  });
}

}  // namespace scanmerge::app
