// A row-major image of one value type per pixel: pixel (x, y) is pixels[y * width + x]. Colour is
// Image<geom::Rgb8>, depth Image<float> (+inf where nothing was seen), indices Image<int32_t> (-1:
// none).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace scanmerge::render {

template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T> pixels;

  Image() = default;
  Image(int w, int h, const T& fill)
      : width(w), height(h), pixels(static_cast<size_t>(w) * h, fill) {}

  bool empty() const { return pixels.empty(); }
  size_t size() const { return pixels.size(); }
  T& operator()(int x, int y) { return pixels[static_cast<size_t>(y) * width + x]; }
  const T& operator()(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
};

}  // namespace scanmerge::render
