// The geodesic dome of the paper's Eq. 14: directions over the sphere from a
// frequency-ν subdivision of the icosahedron (class I), each with the solid angle of
// its cell, for summing radiance over directions.
//
// Each of the icosahedron's 20 faces is cut into ν² triangles whose corners are
// projected onto the unit sphere: 10ν² + 2 nodes. A node's weight is one third of the
// spherical area of every dome triangle it is a corner of, so the weights partition
// the sphere and sum to 4π exactly (up to rounding); they are nearly equal (within
// solid_angle_spread()), which is what makes the dome a uniform quadrature.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace omnilux {

class GeodesicDome {
 public:
  // Throws omnilux::Error (kInvalidArgument) for frequency < 1.
  explicit GeodesicDome(int frequency);

  // 10ν² + 2.
  static std::size_t node_count(int frequency);

  int frequency() const { return frequency_; }
  std::size_t size() const { return directions_.size(); }
  const std::vector<Eigen::Vector3d>& directions() const { return directions_; }  // unit
  const std::vector<double>& solid_angles() const { return solid_angles_; }       // steradians
  // The dome's triangles (indices into directions()), counter-clockwise seen from outside.
  const std::vector<Eigen::Vector3i>& triangles() const { return triangles_; }

  // Nodes strictly above the plane through the origin with this normal (d·n > 0): the
  // ones a surface with that normal receives light from. `normal` need not be unit.
  std::vector<std::uint32_t> hemisphere(const Eigen::Vector3d& normal) const;

  // Uniformity: the longest over the shortest dome edge (as angles), and the largest
  // over the smallest node solid angle.
  double spacing_ratio() const;
  double solid_angle_spread() const;
  // Mean angular distance between neighbouring nodes, radians.
  double mean_spacing_rad() const { return mean_spacing_rad_; }

 private:
  int frequency_;
  std::vector<Eigen::Vector3d> directions_;
  std::vector<double> solid_angles_;
  std::vector<Eigen::Vector3i> triangles_;
  double mean_spacing_rad_ = 0;
};

// Solid angle of the spherical triangle with corners at unit vectors a, b, c (Van
// Oosterom & Strackee 1983), in [0, 2π).
double spherical_triangle_area(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace omnilux
