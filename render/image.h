// A row-major image of one value type per pixel: pixel (x, y) is pixels[y * width + x]. Colour is
// Image<geom::Rgb8>, depth Image<float> (+inf where nothing was seen), indices Image<int32_t> (-1:
// none).
#pragma once

#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

namespace scanmerge::render {

// Allocates on 64-byte boundaries, so that the rows of an image whose row size is a multiple of 64
// bytes (a 3840-pixel face of any pixel type) start on cache lines: the CPU splatter streams whole
// tile rows out, and a non-temporal store to part of a line costs a read of the rest.
template <typename T>
struct CacheLineAllocator {
  using value_type = T;
  static constexpr std::align_val_t kAlignment{64};

  CacheLineAllocator() = default;
  template <typename U>
  CacheLineAllocator(const CacheLineAllocator<U>&) {}  // NOLINT: the allocator concept's rebind

  T* allocate(size_t n) { return static_cast<T*>(::operator new(n * sizeof(T), kAlignment)); }
  void deallocate(T* p, size_t) { ::operator delete(p, kAlignment); }
  template <typename U>
  bool operator==(const CacheLineAllocator<U>&) const {
    return true;
  }
};

template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  std::vector<T, CacheLineAllocator<T>> pixels;

  Image() = default;
  Image(int w, int h, const T& fill)
      : width(w), height(h), pixels(static_cast<size_t>(w) * h, fill) {}

  bool empty() const { return pixels.empty(); }
  size_t size() const { return pixels.size(); }
  T& operator()(int x, int y) { return pixels[static_cast<size_t>(y) * width + x]; }
  const T& operator()(int x, int y) const { return pixels[static_cast<size_t>(y) * width + x]; }
};

}  // namespace scanmerge::render
