// The scanmerge command line: one subcommand per pipeline stage (DESIGN.md), plus `info`, `run`,
// `demo`. Bad input surfaces as scanmerge::Error: one line on stderr and exit code 2.
#include <malloc.h>

#include <cstdio>
#include <exception>
#include <string>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include "app/commands.h"
#include "geom/error.h"
#include "render/parallel.h"

int main(int argc, char** argv) {
  // Stages allocate and free image-sized buffers in loops; on VMs where a fresh page costs ~10 us
  // to fault in, glibc returning them to the system each time doubles the run time. Keep them
  // instead.
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
  CLI::App app{"scanmerge: plan laser scans from SfM and merge them with the images"};
  app.set_version_flag("--version", std::string("scanmerge ") + SCANMERGE_VERSION);
  app.require_subcommand(1);
  app.fallthrough();  // global options such as --log-level may follow the subcommand
  std::string log_level = "info";
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  int threads = 0;
  app.add_option("--threads", threads,
                 "threads for every stage (0: all; outputs do not depend on it)")
      ->check(CLI::NonNegativeNumber);

  scanmerge::app::CommandRegistry registry;
  scanmerge::app::RegisterCommands(app, &registry);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }

  auto logger = spdlog::stderr_color_mt("scanmerge");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%H:%M:%S.%e] [%^%l%$] %v");
  spdlog::set_level(spdlog::level::from_str(log_level));
  scanmerge::render::SetDefaultThreads(threads);

  try {
    return registry.Run();
  } catch (const scanmerge::Error& e) {
    std::fflush(stdout);  // what was printed comes first, the error last
    std::fprintf(stderr, "scanmerge: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fflush(stdout);
    std::fprintf(stderr, "scanmerge: internal error: %s\n", e.what());
    return 1;
  }
}
