#include "pipeline/report_html.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "geom/atomic_file.h"
#include "geom/colmap_io.h"
#include "geom/error.h"

namespace scanmerge::pipeline {
namespace {

namespace fs = std::filesystem;

constexpr char kStyle[] = R"(
body { font-family: sans-serif; margin: 2em; color: #222; max-width: 1400px; }
h1 { border-bottom: 2px solid #444; }
h2 { border-bottom: 1px solid #aaa; margin-top: 2em; }
h3 { margin-bottom: 0.3em; }
table { border-collapse: collapse; margin: 0.3em 0 1em 0; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 2px 6px; text-align: left; vertical-align: top; }
th { background: #eee; }
td.num { text-align: right; font-family: monospace; }
.note { color: #a33; }
.path { font-family: monospace; color: #555; }
img { max-width: 100%; border: 1px solid #ccc; margin: 0.3em 0; }
pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; }
)";

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path.string(), "", "cannot open");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string FormatNumber(const nlohmann::json& value) {
  if (value.is_number_integer() || value.is_number_unsigned()) return value.dump();
  char text[64];
  std::snprintf(text, sizeof(text), "%.6g", value.get<double>());
  return text;
}

// Files of `dir` with extension `ext`, sorted by name.
std::vector<fs::path> FilesIn(const fs::path& dir, const std::string& ext) {
  std::vector<fs::path> files;
  std::error_code error;
  if (!fs::is_directory(dir, error)) return files;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    if (entry.is_regular_file() && entry.path().extension() == ext) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

class Page {
 public:
  Page(const Workspace& workspace, const HtmlReportOptions& options)
      : workspace_(workspace), options_(options) {}

  void Section(const std::string& title) {
    html_ += "<h2>" + HtmlEscape(title) + "</h2>\n";
    ++summary_.sections;
  }
  void Note(const std::string& text) {
    html_ += "<p class=\"note\">" + HtmlEscape(text) + "</p>\n";
  }
  void Raw(const std::string& html) { html_ += html; }

  void Heading(const fs::path& path) {
    html_ += "<h3>" + HtmlEscape(path.filename().string()) + " <span class=\"path\">" +
             HtmlEscape(Relative(path)) + "</span></h3>\n";
    summary_.sources.push_back(Relative(path));
  }

  // A JSON file, shown whole, or only `key` of it.
  void Json(const fs::path& path, const std::string& key = "") {
    Heading(path);
    nlohmann::json json = nlohmann::json::parse(ReadFileOrEmpty(path), nullptr, false);
    if (json.is_discarded()) {
      Note("could not be read or parsed");
      return;
    }
    if (!key.empty()) {
      if (!json.is_object() || !json.contains(key)) {
        Note("has no \"" + key + "\"");
        return;
      }
      json = nlohmann::json{{key, json[key]}};
    }
    html_ += Value(json, 0) + "\n";
  }

  void Csv(const fs::path& path) {
    Heading(path);
    std::istringstream in(ReadFileOrEmpty(path));
    std::vector<std::vector<std::string>> rows;
    for (std::string line; std::getline(in, line);) {
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty() || line[0] == '#') continue;
      std::vector<std::string> cells;
      std::stringstream cell_stream(line);
      for (std::string cell; std::getline(cell_stream, cell, ',');) cells.push_back(cell);
      rows.push_back(cells);
    }
    if (rows.empty()) {
      Note("empty");
      return;
    }
    std::string table = "<table>\n<tr>";
    for (const std::string& cell : rows[0]) table += "<th>" + HtmlEscape(cell) + "</th>";
    table += "</tr>\n";
    const size_t shown = std::min<size_t>(rows.size(), options_.max_table_rows + 1);
    for (size_t r = 1; r < shown; ++r) {
      table += "<tr>";
      for (const std::string& cell : rows[r]) table += "<td>" + HtmlEscape(cell) + "</td>";
      table += "</tr>\n";
    }
    table += "</table>\n";
    if (rows.size() > shown) {
      table += "<p>" + std::to_string(rows.size() - shown) + " more rows in the file</p>\n";
    }
    html_ += table;
    ++summary_.tables;
    html_ += Plot(rows);
  }

  void Image(const fs::path& path) {
    Heading(path);
    std::error_code error;
    const auto size = fs::file_size(path, error);
    if (error || static_cast<int64_t>(size) > options_.max_image_bytes) {
      Note(error ? "could not be read" : "too large to embed (" + std::to_string(size) + " bytes)");
      return;
    }
    html_ += "<img alt=\"" + HtmlEscape(path.filename().string()) +
             "\" src=\"data:image/png;base64," + Base64(ReadFileOrEmpty(path)) + "\">\n";
    ++summary_.images;
  }

  void Text(const fs::path& path) {
    Heading(path);
    html_ += "<pre>" + HtmlEscape(ReadFileOrEmpty(path)) + "</pre>\n";
  }

  std::string Relative(const fs::path& path) const {
    const fs::path relative = path.lexically_relative(workspace_.root());
    return relative.empty() || *relative.begin() == ".." ? path.string() : relative.string();
  }

  const std::string& html() const { return html_; }
  HtmlReportSummary& summary() { return summary_; }

 private:
  std::string ReadFileOrEmpty(const fs::path& path) {
    try {
      return ReadFile(path);
    } catch (const Error&) {
      return "";
    }
  }

  std::string ScalarText(const nlohmann::json& value) {
    if (value.is_null()) return "null";
    if (value.is_number()) return FormatNumber(value);
    if (value.is_boolean()) return value.get<bool>() ? "true" : "false";
    return HtmlEscape(value.get<std::string>());
  }

  std::string Scalar(const nlohmann::json& value) {
    if (value.is_number()) return "<td class=\"num\">" + FormatNumber(value) + "</td>";
    if (value.is_primitive()) return "<td>" + ScalarText(value) + "</td>";
    return "<td>" + Value(value, 1) + "</td>";
  }

  std::string Value(const nlohmann::json& value, int depth) {
    if (value.is_primitive()) return ScalarText(value);
    if (value.is_array()) {
      const bool scalars =
          std::all_of(value.begin(), value.end(), [](const auto& v) { return v.is_primitive(); });
      const bool long_strings =
          !value.empty() &&
          std::all_of(value.begin(), value.end(), [](const auto& v) { return v.is_string(); }) &&
          std::any_of(value.begin(), value.end(),
                      [](const auto& v) { return v.template get<std::string>().size() > 24; });
      if (long_strings) {  // notes, reasons: one per line
        std::string list = "<ul>";
        for (const nlohmann::json& item : value) list += "<li>" + ScalarText(item) + "</li>";
        return list + "</ul>";
      }
      if (scalars) {
        std::string text = "[";
        const size_t shown = std::min<size_t>(value.size(), 12);
        for (size_t i = 0; i < shown; ++i) {
          if (i > 0) text += ", ";
          text += ScalarText(value[i]);
        }
        if (value.size() > shown) text += ", ... (" + std::to_string(value.size()) + " values)";
        return text + "]";
      }
      const bool objects =
          std::all_of(value.begin(), value.end(), [](const auto& v) { return v.is_object(); });
      if (objects) return ObjectTable(value, depth);
    }
    if (value.is_object()) {
      std::string table = "<table>\n";
      for (auto it = value.begin(); it != value.end(); ++it) {
        table += "<tr><th>" + HtmlEscape(it.key()) + "</th>" + Scalar(it.value()) + "</tr>\n";
      }
      ++summary_.tables;
      return table + "</table>";
    }
    return HtmlEscape(value.dump());
  }

  // An array of objects: one row each, columns the union of their keys in order of appearance.
  std::string ObjectTable(const nlohmann::json& rows, int depth) {
    std::vector<std::string> columns;
    for (const auto& row : rows) {
      for (auto it = row.begin(); it != row.end(); ++it) {
        if (std::find(columns.begin(), columns.end(), it.key()) == columns.end()) {
          columns.push_back(it.key());
        }
      }
    }
    std::string table = "<table>\n<tr>";
    for (const std::string& column : columns) table += "<th>" + HtmlEscape(column) + "</th>";
    table += "</tr>\n";
    const size_t shown = std::min<size_t>(rows.size(), options_.max_table_rows);
    for (size_t r = 0; r < shown; ++r) {
      table += "<tr>";
      for (const std::string& column : columns) {
        if (!rows[r].contains(column)) {
          table += "<td></td>";
        } else if (rows[r][column].is_primitive() || depth < 2) {
          table += Scalar(rows[r][column]);
        } else {
          std::string text = rows[r][column].dump();
          if (text.size() > 80) text = text.substr(0, 77) + "...";
          table += "<td>" + HtmlEscape(text) + "</td>";
        }
      }
      table += "</tr>\n";
    }
    table += "</table>";
    if (rows.size() > shown) {
      table += "<p>" + std::to_string(rows.size() - shown) + " more rows in the file</p>";
    }
    ++summary_.tables;
    return table;
  }

  // An SVG line plot of the numeric columns against the first, when there are any.
  std::string Plot(const std::vector<std::vector<std::string>>& rows) {
    if (rows.size() < 3 || rows[0].size() < 2) return "";
    std::vector<std::vector<double>> values(rows[0].size());
    for (size_t r = 1; r < rows.size(); ++r) {
      if (rows[r].size() != rows[0].size()) return "";
      for (size_t c = 0; c < rows[r].size(); ++c) {
        char* end = nullptr;
        const double v = std::strtod(rows[r][c].c_str(), &end);
        if (end == rows[r][c].c_str() || *end != '\0' || !std::isfinite(v)) return "";
        values[c].push_back(v);
      }
    }
    const auto [x_lo, x_hi] = std::minmax_element(values[0].begin(), values[0].end());
    double y_lo = values[1][0], y_hi = values[1][0];
    for (size_t c = 1; c < values.size(); ++c) {
      for (double v : values[c]) {
        y_lo = std::min(y_lo, v);
        y_hi = std::max(y_hi, v);
      }
    }
    if (!(*x_hi > *x_lo)) return "";
    if (!(y_hi > y_lo)) y_hi = y_lo + 1.0;
    constexpr double kW = 520, kH = 300, kL = 60, kR = 140, kT = 10, kB = 40;
    auto px = [&](double x) { return kL + (x - *x_lo) / (*x_hi - *x_lo) * (kW - kL - kR); };
    auto py = [&](double y) { return kH - kB - (y - y_lo) / (y_hi - y_lo) * (kH - kT - kB); };
    static constexpr const char* kColors[] = {"#1f77b4", "#d62728", "#2ca02c",
                                              "#ff7f0e", "#9467bd", "#8c564b"};
    char buffer[256];
    std::string svg = "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"520\" height=\"300\">\n";
    std::snprintf(buffer, sizeof(buffer),
                  "<rect x=\"%g\" y=\"%g\" width=\"%g\" height=\"%g\" fill=\"none\" "
                  "stroke=\"#888\"/>\n",
                  kL, kT, kW - kL - kR, kH - kT - kB);
    svg += buffer;
    std::snprintf(buffer, sizeof(buffer),
                  "<text x=\"%g\" y=\"%g\" font-size=\"11\">%.4g</text><text x=\"%g\" y=\"%g\" "
                  "font-size=\"11\" text-anchor=\"end\">%.4g</text>\n",
                  kL, kH - kB + 14, *x_lo, kW - kR, kH - kB + 14, *x_hi);
    svg += buffer;
    std::snprintf(buffer, sizeof(buffer),
                  "<text x=\"%g\" y=\"%g\" font-size=\"11\" text-anchor=\"end\">%.4g</text>"
                  "<text x=\"%g\" y=\"%g\" font-size=\"11\" text-anchor=\"end\">%.4g</text>\n",
                  kL - 4, kH - kB, y_lo, kL - 4, kT + 10, y_hi);
    svg += buffer;
    svg += "<text x=\"" + std::to_string(static_cast<int>((kL + kW - kR) / 2)) + "\" y=\"" +
           std::to_string(static_cast<int>(kH - 8)) +
           "\" font-size=\"12\" text-anchor=\"middle\">" + HtmlEscape(rows[0][0]) + "</text>\n";
    for (size_t c = 1; c < values.size(); ++c) {
      const char* color = kColors[(c - 1) % std::size(kColors)];
      std::string points;
      for (size_t i = 0; i < values[c].size(); ++i) {
        std::snprintf(buffer, sizeof(buffer), "%.1f,%.1f ", px(values[0][i]), py(values[c][i]));
        points += buffer;
      }
      svg += std::string("<polyline fill=\"none\" stroke=\"") + color +
             "\" stroke-width=\"2\" points=\"" + points + "\"/>\n";
      std::snprintf(buffer, sizeof(buffer), "<text x=\"%g\" y=\"%g\" font-size=\"12\" fill=\"%s\">",
                    kW - kR + 8, kT + 14.0 * c, color);
      svg += buffer + HtmlEscape(rows[0][c]) + "</text>\n";
    }
    return svg + "</svg>\n";
  }

  const Workspace& workspace_;
  const HtmlReportOptions& options_;
  std::string html_;
  HtmlReportSummary summary_;
};

void ModelSection(const Workspace& workspace, Page* page) {
  page->Section("SfM model");
  for (const fs::path& dir : {workspace.sparse(), workspace.merged() / "sparse"}) {
    std::error_code error;
    if (!fs::is_directory(dir, error)) continue;
    try {
      const geom::Reconstruction model = geom::ReadColmapModel(dir.string());
      const size_t observations = model.NumObservations();
      char text[512];
      std::snprintf(text, sizeof(text),
                    "<table>\n<tr><th>model</th><td>%s</td></tr>\n<tr><th>cameras</th><td "
                    "class=\"num\">%zu</td></tr>\n<tr><th>images</th><td "
                    "class=\"num\">%zu</td></tr>\n<tr><th>3D points</th><td "
                    "class=\"num\">%zu</td></tr>\n<tr><th>observations</th><td "
                    "class=\"num\">%zu</td></tr>\n<tr><th>mean reprojection error (px)</th><td "
                    "class=\"num\">%.4f</td></tr>\n</table>\n",
                    HtmlEscape(page->Relative(dir)).c_str(), model.cameras.size(),
                    model.images.size(), model.points3D.size(), observations,
                    model.MeanReprojectionError());
      page->Raw(text);
      ++page->summary().tables;
      page->summary().sources.push_back(page->Relative(dir));
    } catch (const Error& e) {
      page->Note(std::string("model ") + page->Relative(dir) + ": " + e.what());
    }
  }
}

}  // namespace

void HtmlReportOptions::Check() const {
  if (max_table_rows < 1 || max_image_bytes < 1) {
    throw std::invalid_argument("HtmlReportOptions: max_table_rows and max_image_bytes >= 1");
  }
}

std::string Base64(std::string_view bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint32_t{static_cast<uint8_t>(bytes[i])} << 16) |
                       (uint32_t{static_cast<uint8_t>(bytes[i + 1])} << 8) |
                       uint32_t{static_cast<uint8_t>(bytes[i + 2])};
    for (int k = 3; k >= 0; --k) out.push_back(kAlphabet[(v >> (6 * k)) & 63]);
  }
  const size_t rest = bytes.size() - i;
  if (rest > 0) {
    uint32_t v = uint32_t{static_cast<uint8_t>(bytes[i])} << 16;
    if (rest == 2) v |= uint32_t{static_cast<uint8_t>(bytes[i + 1])} << 8;
    out.push_back(kAlphabet[(v >> 18) & 63]);
    out.push_back(kAlphabet[(v >> 12) & 63]);
    out.push_back(rest == 2 ? kAlphabet[(v >> 6) & 63] : '=');
    out.push_back('=');
  }
  return out;
}

std::string HtmlEscape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out.push_back(c);
    }
  }
  return out;
}

HtmlReportSummary WriteHtmlReport(const Workspace& workspace, const fs::path& out,
                                  const HtmlReportOptions& options) {
  options.Check();
  const fs::path export_dir = options.export_dir.empty() ? workspace.exports() : options.export_dir;
  Page page(workspace, options);

  ModelSection(workspace, &page);

  const fs::path mesh_summary = workspace.mesh() / "summary.json";
  if (fs::exists(mesh_summary)) {
    page.Section("Mesh");
    page.Json(mesh_summary);
  }

  if (fs::is_directory(workspace.plan())) {
    page.Section("Scan planning");
    for (const fs::path& file : FilesIn(workspace.plan(), ".json")) page.Json(file);
    for (const fs::path& file : FilesIn(workspace.plan(), ".csv")) page.Csv(file);
    for (const fs::path& file : FilesIn(workspace.plan(), ".png")) page.Image(file);
  }

  if (fs::is_directory(workspace.synth())) {
    page.Section("Synthetic views");
    std::vector<fs::path> metas;
    for (const fs::directory_entry& entry : fs::directory_iterator(workspace.synth())) {
      if (fs::exists(entry.path() / "meta.json")) metas.push_back(entry.path() / "meta.json");
    }
    std::sort(metas.begin(), metas.end());
    for (const fs::path& meta : metas) page.Json(meta);
  }

  if (fs::is_directory(workspace.matches())) {
    page.Section("Matches");
    for (const fs::path& file : FilesIn(workspace.matches(), ".json")) page.Json(file, "pairs");
  }

  if (fs::is_directory(workspace.coarse())) {
    page.Section("Coarse registration");
    const fs::path summary = workspace.coarse() / "summary.json";
    if (fs::exists(summary)) page.Json(summary);
    for (const fs::path& file : FilesIn(workspace.coarse(), ".json")) {
      if (file != summary) page.Json(file);
    }
  }

  if (fs::is_directory(workspace.merged())) {
    page.Section("Merged (generalized bundle adjustment)");
    for (const char* name : {"report.json", "scans.json"}) {
      if (fs::exists(workspace.merged() / name)) page.Json(workspace.merged() / name);
    }
  }

  if (fs::is_directory(workspace.eval())) {
    page.Section("Evaluation");
    for (const fs::path& file : FilesIn(workspace.eval(), ".json")) page.Json(file);
    for (const fs::path& file : FilesIn(workspace.eval(), ".md")) page.Text(file);
    for (const fs::path& file : FilesIn(workspace.eval(), ".csv")) page.Csv(file);
    for (const fs::path& file : FilesIn(workspace.eval(), ".png")) page.Image(file);
  }

  const fs::path export_summary = export_dir / "summary.json";
  const std::vector<fs::path> compares = FilesIn(export_dir / "compare", ".png");
  if (fs::exists(export_summary) || !compares.empty()) {
    page.Section("Export");
    if (fs::exists(export_summary)) page.Json(export_summary);
    for (const fs::path& file : FilesIn(export_dir / "compare", ".json")) page.Json(file);
    for (const fs::path& file : compares) page.Image(file);
  }

  std::string html =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; img-src data:; "
      "style-src 'unsafe-inline'\">\n<title>scanmerge report</title>\n<style>";
  html += kStyle;
  html += "</style>\n</head>\n<body>\n<h1>scanmerge report</h1>\n<p class=\"path\">" +
          HtmlEscape(fs::absolute(workspace.root()).lexically_normal().string()) + "</p>\n";
  html += page.html();
  html += "</body>\n</html>\n";
  geom::WriteFileAtomic(out.string(), html);
  HtmlReportSummary summary = page.summary();
  summary.bytes = static_cast<int64_t>(html.size());
  return summary;
}

}  // namespace scanmerge::pipeline
