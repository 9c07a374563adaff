// Triangle meshes of the virtual objects: the paper's built-in test shapes (sphere,
// cube, dodecahedron, hemisphere) and OBJ/PLY files (read with assimp), placed in the
// world (board) frame by an [[objects]] entry.
//
// Triangles are wound counter-clockwise seen from outside, so (v1-v0)×(v2-v0) points
// out. Shading normals are per vertex: smooth on curved shapes, one per face (vertices
// duplicated) on flat-faced ones.
#pragma once

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "render/object_options.h"

namespace omnilux {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3d> normals;  // per vertex, unit
  std::vector<Eigen::Vector3i> triangles;

  // Shading normal at barycentrics (u, v) of triangle t: interpolated and normalised.
  Eigen::Vector3d normal_at(std::size_t t, double u, double v) const;
  Eigen::Vector3d point_at(std::size_t t, double u, double v) const;
  // Axis-aligned bounds.
  Eigen::Vector3d min_corner() const;
  Eigen::Vector3d max_corner() const;
};

// Unit-size shapes about the origin: a sphere of radius 1 (a geodesic sphere of the
// given icosahedral frequency), a cube of half edge 1, a dodecahedron of circumradius
// 1, and the upper half (z >= 0) of the unit sphere closed by its base disc at z = 0.
TriangleMesh make_sphere(int frequency = 16);
TriangleMesh make_cube();
TriangleMesh make_dodecahedron();
TriangleMesh make_hemisphere(int rings = 24, int segments = 96);

// Reads an OBJ or PLY (any format assimp reads) as one mesh: every mesh of the file,
// triangulated, with the file's node transforms applied, normals from the file or
// smooth ones computed. Throws omnilux::Error (kNotFound, or kInvalidInput naming the
// file) when it cannot be read or holds no triangles. The file is read in a child process
// that is given `timeout` before the file is refused as one the reader hangs on: a mesh
// that takes longer than kMeshReadTimeout to parse is no mesh for a table-top object.
inline constexpr std::chrono::milliseconds kMeshReadTimeout{30'000};
TriangleMesh load_mesh_file(const std::filesystem::path& path, std::chrono::milliseconds timeout = kMeshReadTimeout);

// x_world = position + R · (scale · x_object), R = Rz·Ry·Rx of rotation_deg.
TriangleMesh transformed(const TriangleMesh& mesh, double scale, const Eigen::Matrix3d& rotation,
                         const Eigen::Vector3d& position);

// A virtual object ready to render: its mesh in the world frame and its material.
struct VirtualObject {
  std::string name;
  TriangleMesh mesh;
  Material material;
};

// The object of an [[objects]] entry: its primitive (or its mesh file, relative to
// `base_dir`), posed in the world. Throws omnilux::Error as load_mesh_file does.
VirtualObject build_object(const ObjectOptions& options, const std::filesystem::path& base_dir = {});
std::vector<VirtualObject> build_objects(const std::vector<ObjectOptions>& options,
                                         const std::filesystem::path& base_dir = {});

}  // namespace omnilux
