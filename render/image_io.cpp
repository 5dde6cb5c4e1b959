#include "render/image_io.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <sstream>

#include <OpenImageIO/imageio.h>

#include "geom/error.h"

namespace scanmerge::render {
namespace {

namespace fs = std::filesystem;

// OpenImageIO picks the format by the extension, so the temp file keeps it:
// "dir/.name.tmp.PID.N.ext".
std::string TempPath(const std::string& path) {
  static std::atomic<uint64_t> counter{0};
  const fs::path p(path);
  std::string name = ".";
  name.append(p.stem().string()).append(".tmp.").append(std::to_string(::getpid()));
  name.append(".").append(std::to_string(counter++)).append(p.extension().string());
  return (p.parent_path() / name).string();
}

void Write(const std::string& path, int width, int height, int channels, OIIO::TypeDesc type,
           const void* data, bool zip) {
  if (width <= 0 || height <= 0) throw Error(path, "", "refusing to write an empty image");
  const fs::path parent = fs::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty()) fs::create_directories(parent, ec);
  auto out = OIIO::ImageOutput::create(path);
  if (!out) throw Error(path, "", "no image writer for this extension: " + OIIO::geterror());
  OIIO::ImageSpec spec(width, height, channels, type);
  if (zip) spec.attribute("compression", "zip");
  // OpenEXR files get the time of writing (capDate) unless told otherwise: an empty one keeps the
  // same inputs giving the same bytes.
  spec.attribute("DateTime", "");
  // zlib level 1 instead of 6: a third of the time on noisy renders (the synthetic world writes
  // thousands), files about 5 % larger, the same pixels.
  spec.attribute("png:compressionLevel", 1);
  const std::string temp = TempPath(path);
  if (!out->open(temp, spec) || !out->write_image(type, data) || !out->close()) {
    const std::string why = out->geterror();
    std::remove(temp.c_str());
    throw Error(path, "", "cannot write image: " + why);
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    std::remove(temp.c_str());
    throw Error(path, "", "cannot rename the finished image into place");
  }
}

// A PNG cut short (an interrupted copy) is found here, by walking its chunk headers to IEND, and
// named with the byte where it ends: libpng, reading it, prints a line of its own on stderr before
// OpenImageIO reports the error. Files that are not PNG are left to OpenImageIO.
void CheckPngIsWhole(const std::string& path) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) return;  // Open() reports it
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> closer(file, &std::fclose);
  static constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  unsigned char header[8];
  if (std::fread(header, 1, 8, file) != 8 || std::memcmp(header, kSignature, 8) != 0) return;
  const uint64_t size = fs::file_size(path);
  uint64_t at = 8;
  while (true) {
    if (std::fseek(file, static_cast<long>(at), SEEK_SET) != 0 ||
        std::fread(header, 1, 8, file) != 8) {
      throw Error(path, "byte " + std::to_string(at),
                  "truncated PNG: the file ends (" + std::to_string(size) +
                      " bytes) where a chunk should start, before IEND");
    }
    const uint64_t length = (uint64_t{header[0]} << 24) | (uint64_t{header[1]} << 16) |
                            (uint64_t{header[2]} << 8) | uint64_t{header[3]};
    const std::string type(reinterpret_cast<const char*>(header + 4), 4);
    if (at + 12 + length > size) {
      throw Error(path, "byte " + std::to_string(at),
                  "truncated PNG: its " + type + " chunk needs " + std::to_string(length + 12) +
                      " bytes, the file ends " + std::to_string(size - at) + " bytes on");
    }
    if (type == "IEND") return;
    at += 12 + length;
  }
}

std::unique_ptr<OIIO::ImageInput> Open(const std::string& path) {
  if (!fs::is_regular_file(path)) throw Error(path, "", "image file does not exist");
  CheckPngIsWhole(path);
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw Error(path, "", "cannot read image: " + OIIO::geterror());
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0)
    throw Error(path, "", "image is empty");
  return in;
}

// Decodes channels [0, channels) as `type` into `data`, replicating channel 0 for grey input.
void Decode(const std::string& path, OIIO::ImageInput& in, int channels, OIIO::TypeDesc type,
            void* data) {
  const int have = in.spec().nchannels;
  const int take = std::min(have, channels);
  const size_t elem = type.size();
  const OIIO::stride_t xstride = static_cast<OIIO::stride_t>(channels * elem);
  // One thread, and every message taken on failure: OIIO prints what is left pending when the
  // process exits, after the error line (a truncated PNG did).
  in.threads(1);
  if (!in.read_image(0, 0, 0, take, type, data, xstride)) {
    std::string why;
    std::istringstream lines(in.geterror() + "\n" + OIIO::geterror());
    for (std::string line; std::getline(lines, line);) {
      if (!line.empty()) why += (why.empty() ? "" : "; ") + line;
    }
    throw Error(path, "", "cannot decode image: " + why);
  }
  if (take < channels) {
    auto* bytes = static_cast<unsigned char*>(data);
    const size_t n = static_cast<size_t>(in.spec().width) * in.spec().height;
    for (size_t i = 0; i < n; ++i) {
      for (int c = take; c < channels; ++c)
        std::memcpy(bytes + (i * channels + c) * elem, bytes + i * channels * elem, elem);
    }
  }
}

}  // namespace

void WriteImage(const std::string& path, const Image<geom::Rgb8>& image) {
  Write(path, image.width, image.height, 3, OIIO::TypeDesc::UINT8, image.pixels.data(), false);
}

void WriteImage(const std::string& path, const Image<uint8_t>& image) {
  Write(path, image.width, image.height, 1, OIIO::TypeDesc::UINT8, image.pixels.data(), false);
}

void WriteImage(const std::string& path, const Image<float>& image) {
  Write(path, image.width, image.height, 1, OIIO::TypeDesc::FLOAT, image.pixels.data(), true);
}

void WriteIndexImage(const std::string& path, const Image<int32_t>& image) {
  std::vector<uint32_t> shifted(image.pixels.size());
  for (size_t i = 0; i < shifted.size(); ++i)
    shifted[i] = static_cast<uint32_t>(image.pixels[i]) + 1u;
  Write(path, image.width, image.height, 1, OIIO::TypeDesc::UINT32, shifted.data(), true);
}

Image<geom::Rgb8> ReadColorImage(const std::string& path) {
  auto in = Open(path);
  Image<geom::Rgb8> image(in->spec().width, in->spec().height, geom::Rgb8{0, 0, 0});
  Decode(path, *in, 3, OIIO::TypeDesc::UINT8, image.pixels.data());
  return image;
}

Image<float> ReadFloatImage(const std::string& path) {
  auto in = Open(path);
  Image<float> image(in->spec().width, in->spec().height, 0.0f);
  Decode(path, *in, 1, OIIO::TypeDesc::FLOAT, image.pixels.data());
  return image;
}

Image<int32_t> ReadIndexImage(const std::string& path) {
  auto in = Open(path);
  Image<uint32_t> shifted(in->spec().width, in->spec().height, 0u);
  Decode(path, *in, 1, OIIO::TypeDesc::UINT32, shifted.pixels.data());
  Image<int32_t> image(shifted.width, shifted.height, -1);
  for (size_t i = 0; i < image.pixels.size(); ++i)
    image.pixels[i] = static_cast<int32_t>(shifted.pixels[i] - 1u);
  return image;
}

void ReadImageSize(const std::string& path, int* width, int* height) {
  auto in = Open(path);
  *width = in->spec().width;
  *height = in->spec().height;
}

}  // namespace scanmerge::render
