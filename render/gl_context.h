// Offscreen OpenGL 4.5 core contexts for the GL splatter, through OSMesa or EGL. Internal to
// render/: no GL, OSMesa or EGL header comes in through here (DESIGN.md), and nothing outside
// render/ includes it.
//
// GL entry points are loaded through the context's own GetProcAddress, never linked: OSMesa and
// the EGL vendor (Mesa, or a GPU's driver behind libglvnd) each hand out the functions that reach
// their contexts, so that both can live in one process.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace scanmerge::render::internal {

using GlProc = void (*)();

class OffscreenGl {
 public:
  virtual ~OffscreenGl() = default;

  // Makes the context current on the calling thread, without a window or surface: rendering goes
  // to framebuffer objects. Throws std::runtime_error when the driver refuses.
  virtual void MakeCurrent() = 0;
  // Leaves no context current on the calling thread.
  virtual void ReleaseCurrent() = 0;
  // The entry point of a GL function by name ("glDrawArrays"); nullptr when there is none.
  virtual GlProc GetProc(const char* name) const = 0;
  // How the context was made: "OSMesa", "EGL device /dev/dri/renderD128", "EGL surfaceless".
  virtual const std::string& Description() const = 0;
};

// An OSMesa context (Mesa's llvmpipe here). Throws std::runtime_error saying why when none can be
// made.
std::unique_ptr<OffscreenGl> CreateOsMesaGl();

// The EGL displays there are, in the order CreateEglGl tries them: hardware devices (a GPU, "EGL
// device /dev/dri/renderD128"), Mesa's surfaceless platform ("EGL surfaceless"), software devices
// ("EGL device 0 (software)").
std::vector<std::string> EglDisplays();

// An EGL context without surfaces. With `display` empty, on the first of EglDisplays() that gives
// one, and std::runtime_error listing what each answered when none does; else on that display
// alone, and std::runtime_error naming the displays there are when none has that name.
std::unique_ptr<OffscreenGl> CreateEglGl(const std::string& display = "");

// Makes a context current for a scope and releases it at the end, so that a thread holds no
// context between calls and splatters of both kinds can take turns on one thread.
class ScopedCurrent {
 public:
  explicit ScopedCurrent(OffscreenGl* gl) : gl_(gl) { gl_->MakeCurrent(); }
  ~ScopedCurrent() { gl_->ReleaseCurrent(); }
  ScopedCurrent(const ScopedCurrent&) = delete;
  ScopedCurrent& operator=(const ScopedCurrent&) = delete;

 private:
  OffscreenGl* gl_;
};

}  // namespace scanmerge::render::internal
