// A converged irradiance (Eq. 14, no virtual objects) of any radiance field, to measure
// other estimates against: the map's against the scene's truth, a method against it.
//
// The cosine-weighted hemisphere is cut into strata_per_side² cells of equal weight
// (Shirley and Chiu's concentric map of a square onto the disc, lifted to the
// hemisphere: cells stay nearly square), each sampled once at a jittered position. A
// thin lamp (the lab's 2.5 cm strips: 0.011 rad overhead, a quarter of a cell when seen
// 57° off the normal) covers few cells and which ones changes with the point. So every
// cell next to a bright sample is sampled again on a jittered refine_per_side² sub-grid,
// and the refinement grows from cell to cell while the sub-samples still find the
// bright part: one coarse sample on a strip refines all of it. A grid without jitter
// aligned with a strip's edges was 2 % off; with the growth, a strip is within 1.5 % up
// to 57° off the normal at 256 × 8.
//
// Deterministic: the jitter is a hash of the sample's index, and the sum's order fixed.
#pragma once

#include <cstddef>

#include <Eigen/Core>

#include "render/radiance_field.h"

namespace omnilux {

struct ReferenceIrradianceOptions {
  // 256: cells of 0.008 rad overhead, against walls whose light varies over decimetres.
  int strata_per_side = 256;
  int refine_per_side = 8;
  // Cells within this many of a bright coarse sample are refined to start with.
  int refine_margin = 1;
  // A cell is bright when its largest channel exceeds this many times the mean.
  double bright_factor = 4.0;
};

// E(p, n) in R, G, B: rays leave p + kRayOffsetM · n. Throws omnilux::Error
// (kInvalidArgument) for a non-unit normal or options below 1.
Eigen::Vector3d reference_irradiance(const RadianceField& field, const Eigen::Vector3d& p, const Eigen::Vector3d& n,
                                     const ReferenceIrradianceOptions& options = {}, std::size_t* rays = nullptr);

}  // namespace omnilux
