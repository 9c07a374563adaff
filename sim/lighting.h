// The light bake of the simulated scene: the irradiance E on every reflecting panel,
// from which its radiance follows (sim/panel.h).
//
// Each pass gathers, at the centre of every lightmap cell, the direct light of the
// emitters (n × n stratified samples on each, with shadow rays) and the light the other
// panels reflected in the previous pass (n × n stratified cosine-weighted directions).
// After `bounces` passes over the whole scene, one more pass over the table top and the
// objects on it makes their radiance agree with the final radiance of everything they
// see: the table is what the paper's shadows (E2/E1) and the photometric link rest on.
//
// Deterministic for a seed: every sample position is a function of (seed, pass, panel,
// cell, sample), whatever the thread count.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "render/embree_scene.h"
#include "sim/panel.h"
#include "sim/scene_options.h"

namespace omnilux {

struct BakeStats {
  std::size_t cells = 0;
  std::size_t rays = 0;
  double seconds = 0;
};

// Fills panels[i].irradiance for every reflecting panel. `geometry` holds panel i as
// geometry id i. Runs on all cores (OpenCV's parallel_for_).
BakeStats bake_lighting(std::vector<Panel>& panels, const EmbreeScene& geometry, const LightingOptions& options,
                        std::uint64_t seed);

// The irradiance at a point with normal `n` from the emitters alone (direct light) and
// from the reflected light of `panels` as they are (one gather), with the sample counts
// of `options` (table_hemisphere_samples for the indirect part). For checks and truth.
Eigen::Vector3d gather_irradiance(const std::vector<Panel>& panels, const EmbreeScene& geometry,
                                  const Eigen::Vector3d& point, const Eigen::Vector3d& n,
                                  const LightingOptions& options, std::uint64_t seed);

// The irradiance lightmap (laid out as Panel::irradiance) of a reflecting panel that is
// not part of `geometry`, such as the calibration board held in the air: it neither
// shadows nor lights the scene. Gathered as the bake's last pass gathers the table's
// (cells of table_cell_m, emitter_samples, table_hemisphere_samples, the indirect part
// low-pass filtered), from the panels' light as baked.
cv::Mat gather_lightmap(const std::vector<Panel>& panels, const EmbreeScene& geometry, const Panel& panel,
                        const LightingOptions& options, std::uint64_t seed);

}  // namespace omnilux
