// libFuzzer target: PLY files through ReadPlyHeader, ReadPly, ReadPlyPoints and PlyVertexStream.
#include <cstddef>
#include <cstdint>

#include "fuzz/target.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return scanmerge::fuzz::RunOne(scanmerge::fuzz::Format::kPly, data, size);
}
