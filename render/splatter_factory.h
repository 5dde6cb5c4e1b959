// Choosing a splatter backend by name: the CPU splatter, or the GL one through OSMesa or EGL.
#pragma once

#include <memory>
#include <string_view>

#include "render/splat.h"

namespace scanmerge::render {

enum class SplatBackend { kAuto, kCpu, kOsMesa, kEgl };

// "auto", "cpu", "osmesa", "egl"; throws std::invalid_argument for anything else.
SplatBackend ParseSplatBackend(std::string_view name);
std::string_view SplatBackendName(SplatBackend backend);

// Creates a splatter. kAuto picks the fastest backend that works here; *chosen (when given) says
// which. Throws std::runtime_error, saying why, when the backend asked for cannot start.
std::unique_ptr<Splatter> CreateSplatter(SplatBackend backend, const SplatOptions& options,
                                         SplatBackend* chosen = nullptr);

}  // namespace scanmerge::render
