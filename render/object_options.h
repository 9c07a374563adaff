// Options of one virtual object: a [[objects]] entry of the config.
#pragma once

#include <array>
#include <string>

#include "core/problem.h"

namespace omnilux {

enum class Primitive { kSphere, kCube, kDodecahedron, kHemisphere, kMesh };

// Simplified Torrance–Sparrow material (the paper's Eq. 15), linear RGB.
struct Material {
  std::array<double, 3> kd = {0.6, 0.6, 0.6};  // diffuse reflectance
  std::array<double, 3> ks = {0.0, 0.0, 0.0};  // specular reflectance
  double sigma = 0.3;                          // surface roughness (radians)

  bool operator==(const Material&) const = default;
};

struct ObjectOptions {
  std::string name;
  Primitive primitive = Primitive::kSphere;
  std::string mesh_file;                             // primitive = "mesh" only: OBJ or PLY
  std::array<double, 3> position_m = {0, 0, 0};      // world (board) frame
  std::array<double, 3> rotation_deg = {0, 0, 0};    // R = Rz(z)·Ry(y)·Rx(x)
  double scale_m = 0.05;                             // radius, half edge or mesh scale
  Material material;

  bool operator==(const ObjectOptions&) const = default;

  Problems validate() const;
};

}  // namespace omnilux
