#include "pipeline/map/delaunay.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <set>
#include <tuple>
#include <unordered_map>

#include <opencv2/imgproc.hpp>

namespace omnilux {

std::vector<Eigen::Vector3i> delaunay_triangulation(const std::vector<Eigen::Vector2d>& points) {
  // Finite points, duplicates merged (sorted so that merging is O(n log n)).
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(points.size()); ++i) {
    if (points[i].allFinite()) order.push_back(i);
  }
  if (order.size() < 3) return {};
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return std::tie(points[a].x(), points[a].y(), a) < std::tie(points[b].x(), points[b].y(), b);
  });
  std::vector<int> unique;
  for (int i : order) {
    bool duplicate = false;
    for (auto it = unique.rbegin(); it != unique.rend(); ++it) {
      if (points[i].x() - points[*it].x() > kDelaunayMergeDistancePx) break;
      if ((points[i] - points[*it]).norm() <= kDelaunayMergeDistancePx) {
        duplicate = true;
        break;
      }
    }
    if (!duplicate) unique.push_back(i);
  }
  if (unique.size() < 3) return {};

  double min_x = points[unique[0]].x(), max_x = min_x, min_y = points[unique[0]].y(), max_y = min_y;
  for (int i : unique) {
    min_x = std::min(min_x, points[i].x());
    max_x = std::max(max_x, points[i].x());
    min_y = std::min(min_y, points[i].y());
    max_y = std::max(max_y, points[i].y());
  }
  // Subdiv2D needs every point strictly inside its rectangle.
  const double margin = 1.0 + 0.01 * std::max(max_x - min_x, max_y - min_y);
  const cv::Rect rect(static_cast<int>(std::floor(min_x - margin)), static_cast<int>(std::floor(min_y - margin)),
                      static_cast<int>(std::ceil(max_x - min_x + 2 * margin)) + 1,
                      static_cast<int>(std::ceil(max_y - min_y + 2 * margin)) + 1);
  cv::Subdiv2D subdiv(rect);
  std::unordered_map<int, int> index_of_vertex;  // Subdiv2D vertex id → input index
  for (int i : unique) {
    const int id = subdiv.insert(cv::Point2f(static_cast<float>(points[i].x()), static_cast<float>(points[i].y())));
    index_of_vertex.emplace(id, i);  // a float collision keeps the first
  }

  // Walk the left face of every directed edge; keep faces of three real vertices.
  std::vector<int> leading;
  subdiv.getLeadingEdgeList(leading);
  std::set<std::array<int, 3>> seen;
  std::vector<Eigen::Vector3i> triangles;
  for (int lead : leading) {
    for (int e0 : {lead, subdiv.symEdge(lead)}) {
      const int e1 = subdiv.getEdge(e0, cv::Subdiv2D::NEXT_AROUND_LEFT);
      const int e2 = subdiv.getEdge(e1, cv::Subdiv2D::NEXT_AROUND_LEFT);
      if (subdiv.getEdge(e2, cv::Subdiv2D::NEXT_AROUND_LEFT) != e0) continue;
      std::array<int, 3> tri{};
      bool real = true;
      const std::array<int, 3> edges{e0, e1, e2};
      for (int k = 0; k < 3 && real; ++k) {
        const int v = subdiv.edgeOrg(edges[k]);
        const auto it = index_of_vertex.find(v);
        real = it != index_of_vertex.end();
        if (real) tri[k] = it->second;
      }
      if (!real || tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) continue;
      const Eigen::Vector2d& a = points[tri[0]];
      const Eigen::Vector2d& b = points[tri[1]];
      const Eigen::Vector2d& c = points[tri[2]];
      const double area2 = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
      if (area2 == 0) continue;  // collinear (float rounding in Subdiv2D)
      if (area2 < 0) std::swap(tri[1], tri[2]);
      std::array<int, 3> key = tri;
      std::sort(key.begin(), key.end());
      if (!seen.insert(key).second) continue;
      triangles.emplace_back(tri[0], tri[1], tri[2]);
    }
  }
  // Deterministic order, independent of Subdiv2D's edge numbering.
  std::sort(triangles.begin(), triangles.end(), [](const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
    return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
  });
  return triangles;
}

std::vector<std::vector<int>> boundary_loops(const std::vector<Eigen::Vector3i>& triangles) {
  // Directed edges; a boundary edge has no reverse twin.
  std::set<std::pair<int, int>> edges;
  for (const auto& t : triangles) {
    for (int k = 0; k < 3; ++k) edges.emplace(t[k], t[(k + 1) % 3]);
  }
  std::map<int, int> next;  // boundary edge a → b, keyed by a
  for (const auto& [a, b] : edges) {
    if (!edges.contains({b, a})) next.emplace(a, b);  // a vertex on two loops keeps one
  }
  std::vector<std::vector<int>> loops;
  std::set<int> used;
  for (const auto& [start, unused] : next) {
    if (used.contains(start)) continue;
    std::vector<int> loop;
    int v = start;
    while (!used.contains(v)) {
      used.insert(v);
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end()) break;
      v = it->second;
    }
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  return loops;
}

}  // namespace omnilux
