// Options of the radiance-map build: [map] in the config.
#pragma once

#include <string>

#include "core/problem.h"

namespace omnilux {

// Lens falloff compensation of the fisheye images.
enum class FalloffModel {
  kSato1999,   // (1+θ²)²·cos³(atan θ)·cos θ, the paper's Eq. 12
  kNone,       // no compensation
  kFlatField,  // divide by a measured flat-field image (flat_field_file)
};

// A correction of the falloff model fitted from FEV1 against FEV2 over the mesh
// (radiance_texture.h): when to fit and apply it.
enum class FalloffFit {
  kAuto,    // when the falloff check finds the lens otherwise than the model
  kOff,     // never: the check only warns
  kAlways,  // on every build (a lens known to be off the model)
};

struct MapOptions {
  int feature_count = 800;             // Tomasi–Kanade corners per fisheye image
  double feature_quality = 0.01;       // goodFeaturesToTrack quality level
  double feature_min_distance_px = 6;  // minimum spacing of corners
  double stereo_angle_tol_deg = 0.5;   // closest-approach distance over range, as an angle
  double min_parallax_deg = 1.0;       // below this, a match is too close to parallel rays
  FalloffModel falloff = FalloffModel::kSato1999;
  std::string flat_field_file;         // falloff = "flat_field" only
  FalloffFit falloff_fit = FalloffFit::kAuto;
  double theta_max_deg = 88.0;         // mask fisheye pixels beyond this angle off the axis
  double ground_height_m = -0.72;      // floor below the table top (z = 0)
  double rebuild_interval_s = 0;       // periodic rebuild; 0: only on start, light change or request
  double light_change_threshold = 0.2; // change of mean log-radiance that triggers a rebuild

  bool operator==(const MapOptions&) const = default;

  Problems validate() const;
};

}  // namespace omnilux
