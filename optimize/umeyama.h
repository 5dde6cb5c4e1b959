// Umeyama's (1991) closed-form least-squares similarity between two point sets: the s, R, t
// minimising sum_i w_i ||x_target_i - (s R x_source_i + t)||^2, with R a proper rotation (det +1)
// even where the unconstrained optimum would be a reflection.
#pragma once

#include <optional>
#include <span>

#include <Eigen/Core>

#include "geom/rigid3.h"

namespace scanmerge::optimize {

// target_from_source, so that x_target ~ s R x_source + t; the scale is 1 when `with_scale` is
// false (the rigid case). Returns nullopt, never NaN, for input that does not fix a unique
// transform: fewer than 3 pairs, a non-finite coordinate, or a cross-covariance of rank < 2
// (coincident or collinear points on either side). Throws std::invalid_argument when the spans
// differ in length.
std::optional<geom::Sim3> EstimateSim3(std::span<const Eigen::Vector3d> source,
                                       std::span<const Eigen::Vector3d> target,
                                       bool with_scale = true);

// The same with a weight per pair. Pairs of zero weight take no part (they are not counted towards
// the 3); nullopt also when the weights sum to zero. Throws std::invalid_argument for unequal
// lengths and for a negative or non-finite weight.
std::optional<geom::Sim3> EstimateSim3Weighted(std::span<const Eigen::Vector3d> source,
                                               std::span<const Eigen::Vector3d> target,
                                               std::span<const double> weights,
                                               bool with_scale = true);

}  // namespace scanmerge::optimize
