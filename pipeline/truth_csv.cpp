#include "pipeline/truth_csv.h"

#include <cmath>
#include <exception>
#include <fstream>
#include <string>

#include <fmt/format.h>

#include "geom/error.h"

namespace scanmerge::pipeline {

void ForEachCsvRow(const std::filesystem::path& path, const std::string& header,
                   const std::string& shown,
                   const std::function<void(int64_t, const std::vector<std::string>&)>& row) {
  std::ifstream in(path);
  if (!in) throw Error(path.string(), "", "cannot open");
  std::string line;
  std::getline(in, line);
  if (line.rfind(header, 0) != 0)
    throw Error::AtLine(path.string(), 1, "header " + shown + " expected");
  std::vector<std::string> fields;
  for (int64_t line_number = 2; std::getline(in, line); ++line_number) {
    if (line.empty()) continue;
    fields.clear();
    size_t start = 0;
    for (size_t comma; (comma = line.find(',', start)) != std::string::npos; start = comma + 1)
      fields.push_back(line.substr(start, comma - start));
    fields.push_back(line.substr(start));
    row(line_number, fields);
  }
}

std::vector<TruePoint> ReadTruePoints(const std::filesystem::path& path, int64_t num_faces) {
  std::vector<TruePoint> points;
  const std::string header = "point3D_id,x,y,z,face,consistent";
  ForEachCsvRow(
      path, header, header, [&](int64_t line_number, const std::vector<std::string>& fields) {
        TruePoint point;
        bool ok = fields.size() == 6 && (fields[5] == "0" || fields[5] == "1");
        if (ok) {
          try {
            size_t used = 0;
            point.point3D_id = std::stoull(fields[0], &used);
            ok = used == fields[0].size() && fields[0][0] != '-';
            for (int k = 0; k < 3 && ok; ++k) {
              point.world[k] = std::stod(fields[1 + k], &used);
              ok = used == fields[1 + k].size() && std::isfinite(point.world[k]);
            }
            point.face = std::stoll(fields[4], &used);
            ok = ok && used == fields[4].size() && point.face >= -1 && point.face < num_faces;
          } catch (const std::exception&) {
            ok = false;
          }
        }
        if (!ok) {
          throw Error::AtLine(path.string(), line_number,
                              num_faces == std::numeric_limits<int64_t>::max()
                                  ? std::string("an id, x, y, z, a face id >= -1 and 0/1 expected")
                                  : fmt::format("an id, x, y, z, a face id in [-1, {}) and 0/1 "
                                                "expected",
                                                num_faces));
        }
        point.consistent = fields[5] == "1";
        points.push_back(point);
      });
  return points;
}

}  // namespace scanmerge::pipeline
