// 2D Delaunay triangulation of points (the fisheye pixels of the matched features),
// on OpenCV's Subdiv2D, returning index triangles. Robust to what feature sets contain:
// duplicate points (merged: the first index stands for all), all-collinear sets (no
// triangle), fewer than three points (none), co-circular grids.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace omnilux {

// Points closer than this (pixels) are one point for the triangulation: Subdiv2D works
// in float, whose step at 2048 px is 1.2e-4 px.
inline constexpr double kDelaunayMergeDistancePx = 1e-3;

// Triangles as indices into `points`, counter-clockwise in the image's (x right, y
// down) coordinates, i.e. with positive signed area (x1−x0)(y2−y0) − (x2−x0)(y1−y0).
// Non-finite points are ignored.
std::vector<Eigen::Vector3i> delaunay_triangulation(const std::vector<Eigen::Vector2d>& points);

// The boundary of a triangulation: its edges used by one triangle only, chained into
// closed loops of vertex indices, each following the triangles' winding.
std::vector<std::vector<int>> boundary_loops(const std::vector<Eigen::Vector3i>& triangles);

}  // namespace omnilux
