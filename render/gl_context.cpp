#include "render/gl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/osmesa.h>

#include <algorithm>
#include <array>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace scanmerge::render::internal {

namespace {

// --- OSMesa ------------------------------------------------------------------------------------

class OsMesaGl : public OffscreenGl {
 public:
  OsMesaGl() {
    const int attributes[] = {OSMESA_FORMAT,
                              OSMESA_RGBA,
                              OSMESA_DEPTH_BITS,
                              0,
                              OSMESA_STENCIL_BITS,
                              0,
                              OSMESA_ACCUM_BITS,
                              0,
                              OSMESA_PROFILE,
                              OSMESA_CORE_PROFILE,
                              OSMESA_CONTEXT_MAJOR_VERSION,
                              4,
                              OSMESA_CONTEXT_MINOR_VERSION,
                              5,
                              0};
    context_ = OSMesaCreateContextAttribs(attributes, nullptr);
    if (context_ == nullptr) {
      throw std::runtime_error("OSMesa: no OpenGL 4.5 core context (OSMesaCreateContextAttribs)");
    }
  }
  ~OsMesaGl() override { OSMesaDestroyContext(context_); }

  void MakeCurrent() override {
    // OSMesa wants a colour buffer to make a context current; the splatter draws into its own
    // framebuffer objects, so one pixel does.
    if (!OSMesaMakeCurrent(context_, pixel_.data(), GL_UNSIGNED_BYTE, 1, 1)) {
      throw std::runtime_error("OSMesa: OSMesaMakeCurrent failed");
    }
  }
  void ReleaseCurrent() override { OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0); }
  GlProc GetProc(const char* name) const override {
    return reinterpret_cast<GlProc>(OSMesaGetProcAddress(name));
  }
  const std::string& Description() const override { return description_; }

 private:
  OSMesaContext context_ = nullptr;
  std::array<unsigned char, 4> pixel_{};
  std::string description_ = "OSMesa";
};

// --- EGL ---------------------------------------------------------------------------------------

bool HasExtension(const char* extensions, const char* name) {
  if (extensions == nullptr) return false;
  const size_t length = std::strlen(name);
  for (const char* p = extensions; (p = std::strstr(p, name)) != nullptr; p += length) {
    const bool starts = p == extensions || p[-1] == ' ';
    const bool ends = p[length] == '\0' || p[length] == ' ';
    if (starts && ends) return true;
  }
  return false;
}

std::string EglErrorName(EGLint error) {
  switch (error) {
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    default:
      return "EGL error " + std::to_string(error);
  }
}

// A display to try, in order of preference.
struct EglCandidate {
  EGLenum platform;
  void* native;
  std::string description;
};

std::vector<EglCandidate> EglCandidates() {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  std::vector<EglCandidate> hardware, software;
  if (HasExtension(client, "EGL_EXT_device_enumeration") &&
      HasExtension(client, "EGL_EXT_platform_device")) {
    auto query_devices =
        reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
    auto query_string = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(
        eglGetProcAddress("eglQueryDeviceStringEXT"));
    EGLint count = 0;
    if (query_devices != nullptr && query_string != nullptr && query_devices(0, nullptr, &count) &&
        count > 0) {
      std::vector<EGLDeviceEXT> devices(count);
      if (query_devices(count, devices.data(), &count)) {
        for (EGLint i = 0; i < count; ++i) {
          const char* extensions = query_string(devices[i], EGL_EXTENSIONS);
          std::string description = "EGL device " + std::to_string(i);
          if (HasExtension(extensions, "EGL_EXT_device_drm")) {
            if (const char* file = query_string(devices[i], EGL_DRM_DEVICE_FILE_EXT)) {
              description = std::string("EGL device ") + file;
            }
          }
          const bool is_software = HasExtension(extensions, "EGL_MESA_device_software");
          (is_software ? software : hardware)
              .push_back({EGL_PLATFORM_DEVICE_EXT, devices[i],
                          description + (is_software ? " (software)" : "")});
        }
      }
    }
  }
  std::vector<EglCandidate> candidates = std::move(hardware);
  if (HasExtension(client, "EGL_MESA_platform_surfaceless")) {
    candidates.push_back({EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, "EGL surfaceless"});
  }
  candidates.insert(candidates.end(), software.begin(), software.end());
  return candidates;
}

class EglGl : public OffscreenGl {
 public:
  // Throws std::runtime_error saying why the candidate gives no context. Displays are never
  // terminated: EGL does not count eglInitialize calls, and another context may live on the same
  // display.
  explicit EglGl(const EglCandidate& candidate) : description_(candidate.description) {
    auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
        eglGetProcAddress("eglGetPlatformDisplayEXT"));
    if (get_platform_display == nullptr) throw std::runtime_error("no eglGetPlatformDisplayEXT");
    display_ = get_platform_display(candidate.platform, candidate.native, nullptr);
    if (display_ == EGL_NO_DISPLAY) Fail("eglGetPlatformDisplayEXT");
    EGLint major = 0, minor = 0;
    if (!eglInitialize(display_, &major, &minor)) Fail("eglInitialize");
    const char* extensions = eglQueryString(display_, EGL_EXTENSIONS);
    if (!HasExtension(extensions, "EGL_KHR_surfaceless_context")) {
      throw std::runtime_error("no EGL_KHR_surfaceless_context");
    }
    if (!(major > 1 || minor >= 5) && !HasExtension(extensions, "EGL_KHR_create_context")) {
      throw std::runtime_error("neither EGL 1.5 nor EGL_KHR_create_context");
    }
    if (!eglBindAPI(EGL_OPENGL_API)) Fail("eglBindAPI(EGL_OPENGL_API)");
    EGLConfig config = nullptr;  // EGL_NO_CONFIG_KHR
    if (!HasExtension(extensions, "EGL_KHR_no_config_context")) {
      // No surface is ever made, so any OpenGL-capable config does.
      const EGLint config_attributes[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, 0,
                                          EGL_NONE};
      EGLint count = 0;
      if (!eglChooseConfig(display_, config_attributes, &config, 1, &count) || count < 1) {
        Fail("eglChooseConfig");
      }
    }
    const EGLint context_attributes[] = {EGL_CONTEXT_MAJOR_VERSION,
                                         4,
                                         EGL_CONTEXT_MINOR_VERSION,
                                         5,
                                         EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                         EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                         EGL_NONE};
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, context_attributes);
    if (context_ == EGL_NO_CONTEXT) Fail("eglCreateContext(OpenGL 4.5 core)");
  }
  ~EglGl() override {
    if (context_ != EGL_NO_CONTEXT) eglDestroyContext(display_, context_);
  }

  void MakeCurrent() override {
    if (!eglBindAPI(EGL_OPENGL_API) ||
        !eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) {
      throw std::runtime_error(description_ + ": eglMakeCurrent failed, " +
                               EglErrorName(eglGetError()));
    }
  }
  void ReleaseCurrent() override {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  }
  GlProc GetProc(const char* name) const override { return eglGetProcAddress(name); }
  const std::string& Description() const override { return description_; }

 private:
  [[noreturn]] static void Fail(const char* call) {
    throw std::runtime_error(std::string(call) + " failed, " + EglErrorName(eglGetError()));
  }

  EGLDisplay display_ = EGL_NO_DISPLAY;
  EGLContext context_ = EGL_NO_CONTEXT;
  std::string description_;
};

}  // namespace

std::unique_ptr<OffscreenGl> CreateOsMesaGl() { return std::make_unique<OsMesaGl>(); }

std::vector<std::string> EglDisplays() {
  std::vector<std::string> names;
  for (const EglCandidate& candidate : EglCandidates()) names.push_back(candidate.description);
  return names;
}

std::unique_ptr<OffscreenGl> CreateEglGl(const std::string& display) {
  std::vector<EglCandidate> candidates = EglCandidates();
  if (candidates.empty()) {
    throw std::runtime_error(
        "EGL: no device and no surfaceless platform (client extensions lack "
        "EGL_EXT_platform_device and EGL_MESA_platform_surfaceless)");
  }
  if (!display.empty()) {
    const auto chosen = std::find_if(
        candidates.begin(), candidates.end(),
        [&](const EglCandidate& candidate) { return candidate.description == display; });
    if (chosen == candidates.end()) {
      std::string names;
      for (const EglCandidate& candidate : candidates) {
        names += (names.empty() ? "" : ", ") + candidate.description;
      }
      throw std::runtime_error("EGL: no display '" + display + "' (there are: " + names + ")");
    }
    candidates = {*chosen};
  }
  std::string reasons;
  for (const EglCandidate& candidate : candidates) {
    try {
      return std::make_unique<EglGl>(candidate);
    } catch (const std::runtime_error& error) {
      reasons += (reasons.empty() ? "" : "; ") + candidate.description + ": " + error.what();
    }
  }
  throw std::runtime_error("EGL: no OpenGL 4.5 core context (" + reasons + ")");
}

}  // namespace scanmerge::render::internal
