#include "pipeline/scan_set.h"

#include <algorithm>
#include <map>

#include "geom/error.h"
#include "geom/ply.h"
#include "geom/ptx.h"
#include "pipeline/json_io.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

void ReadSidecar(const fs::path& path, ScanEntry* entry) {
  const nlohmann::json sidecar = ReadJsonFile(path);
  const std::string file = path.string();
  if (!sidecar.is_object()) throw Error(file, "(root)", "expected an object");
  if (const auto it = sidecar.find("sfm_from_scan_prior"); it != sidecar.end()) {
    entry->sfm_from_scan_prior = RigidFromJson(*it, file, "sfm_from_scan_prior");
  }
  if (const auto it = sidecar.find("indoor"); it != sidecar.end()) {
    if (!it->is_boolean()) throw Error(file, "indoor", "expected true or false");
    entry->indoor = it->get<bool>();
  }
  if (const auto it = sidecar.find("station"); it != sidecar.end() && it->is_number_integer()) {
    entry->station = it->get<int64_t>();
  }
}

}  // namespace

std::vector<ScanEntry> ListScans(const Workspace& workspace) {
  const fs::path folder = workspace.scans();
  if (!fs::is_directory(folder)) throw Error(folder.string(), "", "no scans folder");
  std::map<std::string, ScanEntry> by_name;
  for (const fs::directory_entry& item : fs::directory_iterator(folder)) {
    if (!item.is_regular_file()) continue;
    const fs::path& path = item.path();
    const std::string ext = path.extension().string();
    if (ext != ".ply" && ext != ".ptx") continue;
    ScanEntry& entry = by_name[path.stem().string()];
    if (entry.points_path.empty() || ext == ".ply") entry.points_path = path;
  }
  if (by_name.empty()) throw Error(folder.string(), "", "holds no scan (.ply or .ptx)");
  std::vector<ScanEntry> scans;
  for (auto& [name, entry] : by_name) {
    entry.name = name;
    const fs::path sidecar = folder / (name + ".json");
    if (fs::exists(sidecar)) ReadSidecar(sidecar, &entry);
    scans.push_back(std::move(entry));
  }
  return scans;
}

geom::Scan LoadScan(const ScanEntry& entry) {
  const std::string file = entry.points_path.string();
  geom::Scan scan;
  if (entry.points_path.extension() == ".ptx") {
    geom::PtxReader reader(file);
    if (!reader.Next(&scan)) throw Error(file, "", "holds no scan");
    geom::Scan extra;
    if (reader.Next(&extra)) {
      throw Error(file, "scan 2", "holds several scans: split it into one file per scan");
    }
  } else {
    scan.points = geom::ReadPlyPoints(file);
  }
  scan.name = entry.name;
  // Non-finite coordinates never get here: both readers reject them, naming the line or vertex.
  if (scan.points.empty()) throw Error(file, "", "the scan holds no point");
  return scan;
}

}  // namespace scanmerge::pipeline
