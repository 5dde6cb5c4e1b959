// A terrestrial laser scanner in the synthetic world, after a Leica ScanStation P30: a full dome
// (360 degrees of azimuth, -55..+90 degrees of elevation) on a regular angular grid, range noise of
// 1 mm + 10 ppm, colour from the scanner's camera (the same shading as the photos, HDR-exposed for
// the station), intensity from the surface's albedo and incidence. Points come out in the scan's
// own frame.
#pragma once

#include <cstdint>

#include "geom/rigid3.h"
#include "geom/scan.h"
#include "sim/view_renderer.h"

namespace scanmerge::sim {

struct LaserScannerOptions {
  double instrument_height = 1.5;  // m, optical centre above the floor mark
  double angular_step_deg = 0.2;   // both axes
  double min_elevation_deg = -55.0;
  double max_elevation_deg = 90.0;
  double min_range = 0.4;         // m
  double max_range = 120.0;       // m
  double range_noise = 0.001;     // m, constant part of the range sigma
  double range_noise_ppm = 10.0;  // proportional part, per million of the range
  void Check() const;
  int NumColumns() const;  // azimuth steps over 360 degrees
  int NumRows() const;     // elevation steps, both ends included
};

// The field's knowledge of a scan's pose: the planned station's position, a few dm off, and a level
// instrument whose compass heading is off by a few degrees.
struct PriorPoseOptions {
  double position_sigma = 0.2;  // m, horizontal, per axis
  double heading_sigma_deg = 3.0;
  void Check() const;
};

// Scans from `world_from_scan` (its origin the optical centre, z up, x at azimuth 0). The grid is
// column-major as PTX stores it: column = azimuth step, row = elevation step from the lowest. Cells
// with no return within range are left out (grid_index keeps the others' places). `indoor` selects
// the colour camera's exposure.
geom::Scan SimulateScan(const ViewRenderer& renderer, const geom::Rigid3& world_from_scan,
                        bool indoor, const LaserScannerOptions& options, uint64_t seed);

// A prior for `planned_from_scan`-style use: `true_pose` perturbed as the field gets it wrong.
geom::Rigid3 PerturbPrior(const geom::Rigid3& pose, const PriorPoseOptions& options, uint64_t seed);

}  // namespace scanmerge::sim
