// COLMAP sparse models (cameras, images, points3D) in COLMAP 3.8's text and binary formats.
//
// Readers reject malformed or inconsistent input with scanmerge::Error naming the file and the line
// (text) or byte offset (binary): truncation, counts beyond the file, non-numbers, NaN/Inf, zero
// quaternions, unsupported camera models, duplicate ids and dangling links between the three files.
// A text file's header count ("# Number of images: N"), when present, must match its records, which
// catches a text file cut at a line end.
// Writers refuse (with an Error naming the folder and the record) any model the readers would
// reject, so whatever is written reads back.
//
// Quaternions: one of unit norm up to rounding (|q|^2 within 1e-12 of 1) is kept bit for bit, which
// makes the binary round trip byte-identical; any other is normalized on read and on write.
#pragma once

#include <string>

#include "geom/reconstruction.h"

namespace scanmerge::geom {

// Binary when cameras.bin, images.bin and points3D.bin all exist in `dir`, else text when
// cameras.txt, images.txt and points3D.txt all exist; otherwise an Error naming the folder.
Reconstruction ReadColmapModel(const std::string& dir);

Reconstruction ReadColmapText(const std::string& dir);
Reconstruction ReadColmapBinary(const std::string& dir);

// Write the three files into `dir` (created if needed), each through an AtomicFile. Text is written
// as COLMAP writes it: its header comments with the counts and means, doubles with 17 significant
// digits (so they read back bit-identical), -1 for a 2D point without a 3D point. Image names must
// be non-empty and, for text, free of blanks and line breaks.
void WriteColmapText(const Reconstruction& model, const std::string& dir);
void WriteColmapBinary(const Reconstruction& model, const std::string& dir);

}  // namespace scanmerge::geom
