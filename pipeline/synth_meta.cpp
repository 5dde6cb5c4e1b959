#include "pipeline/synth_meta.h"

#include <cmath>
#include <limits>
#include <set>

#include "geom/error.h"
#include "pipeline/json_io.h"
#include "render/image_io.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

std::string ViewKey(size_t i) { return "views[" + std::to_string(i) + "]"; }

const std::string& StringMember(const nlohmann::json& value, const char* key,
                                const std::string& file, const std::string& where) {
  const nlohmann::json& member = JsonMember(value, key, file, where);
  const std::string path = where.empty() ? key : where + "." + key;
  if (!member.is_string() || member.get_ref<const std::string&>().empty()) {
    throw Error(file, path, "expected a non-empty string");
  }
  return member.get_ref<const std::string&>();
}

int64_t CountMember(const nlohmann::json& value, const char* key, const std::string& file,
                    const std::string& where) {
  const nlohmann::json& member = JsonMember(value, key, file, where);
  const std::string path = where.empty() ? key : where + "." + key;
  if (!member.is_number_integer() || member.get<int64_t>() < 0) {
    throw Error(file, path, "expected an integer >= 0");
  }
  return member.get<int64_t>();
}

SynthView ViewFromJson(const nlohmann::json& value, const std::string& file,
                       const std::string& where) {
  SynthView view;
  view.name = StringMember(value, "name", file, where);
  const std::string& kind = StringMember(value, "kind", file, where);
  if (kind == "cube") {
    view.kind = SynthViewKind::kCube;
  } else if (kind == "aerial") {
    view.kind = SynthViewKind::kAerial;
  } else {
    throw Error(file, where + ".kind", "expected \"cube\" or \"aerial\", got \"" + kind + "\"");
  }
  const nlohmann::json& image = JsonMember(value, "image", file, where);
  if (view.kind == SynthViewKind::kAerial) {
    view.image = StringMember(value, "image", file, where);
  } else if (!image.is_null()) {
    throw Error(file, where + ".image", "expected null for a cube face");
  }
  view.camera = CameraFromJson(JsonMember(value, "camera", file, where), file, where + ".camera");
  if (view.camera.HasDistortion()) {
    throw Error(file, where + ".camera.model", "expected SIMPLE_PINHOLE or PINHOLE");
  }
  if (!(view.camera.FocalX() > 0.0 && view.camera.FocalY() > 0.0)) {
    throw Error(file, where + ".camera.params", "expected focal lengths > 0");
  }
  constexpr uint64_t kMaxSide = uint64_t{1} << 20;
  if (view.camera.width > kMaxSide || view.camera.height > kMaxSide) {
    throw Error(file, where + ".camera", "expected sides of at most 2^20 pixels");
  }
  view.cam_from_scan = RigidFromJson(JsonMember(value, "cam_from_scan", file, where), file,
                                     where + ".cam_from_scan");
  view.covered = CountMember(value, "covered", file, where);
  view.filled = CountMember(value, "filled", file, where);
  const uint64_t pixels = view.camera.width * view.camera.height;
  if (static_cast<uint64_t>(view.covered) + static_cast<uint64_t>(view.filled) > pixels) {
    throw Error(file, where, "covered + filled exceeds the view's pixels");
  }
  return view;
}

// Fails with the file and pixel of the first offence.
[[noreturn]] void BadPixel(const fs::path& file, int x, int y, const std::string& what) {
  throw Error(file.string(), "pixel (" + std::to_string(x) + ", " + std::to_string(y) + ")", what);
}

}  // namespace

std::string_view SynthViewKindName(SynthViewKind kind) {
  return kind == SynthViewKind::kCube ? "cube" : "aerial";
}

const SynthView* SynthMeta::Find(std::string_view name) const {
  for (const SynthView& view : views) {
    if (view.name == name) return &view;
  }
  return nullptr;
}

void WriteSynthMeta(const fs::path& path, const SynthMeta& meta) {
  nlohmann::json views = nlohmann::json::array();
  for (const SynthView& view : meta.views) {
    views.push_back({{"name", view.name},
                     {"kind", SynthViewKindName(view.kind)},
                     {"image", view.image ? nlohmann::json(*view.image) : nlohmann::json()},
                     {"camera", CameraToJson(view.camera)},
                     {"cam_from_scan", RigidToJson(view.cam_from_scan)},
                     {"covered", view.covered},
                     {"filled", view.filled}});
  }
  WriteJsonFile(path, {{"format", kSynthMetaFormat},
                       {"scan", meta.scan},
                       {"backend", meta.backend},
                       {"points", meta.points},
                       {"views", views},
                       {"notes", meta.notes}});
}

SynthMeta ReadSynthMeta(const fs::path& path) {
  const std::string file = path.string();
  const nlohmann::json root = ReadJsonFile(path);
  if (!root.is_object()) throw Error(file, "(root)", "expected an object");
  const nlohmann::json& format = JsonMember(root, "format", file, "");
  if (!format.is_string() || format.get<std::string>() != kSynthMetaFormat) {
    throw Error(file, "format", "expected \"" + std::string(kSynthMetaFormat) + "\"");
  }
  SynthMeta meta;
  meta.scan = StringMember(root, "scan", file, "");
  meta.backend = StringMember(root, "backend", file, "");
  meta.points = CountMember(root, "points", file, "");
  const nlohmann::json& views = JsonMember(root, "views", file, "");
  if (!views.is_array()) throw Error(file, "views", "expected an array");
  std::set<std::string> names;
  for (size_t i = 0; i < views.size(); ++i) {
    SynthView view = ViewFromJson(views[i], file, ViewKey(i));
    if (!names.insert(view.name).second) {
      throw Error(file, ViewKey(i) + ".name", "repeats view \"" + view.name + "\"");
    }
    meta.views.push_back(std::move(view));
  }
  if (const auto it = root.find("notes"); it != root.end()) {
    if (!it->is_array()) throw Error(file, "notes", "expected an array of strings");
    for (size_t i = 0; i < it->size(); ++i) {
      if (!(*it)[i].is_string()) {
        throw Error(file, "notes[" + std::to_string(i) + "]", "expected a string");
      }
      meta.notes.push_back((*it)[i].get<std::string>());
    }
  }
  return meta;
}

SynthViewFiles SynthViewPaths(const fs::path& scan_folder, std::string_view view) {
  const std::string name(view);
  return {scan_folder / (name + ".png"), scan_folder / (name + ".depth.exr"),
          scan_folder / (name + ".index.exr"), scan_folder / (name + ".mask.png")};
}

void WriteSynthViewImages(const fs::path& scan_folder, std::string_view view,
                          const render::SplatOutput& output) {
  const SynthViewFiles files = SynthViewPaths(scan_folder, view);
  render::Image<uint8_t> mask(output.mask.width, output.mask.height, 0);
  for (size_t i = 0; i < mask.pixels.size(); ++i) mask.pixels[i] = output.mask.pixels[i] ? 255 : 0;
  render::WriteImage(files.rgb.string(), output.rgb);
  render::WriteImage(files.depth.string(), output.depth);
  render::WriteIndexImage(files.index.string(), output.index);
  render::WriteImage(files.mask.string(), mask);
}

render::SplatOutput LoadSynthView(const fs::path& scan_folder, const SynthMeta& meta,
                                  const SynthView& view) {
  const SynthViewFiles files = SynthViewPaths(scan_folder, view.name);
  const int width = static_cast<int>(view.camera.width);
  const int height = static_cast<int>(view.camera.height);
  auto check_size = [&](const fs::path& file, int w, int h) {
    if (w != width || h != height) {
      throw Error(file.string(), "",
                  "is " + std::to_string(w) + " x " + std::to_string(h) + ", the view's camera " +
                      std::to_string(width) + " x " + std::to_string(height));
    }
  };
  render::SplatOutput output;
  output.rgb = render::ReadColorImage(files.rgb.string());
  check_size(files.rgb, output.rgb.width, output.rgb.height);
  output.depth = render::ReadFloatImage(files.depth.string());
  check_size(files.depth, output.depth.width, output.depth.height);
  output.index = render::ReadIndexImage(files.index.string());
  check_size(files.index, output.index.width, output.index.height);
  const render::Image<geom::Rgb8> mask = render::ReadColorImage(files.mask.string());
  check_size(files.mask, mask.width, mask.height);

  output.mask = render::Image<uint8_t>(width, height, 0);
  int64_t real = 0, filled = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const uint8_t m = mask(x, y)[0];
      if (m != 0 && m != 255) BadPixel(files.mask, x, y, "expected a mask value of 0 or 255");
      const float z = output.depth(x, y);
      const int32_t index = output.index(x, y);
      const bool empty = z == std::numeric_limits<float>::infinity();
      if (!empty && !(std::isfinite(z) && z > 0.0f)) {
        BadPixel(files.depth, x, y, "expected a depth > 0 or +inf");
      }
      if (index < -1 || index >= meta.points) {
        BadPixel(files.index, x, y,
                 "index " + std::to_string(index) + " is not a point of the scan's " +
                     std::to_string(meta.points));
      }
      if ((index == -1) != empty) {
        BadPixel(files.index, x, y, "expected no point exactly where the depth is +inf");
      }
      if (m == 255) {
        if (empty) BadPixel(files.mask, x, y, "a real pixel without a point");
        output.mask(x, y) = 1;
        ++real;
      } else if (!empty) {
        ++filled;
      }
    }
  }
  if (real != view.covered || filled != view.filled) {
    throw Error(files.mask.string(), "",
                "holds " + std::to_string(real) + " real and " + std::to_string(filled) +
                    " filled pixels, meta.json says " + std::to_string(view.covered) + " and " +
                    std::to_string(view.filled));
  }
  return output;
}

}  // namespace scanmerge::pipeline
