#include "render/gl_splatter.h"

#include <GL/glcorearb.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "render/gl_context.h"
#include "render/gl_shaders.h"  // generated from shaders/ by render/CMakeLists.txt
#include "render/parallel.h"

namespace scanmerge::render {

namespace {

static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float), "positions go to GL as they are");
static_assert(sizeof(geom::Rgb8) == 3, "colours go to GL as they are");

// Points per upload: 15 MB of vertex data.
constexpr int64_t kUploadPoints = int64_t{1} << 20;

// The GL functions the splatter calls, loaded through the context's GetProcAddress.
#define SCANMERGE_GL_FUNCTIONS(X)                              \
  X(PFNGLGETERRORPROC, GetError)                               \
  X(PFNGLGETSTRINGPROC, GetString)                             \
  X(PFNGLGETINTEGERVPROC, GetIntegerv)                         \
  X(PFNGLCREATESHADERPROC, CreateShader)                       \
  X(PFNGLSHADERSOURCEPROC, ShaderSource)                       \
  X(PFNGLCOMPILESHADERPROC, CompileShader)                     \
  X(PFNGLGETSHADERIVPROC, GetShaderiv)                         \
  X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog)               \
  X(PFNGLDELETESHADERPROC, DeleteShader)                       \
  X(PFNGLCREATEPROGRAMPROC, CreateProgram)                     \
  X(PFNGLATTACHSHADERPROC, AttachShader)                       \
  X(PFNGLLINKPROGRAMPROC, LinkProgram)                         \
  X(PFNGLGETPROGRAMIVPROC, GetProgramiv)                       \
  X(PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog)             \
  X(PFNGLUSEPROGRAMPROC, UseProgram)                           \
  X(PFNGLUNIFORM1FPROC, Uniform1f)                             \
  X(PFNGLUNIFORM1FVPROC, Uniform1fv)                           \
  X(PFNGLUNIFORM3FPROC, Uniform3f)                             \
  X(PFNGLUNIFORM4FPROC, Uniform4f)                             \
  X(PFNGLUNIFORM1IPROC, Uniform1i)                             \
  X(PFNGLUNIFORM2IPROC, Uniform2i)                             \
  X(PFNGLUNIFORM4IPROC, Uniform4i)                             \
  X(PFNGLGENVERTEXARRAYSPROC, GenVertexArrays)                 \
  X(PFNGLBINDVERTEXARRAYPROC, BindVertexArray)                 \
  X(PFNGLGENBUFFERSPROC, GenBuffers)                           \
  X(PFNGLBINDBUFFERPROC, BindBuffer)                           \
  X(PFNGLBINDBUFFERBASEPROC, BindBufferBase)                   \
  X(PFNGLBUFFERDATAPROC, BufferData)                           \
  X(PFNGLBUFFERSUBDATAPROC, BufferSubData)                     \
  X(PFNGLGETBUFFERSUBDATAPROC, GetBufferSubData)               \
  X(PFNGLVERTEXATTRIBPOINTERPROC, VertexAttribPointer)         \
  X(PFNGLENABLEVERTEXATTRIBARRAYPROC, EnableVertexAttribArray) \
  X(PFNGLGENTEXTURESPROC, GenTextures)                         \
  X(PFNGLDELETETEXTURESPROC, DeleteTextures)                   \
  X(PFNGLBINDTEXTUREPROC, BindTexture)                         \
  X(PFNGLACTIVETEXTUREPROC, ActiveTexture)                     \
  X(PFNGLTEXSTORAGE2DPROC, TexStorage2D)                       \
  X(PFNGLTEXPARAMETERIPROC, TexParameteri)                     \
  X(PFNGLGENRENDERBUFFERSPROC, GenRenderbuffers)               \
  X(PFNGLDELETERENDERBUFFERSPROC, DeleteRenderbuffers)         \
  X(PFNGLBINDRENDERBUFFERPROC, BindRenderbuffer)               \
  X(PFNGLRENDERBUFFERSTORAGEPROC, RenderbufferStorage)         \
  X(PFNGLGENFRAMEBUFFERSPROC, GenFramebuffers)                 \
  X(PFNGLDELETEFRAMEBUFFERSPROC, DeleteFramebuffers)           \
  X(PFNGLBINDFRAMEBUFFERPROC, BindFramebuffer)                 \
  X(PFNGLFRAMEBUFFERTEXTURE2DPROC, FramebufferTexture2D)       \
  X(PFNGLFRAMEBUFFERRENDERBUFFERPROC, FramebufferRenderbuffer) \
  X(PFNGLCHECKFRAMEBUFFERSTATUSPROC, CheckFramebufferStatus)   \
  X(PFNGLDRAWBUFFERPROC, DrawBuffer)                           \
  X(PFNGLDRAWBUFFERSPROC, DrawBuffers)                         \
  X(PFNGLREADBUFFERPROC, ReadBuffer)                           \
  X(PFNGLCLEARBUFFERFVPROC, ClearBufferfv)                     \
  X(PFNGLCLEARBUFFERIVPROC, ClearBufferiv)                     \
  X(PFNGLCLEARBUFFERFIPROC, ClearBufferfi)                     \
  X(PFNGLVIEWPORTPROC, Viewport)                               \
  X(PFNGLENABLEPROC, Enable)                                   \
  X(PFNGLDISABLEPROC, Disable)                                 \
  X(PFNGLDEPTHFUNCPROC, DepthFunc)                             \
  X(PFNGLSTENCILFUNCPROC, StencilFunc)                         \
  X(PFNGLSTENCILOPPROC, StencilOp)                             \
  X(PFNGLDRAWARRAYSPROC, DrawArrays)                           \
  X(PFNGLMULTIDRAWARRAYSPROC, MultiDrawArrays)                 \
  X(PFNGLMULTIDRAWELEMENTSPROC, MultiDrawElements)             \
  X(PFNGLPIXELSTOREIPROC, PixelStorei)                         \
  X(PFNGLREADPIXELSPROC, ReadPixels)                           \
  X(PFNGLMEMORYBARRIERPROC, MemoryBarrier)

struct GlFunctions {
#define SCANMERGE_GL_MEMBER(type, name) type name = nullptr;
  SCANMERGE_GL_FUNCTIONS(SCANMERGE_GL_MEMBER)
#undef SCANMERGE_GL_MEMBER

  void Load(const internal::OffscreenGl& context) {
#define SCANMERGE_GL_LOAD(type, name)                                              \
  name = reinterpret_cast<type>(context.GetProc("gl" #name));                      \
  if (name == nullptr) {                                                           \
    throw std::runtime_error(context.Description() + ": no entry point gl" #name); \
  }
    SCANMERGE_GL_FUNCTIONS(SCANMERGE_GL_LOAD)
#undef SCANMERGE_GL_LOAD
  }
};

// Uniform locations of shaders/splat.vert and splat.frag.
constexpr GLint kRotationLocation = 0;
constexpr GLint kTranslationLocation = 9;
constexpr GLint kIntrinsicsLocation = 10;
constexpr GLint kViewSizeLocation = 11;
constexpr GLint kTileLocation = 12;
constexpr GLint kNearLocation = 13;
constexpr GLint kDepthScaleLocation = 14;
constexpr GLint kFirstIndexLocation = 15;
constexpr GLint kCountLandedLocation = 16;
// Of shaders/higher_winner.frag.
constexpr GLint kChunkEndLocation = 0;

std::string GlErrorName(GLenum error) {
  switch (error) {
    case GL_INVALID_ENUM:
      return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE:
      return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION:
      return "GL_INVALID_OPERATION";
    case GL_INVALID_FRAMEBUFFER_OPERATION:
      return "GL_INVALID_FRAMEBUFFER_OPERATION";
    case GL_OUT_OF_MEMORY:
      return "GL_OUT_OF_MEMORY";
    default: {
      char hex[16];
      std::snprintf(hex, sizeof(hex), "0x%04X", error);
      return std::string("GL error ") + hex;
    }
  }
}

// One framebuffer tile of a view: pixels [x0, x0 + width) x [y0, y0 + height) of view `view`.
struct Tile {
  int view = 0;
  int x0 = 0, y0 = 0, width = 0, height = 0;
};

// Points per culling block: a block is drawn into a tile only when its bounding box meets the
// tile's frustum. In scan order a block lies in one or two faces of a cube map, so most of the
// vertex work (done by the CPU under llvmpipe) goes.
constexpr int64_t kCullBlock = 256;

struct Box {
  std::array<double, 3> centre, half, reach;  // reach: |centre| + |half|, for the slack
};

// A frustum plane in the scan frame: p is inside when dot(normal, p) + offset >= 0.
struct Plane {
  std::array<double, 3> normal, abs_normal;
  double offset, abs_offset;
};

// The tile's five planes z >= near, x0 <= u <= x0 + width, y0 <= v <= y0 + height (closed: the
// last column also takes u = width), each multiplied by z > 0, from the rule's float pose.
std::array<Plane, 5> TilePlanes(const SplatProjection& p, const Tile& tile) {
  const double x0 = tile.x0, x1 = tile.x0 + tile.width, y0 = tile.y0, y1 = tile.y0 + tile.height;
  const std::array<std::array<double, 4>, 5> camera_planes = {{
      {0.0, 0.0, 1.0, -static_cast<double>(p.near_z)},
      {p.fx, 0.0, p.cx - x0, 0.0},
      {-static_cast<double>(p.fx), 0.0, x1 - p.cx, 0.0},
      {0.0, p.fy, p.cy - y0, 0.0},
      {0.0, -static_cast<double>(p.fy), y1 - p.cy, 0.0},
  }};
  std::array<Plane, 5> planes;
  for (int k = 0; k < 5; ++k) {
    const std::array<double, 4>& n = camera_planes[k];
    Plane& plane = planes[k];
    plane.offset = n[3];
    plane.abs_offset = std::abs(n[3]);
    for (int j = 0; j < 3; ++j) {
      plane.offset += n[j] * p.translation[j];
      plane.abs_offset += std::abs(n[j]) * std::abs(p.translation[j]);
    }
    for (int i = 0; i < 3; ++i) {  // R^T n
      plane.normal[i] = n[0] * p.rotation[i] + n[1] * p.rotation[3 + i] + n[2] * p.rotation[6 + i];
      plane.abs_normal[i] = std::abs(plane.normal[i]);
    }
  }
  return planes;
}

// A box is culled when even its best corner is outside a plane by more than kCullSlack times the
// magnitudes involved: the rule's float rounding stays below 1e-6 of them, so no point that lands
// is culled.
constexpr double kCullSlack = 1e-4;

bool Culled(const std::array<Plane, 5>& planes, const Box& box) {
  for (const Plane& plane : planes) {
    double best = plane.offset, magnitude = plane.abs_offset;
    for (int i = 0; i < 3; ++i) {
      best += plane.normal[i] * box.centre[i] + plane.abs_normal[i] * box.half[i];
      magnitude += plane.abs_normal[i] * box.reach[i];
    }
    if (best < -kCullSlack * magnitude) return true;
  }
  return false;
}

// The bounding boxes of the blocks of kCullBlock points. Non-finite points are left out (they
// never land); a block of only such points gets an inverted box that no plane lets through.
std::vector<Box> BlockBoxes(std::span<const Eigen::Vector3f> points) {
  std::vector<Box> boxes;
  boxes.reserve((points.size() + kCullBlock - 1) / kCullBlock);
  for (size_t begin = 0; begin < points.size(); begin += kCullBlock) {
    const size_t end = std::min<size_t>(points.size(), begin + kCullBlock);
    Eigen::Array3f lo = Eigen::Array3f::Constant(std::numeric_limits<float>::max());
    Eigen::Array3f hi = -lo;
    for (size_t i = begin; i < end; ++i) {
      if (!points[i].allFinite()) continue;
      lo = lo.min(points[i].array());
      hi = hi.max(points[i].array());
    }
    Box box;
    for (int k = 0; k < 3; ++k) {
      const double l = lo[k], h = hi[k];
      box.centre[k] = 0.5 * (l + h);
      box.half[k] = 0.5 * (h - l);  // -FLT_MAX for an empty block
      box.reach[k] = std::abs(box.centre[k]) + std::abs(box.half[k]);
    }
    boxes.push_back(box);
  }
  return boxes;
}

// The GL objects of a tile.
struct TileTargets {
  int width = 0, height = 0;
  GLuint color = 0;             // RGBA8 renderbuffer
  GLuint depth_stencil = 0;     // DEPTH32F_STENCIL8 renderbuffer
  GLuint index = 0;             // R32I texture, sampled by the stencil-mask pass
  GLuint framebuffer = 0;       // colour, index, depth and stencil
  GLuint mask_framebuffer = 0;  // stencil (and depth) only
};

// Images are resized to the view, their pixels left as they are: the read-back writes them all.
template <typename T>
void SizeImage(Image<T>* image, int width, int height) {
  image->width = width;
  image->height = height;
  image->pixels.resize(static_cast<size_t>(width) * height);
}

}  // namespace

struct GlSplatter::Impl {
  SplatOptions options;
  GlSplatterOptions gl_options;
  std::unique_ptr<internal::OffscreenGl> context;
  GlFunctions gl;
  std::string renderer;
  int max_tile_size = 0;

  GLuint splat_program = 0;
  GLuint mask_program = 0;
  GLuint points_vertex_array = 0;
  GLuint empty_vertex_array = 0;
  GLuint positions = 0;
  GLuint colors = 0;
  GLuint backward_elements = 0;  // kUploadPoints - 1 down to 0, made when first needed
  GLuint landed_counter = 0;     // two uints: low and high word

  std::vector<TileTargets> targets;  // kept across frames while the tile sizes stay
  std::vector<Tile> tiles;
  std::vector<SplatProjection> projections;
  std::vector<SplatOutput>* outputs = nullptr;
  bool in_frame = false;
  int depth_exponent = 0;  // k of gl_FragDepth = z * 2^-k
  int64_t max_drawn_index = -1;
  SplatSummary summary;

  void CheckGl(const std::string& where) const {
    const GLenum error = gl.GetError();
    if (error != GL_NO_ERROR) {
      throw std::runtime_error("GlSplatter (" + renderer + "): " + where + ": " +
                               GlErrorName(error));
    }
  }
  GLuint CompileProgram(const char* name, const char* vertex_source, const char* fragment_source);
  void MakeTargets(std::span<const Tile> layout);
  // Draws the uploaded chunk: points first .. first + count - 1 of the frame, these in the span.
  void DrawChunk(std::span<const Eigen::Vector3f> points, int64_t first);
  void ReadBack();
};

GLuint GlSplatter::Impl::CompileProgram(const char* name, const char* vertex_source,
                                        const char* fragment_source) {
  const GLuint program = gl.CreateProgram();
  for (const auto& [stage, source] : {std::pair{GL_VERTEX_SHADER, vertex_source},
                                      std::pair{GL_FRAGMENT_SHADER, fragment_source}}) {
    const GLuint shader = gl.CreateShader(stage);
    gl.ShaderSource(shader, 1, &source, nullptr);
    gl.CompileShader(shader);
    GLint ok = GL_FALSE;
    gl.GetShaderiv(shader, GL_COMPILE_STATUS, &ok);
    if (ok != GL_TRUE) {
      std::string log(4096, '\0');
      GLsizei length = 0;
      gl.GetShaderInfoLog(shader, static_cast<GLsizei>(log.size()), &length, log.data());
      log.resize(length);
      throw std::runtime_error("GlSplatter (" + renderer + "): shader " + name +
                               (stage == GL_VERTEX_SHADER ? ".vert" : ".frag") +
                               " does not compile: " + log);
    }
    gl.AttachShader(program, shader);
    gl.DeleteShader(shader);  // freed with the program
  }
  gl.LinkProgram(program);
  GLint ok = GL_FALSE;
  gl.GetProgramiv(program, GL_LINK_STATUS, &ok);
  if (ok != GL_TRUE) {
    std::string log(4096, '\0');
    GLsizei length = 0;
    gl.GetProgramInfoLog(program, static_cast<GLsizei>(log.size()), &length, log.data());
    log.resize(length);
    throw std::runtime_error("GlSplatter (" + renderer + "): program " + name +
                             " does not link: " + log);
  }
  return program;
}

void GlSplatter::Impl::MakeTargets(std::span<const Tile> layout) {
  bool same = layout.size() == targets.size();
  for (size_t i = 0; same && i < layout.size(); ++i) {
    same = layout[i].width == targets[i].width && layout[i].height == targets[i].height;
  }
  if (same) return;
  for (TileTargets& t : targets) {
    gl.DeleteFramebuffers(1, &t.framebuffer);
    gl.DeleteFramebuffers(1, &t.mask_framebuffer);
    gl.DeleteRenderbuffers(1, &t.color);
    gl.DeleteRenderbuffers(1, &t.depth_stencil);
    gl.DeleteTextures(1, &t.index);
  }
  targets.clear();
  for (const Tile& tile : layout) {
    TileTargets t;
    t.width = tile.width;
    t.height = tile.height;
    gl.GenRenderbuffers(1, &t.color);
    gl.BindRenderbuffer(GL_RENDERBUFFER, t.color);
    gl.RenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, t.width, t.height);
    gl.GenRenderbuffers(1, &t.depth_stencil);
    gl.BindRenderbuffer(GL_RENDERBUFFER, t.depth_stencil);
    gl.RenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH32F_STENCIL8, t.width, t.height);
    gl.GenTextures(1, &t.index);
    gl.BindTexture(GL_TEXTURE_2D, t.index);
    gl.TexStorage2D(GL_TEXTURE_2D, 1, GL_R32I, t.width, t.height);
    gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);  // integer: complete
    gl.TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    targets.push_back(t);  // freed with the others should what follows fail
    CheckGl("allocating a " + std::to_string(t.width) + " x " + std::to_string(t.height) + " tile");

    gl.GenFramebuffers(1, &targets.back().framebuffer);
    gl.BindFramebuffer(GL_FRAMEBUFFER, targets.back().framebuffer);
    gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, t.color);
    gl.FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, t.index, 0);
    gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER,
                               t.depth_stencil);
    const GLenum draw_buffers[] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    gl.DrawBuffers(2, draw_buffers);
    const GLenum status = gl.CheckFramebufferStatus(GL_FRAMEBUFFER);
    gl.GenFramebuffers(1, &targets.back().mask_framebuffer);
    gl.BindFramebuffer(GL_FRAMEBUFFER, targets.back().mask_framebuffer);
    gl.FramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER,
                               t.depth_stencil);
    gl.DrawBuffer(GL_NONE);
    gl.ReadBuffer(GL_NONE);
    const GLenum mask_status = gl.CheckFramebufferStatus(GL_FRAMEBUFFER);
    if (status != GL_FRAMEBUFFER_COMPLETE || mask_status != GL_FRAMEBUFFER_COMPLETE) {
      throw std::runtime_error("GlSplatter (" + renderer + "): framebuffer incomplete (" +
                               std::to_string(status) + ", " + std::to_string(mask_status) + ")");
    }
    CheckGl("making a framebuffer");
  }
}

void GlSplatter::Impl::DrawChunk(std::span<const Eigen::Vector3f> points, int64_t first) {
  const int64_t count = static_cast<int64_t>(points.size());
  // Chunks after every point drawn so far need one forward pass; others the stencil-masked two.
  const bool forward_only = first > max_drawn_index;
  max_drawn_index = std::max(max_drawn_index, first + count - 1);
  if (!forward_only && backward_elements == 0) {
    std::vector<GLuint> elements(kUploadPoints);
    for (int64_t j = 0; j < kUploadPoints; ++j) {
      elements[j] = static_cast<GLuint>(kUploadPoints - 1 - j);
    }
    gl.BindVertexArray(points_vertex_array);
    gl.GenBuffers(1, &backward_elements);
    gl.BindBuffer(GL_ELEMENT_ARRAY_BUFFER, backward_elements);  // part of the vertex array
    gl.BufferData(GL_ELEMENT_ARRAY_BUFFER, kUploadPoints * sizeof(GLuint), elements.data(),
                  GL_STATIC_DRAW);
  }
  const std::vector<Box> boxes = BlockBoxes(points);
  std::vector<GLint> firsts;
  std::vector<GLsizei> counts;
  std::vector<const void*> backward_offsets;
  for (size_t i = 0; i < tiles.size(); ++i) {
    const Tile& tile = tiles[i];
    const TileTargets& t = targets[i];
    const SplatProjection& p = projections[tile.view];
    // The runs of blocks that may land on the tile, in increasing index.
    const std::array<Plane, 5> planes = TilePlanes(p, tile);
    firsts.clear();
    counts.clear();
    for (size_t b = 0; b < boxes.size(); ++b) {
      if (Culled(planes, boxes[b])) continue;
      const GLint begin = static_cast<GLint>(b * kCullBlock);
      const GLsizei n = static_cast<GLsizei>(std::min<int64_t>(kCullBlock, count - begin));
      if (!firsts.empty() && firsts.back() + counts.back() == begin) {
        counts.back() += n;
      } else {
        firsts.push_back(begin);
        counts.push_back(n);
      }
    }
    if (firsts.empty()) continue;
    gl.Viewport(0, 0, tile.width, tile.height);
    if (!forward_only) {
      // Stencil 1 where the winner so far has an index >= the chunk's end.
      gl.BindFramebuffer(GL_FRAMEBUFFER, t.mask_framebuffer);
      const GLint zero = 0;
      gl.ClearBufferiv(GL_STENCIL, 0, &zero);
      gl.UseProgram(mask_program);
      gl.Uniform1i(kChunkEndLocation, static_cast<GLint>(first + count));
      gl.ActiveTexture(GL_TEXTURE0);
      gl.BindTexture(GL_TEXTURE_2D, t.index);
      gl.Disable(GL_DEPTH_TEST);
      gl.Enable(GL_STENCIL_TEST);
      gl.StencilFunc(GL_ALWAYS, 1, 0xFF);
      gl.StencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
      gl.BindVertexArray(empty_vertex_array);
      gl.DrawArrays(GL_TRIANGLES, 0, 3);
      gl.StencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
    }
    gl.BindFramebuffer(GL_FRAMEBUFFER, t.framebuffer);
    gl.UseProgram(splat_program);
    gl.Uniform1fv(kRotationLocation, 9, p.rotation.data());
    gl.Uniform3f(kTranslationLocation, p.translation[0], p.translation[1], p.translation[2]);
    gl.Uniform4f(kIntrinsicsLocation, p.fx, p.fy, p.cx, p.cy);
    gl.Uniform2i(kViewSizeLocation, p.width, p.height);
    gl.Uniform4i(kTileLocation, tile.x0, tile.y0, tile.width, tile.height);
    gl.Uniform1f(kNearLocation, p.near_z);
    gl.Uniform1f(kDepthScaleLocation, std::ldexp(1.0f, -depth_exponent));
    gl.Uniform1i(kFirstIndexLocation, static_cast<GLint>(first));
    gl.Uniform1i(kCountLandedLocation, 1);
    gl.BindVertexArray(points_vertex_array);
    gl.Enable(GL_DEPTH_TEST);
    gl.DepthFunc(GL_LESS);
    const GLsizei runs = static_cast<GLsizei>(firsts.size());
    if (forward_only) {
      gl.Disable(GL_STENCIL_TEST);
      gl.MultiDrawArrays(GL_POINTS, firsts.data(), counts.data(), runs);
      continue;
    }
    // Where the winner has a lower index: in increasing index, equal z keeps the first.
    gl.StencilFunc(GL_EQUAL, 0, 0xFF);
    gl.MultiDrawArrays(GL_POINTS, firsts.data(), counts.data(), runs);
    // Where it has a higher one: in decreasing index, equal z takes the last. Points [f, f + c)
    // lie backward from element kUploadPoints - f - c on. They land again: not counted twice.
    std::reverse(firsts.begin(), firsts.end());
    std::reverse(counts.begin(), counts.end());
    backward_offsets.clear();
    for (GLsizei r = 0; r < runs; ++r) {
      backward_offsets.push_back(reinterpret_cast<const void*>(
          (kUploadPoints - firsts[r] - counts[r]) * static_cast<int64_t>(sizeof(GLuint))));
    }
    gl.StencilFunc(GL_EQUAL, 1, 0xFF);
    gl.DepthFunc(GL_LEQUAL);
    gl.Uniform1i(kCountLandedLocation, 0);
    gl.MultiDrawElements(GL_POINTS, counts.data(), GL_UNSIGNED_INT, backward_offsets.data(), runs);
    gl.Disable(GL_STENCIL_TEST);
  }
}

void GlSplatter::Impl::ReadBack() {
  gl.PixelStorei(GL_PACK_ALIGNMENT, 1);
  for (size_t i = 0; i < tiles.size(); ++i) {
    const Tile& tile = tiles[i];
    SplatOutput& output = (*outputs)[tile.view];
    const size_t origin = static_cast<size_t>(tile.y0) * output.depth.width + tile.x0;
    gl.PixelStorei(GL_PACK_ROW_LENGTH, output.depth.width);
    gl.BindFramebuffer(GL_READ_FRAMEBUFFER, targets[i].framebuffer);
    gl.ReadBuffer(GL_COLOR_ATTACHMENT0);
    gl.ReadPixels(0, 0, tile.width, tile.height, GL_RGB, GL_UNSIGNED_BYTE,
                  output.rgb.pixels.data() + origin);
    gl.ReadBuffer(GL_COLOR_ATTACHMENT1);
    gl.ReadPixels(0, 0, tile.width, tile.height, GL_RED_INTEGER, GL_INT,
                  output.index.pixels.data() + origin);
    gl.ReadPixels(0, 0, tile.width, tile.height, GL_DEPTH_COMPONENT, GL_FLOAT,
                  output.depth.pixels.data() + origin);
  }
  gl.PixelStorei(GL_PACK_ROW_LENGTH, 0);
  CheckGl("reading back");

  // Scaled depth back to metres (exact: a power of two), sentinels and mask, rows in parallel.
  struct Rows {
    size_t view;
    int begin, end;
  };
  constexpr int kRowsPerItem = 64;
  std::vector<Rows> items;
  for (size_t v = 0; v < outputs->size(); ++v) {
    for (int y = 0; y < (*outputs)[v].depth.height; y += kRowsPerItem) {
      items.push_back({v, y, std::min((*outputs)[v].depth.height, y + kRowsPerItem)});
    }
  }
  const float unscale = std::ldexp(1.0f, depth_exponent);
  constexpr float kInf = std::numeric_limits<float>::infinity();
  std::atomic<int64_t> covered{0};
  ParallelFor(items.size(), ResolveThreads(options.threads), [&](size_t item) {
    SplatOutput& output = (*outputs)[items[item].view];
    const size_t begin = static_cast<size_t>(items[item].begin) * output.depth.width;
    const size_t end = static_cast<size_t>(items[item].end) * output.depth.width;
    int64_t real = 0;
    for (size_t k = begin; k < end; ++k) {
      const bool landed = output.index.pixels[k] >= 0;
      output.depth.pixels[k] = landed ? output.depth.pixels[k] * unscale : kInf;
      output.mask.pixels[k] = landed ? 1 : 0;
      real += landed;
    }
    covered += real;
  });
  summary.covered = covered;
}

GlSplatter::GlSplatter(GlContext context, const SplatOptions& options,
                       const GlSplatterOptions& gl_options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  gl_options.Check();
  Impl& impl = *impl_;
  impl.options = options;
  impl.gl_options = gl_options;
  if (context == GlContext::kOsMesa && !gl_options.egl_display.empty()) {
    throw std::invalid_argument("GlSplatter: an EGL display ('" + gl_options.egl_display +
                                "') for an OSMesa context");
  }
  impl.context = context == GlContext::kOsMesa ? internal::CreateOsMesaGl()
                                               : internal::CreateEglGl(gl_options.egl_display);
  internal::ScopedCurrent current(impl.context.get());
  GlFunctions& gl = impl.gl;
  gl.Load(*impl.context);
  const GLubyte* renderer = gl.GetString(GL_RENDERER);
  impl.renderer = impl.context->Description() + ": " +
                  (renderer != nullptr ? reinterpret_cast<const char*>(renderer) : "?");
  GLint major = 0, minor = 0;
  gl.GetIntegerv(GL_MAJOR_VERSION, &major);
  gl.GetIntegerv(GL_MINOR_VERSION, &minor);
  if (major < 4 || (major == 4 && minor < 5)) {
    throw std::runtime_error("GlSplatter (" + impl.renderer + "): OpenGL " + std::to_string(major) +
                             "." + std::to_string(minor) + ", not 4.5 core");
  }

  // The largest tile every part of GL takes.
  GLint limits[6] = {};
  gl.GetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &limits[0]);
  gl.GetIntegerv(GL_MAX_TEXTURE_SIZE, &limits[1]);
  gl.GetIntegerv(GL_MAX_VIEWPORT_DIMS, &limits[2]);  // two values
  gl.GetIntegerv(GL_MAX_FRAMEBUFFER_WIDTH, &limits[4]);
  gl.GetIntegerv(GL_MAX_FRAMEBUFFER_HEIGHT, &limits[5]);
  impl.max_tile_size = *std::min_element(std::begin(limits), std::end(limits));
  if (gl_options.max_tile_size > 0) {
    impl.max_tile_size = std::min(impl.max_tile_size, gl_options.max_tile_size);
  }
  if (impl.max_tile_size < 1) {
    throw std::runtime_error("GlSplatter (" + impl.renderer + "): no framebuffer size limits");
  }

  impl.splat_program =
      impl.CompileProgram("splat", shaders::kShader_splat_vert, shaders::kShader_splat_frag);
  impl.mask_program = impl.CompileProgram("higher_winner", shaders::kShader_fullscreen_vert,
                                          shaders::kShader_higher_winner_frag);

  gl.GenVertexArrays(1, &impl.empty_vertex_array);
  gl.GenVertexArrays(1, &impl.points_vertex_array);
  gl.BindVertexArray(impl.points_vertex_array);
  gl.GenBuffers(1, &impl.positions);
  gl.BindBuffer(GL_ARRAY_BUFFER, impl.positions);
  gl.VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, sizeof(Eigen::Vector3f), nullptr);
  gl.EnableVertexAttribArray(0);
  gl.GenBuffers(1, &impl.colors);
  gl.BindBuffer(GL_ARRAY_BUFFER, impl.colors);
  gl.VertexAttribPointer(1, 3, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(geom::Rgb8), nullptr);
  gl.EnableVertexAttribArray(1);
  gl.GenBuffers(1, &impl.landed_counter);
  gl.BindBuffer(GL_ATOMIC_COUNTER_BUFFER, impl.landed_counter);
  gl.BufferData(GL_ATOMIC_COUNTER_BUFFER, 2 * sizeof(GLuint), nullptr, GL_DYNAMIC_READ);
  gl.BindBufferBase(GL_ATOMIC_COUNTER_BUFFER, 0, impl.landed_counter);
  impl.CheckGl("setting up");
}

// The context goes with its objects.
GlSplatter::~GlSplatter() = default;

const std::string& GlSplatter::renderer() const { return impl_->renderer; }

void GlSplatter::Begin(std::span<const SplatView> views, std::vector<SplatOutput>* outputs) {
  Impl& impl = *impl_;
  if (outputs == nullptr) throw std::invalid_argument("GlSplatter::Begin: outputs is null");
  std::vector<SplatProjection> projections;
  projections.reserve(views.size());
  for (const SplatView& view : views) {
    projections.push_back(SplatProjection::FromView(view, impl.options.near_z));
  }
  std::vector<Tile> tiles;
  const int side = impl.max_tile_size;
  for (size_t v = 0; v < projections.size(); ++v) {
    const int w = projections[v].width, h = projections[v].height;
    for (int y0 = 0; y0 < h; y0 += side) {
      for (int x0 = 0; x0 < w; x0 += side) {
        tiles.push_back(
            {static_cast<int>(v), x0, y0, std::min(side, w - x0), std::min(side, h - y0)});
      }
    }
  }
  internal::ScopedCurrent current(impl.context.get());
  GlFunctions& gl = impl.gl;
  impl.in_frame = false;
  impl.MakeTargets(tiles);
  for (const TileTargets& t : impl.targets) {
    gl.BindFramebuffer(GL_FRAMEBUFFER, t.framebuffer);
    const GLfloat no_color[4] = {0, 0, 0, 0};
    const GLint no_index[4] = {-1, -1, -1, -1};
    gl.ClearBufferfv(GL_COLOR, 0, no_color);
    gl.ClearBufferiv(GL_COLOR, 1, no_index);
    gl.ClearBufferfi(GL_DEPTH_STENCIL, 0, 1.0f, 0);
  }
  const GLuint zeros[2] = {0, 0};
  gl.BindBuffer(GL_ATOMIC_COUNTER_BUFFER, impl.landed_counter);
  gl.BufferSubData(GL_ATOMIC_COUNTER_BUFFER, 0, sizeof(zeros), zeros);
  impl.CheckGl("starting a frame");

  outputs->resize(views.size());
  for (size_t v = 0; v < views.size(); ++v) {
    const int w = projections[v].width, h = projections[v].height;
    SplatOutput& output = (*outputs)[v];
    SizeImage(&output.rgb, w, h);
    SizeImage(&output.depth, w, h);
    SizeImage(&output.index, w, h);
    SizeImage(&output.mask, w, h);
  }
  // z * 2^-k is exact for z in [2^(k - 126), 2^k): from the near plane up.
  impl.depth_exponent = std::clamp(std::ilogb(impl.options.near_z) + 126, 64, 126);
  impl.projections = std::move(projections);
  impl.tiles = std::move(tiles);
  impl.outputs = outputs;
  impl.max_drawn_index = -1;
  impl.summary = SplatSummary();
  impl.in_frame = true;
}

void GlSplatter::Add(std::span<const Eigen::Vector3f> points_in_scan,
                     std::span<const geom::Rgb8> colors, int64_t first_index) {
  Impl& impl = *impl_;
  if (!impl.in_frame) throw std::logic_error("GlSplatter::Add outside Begin..Finish");
  if (colors.size() != points_in_scan.size()) {
    throw std::invalid_argument("GlSplatter::Add: " + std::to_string(points_in_scan.size()) +
                                " points but " + std::to_string(colors.size()) + " colours");
  }
  const int64_t n = static_cast<int64_t>(points_in_scan.size());
  if (first_index < 0 || first_index + n - 1 > std::numeric_limits<int32_t>::max()) {
    throw std::invalid_argument("GlSplatter::Add: point indices must lie in [0, 2^31 - 1]");
  }
  impl.summary.points += n;
  if (n == 0 || impl.tiles.empty()) return;
  internal::ScopedCurrent current(impl.context.get());
  GlFunctions& gl = impl.gl;
  for (int64_t begin = 0; begin < n; begin += kUploadPoints) {
    const int64_t count = std::min(kUploadPoints, n - begin);
    // Fresh storage each time, so that a GPU still drawing the last chunk need not be waited for.
    gl.BindBuffer(GL_ARRAY_BUFFER, impl.positions);
    gl.BufferData(GL_ARRAY_BUFFER, count * sizeof(Eigen::Vector3f), points_in_scan.data() + begin,
                  GL_STREAM_DRAW);
    gl.BindBuffer(GL_ARRAY_BUFFER, impl.colors);
    gl.BufferData(GL_ARRAY_BUFFER, count * sizeof(geom::Rgb8), colors.data() + begin,
                  GL_STREAM_DRAW);
    impl.DrawChunk(points_in_scan.subspan(begin, count), first_index + begin);
  }
  impl.CheckGl("drawing points");
}

SplatSummary GlSplatter::Finish() {
  Impl& impl = *impl_;
  if (!impl.in_frame) throw std::logic_error("GlSplatter::Finish without Begin");
  impl.in_frame = false;
  internal::ScopedCurrent current(impl.context.get());
  GlFunctions& gl = impl.gl;
  gl.MemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);  // the shaders' counts, for GetBufferSubData
  GLuint landed[2] = {0, 0};
  gl.BindBuffer(GL_ATOMIC_COUNTER_BUFFER, impl.landed_counter);
  gl.GetBufferSubData(GL_ATOMIC_COUNTER_BUFFER, 0, sizeof(landed), landed);
  impl.summary.landed = static_cast<int64_t>((static_cast<uint64_t>(landed[1]) << 32) | landed[0]);
  impl.ReadBack();
  impl.outputs = nullptr;
  return impl.summary;
}

std::vector<std::string> EglDisplays() { return internal::EglDisplays(); }

}  // namespace scanmerge::render
