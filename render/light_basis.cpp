#include "render/light_basis.h"

#include <cmath>

#include "core/error.h"

namespace omnilux {
namespace {

// The cube-map cell of a direction: face (0..5: +x, -x, +y, -y, +z, -z) and (u, v) in
// [0, 1) on it.
struct CubeCell {
  int face;
  float u, v;
};

CubeCell cube_cell(const Eigen::Vector3f& d) {
  const Eigen::Vector3f a = d.cwiseAbs();
  int axis = 0;
  if (a.y() > a[axis]) axis = 1;
  if (a.z() > a[axis]) axis = 2;
  const float m = a[axis] > 0 ? a[axis] : 1.0f;
  const int u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
  const int face = 2 * axis + (d[axis] < 0 ? 1 : 0);
  return {face, 0.5f * (d[u_axis] / m + 1), 0.5f * (d[v_axis] / m + 1)};
}

}  // namespace

LightBasis::LightBasis(const Eigen::Vector3d& centre, int dim_frequency, std::uint32_t bright_groups,
                       std::optional<std::uint32_t> table_primitive, float bright_threshold)
    : centre_(centre), bright_(bright_groups), table_primitive_(table_primitive), bright_threshold_(bright_threshold) {
  const GeodesicDome dome(dim_frequency);
  for (const Eigen::Vector3d& d : dome.directions()) dim_.push_back(d.cast<float>());
  size_ = bright_ + dim_.size() + (table_primitive_ ? 1 : 0);
  if (size_ > 0xffff) throw Error(ErrorCode::kInvalidArgument, "LightBasis: more than 65535 components");
  // Each cube cell takes the bin nearest its centre's direction.
  cube_.resize(6 * kCubeCells * kCubeCells);
  for (int face = 0; face < 6; ++face) {
    const int axis = face / 2, u_axis = (axis + 1) % 3, v_axis = (axis + 2) % 3;
    for (int j = 0; j < kCubeCells; ++j) {
      for (int i = 0; i < kCubeCells; ++i) {
        Eigen::Vector3f d;
        d[axis] = face % 2 ? -1.0f : 1.0f;
        d[u_axis] = 2 * (i + 0.5f) / kCubeCells - 1;
        d[v_axis] = 2 * (j + 0.5f) / kCubeCells - 1;
        d.normalize();
        std::size_t best = 0;
        for (std::size_t b = 1; b < dim_.size(); ++b) {
          if (dim_[b].dot(d) > dim_[best].dot(d)) best = b;
        }
        cube_[(static_cast<std::size_t>(face) * kCubeCells + j) * kCubeCells + i] = static_cast<std::uint16_t>(best);
      }
    }
  }
}

std::uint16_t LightBasis::of_direction(const Eigen::Vector3f& d) const {
  const CubeCell c = cube_cell(d);
  const int i = std::min(kCubeCells - 1, std::max(0, static_cast<int>(c.u * kCubeCells)));
  const int j = std::min(kCubeCells - 1, std::max(0, static_cast<int>(c.v * kCubeCells)));
  return static_cast<std::uint16_t>(bright_ + cube_[(static_cast<std::size_t>(c.face) * kCubeCells + j) * kCubeCells + i]);
}

std::uint16_t LightBasis::of_hit(const FieldHit& hit) const {
  if (table_primitive_ && hit.primitive == *table_primitive_) return static_cast<std::uint16_t>(size_ - 1);
  if (hit.distant()) return of_direction(hit.direction);
  return of_direction(hit.point - centre_.cast<float>());
}

std::uint16_t LightBasis::of_patch(const SurfacePatch& patch) const {
  if (patch.group > 0 && patch.group <= bright_) return static_cast<std::uint16_t>(patch.group - 1);
  if (patch.normal.isZero()) return of_direction(patch.direction.cast<float>());
  return of_direction((patch.point - centre_).cast<float>());
}

}  // namespace omnilux
