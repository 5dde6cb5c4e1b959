#include "render/splatter_factory.h"

#include <stdexcept>
#include <string>

#include "render/cpu_splatter.h"
#include "render/gl_splatter.h"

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
  if (backend == SplatBackend::kOsMesa || backend == SplatBackend::kEgl) {
    const GlContext context =
        backend == SplatBackend::kOsMesa ? GlContext::kOsMesa : GlContext::kEgl;
    std::unique_ptr<Splatter> splatter;
    try {
      splatter = std::make_unique<GlSplatter>(context, options);
    } catch (const std::runtime_error& error) {
      throw std::runtime_error(std::string(SplatBackendName(backend)) +
                               " splatter cannot start: " + error.what());
    }
    if (chosen != nullptr) *chosen = backend;
    return splatter;
  }
  // kAuto is the CPU splatter. Measured with bench_splat (20M points in scan order into six
  // 3840 x 3840 faces) on the 2-core machine this was written on: CPU about 160 Mpts/s (0.25 s of
  // process CPU time per frame) against GL 5 Mpts/s (6.3 s) through llvmpipe, the only GL driver
  // there, OSMesa and EGL alike. No EGL device with a GPU was at hand to measure, so auto does
  // not assume that one would win.
  if (chosen != nullptr) *chosen = SplatBackend::kCpu;
  return std::make_unique<CpuSplatter>(options);
}

}  // namespace scanmerge::render
