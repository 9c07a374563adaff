#include "render/object_options.h"

#include <cmath>

#include "core/checks.h"

namespace omnilux {

Problems ObjectOptions::validate() const {
  Problems problems;
  if (name.empty()) problems.push_back({"name", "must not be empty"});
  if (primitive == Primitive::kMesh && mesh_file.empty()) {
    problems.push_back({"mesh_file", "primitive = \"mesh\" needs a mesh file (OBJ or PLY)"});
  }
  if (primitive != Primitive::kMesh && !mesh_file.empty()) {
    problems.push_back({"mesh_file", "only used with primitive = \"mesh\""});
  }
  check::numbers(problems, "position_m", position_m, check::kCoordinateM);
  check::numbers(problems, "rotation_deg", rotation_deg, check::kAngleDeg);
  check::number(problems, "scale_m", scale_m, check::kPositiveLengthM);
  auto in_unit = [](const std::array<double, 3>& v) {
    for (double x : v) {
      if (!(x >= 0 && x <= 1)) return false;
    }
    return true;
  };
  if (!in_unit(material.kd)) problems.push_back({"kd", "every channel must be in [0, 1]"});
  if (!in_unit(material.ks)) problems.push_back({"ks", "every channel must be in [0, 1]"});
  for (std::size_t c = 0; c < 3; ++c) {
    if (material.kd[c] + material.ks[c] > 1) {
      problems.push_back({"ks", "kd + ks must not exceed 1 in any channel: the surface would create energy"});
      break;
    }
  }
  if (!(material.sigma > 0 && material.sigma < 1.6)) problems.push_back({"sigma", "must be in (0, 1.6) radians"});
  return problems;
}

}  // namespace omnilux
