// libFuzzer target: the workspace manifest through Manifest::Load. A manifest that loads must also
// save and load back to the same bytes (what `scanmerge run` does with it after every stage).
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "fuzz/target.h"
#include "pipeline/manifest.h"

namespace scanmerge::fuzz {
namespace {

std::string ReadFile(const std::filesystem::path& path) {
  std::string bytes;
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) throw ContractViolation("Manifest::Save wrote no file " + path.string());
  char buffer[4096];
  size_t got = 0;
  while ((got = std::fread(buffer, 1, sizeof(buffer), file)) > 0) bytes.append(buffer, got);
  std::fclose(file);
  return bytes;
}

int RunManifest(const uint8_t* data, size_t size) {
  const std::filesystem::path& dir = ScratchDir::Get();
  const std::filesystem::path path = dir / "manifest.json";
  WriteBytes(path, AsText(data, size));
  pipeline::Manifest manifest;
  if (!ReturnsOrNames("Manifest::Load", {path.string()},
                      [&] { manifest = pipeline::Manifest::Load(path); })) {
    return 0;
  }
  const std::filesystem::path saved = dir / "saved.json";
  manifest.Save(saved);
  const std::string first = ReadFile(saved);
  pipeline::Manifest::Load(saved).Save(saved);
  Require(ReadFile(saved) == first, "Manifest::Load",
          "a manifest that does not save and load back to the same bytes");
  return 0;
}

}  // namespace
}  // namespace scanmerge::fuzz

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return scanmerge::fuzz::RunManifest(data, size);
}
