#include "render/object_mesh.h"

#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/rotation.h"

namespace omnilux {
namespace {

// Volume by the divergence theorem: exact for a closed mesh wound outwards.
double volume(const TriangleMesh& m) {
  double v = 0;
  for (const auto& t : m.triangles) v += m.vertices[t[0]].dot(m.vertices[t[1]].cross(m.vertices[t[2]])) / 6;
  return v;
}

// Every face normal agrees with the vertex normals of its corners (outward winding).
void expect_outward(const TriangleMesh& m) {
  ASSERT_EQ(m.normals.size(), m.vertices.size());
  for (const auto& t : m.triangles) {
    const Eigen::Vector3d face = (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) EXPECT_GT(face.dot(m.normals[t[k]]), 0);
  }
}

// A frequency-16 geodesic sphere's inscribed polyhedron: volume short of 4π/3 by about
// 3·(mean edge)²/8 relative (chord sag); about 0.3%.
constexpr double kTessellationVolumeTolerance = 0.005;

TEST(Primitives, SphereIsClosedAndOutward) {
  const TriangleMesh m = make_sphere();
  expect_outward(m);
  EXPECT_NEAR(volume(m) / (4 * std::numbers::pi / 3), 1.0, kTessellationVolumeTolerance);
}

TEST(Primitives, CubeHasHalfEdgeOne) {
  const TriangleMesh m = make_cube();
  expect_outward(m);
  EXPECT_EQ(m.triangles.size(), 12u);
  EXPECT_NEAR(volume(m), 8.0, 1e-12);
  EXPECT_TRUE(m.min_corner().isApprox(Eigen::Vector3d(-1, -1, -1)));
  EXPECT_TRUE(m.max_corner().isApprox(Eigen::Vector3d(1, 1, 1)));
}

TEST(Primitives, DodecahedronHasTwelvePentagonsOnTheUnitSphere) {
  const TriangleMesh m = make_dodecahedron();
  expect_outward(m);
  EXPECT_EQ(m.triangles.size(), 36u);  // 12 pentagons, 3 triangles each
  for (const auto& v : m.vertices) EXPECT_NEAR(v.norm(), 1.0, 1e-12);
  // Edge a = 4R / (√3 (1 + √5)); V = (15 + 7√5) a³ / 4.
  const double a = 4 / (std::sqrt(3.0) * (1 + std::sqrt(5.0)));
  EXPECT_NEAR(volume(m), (15 + 7 * std::sqrt(5.0)) * a * a * a / 4, 1e-9);
}

TEST(Primitives, HemisphereSitsOnItsBase) {
  const TriangleMesh m = make_hemisphere();
  expect_outward(m);
  EXPECT_NEAR(m.min_corner().z(), 0.0, 1e-12);
  EXPECT_NEAR(m.max_corner().z(), 1.0, 1e-12);
  EXPECT_NEAR(volume(m) / (2 * std::numbers::pi / 3), 1.0, kTessellationVolumeTolerance);
}

TEST(Primitives, ShadingNormalsInterpolate) {
  const TriangleMesh m = make_sphere(4);
  const Eigen::Vector3d n = m.normal_at(0, 1.0 / 3, 1.0 / 3);
  EXPECT_NEAR(n.norm(), 1.0, 1e-12);
  EXPECT_GT(n.dot(m.point_at(0, 1.0 / 3, 1.0 / 3).normalized()), 0.9999);
}

class MeshFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("omnilux_mesh_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }
  std::filesystem::path dir_;
};

// A unit right tetrahedron at the origin, wound outwards: volume 1/6.
constexpr const char* kTetraObj =
    "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
    "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";

TEST_F(MeshFileTest, ReadsObj) {
  const TriangleMesh m = load_mesh_file(write("tetra.obj", kTetraObj));
  EXPECT_EQ(m.triangles.size(), 4u);
  EXPECT_NEAR(volume(m), 1.0 / 6, 1e-9);
  for (const auto& n : m.normals) EXPECT_NEAR(n.norm(), 1.0, 1e-6);
}

TEST_F(MeshFileTest, ReadsAsciiPly) {
  const std::string ply =
      "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
  const TriangleMesh m = load_mesh_file(write("tetra.ply", ply));
  EXPECT_EQ(m.triangles.size(), 4u);
  EXPECT_NEAR(volume(m), 1.0 / 6, 1e-9);
}

TEST_F(MeshFileTest, QuadsAreTriangulated) {
  const TriangleMesh m = load_mesh_file(write("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n"));
  EXPECT_EQ(m.triangles.size(), 2u);
}

// The mesh file of a reproducer of the object-mesh fuzzer (fuzz/regressions/), without
// the harness's first byte (which picks the format).
std::string fuzz_reproducer(const std::string& name) {
  const std::filesystem::path file = std::filesystem::path(OMNILUX_SOURCE_DIR) / "fuzz/regressions/object_mesh_fuzzer" / name;
  std::ifstream in(file, std::ios::binary);
  EXPECT_TRUE(in) << file;
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_FALSE(bytes.empty()) << file;
  return bytes.empty() ? bytes : bytes.erase(0, 1);
}

// A PLY file on which assimp's own triangulation asserts (found by the object-mesh
// fuzzer): the reader runs in a child process, so the abort is an error naming the file.
TEST_F(MeshFileTest, AFileThatCrashesTheImporterIsAnErrorNamingIt) {
  const std::string bytes = fuzz_reproducer("assimp_triangulate_assert.ply.bin");
  try {
    load_mesh_file(write("asserts.ply", bytes));
    FAIL() << "the file read as a mesh";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
    EXPECT_NE(std::string(e.what()).find("asserts.ply"), std::string::npos) << e.what();
  }
}

// A PLY file on which assimp's parser loops for ever (found by the object-mesh fuzzer):
// the child is killed at the time-out, and the file is refused naming it. The loop does
// not end, so the short time-out here cannot be met by a busy machine's slow read.
TEST_F(MeshFileTest, AFileTheImporterHangsOnIsRefusedAtTheTimeOut) {
  constexpr std::chrono::milliseconds kShortTimeout{500};
  const std::string bytes = fuzz_reproducer("assimp_ply_parser_hang.ply.bin");
  try {
    load_mesh_file(write("hangs.ply", bytes), kShortTimeout);
    FAIL() << "the file read as a mesh";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
    EXPECT_NE(std::string(e.what()).find("hangs.ply"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("did not finish within 0.5 s"), std::string::npos) << e.what();
  }
}

TEST_F(MeshFileTest, MissingAndBrokenFilesNameTheFile) {
  try {
    load_mesh_file(dir_ / "absent.obj");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kNotFound);
    EXPECT_NE(std::string(e.what()).find("absent.obj"), std::string::npos);
  }
  try {
    load_mesh_file(write("garbage.ply", "ply\nthis is not a ply file\n"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
    EXPECT_NE(std::string(e.what()).find("garbage.ply"), std::string::npos);
  }
  try {
    load_mesh_file(write("points.obj", "v 0 0 0\nv 1 0 0\n"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
  }
}

TEST_F(MeshFileTest, ObjectOptionsPlaceTheMeshInTheWorld) {
  write("tetra.obj", kTetraObj);
  ObjectOptions o;
  o.name = "tetra";
  o.primitive = Primitive::kMesh;
  o.mesh_file = "tetra.obj";  // relative to the config's folder
  o.position_m = {0.1, 0.2, 0.3};
  o.rotation_deg = {10, 20, 30};
  o.scale_m = 0.5;
  const VirtualObject object = build_object(o, dir_);
  const Eigen::Matrix3d R = rotation_from_euler_deg(o.rotation_deg);
  // Vertex (1, 0, 0) of the file.
  const Eigen::Vector3d expected = Eigen::Vector3d(0.1, 0.2, 0.3) + R * Eigen::Vector3d(0.5, 0, 0);
  bool found = false;
  for (const auto& v : object.mesh.vertices) found |= (v - expected).norm() < 1e-6;
  EXPECT_TRUE(found);
  EXPECT_NEAR(volume(object.mesh), 0.125 / 6, 1e-6);  // volume scales by 0.5³, rotation keeps it
}

TEST(BuildObject, SphereRadiusIsScale) {
  ObjectOptions o;
  o.name = "ball";
  o.position_m = {0, 0, 0.05};
  o.scale_m = 0.05;
  const VirtualObject object = build_object(o);
  for (const auto& v : object.mesh.vertices) EXPECT_NEAR((v - Eigen::Vector3d(0, 0, 0.05)).norm(), 0.05, 1e-12);
}

}  // namespace
}  // namespace omnilux
