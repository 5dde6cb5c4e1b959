// Image files through OpenImageIO: PNG for colour and masks, OpenEXR for float depth and for 32-bit
// index maps, and anything OpenImageIO reads on input. Writes are atomic (temp file + rename).
#pragma once

#include <cstdint>
#include <string>

#include "geom/point_cloud.h"
#include "render/image.h"

namespace scanmerge::render {

// Colour as 8-bit RGB (PNG, or whatever 8-bit format the extension names).
void WriteImage(const std::string& path, const Image<geom::Rgb8>& image);
// A mask or grey image as 8-bit single channel.
void WriteImage(const std::string& path, const Image<uint8_t>& image);
// Float images (depth) as OpenEXR, one FLOAT channel, lossless ZIP.
void WriteImage(const std::string& path, const Image<float>& image);
// Index maps as OpenEXR with one UINT channel holding index + 1, so that -1 (none) is 0: EXR has no
// signed 32-bit type. ReadIndexImage undoes the offset.
void WriteIndexImage(const std::string& path, const Image<int32_t>& image);

// Readers throw scanmerge::Error naming the file when it is missing, unreadable or empty. Colour is
// converted to 8-bit RGB (grey is replicated, alpha dropped).
Image<geom::Rgb8> ReadColorImage(const std::string& path);
Image<float> ReadFloatImage(const std::string& path);  // first channel
Image<int32_t> ReadIndexImage(const std::string& path);

// Width and height without decoding the pixels.
void ReadImageSize(const std::string& path, int* width, int* height);

}  // namespace scanmerge::render
