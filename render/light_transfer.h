// What a full render keeps to relight its layers (render/relight.h): the transfer of
// every shaded pixel and E1 grid node over the light basis, and what the new map is
// measured against. Filled by render_layers, read by relight().
#pragma once

#include <array>
#include <cstdint>
#include <utility>
#include <memory>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/ray.h"
#include "render/light_basis.h"

namespace omnilux {

// E1 on the grid of every step-th pixel, interpolated bilinearly between its nodes.
struct E1Grid {
  int step = 8;
  int width = 0, height = 0;  // nodes
  std::vector<Eigen::Vector3d> values;

  E1Grid() = default;
  E1Grid(int image_width, int image_height, int grid_step)
      : step(grid_step),
        width((image_width + grid_step - 1) / grid_step + 1),
        height((image_height + grid_step - 1) / grid_step + 1),
        values(static_cast<std::size_t>(width) * height, Eigen::Vector3d::Zero()) {}

  Eigen::Vector3d& at_node(int gx, int gy) { return values[static_cast<std::size_t>(gy) * width + gx]; }
  const Eigen::Vector3d& at_node(int gx, int gy) const { return values[static_cast<std::size_t>(gy) * width + gx]; }
  // Bilinear between the nodes around pixel (x, y); a vector, not an Eigen expression of
  // the corners.
  Eigen::Vector3d at(double x, double y) const;
  double max_coeff() const;
};

// The lattices the renderer shades coarse to fine: pixels whose coordinates are both
// multiples of kLatticeStep first, then at each halving of the step h the pixels of the
// h-lattice that are not on the 2h one, each from its 2h-lattice neighbours at distance
// h: the two along its row or column, or the four diagonal ones. Returns their count.
inline constexpr int kLatticeStep = 8;
inline int lattice_neighbours(int x, int y, int h, std::array<std::pair<int, int>, 4>& at) {
  const bool odd_x = ((x / h) & 1) != 0, odd_y = ((y / h) & 1) != 0;
  if (!odd_x && !odd_y) return 0;
  if (odd_x && !odd_y) {
    at[0] = {x - h, y}, at[1] = {x + h, y};
    return 2;
  }
  if (!odd_x && odd_y) {
    at[0] = {x, y - h}, at[1] = {x, y + h};
    return 2;
  }
  at = {{{x - h, y - h}, {x + h, y - h}, {x - h, y + h}, {x + h, y + h}}};
  return 4;
}

// Rows of per-component RGB parts, one row per pixel (or grid node) listed in `index`.
struct TransferRows {
  struct Entry {
    std::uint16_t component;
    float rgb[3];
  };
  std::vector<std::uint32_t> index;  // pixel y·width + x, or grid node
  std::vector<std::uint32_t> begin;  // index.size() + 1 offsets into entries
  std::vector<Entry> entries;
  // Rows that are a pixel's samples (the table's blocked part): where in the image each
  // sample was, and its weight in the pixel's mean. Empty for rows of whole pixels.
  std::vector<Eigen::Vector2f> sample_at;
  std::vector<float> sample_weight;

  std::size_t rows() const { return index.size(); }
  // Appends a row of the split's parts divided by `divisor`.
  void append(std::uint32_t at, const LightSplit& split, double divisor);
  // Appends another's rows after these.
  void append(const TransferRows& other);
  // Σ_k scale_k · part_k of row r.
  Eigen::Vector3d relit(std::size_t r, const std::vector<Eigen::Vector3d>& scales) const;
  std::size_t bytes() const;
};

class LightTransfer {
 public:
  std::shared_ptr<const LightBasis> basis;
  cv::Size size;
  cv::Mat coverage;       // CV_32FC1, as rendered
  TransferRows objects;   // object radiance, per pixel with coverage > 0
  TransferRows blocked;   // the table's blocked part, per table sample where it is not zero
  cv::Mat lattice_mean;   // CV_8UC1: h where the pixel is its lattice neighbours' mean at distance h, else 0
  E1Grid e1_shape;        // the grid's geometry (values unused)
  TransferRows e1;        // per grid node on the table

  // The old map, measured: probe rays from the objects' centres, and what they met.
  std::vector<Ray> probe_rays;
  std::vector<Eigen::Vector3f> probe_radiance;
  std::vector<std::uint16_t> probe_component;
  // The bright regions (FEV1's labels at the threshold the patches were split at) and
  // each region's radiance summed over its pixels (B, G, R as FEV1 holds it).
  float bright_threshold = 0;
  cv::Mat bright_labels;  // CV_32SC1, empty when the field had no measured patches
  std::vector<Eigen::Vector3d> region_sum;  // R, G, B
  // Each labelled pixel (y·cols + x) and its old radiance, R, G, B.
  std::vector<std::uint32_t> region_pixel;
  std::vector<Eigen::Vector3f> region_radiance;
  // The old map's surfaces (its stereo, band and ground triangles) that the new map's
  // stereo points are checked against.
  std::vector<Eigen::Vector3f> surface_vertices;
  std::vector<Eigen::Vector3i> surface_triangles;
  // The fisheye poses of the old map.
  Eigen::Vector3d fev1_position = Eigen::Vector3d::Zero(), fev2_position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d fev1_rotation = Eigen::Matrix3d::Identity(), fev2_rotation = Eigen::Matrix3d::Identity();

  std::size_t bytes() const;
};

class MapRadianceField;
class ObjectScene;
// Measures the old map for `transfer` (its probes, bright regions and poses) and returns
// the basis the render splits over: centred on the objects' centroid, at the importance
// threshold seen from there. Null (and no transfer) when the field has more bright
// regions than kMaxBrightRegions.
std::shared_ptr<const LightBasis> measure_light_for_transfer(LightTransfer& transfer, const MapRadianceField& field,
                                                             const ObjectScene& objects);

}  // namespace omnilux
