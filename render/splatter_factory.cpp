#include "render/splatter_factory.h"

#include <stdexcept>
#include <string>

#include "render/cpu_splatter.h"

namespace scanmerge::render {

SplatBackend ParseSplatBackend(std::string_view name) {
  if (name == "auto") return SplatBackend::kAuto;
  if (name == "cpu") return SplatBackend::kCpu;
  if (name == "osmesa") return SplatBackend::kOsMesa;
  if (name == "egl") return SplatBackend::kEgl;
  throw std::invalid_argument("unknown splat backend \"" + std::string(name) +
                              "\": expected auto, cpu, osmesa or egl");
}

std::string_view SplatBackendName(SplatBackend backend) {
  switch (backend) {
    case SplatBackend::kAuto:
      return "auto";
    case SplatBackend::kCpu:
      return "cpu";
    case SplatBackend::kOsMesa:
      return "osmesa";
    case SplatBackend::kEgl:
      return "egl";
  }
  return "?";
}

std::unique_ptr<Splatter> CreateSplatter(SplatBackend backend, const SplatOptions& options,
                                         SplatBackend* chosen) {
  // The GL backends come with render/gl_splatter (issue 5); until then only the CPU one exists.
  if (backend == SplatBackend::kOsMesa || backend == SplatBackend::kEgl) {
    throw std::runtime_error(std::string(SplatBackendName(backend)) +
                             " splatter: not in this build yet");
  }
  if (chosen != nullptr) *chosen = SplatBackend::kCpu;
  return std::make_unique<CpuSplatter>(options);
}

}  // namespace scanmerge::render
