// A workspace is a folder like a COLMAP workspace: each stage reads what earlier stages wrote and
// writes its own folder (DESIGN.md). This names the folders, so no stage spells a path twice.
#pragma once

#include <filesystem>
#include <string>

namespace scanmerge::pipeline {

class Workspace {
 public:
  explicit Workspace(std::filesystem::path root) : root_(std::move(root)) {}

  const std::filesystem::path& root() const { return root_; }
  std::filesystem::path images() const { return root_ / "images"; }
  std::filesystem::path sparse() const { return root_ / "sparse"; }
  std::filesystem::path mesh() const { return root_ / "mesh"; }
  std::filesystem::path plan() const { return root_ / "plan"; }
  std::filesystem::path scans() const { return root_ / "scans"; }
  std::filesystem::path synth() const { return root_ / "synth"; }
  std::filesystem::path matches() const { return root_ / "matches"; }
  std::filesystem::path coarse() const { return root_ / "coarse"; }
  std::filesystem::path merged() const { return root_ / "merged"; }
  std::filesystem::path eval() const { return root_ / "eval"; }
  std::filesystem::path exports() const { return root_ / "export"; }
  std::filesystem::path truth() const { return root_ / "truth"; }
  std::filesystem::path manifest() const { return root_ / "manifest.json"; }

 private:
  std::filesystem::path root_;
};

}  // namespace scanmerge::pipeline
