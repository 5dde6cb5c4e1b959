#include "render/image_diff.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "geom/atomic_file.h"
#include "geom/error.h"
#include "geom/json.h"
#include "render/image_io.h"

namespace scanmerge::render {
namespace {

constexpr geom::Rgb8 kFailColor = {255, 0, 255};
constexpr geom::Rgb8 kBothMissColor = {40, 40, 40};

void CheckThreshold(double threshold) {
  if (!(threshold >= 0.0 && std::isfinite(threshold))) {
    throw std::invalid_argument("image diff: pixel threshold must be finite and >= 0");
  }
}

template <typename A, typename B>
void CheckSizes(const Image<A>& a, const Image<B>& b) {
  if (a.empty() || b.empty()) throw std::invalid_argument("image diff: empty image");
  if (a.width != b.width || a.height != b.height) {
    throw std::invalid_argument("image diff: sizes differ (" + std::to_string(a.width) + "x" +
                                std::to_string(a.height) + " vs " + std::to_string(b.width) + "x" +
                                std::to_string(b.height) + ")");
  }
}

geom::Rgb8 Shade(double difference, double full_scale) {
  if (difference == 0.0) return {0, 0, 0};
  return HeatColor(difference / full_scale);
}

std::string Number(double value) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.6g", value);
  return text;
}

const char* KindName(DiffKind kind) { return kind == DiffKind::kColor ? "color" : "depth"; }

// The checks and the summary's sizes that both kinds start with; the diff image starts black.
template <typename T>
ImageDiffSummary StartDiff(DiffKind kind, const Image<T>& a, const Image<T>& b,
                           double pixel_threshold, Image<geom::Rgb8>* diff) {
  CheckSizes(a, b);
  CheckThreshold(pixel_threshold);
  ImageDiffSummary summary;
  summary.kind = kind;
  summary.width = a.width;
  summary.height = a.height;
  summary.pixels = static_cast<int64_t>(a.size());
  if (diff != nullptr) *diff = Image<geom::Rgb8>(a.width, a.height, {0, 0, 0});
  return summary;
}

}  // namespace

void ImageTolerance::Check() const {
  auto check = [](double value, const char* name) {
    if (!(value >= 0.0 && std::isfinite(value))) {
      throw std::invalid_argument(std::string("ImageTolerance: ") + name +
                                  " must be finite and >= 0");
    }
  };
  check(pixel_threshold, "pixel_threshold");
  check(max_failing_fraction, "max_failing_fraction");
  if (max_mae) check(*max_mae, "max_mae");
  if (max_abs) check(*max_abs, "max_abs");
  if (min_psnr) check(*min_psnr, "min_psnr");
  if (max_hit_miss_fraction) check(*max_hit_miss_fraction, "max_hit_miss_fraction");
}

std::string ImageDiffSummary::ToString() const {
  std::string text = std::string(KindName(kind)) + " " + std::to_string(width) + "x" +
                     std::to_string(height) + ": MAE " + Number(mae) + ", PSNR " +
                     (std::isinf(psnr) ? std::string("inf") : Number(psnr)) + " dB, max " +
                     Number(max_abs) + ", failing " + Number(100.0 * failing_fraction) + " % (" +
                     std::to_string(failing_pixels) + " of " + std::to_string(pixels) + " px)";
  if (kind == DiffKind::kDepth) {
    text += ", hit/miss " + std::to_string(hit_miss) + " px (" + Number(100.0 * hit_miss_fraction) +
            " %), both hit " + std::to_string(both_hit) + " px";
  }
  return text;
}

ImageDiffSummary DiffColorImages(const Image<geom::Rgb8>& a, const Image<geom::Rgb8>& b,
                                 double pixel_threshold, Image<geom::Rgb8>* diff) {
  ImageDiffSummary summary = StartDiff(DiffKind::kColor, a, b, pixel_threshold, diff);
  const double full_scale = std::max(2.0 * pixel_threshold, 1.0);
  // Integer sums: exact, and the same at any image size.
  uint64_t sum_abs = 0, sum_sq = 0;
  int max_abs = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    int pixel_max = 0;
    for (int c = 0; c < 3; ++c) {
      const int d = std::abs(int{a.pixels[i][c]} - int{b.pixels[i][c]});
      sum_abs += d;
      sum_sq += static_cast<uint64_t>(d * d);
      pixel_max = std::max(pixel_max, d);
    }
    max_abs = std::max(max_abs, pixel_max);
    const bool fails = pixel_max > pixel_threshold;
    summary.failing_pixels += fails;
    if (diff != nullptr) diff->pixels[i] = fails ? kFailColor : Shade(pixel_max, full_scale);
  }
  const double values = 3.0 * static_cast<double>(a.size());
  summary.mae = static_cast<double>(sum_abs) / values;
  summary.max_abs = max_abs;
  const double mse = static_cast<double>(sum_sq) / values;
  summary.psnr =
      mse == 0.0 ? std::numeric_limits<double>::infinity() : 10.0 * std::log10(255.0 * 255.0 / mse);
  summary.failing_fraction = static_cast<double>(summary.failing_pixels) / summary.pixels;
  return summary;
}

ImageDiffSummary DiffDepthImages(const Image<float>& a, const Image<float>& b,
                                 double pixel_threshold, Image<geom::Rgb8>* diff) {
  ImageDiffSummary summary = StartDiff(DiffKind::kDepth, a, b, pixel_threshold, diff);
  const double full_scale = std::max(2.0 * pixel_threshold, 1e-3);
  double sum_abs = 0.0, sum_sq = 0.0, peak = 0.0;
  for (size_t i = 0; i < a.size(); ++i) {
    const bool hit_a = std::isfinite(a.pixels[i]), hit_b = std::isfinite(b.pixels[i]);
    if (hit_a != hit_b) {
      ++summary.hit_miss;
      ++summary.failing_pixels;
      if (diff != nullptr) diff->pixels[i] = kFailColor;
      continue;
    }
    if (!hit_a) {
      if (diff != nullptr) diff->pixels[i] = kBothMissColor;
      continue;
    }
    ++summary.both_hit;
    const double d = std::abs(double{a.pixels[i]} - double{b.pixels[i]});
    sum_abs += d;
    sum_sq += d * d;
    summary.max_abs = std::max(summary.max_abs, d);
    peak = std::max({peak, std::abs(double{a.pixels[i]}), std::abs(double{b.pixels[i]})});
    const bool fails = d > pixel_threshold;
    summary.failing_pixels += fails;
    if (diff != nullptr) diff->pixels[i] = Shade(d, full_scale);
  }
  if (summary.both_hit > 0) {
    summary.mae = sum_abs / summary.both_hit;
    const double mse = sum_sq / summary.both_hit;
    summary.psnr = mse == 0.0 || peak == 0.0 ? std::numeric_limits<double>::infinity()
                                             : 10.0 * std::log10(peak * peak / mse);
  }
  summary.failing_fraction = static_cast<double>(summary.failing_pixels) / summary.pixels;
  summary.hit_miss_fraction = static_cast<double>(summary.hit_miss) / summary.pixels;
  return summary;
}

bool WithinTolerance(const ImageDiffSummary& summary, const ImageTolerance& tolerance,
                     std::string* why) {
  auto fail = [&](const std::string& text) {
    if (why != nullptr) *why = text;
    return false;
  };
  if (summary.kind != tolerance.kind) {
    return fail(std::string("a ") + KindName(summary.kind) + " diff against a " +
                KindName(tolerance.kind) + " tolerance");
  }
  if (summary.failing_fraction > tolerance.max_failing_fraction) {
    return fail("failing fraction " + Number(summary.failing_fraction) + " > " +
                Number(tolerance.max_failing_fraction) + " (pixel threshold " +
                Number(tolerance.pixel_threshold) + ")");
  }
  if (tolerance.max_mae && summary.mae > *tolerance.max_mae) {
    return fail("MAE " + Number(summary.mae) + " > " + Number(*tolerance.max_mae));
  }
  if (tolerance.max_abs && summary.max_abs > *tolerance.max_abs) {
    return fail("max abs " + Number(summary.max_abs) + " > " + Number(*tolerance.max_abs));
  }
  if (tolerance.min_psnr && summary.psnr < *tolerance.min_psnr) {
    return fail("PSNR " + Number(summary.psnr) + " dB < " + Number(*tolerance.min_psnr) + " dB");
  }
  if (tolerance.max_hit_miss_fraction &&
      summary.hit_miss_fraction > *tolerance.max_hit_miss_fraction) {
    return fail("hit/miss fraction " + Number(summary.hit_miss_fraction) + " > " +
                Number(*tolerance.max_hit_miss_fraction));
  }
  if (why != nullptr) why->clear();
  return true;
}

ImageTolerance ReadTolerance(const std::filesystem::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(file, "", "cannot open the tolerance file");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const nlohmann::json json = geom::ParseJson(text, file);
  if (!json.is_object()) throw Error(file, "", "expected a JSON object");
  auto member = [&](const char* key) -> const nlohmann::json* {
    auto it = json.find(key);
    return it == json.end() ? nullptr : &*it;
  };
  auto number = [&](const char* key) -> std::optional<double> {
    const nlohmann::json* value = member(key);
    if (value == nullptr) return std::nullopt;
    if (!value->is_number()) throw Error(file, key, "expected a number");
    const double number_value = value->get<double>();
    if (!(number_value >= 0.0 && std::isfinite(number_value))) {
      throw Error(file, key, "expected a finite number >= 0");
    }
    return number_value;
  };
  const nlohmann::json* format = member("format");
  if (format == nullptr || !format->is_string() ||
      format->get<std::string>() != "scanmerge-tolerance-1") {
    throw Error(file, "format", "expected \"scanmerge-tolerance-1\"");
  }
  ImageTolerance tolerance;
  const nlohmann::json* kind = member("kind");
  if (kind == nullptr || !kind->is_string() ||
      (kind->get<std::string>() != "color" && kind->get<std::string>() != "depth")) {
    throw Error(file, "kind", "expected \"color\" or \"depth\"");
  }
  tolerance.kind = kind->get<std::string>() == "color" ? DiffKind::kColor : DiffKind::kDepth;
  const std::optional<double> threshold = number("pixel_threshold");
  if (!threshold) throw Error(file, "pixel_threshold", "missing");
  tolerance.pixel_threshold = *threshold;
  tolerance.max_failing_fraction = number("max_failing_fraction").value_or(1.0);
  tolerance.max_mae = number("max_mae");
  tolerance.max_abs = number("max_abs");
  tolerance.min_psnr = number("min_psnr");
  tolerance.max_hit_miss_fraction = number("max_hit_miss_fraction");
  if (tolerance.kind == DiffKind::kColor && tolerance.max_hit_miss_fraction) {
    throw Error(file, "max_hit_miss_fraction", "only for \"depth\" tolerances");
  }
  return tolerance;
}

void WriteTolerance(const std::filesystem::path& path, const ImageTolerance& tolerance) {
  tolerance.Check();
  nlohmann::json json = {{"format", "scanmerge-tolerance-1"},
                         {"kind", KindName(tolerance.kind)},
                         {"pixel_threshold", tolerance.pixel_threshold},
                         {"max_failing_fraction", tolerance.max_failing_fraction}};
  if (tolerance.max_mae) json["max_mae"] = *tolerance.max_mae;
  if (tolerance.max_abs) json["max_abs"] = *tolerance.max_abs;
  if (tolerance.min_psnr) json["min_psnr"] = *tolerance.min_psnr;
  if (tolerance.max_hit_miss_fraction) {
    json["max_hit_miss_fraction"] = *tolerance.max_hit_miss_fraction;
  }
  geom::WriteFileAtomic(path.string(), json.dump(2) + "\n");
}

std::filesystem::path TolerancePathFor(const std::filesystem::path& golden) {
  std::filesystem::path path = golden;
  path.replace_extension(".tolerance.json");
  return path;
}

ImageDiffSummary DiffImageFiles(const std::filesystem::path& a, const std::filesystem::path& b,
                                DiffKind kind, double pixel_threshold, Image<geom::Rgb8>* diff) {
  try {
    if (kind == DiffKind::kDepth) {
      return DiffDepthImages(ReadFloatImage(a.string()), ReadFloatImage(b.string()),
                             pixel_threshold, diff);
    }
    return DiffColorImages(ReadColorImage(a.string()), ReadColorImage(b.string()), pixel_threshold,
                           diff);
  } catch (const std::invalid_argument& e) {
    throw Error(a.string() + " vs " + b.string(), "", e.what());
  }
}

namespace {

template <typename T>
bool MatchesGoldenImpl(const Image<T>& image, const Image<T>& golden,
                       const std::filesystem::path& golden_path, DiffKind kind,
                       ImageDiffSummary* summary, std::string* why) {
  const std::filesystem::path tolerance_path = TolerancePathFor(golden_path);
  const ImageTolerance tolerance = ReadTolerance(tolerance_path);
  if (tolerance.kind != kind) {
    throw Error(tolerance_path.string(), "kind",
                std::string("expected \"") + KindName(kind) + "\" for this golden");
  }
  if (image.width != golden.width || image.height != golden.height) {
    throw Error(golden_path.string(), "",
                "golden is " + std::to_string(golden.width) + "x" + std::to_string(golden.height) +
                    ", image is " + std::to_string(image.width) + "x" +
                    std::to_string(image.height));
  }
  ImageDiffSummary result;
  if constexpr (std::is_same_v<T, float>) {
    result = DiffDepthImages(image, golden, tolerance.pixel_threshold);
  } else {
    result = DiffColorImages(image, golden, tolerance.pixel_threshold);
  }
  if (summary != nullptr) *summary = result;
  return WithinTolerance(result, tolerance, why);
}

}  // namespace

bool MatchesGolden(const Image<geom::Rgb8>& image, const std::filesystem::path& golden,
                   ImageDiffSummary* summary, std::string* why) {
  return MatchesGoldenImpl(image, ReadColorImage(golden.string()), golden, DiffKind::kColor,
                           summary, why);
}

bool MatchesGolden(const Image<float>& depth, const std::filesystem::path& golden,
                   ImageDiffSummary* summary, std::string* why) {
  return MatchesGoldenImpl(depth, ReadFloatImage(golden.string()), golden, DiffKind::kDepth,
                           summary, why);
}

geom::Rgb8 HeatColor(double t) {
  if (std::isnan(t)) return {0, 0, 0};
  t = std::clamp(t, 0.0, 1.0);
  // Control points of the map, equally spaced in t.
  static constexpr std::array<std::array<double, 3>, 5> kStops = {
      {{20, 30, 140}, {0, 190, 230}, {40, 200, 60}, {250, 220, 30}, {220, 20, 20}}};
  const double x = t * (kStops.size() - 1);
  const size_t k = std::min(static_cast<size_t>(x), kStops.size() - 2);
  const double f = x - static_cast<double>(k);
  geom::Rgb8 color;
  for (int c = 0; c < 3; ++c) {
    color[c] = static_cast<uint8_t>(std::lround(kStops[k][c] * (1 - f) + kStops[k + 1][c] * f));
  }
  return color;
}

}  // namespace scanmerge::render
