#include "render/hole_fill.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

#include "render/parallel.h"

namespace scanmerge::render {

namespace {

constexpr int32_t kNone = -1;

// During the column pass the index of a pixel that is not real holds the nearest real row of its
// column within reach as -2 - row, or kNone.
int32_t EncodeRow(int32_t row) { return -2 - row; }
int32_t DecodeRow(int32_t code) { return -2 - code; }

struct Limits {
  int32_t rows;     // largest vertical distance worth keeping
  int64_t squared;  // largest squared distance filled
};

// For columns [x0, x1): the nearest real row above each pixel, then the nearer of that and the one
// below (the one above on a tie), encoded into the index of pixels that are not real. Branch-free,
// so that it vectorizes: real and missing pixels mix at random.
void ColumnPass(const Limits& limits, int x0, int x1, SplatOutput* output) {
  const int width = output->mask.width, height = output->mask.height;
  constexpr int32_t kFar = 1 << 30;  // a row no distance limit reaches
  std::vector<int32_t> nearest(x1 - x0, -kFar);
  int32_t* near_row = nearest.data() - x0;
  for (int y = 0; y < height; ++y) {
    const uint8_t* mask = &output->mask.pixels[static_cast<size_t>(y) * width];
    int32_t* index = &output->index.pixels[static_cast<size_t>(y) * width];
    for (int x = x0; x < x1; ++x) {
      const int32_t above = mask[x] ? y : near_row[x];
      near_row[x] = above;
      const int32_t code = y - above <= limits.rows ? EncodeRow(above) : kNone;
      index[x] = mask[x] ? index[x] : code;
    }
  }
  std::fill(nearest.begin(), nearest.end(), kFar);
  for (int y = height - 1; y >= 0; --y) {
    const uint8_t* mask = &output->mask.pixels[static_cast<size_t>(y) * width];
    int32_t* index = &output->index.pixels[static_cast<size_t>(y) * width];
    for (int x = x0; x < x1; ++x) {
      const int32_t below = mask[x] ? y : near_row[x];
      near_row[x] = below;
      const int32_t above_distance = index[x] == kNone ? kFar : y - DecodeRow(index[x]);
      const bool take_below = !mask[x] && below - y <= limits.rows && below - y < above_distance;
      index[x] = take_below ? EncodeRow(below) : index[x];
    }
  }
}

// The lower envelope of one row's parabolas f(x') + (x - x')^2, x' increasing. Parabola k is the
// minimum, ties going to the smaller x', on the integers x with s_k < x <= s_(k+1), where s_k is
// where it starts to beat parabola k - 1, kept as the exact fraction numerator / denominator.
struct Envelope {
  std::vector<int32_t> column;  // x'
  std::vector<int32_t> row;     // the real pixel's row in column x'
  std::vector<int64_t> value;   // f(x') = (y - row)^2
  std::vector<int64_t> numerator;
  std::vector<int64_t> denominator;
  explicit Envelope(int width)
      : column(width), row(width), value(width), numerator(width + 1), denominator(width + 1) {}
};

// Fills row y from the column pass's codes; returns the pixels filled and left empty. Sides are at
// most 2^20, so |numerator| < 2^41, denominator <= 2^21 and their cross products fit in 63 bits.
std::pair<int64_t, int64_t> RowPass(const Limits& limits, int y, Envelope* envelope,
                                    SplatOutput* output) {
  const int width = output->mask.width;
  const size_t row_begin = static_cast<size_t>(y) * width;
  const uint8_t* mask = &output->mask.pixels[row_begin];
  int32_t* index = &output->index.pixels[row_begin];
  int32_t* column = envelope->column.data();
  int32_t* source_row = envelope->row.data();
  int64_t* value = envelope->value.data();
  int64_t* numerator = envelope->numerator.data();
  int64_t* denominator = envelope->denominator.data();
  // Parabola 0 starts at -infinity, -1 / 0: it compares below everything and is never popped.
  numerator[0] = -1;
  denominator[0] = 0;
  int top = -1;
  for (int32_t q = 0; q < width; ++q) {
    const bool real = mask[q];
    if (!real && index[q] == kNone) continue;
    const int32_t real_row = real ? y : DecodeRow(index[q]);
    const int64_t dy = y - real_row;
    const int64_t f = dy * dy;
    // q beats the top parabola p strictly for x > s = ((f_q + q^2) - (f_p + p^2)) / (2 (q - p));
    // p has nothing left, and goes, when s <= s_p.
    int64_t n = 0, d = 0;
    auto nothing_left = [&] {
      const int64_t p = column[top];
      n = (f + int64_t{q} * q) - (value[top] + p * p);
      d = 2 * (q - p);
      return n * denominator[top] <= numerator[top] * d;
    };
    if (top >= 0) {
      while (nothing_left()) --top;
    }
    ++top;
    column[top] = q;
    source_row[top] = real_row;
    value[top] = f;
    if (top > 0) {
      numerator[top] = n;
      denominator[top] = d;
    }
  }
  // Past the last parabola: a start nothing reaches, so the walk below needs no bound.
  numerator[top + 1] = std::numeric_limits<int64_t>::max();
  denominator[top + 1] = 1;

  float* depth = &output->depth.pixels[row_begin];
  geom::Rgb8* rgb = &output->rgb.pixels[row_begin];
  if (top < 0) {  // nothing within reach of this row
    std::fill_n(index, width, -1);
    std::fill_n(depth, width, std::numeric_limits<float>::infinity());
    std::fill_n(rgb, width, geom::Rgb8{0, 0, 0});
    return {0, width};
  }
  // A real pixel is its own nearest (the only one at distance 0), so it copies itself: no branch
  // on the mask.
  int64_t reached = 0;
  int k = 0;
  auto passed = [&](int64_t x) { return numerator[k + 1] < x * denominator[k + 1]; };
  for (int x = 0; x < width; ++x) {
    while (passed(x)) ++k;
    const int64_t dx = x - column[k];
    if (dx * dx + value[k] <= limits.squared) {
      const size_t from = static_cast<size_t>(source_row[k]) * width + column[k];
      index[x] = output->index.pixels[from];
      depth[x] = output->depth.pixels[from];
      rgb[x] = output->rgb.pixels[from];
      ++reached;
    } else {
      index[x] = -1;
      depth[x] = std::numeric_limits<float>::infinity();
      rgb[x] = geom::Rgb8{0, 0, 0};
    }
  }
  int64_t real = 0;
  for (int x = 0; x < width; ++x) real += mask[x];
  return {reached - real, width - reached};
}

}  // namespace

void HoleFillOptions::Check() const {
  if (!(max_radius >= 0.0f))
    throw std::invalid_argument("HoleFillOptions: max_radius must be >= 0");
  if (threads < 0) throw std::invalid_argument("HoleFillOptions: threads must be >= 0");
}

HoleFillSummary FillHoles(const HoleFillOptions& options, SplatOutput* output) {
  options.Check();
  const int width = output->mask.width, height = output->mask.height;
  const size_t n = static_cast<size_t>(width) * height;
  auto fits = [&](int w, int h, size_t size) { return w == width && h == height && size == n; };
  if (!fits(output->rgb.width, output->rgb.height, output->rgb.pixels.size()) ||
      !fits(output->depth.width, output->depth.height, output->depth.pixels.size()) ||
      !fits(output->index.width, output->index.height, output->index.pixels.size()) ||
      output->mask.pixels.size() != n) {
    throw std::invalid_argument("FillHoles: the images of the output differ in size");
  }
  constexpr int kMaxSide = 1 << 20;
  if (width > kMaxSide || height > kMaxSide) {
    throw std::invalid_argument("FillHoles: images must be at most 2^20 pixels wide and high");
  }
  HoleFillSummary summary;
  if (n == 0) return summary;

  // Distances beyond the image's diagonal never matter, so they cap an infinite radius.
  const double diagonal_squared =
      static_cast<double>(width) * width + static_cast<double>(height) * height;
  const double radius = options.max_radius;
  const Limits limits{
      static_cast<int32_t>(std::min<double>(std::floor(radius), height)),
      static_cast<int64_t>(std::min(std::floor(radius * radius), diagonal_squared))};

  const int threads = ResolveThreads(options.threads);
  const int column_threads = std::min(threads, width);
  RunThreads(column_threads, [&](int t) {
    const int x0 = static_cast<int>(static_cast<int64_t>(width) * t / column_threads);
    const int x1 = static_cast<int>(static_cast<int64_t>(width) * (t + 1) / column_threads);
    ColumnPass(limits, x0, x1, output);
  });

  constexpr int kRowsPerGrab = 16;
  std::atomic<int> next{0};
  std::vector<HoleFillSummary> counts(threads);
  RunThreads(std::min(threads, height), [&](int t) {
    Envelope envelope(width);
    for (int begin = next.fetch_add(kRowsPerGrab); begin < height;
         begin = next.fetch_add(kRowsPerGrab)) {
      for (int y = begin; y < std::min(height, begin + kRowsPerGrab); ++y) {
        const auto [filled, empty] = RowPass(limits, y, &envelope, output);
        counts[t].filled += filled;
        counts[t].empty += empty;
      }
    }
  });
  for (const HoleFillSummary& count : counts) {
    summary.filled += count.filled;
    summary.empty += count.empty;
  }
  summary.real = static_cast<int64_t>(n) - summary.filled - summary.empty;
  return summary;
}

}  // namespace scanmerge::render
