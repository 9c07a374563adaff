#include "pipeline/map/mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <set>
#include <string>

#include <Eigen/Geometry>

#include "pipeline/map/delaunay.h"

namespace omnilux {
namespace {

// Ground and band vertices closer than this to the one before them on the loop are
// merged away (a degenerate band quad).
constexpr double kMinBandEdgeM = 1e-6;

// Flags spikes among `pts` triangulated by `tris` (indices into pts).
std::vector<char> find_spikes(const std::vector<Eigen::Vector3d>& pts, const std::vector<Eigen::Vector3i>& tris,
                              const Eigen::Vector3d& c1) {
  std::vector<std::set<int>> neighbours(pts.size());
  for (const auto& t : tris) {
    for (int k = 0; k < 3; ++k) {
      neighbours[t[k]].insert(t[(k + 1) % 3]);
      neighbours[t[k]].insert(t[(k + 2) % 3]);
    }
  }
  const double log_ratio = std::log(kSpikeDepthRatio);
  std::vector<char> spike(pts.size(), 0);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (neighbours[i].size() < 3) continue;  // too few to outvote it
    const double di = (pts[i] - c1).norm();
    int agree = 0;
    for (int n : neighbours[i]) {
      const double dn = (pts[n] - c1).norm();
      if (di > 0 && dn > 0 && std::abs(std::log(di / dn)) < log_ratio) ++agree;
    }
    spike[i] = agree < kSpikeMinAgreement * static_cast<double>(neighbours[i].size());
  }
  return spike;
}

// The points and their FEV1 pixels, spikes removed: Delaunay, spike removal, Delaunay
// again on what is left (twice: removing a spike can expose its accomplice). Returns
// the triangles over what is left.
std::vector<Eigen::Vector3i> triangulate_without_spikes(std::vector<Eigen::Vector3d>& pts,
                                                        std::vector<Eigen::Vector2d>& pixels, const Eigen::Vector3d& c1,
                                                        MapBuildStats& stats) {
  std::vector<Eigen::Vector3i> tris = delaunay_triangulation(pixels);
  for (int pass = 0; pass < 2; ++pass) {
    const std::vector<char> spike = find_spikes(pts, tris, c1);
    const auto removed = static_cast<int>(std::count(spike.begin(), spike.end(), 1));
    if (removed == 0) break;
    stats.spikes_removed += removed;
    std::vector<Eigen::Vector3d> kept_pts;
    std::vector<Eigen::Vector2d> kept_px;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (spike[i]) continue;
      kept_pts.push_back(pts[i]);
      kept_px.push_back(pixels[i]);
    }
    pts = std::move(kept_pts);
    pixels = std::move(kept_px);
    tris = delaunay_triangulation(pixels);
  }
  return tris;
}

// The map's vertices and stereo triangles: only vertices a triangle uses (duplicates
// and collinear leftovers drop out).
void set_stereo_mesh(const std::vector<Eigen::Vector3d>& pts, std::vector<Eigen::Vector3i> tris, RadianceMap& map) {
  std::vector<int> remap(pts.size(), -1);
  map.vertices.clear();
  map.triangles.clear();
  map.triangle_source.clear();
  for (auto& t : tris) {
    for (int k = 0; k < 3; ++k) {
      if (remap[t[k]] < 0) {
        remap[t[k]] = static_cast<int>(map.vertices.size());
        map.vertices.push_back(pts[t[k]]);
      }
      t[k] = remap[t[k]];
    }
    map.triangles.push_back(t);
    map.triangle_source.push_back(TriangleSource::kStereo);
  }
}

int add_vertex(RadianceMap& map, const Eigen::Vector3d& v) {
  map.vertices.push_back(v);
  return static_cast<int>(map.vertices.size()) - 1;
}

void add_triangle(RadianceMap& map, int a, int b, int c, TriangleSource source) {
  map.triangles.emplace_back(a, b, c);
  map.triangle_source.push_back(source);
}

// Too few points for a mesh: a ground disc under the distant environment.
void add_ground_disc(const Eigen::Vector3d& foot, RadianceMap& map) {
  constexpr int kDiscSegments = 32;
  const int centre = add_vertex(map, foot);
  const int first = static_cast<int>(map.vertices.size());
  for (int k = 0; k < kDiscSegments; ++k) {
    const double a = 2 * std::numbers::pi * k / kDiscSegments;
    add_vertex(map, foot + kFallbackGroundRadiusM * Eigen::Vector3d(std::cos(a), std::sin(a), 0));
  }
  for (int k = 0; k < kDiscSegments; ++k) {
    add_triangle(map, centre, first + k, first + (k + 1) % kDiscSegments, TriangleSource::kGround);
  }
}

// Band: each vertex of the outer boundary `loop` dropped vertically to the ground at
// height h, a quad per edge; the ground: a fan from `foot` (below C1) to the dropped
// vertices. Returns whether the boundary winds once around the foot.
bool add_band_and_ground(const std::vector<int>& loop, const Eigen::Vector3d& foot, double h, RadianceMap& map) {
  std::vector<int> boundary;
  std::vector<int> dropped;
  for (int v : loop) {
    const Eigen::Vector3d g(map.vertices[v].x(), map.vertices[v].y(), h);
    if (!dropped.empty() && (g - map.vertices[dropped.back()]).norm() < kMinBandEdgeM) continue;
    boundary.push_back(v);
    dropped.push_back(add_vertex(map, g));
  }
  const int centre = add_vertex(map, foot);
  const std::size_t n = boundary.size();
  int wound_back = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const int a = boundary[k], b = boundary[(k + 1) % n];
    const int ga = dropped[k], gb = dropped[(k + 1) % n];
    add_triangle(map, a, b, gb, TriangleSource::kBand);
    add_triangle(map, a, gb, ga, TriangleSource::kBand);
    add_triangle(map, centre, ga, gb, TriangleSource::kGround);
    // A fan from the foot is only a floor if the boundary winds once around it.
    const Eigen::Vector3d ea = map.vertices[ga] - foot, eb = map.vertices[gb] - foot;
    if (ea.x() * eb.y() - ea.y() * eb.x() < 0) ++wound_back;
  }
  return !(wound_back > 0 && wound_back < static_cast<int>(n));
}

}  // namespace

void build_mesh(const std::vector<StereoPoint>& points, const std::vector<Feature>& features1,
                const FisheyeCamera& camera1, const MapOptions& options, RadianceMap& map, MapBuildStats& stats) {
  const Eigen::Vector3d c1 = camera1.pose().position_m;
  std::vector<Eigen::Vector3d> pts;
  std::vector<Eigen::Vector2d> pixels;
  for (const auto& p : points) {
    if (!p.point.allFinite()) continue;
    pts.push_back(p.point);
    pixels.push_back(features1[p.feature1].pixel);
  }
  std::vector<Eigen::Vector3i> tris = triangulate_without_spikes(pts, pixels, c1, stats);

  // Occlusion edges: Delaunay in FEV1's pixels joins a near thing's points to the far
  // ones around it in the image with sheets that are no surface.
  std::erase_if(tris, [&](const Eigen::Vector3i& t) {
    double lo = std::numeric_limits<double>::infinity(), hi = 0;
    for (int k = 0; k < 3; ++k) {
      const double d = (pts[t[k]] - c1).norm();
      lo = std::min(lo, d), hi = std::max(hi, d);
    }
    const bool edge = hi > kOcclusionEdgeRatio * lo;
    stats.triangles_occlusion_edge += edge;
    return edge;
  });
  set_stereo_mesh(pts, std::move(tris), map);
  stats.points = static_cast<int>(map.vertices.size());
  stats.triangles_stereo = static_cast<int>(map.triangles.size());

  const Eigen::Vector3d foot(c1.x(), c1.y(), options.ground_height_m);
  const auto loops = boundary_loops(map.triangles);
  if (loops.empty()) {
    stats.warnings.push_back({map_warning::kGroundOnly, "only " + std::to_string(pts.size()) +
                                                            " triangulated points: the map is a ground plane under "
                                                            "the distant environment"});
    add_ground_disc(foot, map);
  } else {
    if (loops.size() > 1) {
      stats.warnings.push_back(
          {map_warning::kBoundaryLoops, "the stereo mesh has " + std::to_string(loops.size()) + " boundary loops"});
    }
    // The longest loop is the outer boundary (a Delaunay triangulation has one: its hull).
    const auto& loop = *std::max_element(loops.begin(), loops.end(),
                                         [](const auto& a, const auto& b) { return a.size() < b.size(); });
    if (!add_band_and_ground(loop, foot, options.ground_height_m, map)) {
      stats.warnings.push_back({map_warning::kBoundaryOpen,
                                "the mesh boundary does not surround the camera: the ground may overlap itself"});
    }
  }

  // Wind every triangle counter-clockwise seen from C1: normals point into the room.
  for (auto& t : map.triangles) {
    const Eigen::Vector3d& a = map.vertices[t[0]];
    const Eigen::Vector3d n = (map.vertices[t[1]] - a).cross(map.vertices[t[2]] - a);
    if (n.dot(c1 - a) < 0) std::swap(t[1], t[2]);
  }
  const auto count = [&](TriangleSource source) {
    return static_cast<int>(std::count(map.triangle_source.begin(), map.triangle_source.end(), source));
  };
  stats.triangles_band = count(TriangleSource::kBand);
  stats.triangles_ground = count(TriangleSource::kGround);
}

}  // namespace omnilux
