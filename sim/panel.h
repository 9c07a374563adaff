// A panel of the simulated scene: a rectangle that is a Lambertian emitter of known
// radiance. Its front faces normal = edge_u × edge_v; the back has no radiance.
//
//   radiance(U, V) = emission · mask(U, V) + albedo(U, V) · E(U, V) / π
//
// with (U, V) in [0, 1]² along edge_u and edge_v, the emission only on lamps, windows
// and the sky, and E the irradiance baked into a lightmap (sim/lighting.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core/mat.hpp>

namespace omnilux {

enum class PanelKind {
  kSurface,  // reflects only
  kLamp,     // emits (source_index: the lamp)
  kWindow,   // emits through its panes, its frame reflects (source_index: the window)
  kSky,      // emits: the open sky
};

enum class PanelRole {
  kRoom,       // walls, floor, ceiling, fixtures
  kTableTop,   // the world plane z = 0; carries the board in the calibration frame
  kOnTable,    // the real objects on the table
  kTablePart,  // edges, underside and legs of the table
};

struct Panel {
  std::string name;
  PanelKind kind = PanelKind::kSurface;
  PanelRole role = PanelRole::kRoom;
  int source_index = -1;

  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d edge_u = Eigen::Vector3d::UnitX();
  Eigen::Vector3d edge_v = Eigen::Vector3d::UnitY();

  // Reflectance: `albedo` times the decoded texture (CV_8UC3 sRGB-coded, B, G, R), or
  // `albedo` alone without a texture. Linear RGB.
  Eigen::Vector3f albedo = Eigen::Vector3f::Zero();
  cv::Mat albedo_texture;
  // Emitted radiance (linear RGB) times the mask (CV_8UC1, 255 = full), or everywhere.
  Eigen::Vector3f emission = Eigen::Vector3f::Zero();
  cv::Mat emission_mask;
  // Where the mask is full, as (u0, v0, u1, v1) rectangles in panel coordinates (a
  // window's panes): the light bake samples each alone instead of sampling the mask's
  // steps. Empty: the whole panel.
  std::vector<Eigen::Vector4d> emitting_rects;
  // Irradiance at cell centres, CV_32FC3 (B, G, R), laid out as the textures are: cell
  // (col, row) centred on U = (col + ½) / cols, V = 1 - (row + ½) / rows. Empty: no
  // light arrives.
  cv::Mat irradiance;

  Eigen::Vector3d normal() const { return edge_u.cross(edge_v).normalized(); }
  double area() const { return edge_u.cross(edge_v).norm(); }
  Eigen::Vector3d point(double u, double v) const { return origin + u * edge_u + v * edge_v; }
  bool emits() const { return kind != PanelKind::kSurface && emission.maxCoeff() > 0; }
  bool reflects() const { return albedo.maxCoeff() > 0; }

  Eigen::Vector3f reflectance(double u, double v) const;
  Eigen::Vector3f emitted(double u, double v) const;
  Eigen::Vector3f irradiance_at(double u, double v) const;
  // The light it reflects: reflectance · E / π.
  Eigen::Vector3f reflected(double u, double v) const;
  Eigen::Vector3f radiance(double u, double v) const { return emitted(u, v) + reflected(u, v); }
};

// The panel coordinates (U, V) of a hit on triangle `primitive` (0 or 1, as built by
// panel_triangles) with barycentrics (b1, b2).
Eigen::Vector2d panel_uv(int primitive, float b1, float b2);

// The two triangles of a panel: (o, o+u, o+u+v) and (o, o+u+v, o+v).
void panel_triangles(const Panel& panel, Eigen::Vector3f vertices[4], Eigen::Vector3i triangles[2]);

// sRGB-decoded value of an 8-bit code (a table).
float srgb_decode(std::uint8_t code);

}  // namespace omnilux
