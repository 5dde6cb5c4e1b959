// Image comparison for goldens, cross-backend checks and `scanmerge diff`: mean absolute error,
// PSNR, largest absolute difference and the fraction of failing pixels, for colour (RGB8) or float
// depth images, with a diff image to look at, and tolerance files (JSON) that say how close is
// close enough.
//
// Colour. Differences are per channel, in 8-bit levels. MAE and PSNR are over all channels of all
// pixels (PSNR = 10 log10(255^2 / MSE), +inf for equal images); a pixel fails when its largest
// channel difference exceeds pixel_threshold.
//
// Depth (metres, +inf or any non-finite value = no hit). A pixel where one image hit and the other
// did not is a hit/miss disagreement and always fails; MAE, max and PSNR are over the pixels where
// both hit (PSNR's peak is the largest depth either image has there); a pixel where both hit fails
// when |a - b| exceeds pixel_threshold.
//
// Diff image. Black where equal; otherwise HeatColor of the difference over a full scale of
// 2 * pixel_threshold (at least 1 level for colour, 1 mm for depth), so passing pixels stay in the
// cold half; failing pixels of colour images and hit/miss disagreements are magenta; pixels both
// depth images missed are dark grey.
//
// Tolerance files (`<golden stem>.tolerance.json` beside a golden image, see TolerancePathFor):
//   {"format": "scanmerge-tolerance-1", "kind": "color" | "depth", "pixel_threshold": levels or
//    metres, "max_failing_fraction": f, "max_mae": m, "max_abs": a, "min_psnr": dB,
//    "max_hit_miss_fraction": f}
// Only "format", "kind" and "pixel_threshold" are required; a missing bound does not constrain.
#pragma once

#include <cstdint>
#include <filesystem>
#include <limits>
#include <optional>
#include <string>

#include "geom/point_cloud.h"
#include "render/image.h"

namespace scanmerge::render {

enum class DiffKind { kColor, kDepth };

struct ImageTolerance {
  DiffKind kind = DiffKind::kColor;
  double pixel_threshold = 0.0;       // levels (colour) or metres (depth)
  double max_failing_fraction = 0.0;  // of all pixels
  std::optional<double> max_mae;
  std::optional<double> max_abs;
  std::optional<double> min_psnr;
  std::optional<double> max_hit_miss_fraction;  // depth only
  // Throws std::invalid_argument for a negative or non-finite bound.
  void Check() const;
};

struct ImageDiffSummary {
  DiffKind kind = DiffKind::kColor;
  int width = 0;
  int height = 0;
  int64_t pixels = 0;
  double mae = 0.0;
  double psnr = std::numeric_limits<double>::infinity();  // +inf when equal
  double max_abs = 0.0;
  int64_t failing_pixels = 0;
  double failing_fraction = 0.0;
  // Depth only.
  int64_t both_hit = 0;
  int64_t hit_miss = 0;
  double hit_miss_fraction = 0.0;
  // One line: "MAE 0.12, PSNR 51.3 dB, max 7, failing 0.01 % (3 of 4096 px)" and for depth the
  // hit/miss count.
  std::string ToString() const;
};

// Throws std::invalid_argument for images of different sizes, an empty image or a threshold that
// is negative or not finite. `diff`, when given, receives the diff image.
ImageDiffSummary DiffColorImages(const Image<geom::Rgb8>& a, const Image<geom::Rgb8>& b,
                                 double pixel_threshold, Image<geom::Rgb8>* diff = nullptr);
ImageDiffSummary DiffDepthImages(const Image<float>& a, const Image<float>& b,
                                 double pixel_threshold, Image<geom::Rgb8>* diff = nullptr);

// True when every bound of the tolerance holds; otherwise false, and *why (when given) names the
// first bound that failed with both numbers. A kind mismatch is not within tolerance.
bool WithinTolerance(const ImageDiffSummary& summary, const ImageTolerance& tolerance,
                     std::string* why = nullptr);

// Reads and checks a tolerance file; scanmerge::Error names the file and the key.
ImageTolerance ReadTolerance(const std::filesystem::path& path);
void WriteTolerance(const std::filesystem::path& path, const ImageTolerance& tolerance);
// "golden/face_px.png" -> "golden/face_px.tolerance.json"; "a.depth.exr" ->
// "a.depth.tolerance.json".
std::filesystem::path TolerancePathFor(const std::filesystem::path& golden);

// Reads two image files (depth for kDepth: the first channel of a float image; colour otherwise)
// and diffs them. Throws scanmerge::Error naming the files when one cannot be read or the sizes
// differ.
ImageDiffSummary DiffImageFiles(const std::filesystem::path& a, const std::filesystem::path& b,
                                DiffKind kind, double pixel_threshold,
                                Image<geom::Rgb8>* diff = nullptr);

// Diffs `image` against the golden file with the tolerance file beside it. True when within; *why
// says otherwise. Throws scanmerge::Error when the golden or its tolerance file is missing or bad.
bool MatchesGolden(const Image<geom::Rgb8>& image, const std::filesystem::path& golden,
                   ImageDiffSummary* summary = nullptr, std::string* why = nullptr);
bool MatchesGolden(const Image<float>& depth, const std::filesystem::path& golden,
                   ImageDiffSummary* summary = nullptr, std::string* why = nullptr);

// A perceptually ordered colour map (dark blue, cyan, green, yellow, red) for t in [0, 1]; values
// outside are clamped, NaN is black.
geom::Rgb8 HeatColor(double t);

}  // namespace scanmerge::render
