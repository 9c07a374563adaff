// The radiance map (the paper's Section III-B): a triangle mesh of the room in world
// coordinates whose texture is the radiance FEV1 saw, closed below by a ground plane,
// with the compensated FEV1 kept for the directions the mesh does not cover.
//
// Radiance at a mesh point p is FEV1's compensated radiance in the direction from C1
// to p: the texture is FEV1 projected from its centre, so radiance_at(p) and
// environment_radiance(p - C1) are the same lookup. Per-vertex radiance is that lookup
// at the vertices, for exporters and renderers that prefer vertex colours.
//
// Colour: Eigen vectors here are R, G, B; cv::Mat images are B, G, R in memory, as
// everywhere in omnilux. Radiance is linear, in the HDR merge's relative units.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "pipeline/map/fisheye_camera.h"

namespace omnilux {

// Where a triangle of the map comes from.
enum class TriangleSource : std::uint8_t {
  kStereo,  // Delaunay of matched FEV1 features through their triangulated points
  kBand,    // fills the gap between the stereo mesh's boundary and the ground
  kGround,  // the horizontal ground plane closing the lower half
  kLamp,    // a reconstructed lamp's (or window pane's) own surface (MapLamp)
};

// A surface within this share of a lamp's range of it, along FEV1's ray, is at the lamp
// (a triangle through the lamp's own corners, the ceiling it hangs from); one nearer
// C1 by more is a bad match's (pipeline/map/map_lamps.h drops it).
inline constexpr double kLampDepthSlack = 0.05;

// A lamp or a window pane FEV1 sees as a bright blob, reconstructed as a plane through
// its triangulated points (pipeline/map/map_lamps.h). Its FEV1 pixels are its own: the
// light there is the lamp's, placed on the lamp; another surface seen across them (a
// triangle that bridges the lamp) shows the radiance around the blob instead.
struct MapLamp {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // on the plane, world
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  // unit, the side C1 is on
  Eigen::Vector3f background_rgb = Eigen::Vector3f::Zero();  // FEV1's radiance around the blob
  int points = 0;  // triangulated points the plane was fitted to

  bool operator==(const MapLamp&) const = default;
  // Where the ray from `origin` along `direction` (unit) meets the plane; empty when it
  // does not, in front.
  std::optional<Eigen::Vector3d> hit(const Eigen::Vector3d& origin, const Eigen::Vector3d& direction) const;
};

// A degradation of the map worth telling, by a stable name (for /status, alerts and
// tests) with its message for people.
struct MapWarning {
  std::string name;
  std::string message;

  bool operator==(const MapWarning&) const = default;
};

// Clipped pixels that hold more than this share of the light FEV1 measures (a bare bulb a
// few pixels across that lights the table) are worth a warning, and their flux an
// estimate.
inline constexpr double kClippedShareOfNote = 0.01;

// A bright blob within this angle of the C1–C2 baseline, seen from C1, gets no depth
// from the two views: at 3 m, 20° off a 0.5 m baseline still gives 3° of parallax, 10°
// only 1.6°, near the 1° the stereo needs.
inline constexpr double kNearBaselineDeg = 20.0;

// The names of MapWarning.
namespace map_warning {
inline constexpr const char* kFewPoints = "few_points";                      // the room is coarse
inline constexpr const char* kGroundOnly = "ground_only";                    // no mesh: a ground plane
inline constexpr const char* kBoundaryLoops = "boundary_loops";              // the stereo mesh has holes
inline constexpr const char* kBoundaryOpen = "boundary_open";                // the mesh does not surround C1
inline constexpr const char* kUntriangulatedBlobs = "untriangulated_blobs";  // lamps lit as if from far away
inline constexpr const char* kFalloffMismatch = "falloff_mismatch";          // the lens falls off otherwise
inline constexpr const char* kClipped = "clipped";                           // saturated in every frame
inline constexpr const char* kFalloffFitted = "falloff_fitted";              // the lens's falloff was fitted
inline constexpr const char* kBlobNearBaseline = "blob_near_baseline";       // a lamp two views cannot place
}  // namespace map_warning

// What the build did, for logs, the map's JSON and the benchmark.
struct MapBuildStats {
  int features_fev1 = 0;          // corners + blob points found in FEV1
  int features_fev2 = 0;
  int blob_points_fev1 = 0;       // of which centroids and corners of bright blobs
  int blob_points_fev2 = 0;
  int candidate_pairs = 0;        // FEV1–FEV2 pairs within the angular tolerance
  int matched_unique = 0;         // FEV1 features with a single candidate (shared: the most alike's)
  int matched_by_depth_prior = 0;    // lamp features the surface around them decided
  int matched_by_nearest_pixel = 0;  // ambiguities the paper's rule decided
  int matched_by_mutual_best = 0;    // ... that mutual best match decided after it
  int matched_by_radiance = 0;       // ... that radiance similarity decided last
  int rejected_ambiguous = 0;     // ambiguities no rule could decide
  int rejected_other_lamp = 0;    // lamp features matched into another lamp than the rest of theirs
  int rejected_parallel = 0;      // |v1 × v2|² too small, or parallax below the minimum
  int rejected_behind = 0;        // closest approach behind a camera (t <= 0 or s <= 0)
  int points = 0;                 // triangulated points in the mesh
  int spikes_removed = 0;
  int triangles_occlusion_edge = 0;  // stereo triangles dropped across an occlusion edge
  int triangles_stereo = 0;
  int triangles_band = 0;
  int triangles_ground = 0;
  int lamps = 0;                     // bright blobs reconstructed as lamps (MapLamp)
  int lamps_inconsistent = 0;        // ... whose points lie in no one plane: left to the mesh
  int triangles_lamp = 0;
  int triangles_before_lamps = 0;    // stereo triangles dropped in front of a lamp (a bad match's)
  double mean_confidence = 0;     // over stereo triangles FEV2 sees
  double clipped_fraction_fev1 = 0;  // of the field within θ_max, saturated in every frame
  double clipped_fraction_fev2 = 0;
  double clipped_flux_share_fev1 = 0;  // of the light FEV1 measures, in its clipped pixels, at their bound
  // R, G, B: what the clipped pixels' radiance was multiplied by, their flux estimated
  // from the board (render/photometric_link.h); 0: not estimated (the bound).
  std::array<double, 3> clipped_flux_factor = {0, 0, 0};
  int bright_blobs_fev1 = 0;            // lamps and windows (window panes) FEV1 sees
  int bright_blobs_untriangulated = 0;  // ... none of whose points has a stereo point
  int bright_blobs_near_baseline = 0;   // ... of those, near the C1–C2 baseline (kNearBaselineDeg)
  int blobs_by_extra_view = 0;          // ... of which a further capture position placed
  // The lens falloff check: log(FEV1 / FEV2 radiance) = slope · (θ1² − θ2²) over the
  // stereo mesh (θ in radians off each camera's axis); 0 when the falloff model fits.
  double falloff_slope = 0;
  double falloff_slope_sigma = 0;  // its standard error; 0: not measured
  // The same check after a fitted falloff correction (RadianceMap::falloff_correction)
  // was applied: what the correction leaves. 0 without one.
  double falloff_residual_slope = 0;
  double falloff_residual_sigma = 0;
  std::vector<std::pair<std::string, double>> stage_ms;  // wall time per stage, in order
  std::vector<MapWarning> warnings;                      // degradations worth telling

  // Whether a warning of this name was raised.
  bool warned(const std::string& name) const;

  bool operator==(const MapBuildStats&) const = default;
};

// The lens's falloff beyond the map's model (map.falloff), fitted from FEV1 against FEV2
// over the mesh: the lens's response is the model's times exp(Σ a_k θ^{2k}), θ off the
// axis in radians, 1 on the axis. Empty: none applied.
struct FalloffCorrection {
  std::vector<double> log_coefficients;  // a_1, a_2, ...
  std::vector<double> sigma;             // their standard errors
  int samples = 0;                       // mesh samples fitted

  bool empty() const { return log_coefficients.empty(); }
  double factor(double theta) const;  // exp(Σ a_k θ^{2k})
  bool operator==(const FalloffCorrection&) const = default;
};

struct RadianceMap {
  // Mesh, world frame (metres). Triangles index vertices; each is wound counter-
  // clockwise seen from the room's inside (from C1), so normals point inwards.
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
  // Per vertex: FEV1's radiance where it sees the vertex, else filled from what it does
  // see (radiance_texture.h).
  std::vector<Eigen::Vector3f> vertex_radiance_rgb;
  std::vector<float> triangle_confidence;            // per triangle, [0, 1]; 0: no second opinion
  std::vector<TriangleSource> triangle_source;       // per triangle
  double ground_height_m = 0;                        // z of the ground plane

  // The cameras of the two captures, and FEV1 compensated for the lens falloff with its
  // mask (the distant environment and the texture).
  // (Optional only because a camera has no default; a built or loaded map has both.)
  std::optional<FisheyeCamera> fev1;
  std::optional<FisheyeCamera> fev2;
  cv::Mat fev1_radiance;  // CV_32FC3, B, G, R
  cv::Mat fev1_mask;      // CV_8UC1, 255 where fev1_radiance is valid
  // Applied to both images before the texture (fev1_radiance is corrected).
  FalloffCorrection falloff_correction;
  // FEV1's pixels saturated in every frame of the bracket (CV_8UC1, non-zero; empty:
  // none known): their radiance is a lower bound.
  cv::Mat fev1_clipped;
  // The reconstructed lamps and, per FEV1 pixel, 1 + the index of the lamp that owns it
  // (CV_16UC1; 0 or empty: none).
  std::vector<MapLamp> lamps;
  cv::Mat fev1_lamp;

  MapBuildStats stats;

  // FEV1's compensated radiance in a world direction (any length > 0), bilinear over the
  // valid pixels; empty where FEV1 has no valid pixel (masked, or outside its field).
  std::optional<Eigen::Vector3f> environment_radiance(const Eigen::Vector3d& direction_world) const;
  // The texture at a world point: FEV1's radiance in the direction from C1 to it.
  std::optional<Eigen::Vector3f> radiance_at(const Eigen::Vector3d& point_world) const {
    if (!fev1) return std::nullopt;
    return environment_radiance(point_world - fev1->pose().position_m);
  }
  // The lamp whose FEV1 pixels the direction from C1 to a world point falls on (the
  // pixel nearest it); empty for none.
  std::optional<std::size_t> lamp_at(const Eigen::Vector3d& point_world) const;
  // The radiance a point of a triangle from `source` shows: the texture, except where a
  // surface other than a lamp lies behind a lamp's pixels (further than the lamp by
  // more than kLampDepthSlack), which shows the radiance around the lamp.
  std::optional<Eigen::Vector3f> surface_radiance(const Eigen::Vector3d& point_world, TriangleSource source) const;

  // Below FEV1's image circle (the walls under its horizon, down to the floor): its
  // outermost valid radiance in the same azimuth about its axis as the direction from C1
  // to the point (the lowest valid pixel of that column, kHorizonInsetPx inside the
  // rim). The walls are taken to go on down as FEV1 last saw them, column
  // by column. Empty without FEV1 or where no pixel of that azimuth is valid.
  std::optional<Eigen::Vector3f> horizon_radiance(const Eigen::Vector3d& point_world) const;
  // The direction from C1 to a world point about FEV1's axis: (azimuth from its x axis
  // towards its y axis, angle off the axis), radians. Empty without FEV1 or at C1.
  std::optional<Eigen::Vector2d> fev1_polar(const Eigen::Vector3d& point_world) const;
  // The same by azimuth (radians about FEV1's axis, from its x axis towards its y axis),
  // searched inward from `theta_from` off the axis.
  std::optional<Eigen::Vector3f> fev1_edge_radiance(double azimuth, double theta_from) const;

  // Checks sizes and indices; throws omnilux::Error (kInvalidInput) naming the field.
  void check_consistent() const;
};

// RadianceMap::horizon_radiance searches inward in steps of this many pixels, and takes
// the radiance this many pixels inside the first valid one: the image circle's rim
// pixels are only partly lit.
inline constexpr double kHorizonStepPx = 2;
inline constexpr double kHorizonInsetPx = 3;

// Rec. 709 luminance of an R, G, B radiance.
inline double luminance(const Eigen::Vector3f& rgb) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }

// Bilinear sample of a CV_32FC3 BGR image at a pixel, over the pixels `mask` marks
// valid (weights renormalised); empty when none of the four neighbours is valid.
std::optional<Eigen::Vector3f> sample_rgb(const cv::Mat& bgr, const cv::Mat& mask, const Eigen::Vector2d& pixel);

// Multiplies the radiance of FEV1's clipped pixels by `factor` (R, G, B), and the vertex
// radiance read from them, and records it in the stats: their flux estimated.
void scale_clipped_radiance(RadianceMap& map, const Eigen::Vector3d& factor);

}  // namespace omnilux
