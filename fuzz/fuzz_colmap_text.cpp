// libFuzzer target: COLMAP text models through ReadColmapText; one input holds the three files,
// split as fuzz/readers.h describes.
#include <cstddef>
#include <cstdint>

#include "fuzz/target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return scanmerge::fuzz::RunOne(scanmerge::fuzz::Format::kColmapText, data, size);
}
