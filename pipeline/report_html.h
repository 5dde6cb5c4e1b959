// The workspace report: one self-contained HTML page that opens from disk with no network (images
// embedded as base64 data URIs, styles inline, no script, and a Content-Security-Policy that
// forbids any load but data: images). Every stage's summary that exists is shown, in pipeline
// order: the SfM model, mesh/, plan/ (JSON, CSV tables with an SVG plot of their numeric columns,
// plan.png), synth/<scan>/meta.json, matches/ (the view-image pairs), coarse/, merged/, eval/
// (JSON, CSV, Markdown, PNG plots), export/summary.json and export/compare/ images. JSON is shown
// generically (objects as key-value tables, arrays of objects as tables), so a stage's new keys
// appear without a change here. Written by `scanmerge export` (export/report.html) and by
// `scanmerge report`.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "pipeline/workspace.h"

namespace scanmerge::pipeline {

struct HtmlReportOptions {
  // Where export/summary.json and export/compare/ are read from; empty: the workspace's export/.
  // (`export` points it at its staging folder.)
  std::filesystem::path export_dir;
  int max_table_rows = 200;            // longer arrays show their first rows and a count
  int64_t max_image_bytes = 16 << 20;  // larger images are named, not embedded
  // Throws std::invalid_argument unless both are >= 1.
  void Check() const;
};

struct HtmlReportSummary {
  int sections = 0;
  int tables = 0;
  int images = 0;
  int64_t bytes = 0;
  std::vector<std::string> sources;  // workspace-relative paths shown
};

// Writes the page atomically to `out`. Unreadable or malformed files are shown as a note in the
// page (the report is for looking, not a gate), never as a crash.
HtmlReportSummary WriteHtmlReport(const Workspace& workspace, const std::filesystem::path& out,
                                  const HtmlReportOptions& options = {});

// RFC 4648 base64; exposed for tests.
std::string Base64(std::string_view bytes);
// &, <, >, " and ' as entities.
std::string HtmlEscape(std::string_view text);

}  // namespace scanmerge::pipeline
