#include "render/geodesic_dome.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <map>
#include <string>
#include <utility>

#include "core/error.h"

namespace omnilux {
namespace {

struct Icosahedron {
  std::array<Eigen::Vector3d, 12> vertices;
  std::array<Eigen::Vector3i, 20> faces;
};

// The regular icosahedron on the unit sphere, faces counter-clockwise seen from outside.
Icosahedron icosahedron() {
  const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  Icosahedron ico;
  const std::array<Eigen::Vector3d, 12> raw = {
      Eigen::Vector3d(-1, phi, 0), Eigen::Vector3d(1, phi, 0),   Eigen::Vector3d(-1, -phi, 0),
      Eigen::Vector3d(1, -phi, 0), Eigen::Vector3d(0, -1, phi),  Eigen::Vector3d(0, 1, phi),
      Eigen::Vector3d(0, -1, -phi), Eigen::Vector3d(0, 1, -phi), Eigen::Vector3d(phi, 0, -1),
      Eigen::Vector3d(phi, 0, 1),  Eigen::Vector3d(-phi, 0, -1), Eigen::Vector3d(-phi, 0, 1)};
  for (std::size_t i = 0; i < raw.size(); ++i) ico.vertices[i] = raw[i].normalized();
  ico.faces = {Eigen::Vector3i(0, 11, 5), Eigen::Vector3i(0, 5, 1),  Eigen::Vector3i(0, 1, 7),
               Eigen::Vector3i(0, 7, 10), Eigen::Vector3i(0, 10, 11), Eigen::Vector3i(1, 5, 9),
               Eigen::Vector3i(5, 11, 4), Eigen::Vector3i(11, 10, 2), Eigen::Vector3i(10, 7, 6),
               Eigen::Vector3i(7, 1, 8),  Eigen::Vector3i(3, 9, 4),  Eigen::Vector3i(3, 4, 2),
               Eigen::Vector3i(3, 2, 6),  Eigen::Vector3i(3, 6, 8),  Eigen::Vector3i(3, 8, 9),
               Eigen::Vector3i(4, 9, 5),  Eigen::Vector3i(2, 4, 11), Eigen::Vector3i(6, 2, 10),
               Eigen::Vector3i(8, 6, 7),  Eigen::Vector3i(9, 8, 1)};
  return ico;
}

// The point a fraction t along the great-circle arc from unit a to unit b.
Eigen::Vector3d slerp(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double t) {
  const double omega = std::atan2(a.cross(b).norm(), a.dot(b));
  return ((std::sin((1 - t) * omega) * a + std::sin(t * omega) * b) / std::sin(omega)).normalized();
}

// Intersection, on the side of `near`, of the great circles through (p1, p2) and (q1, q2).
Eigen::Vector3d circle_intersection(const Eigen::Vector3d& p1, const Eigen::Vector3d& p2, const Eigen::Vector3d& q1,
                                    const Eigen::Vector3d& q2, const Eigen::Vector3d& near) {
  const Eigen::Vector3d d = p1.cross(p2).cross(q1.cross(q2)).normalized();
  return d.dot(near) >= 0 ? d : -d;
}

// Interior point (i, j, k) of face ABC (i + j + k = n; i counts towards B, j towards C,
// k towards A) on the sphere: each of the three families of lines of the flat grid
// becomes the great circle through the points that end it on the face's edges, spaced
// evenly by angle; the point is the mean of the three pairwise intersections (they
// nearly coincide). Far more uniform than projecting the flat grid from the centre,
// which crowds the nodes near the icosahedron's vertices.
Eigen::Vector3d interior_point(const Eigen::Vector3d& A, const Eigen::Vector3d& B, const Eigen::Vector3d& C, int i,
                               int j, int k, int n) {
  const double fi = static_cast<double>(i) / n, fj = static_cast<double>(j) / n, fk = static_cast<double>(k) / n;
  // Constant i: from AB at i to CB at i. Constant j: AC to BC at j. Constant k: BA to CA.
  const Eigen::Vector3d i1 = slerp(A, B, fi), i2 = slerp(C, B, fi);
  const Eigen::Vector3d j1 = slerp(A, C, fj), j2 = slerp(B, C, fj);
  const Eigen::Vector3d k1 = slerp(B, A, fk), k2 = slerp(C, A, fk);
  const Eigen::Vector3d flat = (fk * A + fi * B + fj * C).normalized();
  return (circle_intersection(i1, i2, j1, j2, flat) + circle_intersection(j1, j2, k1, k2, flat) +
          circle_intersection(k1, k2, i1, i2, flat))
      .normalized();
}

}  // namespace

double spherical_triangle_area(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const double numerator = std::abs(a.dot(b.cross(c)));
  const double denominator = 1.0 + a.dot(b) + b.dot(c) + c.dot(a);
  return 2.0 * std::atan2(numerator, denominator);
}

std::size_t GeodesicDome::node_count(int frequency) {
  const auto f = static_cast<std::size_t>(frequency);
  return 10 * f * f + 2;
}

namespace {

template <class Fn>
void for_each_edge_angle(const std::vector<Eigen::Vector3i>& triangles, const std::vector<Eigen::Vector3d>& d,
                         Fn&& fn) {
  // Each interior edge is shared by two triangles; visiting it twice does not change
  // a minimum, maximum or mean.
  for (const Eigen::Vector3i& t : triangles) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d& p = d[t[k]];
      const Eigen::Vector3d& q = d[t[(k + 1) % 3]];
      fn(std::atan2(p.cross(q).norm(), p.dot(q)));
    }
  }
}

}  // namespace

GeodesicDome::GeodesicDome(int frequency) : frequency_(frequency) {
  if (frequency < 1) {
    throw Error(ErrorCode::kInvalidArgument, "GeodesicDome: frequency must be at least 1, got " +
                                                 std::to_string(frequency));
  }
  const int n = frequency;
  const Icosahedron ico = icosahedron();
  directions_.reserve(node_count(n));
  for (const auto& v : ico.vertices) directions_.push_back(v);

  // Interior points of each icosahedron edge, created once, stored from its lower
  // vertex index to its higher one.
  std::map<std::pair<int, int>, int> edge_base;
  auto edge_point = [&](int from, int to, int step) {  // step in (0, n) from `from`
    const auto key = std::minmax(from, to);
    auto it = edge_base.find(key);
    if (it == edge_base.end()) {
      const int base = static_cast<int>(directions_.size());
      const Eigen::Vector3d& p = ico.vertices[key.first];
      const Eigen::Vector3d& q = ico.vertices[key.second];
      for (int t = 1; t < n; ++t) directions_.push_back(slerp(p, q, static_cast<double>(t) / n));
      it = edge_base.emplace(key, base).first;
    }
    const int t = from < to ? step : n - step;
    return it->second + t - 1;
  };

  triangles_.reserve(20 * static_cast<std::size_t>(n) * n);
  std::vector<int> grid;  // (i, j) of one face → node index, i + j <= n
  for (const Eigen::Vector3i& face : ico.faces) {
    const int a = face[0], b = face[1], c = face[2];
    const Eigen::Vector3d& A = ico.vertices[a];
    const Eigen::Vector3d& B = ico.vertices[b];
    const Eigen::Vector3d& C = ico.vertices[c];
    grid.assign(static_cast<std::size_t>((n + 1) * (n + 1)), -1);
    auto at = [&](int i, int j) -> int& { return grid[static_cast<std::size_t>(i * (n + 1) + j)]; };
    for (int i = 0; i <= n; ++i) {
      for (int j = 0; i + j <= n; ++j) {
        const int k = n - i - j;  // weight of A; i of B, j of C
        int index;
        if (i == 0 && j == 0) {
          index = a;
        } else if (i == n) {
          index = b;
        } else if (j == n) {
          index = c;
        } else if (j == 0) {
          index = edge_point(a, b, i);
        } else if (i == 0) {
          index = edge_point(a, c, j);
        } else if (k == 0) {
          index = edge_point(b, c, j);
        } else {
          index = static_cast<int>(directions_.size());
          directions_.push_back(interior_point(A, B, C, i, j, k, n));
        }
        at(i, j) = index;
      }
    }
    for (int i = 0; i < n; ++i) {
      for (int j = 0; i + j < n; ++j) {
        triangles_.emplace_back(at(i, j), at(i + 1, j), at(i, j + 1));
        if (i + j + 2 <= n) triangles_.emplace_back(at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
      }
    }
  }
  if (directions_.size() != node_count(n)) {
    throw Error(ErrorCode::kInternal, "GeodesicDome: built " + std::to_string(directions_.size()) +
                                          " nodes, expected " + std::to_string(node_count(n)));
  }

  solid_angles_.assign(directions_.size(), 0.0);
  for (const Eigen::Vector3i& t : triangles_) {
    const double third = spherical_triangle_area(directions_[t[0]], directions_[t[1]], directions_[t[2]]) / 3.0;
    for (int k = 0; k < 3; ++k) solid_angles_[t[k]] += third;
  }

  // Kept: the light integrator asks for it at every shaded point.
  double sum = 0;
  std::size_t count = 0;
  for_each_edge_angle(triangles_, directions_, [&](double a) {
    sum += a;
    ++count;
  });
  mean_spacing_rad_ = sum / static_cast<double>(count);
}

std::vector<std::uint32_t> GeodesicDome::hemisphere(const Eigen::Vector3d& normal) const {
  std::vector<std::uint32_t> nodes;
  nodes.reserve(directions_.size() / 2 + 1);
  for (std::size_t i = 0; i < directions_.size(); ++i) {
    if (directions_[i].dot(normal) > 0) nodes.push_back(static_cast<std::uint32_t>(i));
  }
  return nodes;
}


double GeodesicDome::spacing_ratio() const {
  double lo = std::numeric_limits<double>::infinity(), hi = 0;
  for_each_edge_angle(triangles_, directions_, [&](double a) {
    lo = std::min(lo, a);
    hi = std::max(hi, a);
  });
  return hi / lo;
}

double GeodesicDome::solid_angle_spread() const {
  const auto [lo, hi] = std::minmax_element(solid_angles_.begin(), solid_angles_.end());
  return *hi / *lo;
}

}  // namespace omnilux
