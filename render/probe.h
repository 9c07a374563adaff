// Light probes: a radiance field seen from one point as an equirectangular HDR
// environment map (render/environment_map.h's convention, world frame, z up), for
// Blender, pbrt and game engines, with its nine SH irradiance coefficients.
#pragma once

#include <filesystem>

#include <Eigen/Core>

#include "core/exr_io.h"
#include "render/radiance_field.h"
#include "render/spherical_harmonics.h"

namespace omnilux {

struct ProbeOptions {
  int width = 512;            // the height is half of it
  int samples_per_axis = 2;   // n × n stratified rays per pixel, averaged (antialiasing)
};

// The colour image (linear RGB radiance) and a "distance_m" plane: the mean distance
// of the pixel's rays to the surface they hit, +infinity for the distant environment.
// Throws omnilux::Error (kInvalidArgument) for a width that is not even and positive or
// samples_per_axis < 1.
ExrImage render_probe(const RadianceField& field, const Eigen::Vector3d& at, const ProbeOptions& options = {});

// The probe JSON: {"at_m": [x, y, z], "frame": ..., "order": [...], "coefficients": [...]}.
Status write_sh9_json(const std::filesystem::path& path, const Sh9& sh, const Eigen::Vector3d& at);

}  // namespace omnilux
