#include "render/object_mesh.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numbers>
#include <string>

#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "core/checks.h"
#include "core/error.h"
#include "core/rotation.h"
#include "render/geodesic_dome.h"

namespace omnilux {

Eigen::Vector3d TriangleMesh::normal_at(std::size_t t, double u, double v) const {
  const Eigen::Vector3i& tri = triangles[t];
  const Eigen::Vector3d n = (1 - u - v) * normals[tri[0]] + u * normals[tri[1]] + v * normals[tri[2]];
  const double norm = n.norm();
  if (norm > 0) return n / norm;
  // Opposite vertex normals cancel: fall back to the face's own normal.
  return (vertices[tri[1]] - vertices[tri[0]]).cross(vertices[tri[2]] - vertices[tri[0]]).normalized();
}

Eigen::Vector3d TriangleMesh::point_at(std::size_t t, double u, double v) const {
  const Eigen::Vector3i& tri = triangles[t];
  return (1 - u - v) * vertices[tri[0]] + u * vertices[tri[1]] + v * vertices[tri[2]];
}

Eigen::Vector3d TriangleMesh::min_corner() const {
  Eigen::Vector3d m = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  for (const auto& v : vertices) m = m.cwiseMin(v);
  return m;
}

Eigen::Vector3d TriangleMesh::max_corner() const {
  Eigen::Vector3d m = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  for (const auto& v : vertices) m = m.cwiseMax(v);
  return m;
}

namespace {

// Appends a flat convex polygon (corners counter-clockwise seen from outside) as a fan.
void add_flat_polygon(TriangleMesh& mesh, const std::vector<Eigen::Vector3d>& corners) {
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < corners.size(); ++i) {
    normal += corners[i].cross(corners[(i + 1) % corners.size()]);  // Newell's method
  }
  normal.normalize();
  const int base = static_cast<int>(mesh.vertices.size());
  for (const auto& c : corners) {
    mesh.vertices.push_back(c);
    mesh.normals.push_back(normal);
  }
  for (int i = 1; i + 1 < static_cast<int>(corners.size()); ++i) mesh.triangles.emplace_back(base, base + i, base + i + 1);
}

}  // namespace

TriangleMesh make_sphere(int frequency) {
  const GeodesicDome dome(frequency);
  TriangleMesh mesh;
  mesh.vertices = dome.directions();
  mesh.normals = dome.directions();
  mesh.triangles = dome.triangles();
  return mesh;
}

TriangleMesh make_cube() {
  TriangleMesh mesh;
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign : {-1, 1}) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      n[axis] = sign;
      Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
      a[(axis + 1) % 3] = 1;
      b[(axis + 2) % 3] = 1;
      if (sign < 0) std::swap(a, b);  // keep a × b = n
      add_flat_polygon(mesh, {n - a - b, n + a - b, n + a + b, n - a + b});
    }
  }
  return mesh;
}

TriangleMesh make_dodecahedron() {
  // The dual of the icosahedron (the dome at ν = 1): a corner at the centre of each of
  // its 20 faces, a pentagon about each of its 12 vertices.
  const GeodesicDome icosahedron(1);
  const auto& ico_vertices = icosahedron.directions();
  const auto& ico_faces = icosahedron.triangles();
  std::vector<Eigen::Vector3d> corners;
  for (const auto& f : ico_faces) {
    corners.push_back((ico_vertices[f[0]] + ico_vertices[f[1]] + ico_vertices[f[2]]).normalized());
  }
  TriangleMesh mesh;
  for (std::size_t k = 0; k < ico_vertices.size(); ++k) {
    const Eigen::Vector3d& c = ico_vertices[k];
    const Eigen::Vector3d e1 = c.unitOrthogonal();
    const Eigen::Vector3d e2 = c.cross(e1);
    std::vector<std::pair<double, Eigen::Vector3d>> around;
    for (std::size_t f = 0; f < ico_faces.size(); ++f) {
      const auto& t = ico_faces[f];
      if (t[0] != static_cast<int>(k) && t[1] != static_cast<int>(k) && t[2] != static_cast<int>(k)) continue;
      around.emplace_back(std::atan2(corners[f].dot(e2), corners[f].dot(e1)), corners[f]);
    }
    // Counter-clockwise about the outward centre direction: outward winding.
    std::sort(around.begin(), around.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    std::vector<Eigen::Vector3d> polygon;
    for (const auto& [angle, p] : around) polygon.push_back(p);
    add_flat_polygon(mesh, polygon);
  }
  return mesh;
}

TriangleMesh make_hemisphere(int rings, int segments) {
  TriangleMesh mesh;
  // Curved cap: ring r at polar angle θ = (π/2)·r/rings, r = 0 the pole.
  mesh.vertices.emplace_back(0, 0, 1);
  mesh.normals.emplace_back(0, 0, 1);
  for (int r = 1; r <= rings; ++r) {
    const double theta = (std::numbers::pi / 2) * r / rings;
    for (int s = 0; s < segments; ++s) {
      const double phi = 2 * std::numbers::pi * s / segments;
      const Eigen::Vector3d p(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
      mesh.vertices.push_back(p);
      mesh.normals.push_back(p);
    }
  }
  auto ring_vertex = [segments](int r, int s) { return 1 + (r - 1) * segments + (s % segments); };
  for (int s = 0; s < segments; ++s) mesh.triangles.emplace_back(0, ring_vertex(1, s), ring_vertex(1, s + 1));
  for (int r = 1; r < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = ring_vertex(r, s), b = ring_vertex(r + 1, s), c = ring_vertex(r + 1, s + 1),
                d = ring_vertex(r, s + 1);
      mesh.triangles.emplace_back(a, b, c);
      mesh.triangles.emplace_back(a, c, d);
    }
  }
  // Base disc at z = 0 facing down, its rim the cap's last ring (duplicated for the
  // flat normal).
  const int centre = static_cast<int>(mesh.vertices.size());
  mesh.vertices.emplace_back(0, 0, 0);
  mesh.normals.emplace_back(0, 0, -1);
  for (int s = 0; s < segments; ++s) {
    mesh.vertices.push_back(mesh.vertices[ring_vertex(rings, s)]);
    mesh.normals.emplace_back(0, 0, -1);
  }
  for (int s = 0; s < segments; ++s) {
    mesh.triangles.emplace_back(centre, centre + 1 + (s + 1) % segments, centre + 1 + s);
  }
  return mesh;
}

namespace {

TriangleMesh read_mesh_with_assimp(const std::filesystem::path& path) {
  Assimp::Importer importer;
  // ValidateDataStructure runs before the other steps, which trust the importer's face
  // indices (a PLY face naming a vertex past the end crashed JoinIdenticalVertices).
  const aiScene* scene = importer.ReadFile(
      path.string(), aiProcess_ValidateDataStructure | aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                         aiProcess_GenSmoothNormals | aiProcess_PreTransformVertices | aiProcess_SortByPType |
                         aiProcess_FindInvalidData);
  if (!scene || (scene->mFlags & AI_SCENE_FLAGS_INCOMPLETE)) {
    throw Error(ErrorCode::kInvalidInput, path.string() + ": cannot read the mesh: " + importer.GetErrorString());
  }
  TriangleMesh mesh;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* in = scene->mMeshes[m];
    if (!(in->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;  // points and lines
    const int base = static_cast<int>(mesh.vertices.size());
    for (unsigned i = 0; i < in->mNumVertices; ++i) {
      const aiVector3D& p = in->mVertices[i];
      mesh.vertices.emplace_back(p.x, p.y, p.z);
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      if (in->mNormals) n = Eigen::Vector3d(in->mNormals[i].x, in->mNormals[i].y, in->mNormals[i].z);
      if (!(n.norm() > 0) || !n.allFinite()) n = Eigen::Vector3d::Zero();
      mesh.normals.push_back(n.norm() > 0 ? n.normalized() : n);
    }
    for (unsigned f = 0; f < in->mNumFaces; ++f) {
      const aiFace& face = in->mFaces[f];
      if (face.mNumIndices != 3) continue;
      for (unsigned k = 0; k < 3; ++k) {
        if (face.mIndices[k] >= in->mNumVertices) {
          throw Error(ErrorCode::kInvalidInput, path.string() + ": mesh " + std::to_string(m) + ", face " +
                                                    std::to_string(f) + ": vertex index out of range");
        }
      }
      mesh.triangles.emplace_back(base + static_cast<int>(face.mIndices[0]), base + static_cast<int>(face.mIndices[1]),
                                  base + static_cast<int>(face.mIndices[2]));
    }
  }
  if (mesh.triangles.empty()) throw Error(ErrorCode::kInvalidInput, path.string() + ": the mesh has no triangles");
  // Vertices assimp left without a normal (degenerate neighbourhoods) take the normal of
  // a face that uses them.
  for (const auto& t : mesh.triangles) {
    const Eigen::Vector3d face = (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) {
      if (mesh.normals[t[k]].squaredNorm() == 0 && face.norm() > 0) mesh.normals[t[k]] = face.normalized();
    }
  }
  for (const auto& v : mesh.vertices) {
    if (!v.allFinite()) throw Error(ErrorCode::kInvalidInput, path.string() + ": the mesh has a non-finite vertex");
  }
  return mesh;
}

// The child's answer on the pipe: a header, then the mesh's arrays or the error's text.
struct MeshReply {
  std::int32_t ok = 0;
  std::int32_t code = 0;
  std::uint64_t vertices = 0;
  std::uint64_t triangles = 0;
  std::uint64_t text_bytes = 0;
};

bool write_all(int fd, const void* data, std::size_t size) {
  const char* p = static_cast<const char*>(data);
  while (size > 0) {
    const ssize_t n = ::write(fd, p, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

// Reads `size` bytes before `deadline`; false on EOF, error or time-out. The time left is
// rounded up, so that a time-out returns only once the deadline has passed (which the
// caller then tells from a crash).
bool read_all(int fd, void* data, std::size_t size, std::chrono::steady_clock::time_point deadline) {
  char* p = static_cast<char*>(data);
  while (size > 0) {
    const auto left = std::chrono::ceil<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return false;
    pollfd pfd{fd, POLLIN, 0};
    const int ready = ::poll(&pfd, 1, static_cast<int>(std::min<std::int64_t>(left.count(), 1000)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready < 0) return false;
    if (ready == 0) continue;
    const ssize_t n = ::read(fd, p, size);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    p += n;
    size -= static_cast<std::size_t>(n);
  }
  return true;
}

[[noreturn]] void answer_and_exit(int fd, const std::filesystem::path& path) {
  MeshReply reply;
  std::string text;
  TriangleMesh mesh;
  try {
    mesh = read_mesh_with_assimp(path);
    reply.ok = 1;
    reply.vertices = mesh.vertices.size();
    reply.triangles = mesh.triangles.size();
  } catch (const Error& e) {
    reply.code = static_cast<std::int32_t>(e.code());
    text = e.what();
  } catch (const std::exception& e) {
    reply.code = static_cast<std::int32_t>(ErrorCode::kInvalidInput);
    text = path.string() + ": cannot read the mesh: " + e.what();
  }
  reply.text_bytes = text.size();
  bool written = write_all(fd, &reply, sizeof reply) && write_all(fd, text.data(), text.size());
  if (reply.ok) {
    written = written && write_all(fd, mesh.vertices.data(), mesh.vertices.size() * sizeof(Eigen::Vector3d)) &&
              write_all(fd, mesh.normals.data(), mesh.normals.size() * sizeof(Eigen::Vector3d)) &&
              write_all(fd, mesh.triangles.data(), mesh.triangles.size() * sizeof(Eigen::Vector3i));
  }
  ::_exit(written ? 0 : 1);
}

}  // namespace

// assimp reads dozens of formats and, on some broken files, asserts, leaks or loops
// (fuzz/regressions/object_mesh_fuzzer): the file is read in a child process, so that a
// crash or a hang there is an error naming the file, never the end of the daemon that
// reloads it.
TriangleMesh load_mesh_file(const std::filesystem::path& path, std::chrono::milliseconds timeout) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw Error(ErrorCode::kNotFound, path.string() + ": mesh file not found");
  }
  // A table-top object of more triangles than this is a scan to decimate first.
  constexpr std::uint64_t kMaxMeshElements = 50'000'000;
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    throw Error(ErrorCode::kIo, path.string() + ": cannot start the mesh reader: " + std::strerror(errno));
  }
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    throw Error(ErrorCode::kIo, path.string() + ": cannot start the mesh reader: " + std::strerror(errno));
  }
  if (child == 0) {
    ::close(fds[0]);
    answer_and_exit(fds[1], path);
  }
  ::close(fds[1]);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  MeshReply reply;
  std::string text;
  TriangleMesh mesh;
  // Nothing may throw before the child is reaped (an allocation can): a failure is no answer.
  const auto receive = [&]() noexcept {
    try {
      if (!read_all(fds[0], &reply, sizeof reply, deadline) || reply.text_bytes >= (1u << 20) ||
          reply.vertices > kMaxMeshElements || reply.triangles > kMaxMeshElements) {
        return false;
      }
      text.resize(reply.text_bytes);
      if (!read_all(fds[0], text.data(), text.size(), deadline)) return false;
      if (!reply.ok) return true;
      mesh.vertices.resize(reply.vertices);
      mesh.normals.resize(reply.vertices);
      mesh.triangles.resize(reply.triangles);
      return read_all(fds[0], mesh.vertices.data(), mesh.vertices.size() * sizeof(Eigen::Vector3d), deadline) &&
             read_all(fds[0], mesh.normals.data(), mesh.normals.size() * sizeof(Eigen::Vector3d), deadline) &&
             read_all(fds[0], mesh.triangles.data(), mesh.triangles.size() * sizeof(Eigen::Vector3i), deadline);
    } catch (...) {
      return false;
    }
  };
  const bool received = receive();
  ::close(fds[0]);
  const bool late = std::chrono::steady_clock::now() >= deadline;
  if (!received) ::kill(child, SIGKILL);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {
  }
  if (!received) {
    if (late) {
      throw Error(ErrorCode::kInvalidInput, path.string() + ": the mesh reader did not finish within " +
                                                check::format_number(timeout.count() / 1000.0) + " s");
    }
    if (WIFSIGNALED(status)) {
      throw Error(ErrorCode::kInvalidInput, path.string() + ": the mesh reader crashed on this file (signal " +
                                                std::to_string(WTERMSIG(status)) + ")");
    }
    throw Error(ErrorCode::kInvalidInput, path.string() + ": the mesh reader gave no usable answer");
  }
  if (!reply.ok) throw Error(static_cast<ErrorCode>(reply.code), text);
  return mesh;
}

TriangleMesh transformed(const TriangleMesh& mesh, double scale, const Eigen::Matrix3d& rotation,
                         const Eigen::Vector3d& position) {
  TriangleMesh out = mesh;
  for (auto& v : out.vertices) v = position + rotation * (scale * v);
  for (auto& n : out.normals) n = rotation * n;
  return out;
}

VirtualObject build_object(const ObjectOptions& options, const std::filesystem::path& base_dir) {
  TriangleMesh unit;
  switch (options.primitive) {
    case Primitive::kSphere: unit = make_sphere(); break;
    case Primitive::kCube: unit = make_cube(); break;
    case Primitive::kDodecahedron: unit = make_dodecahedron(); break;
    case Primitive::kHemisphere: unit = make_hemisphere(); break;
    case Primitive::kMesh: {
      std::filesystem::path file = options.mesh_file;
      if (file.is_relative() && !base_dir.empty()) file = base_dir / file;
      unit = load_mesh_file(file);
      break;
    }
  }
  const Eigen::Matrix3d rotation = rotation_from_euler_deg(options.rotation_deg);
  const Eigen::Vector3d position(options.position_m[0], options.position_m[1], options.position_m[2]);
  return {options.name, transformed(unit, options.scale_m, rotation, position), options.material};
}

std::vector<VirtualObject> build_objects(const std::vector<ObjectOptions>& options,
                                         const std::filesystem::path& base_dir) {
  std::vector<VirtualObject> objects;
  objects.reserve(options.size());
  for (const auto& o : options) objects.push_back(build_object(o, base_dir));
  return objects;
}

}  // namespace omnilux
