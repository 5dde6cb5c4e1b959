// libFuzzer target: COLMAP binary models through ReadColmapBinary; one input holds the three files,
// split as fuzz/readers.h describes.
#include <cstddef>
#include <cstdint>

#include "fuzz/target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return scanmerge::fuzz::RunOne(scanmerge::fuzz::Format::kColmapBinary, data, size);
}
