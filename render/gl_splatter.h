// The GL splatter: the rasterization rule of splat.h as GL_POINTS through OpenGL 4.5 core, in an
// offscreen context from OSMesa or EGL (surfaceless Mesa here, a GPU's EGL device where one
// exists). Its images equal the CPU splatter's pixel for pixel.
//
// How. Each view is cut into framebuffer tiles no larger than GL allows, each with an RGBA8
// colour, an R32I point-index and a 32-bit float depth (+ stencil) attachment. The vertex shader
// (shaders/splat.vert) computes the rule's x, y, z, u, v with `precise` floats (no fused
// multiply-add) and x / z in double, which rounded to float is the correctly rounded float quotient
// whatever the GPU's division error (29 spare bits: the quotient of two floats is never that near
// a float midpoint); the point goes to the centre of its pixel with point size 1, so the
// rasterizer's snapping plays no part, and GL row r holds image row r (no flip on read-back).
// gl_FragDepth = z * 2^-k with k = clamp(ilogb(near_z) + 126, 64, 126), exact for every z in
// [2^(k - 126), 2^k), which holds all z > near_z below 2^k (2^116 m for the default near_z); the
// depth test GL_LESS on points drawn in increasing index keeps the first of equal z. A chunk whose
// indices lie below some point already drawn is drawn twice under a stencil mask: forward with
// GL_LESS where the pixel's winner has a lower index, backward with GL_LEQUAL where it has a higher
// one, so that ties go to the lower index for any order of Add calls. A fragment-shader atomic
// counter counts the landing points (SplatSummary::landed).
//
// Points are uploaded in chunks of up to 2^20, so Add takes spans of any size; a tile gets only the
// blocks of 256 points whose bounding box meets its frustum (with a slack far above float
// rounding, so no landing point is culled): in scan order a block falls in one or two cube faces,
// which saves most of the vertex work, the CPU's under llvmpipe. GL memory holds
// 13 bytes per pixel of every view for the frame. The driver picks its own threads (llvmpipe:
// LP_NUM_THREADS); SplatOptions::threads sets only those of the read-back conversion.
#pragma once

#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geom/point_cloud.h"
#include "render/splat.h"

namespace scanmerge::render {

enum class GlContext { kOsMesa, kEgl };

struct GlSplatterOptions {
  // Largest framebuffer tile side in pixels; 0 takes the largest GL allows. Smaller tiles test the
  // tiling, and bound the size of one GL allocation.
  int max_tile_size = 0;
  // EGL only: the display by name, one of EglDisplays() (on a machine with two GPUs, say "EGL
  // device /dev/dri/renderD129"); empty takes the first that gives a context: GPUs, then Mesa's
  // surfaceless platform, then software devices.
  std::string egl_display = "";

  // Throws std::invalid_argument for max_tile_size < 0.
  void Check() const {
    if (max_tile_size < 0) throw std::invalid_argument("GlSplatterOptions: max_tile_size < 0");
  }
};

// The EGL displays there are, in the order GlSplatter tries them when
// GlSplatterOptions::egl_display is empty.
std::vector<std::string> EglDisplays();

class GlSplatter : public Splatter {
 public:
  // Creates the context and compiles the shaders. Throws std::invalid_argument for options that
  // fail Check() and for an EGL display asked of OSMesa, std::runtime_error saying why when no
  // OpenGL 4.5 core context can be made or the shaders do not build.
  explicit GlSplatter(GlContext context, const SplatOptions& options = {},
                      const GlSplatterOptions& gl_options = {});
  ~GlSplatter() override;
  GlSplatter(const GlSplatter&) = delete;
  GlSplatter& operator=(const GlSplatter&) = delete;

  // Splatter's contract; each also throws std::runtime_error when GL reports an error (out of
  // memory, say).
  void Begin(std::span<const SplatView> views, std::vector<SplatOutput>* outputs) override;
  void Add(std::span<const Eigen::Vector3f> points_in_scan, std::span<const geom::Rgb8> colors,
           int64_t first_index) override;
  SplatSummary Finish() override;

  // The context and GL's renderer, e.g. "EGL surfaceless: llvmpipe (LLVM 15.0.6, 256 bits)".
  const std::string& renderer() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace scanmerge::render
