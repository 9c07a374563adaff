// The light basis a full render splits its sums over, so that a change of the light's
// intensities relights the layers without tracing (render/relight.h):
//
//   components [0, bright)           the field's bright regions (SurfacePatch::group 1..),
//                                    a lamp or a window each
//   components [bright, bright + d)  the dim rest, by the direction of the surface point
//                                    the light leaves, seen from `centre` (the objects'
//                                    centroid), binned to the nearest node of a geodesic
//                                    dome of frequency `dim_frequency`
//   the last component               the table top (the field's table primitive), when
//                                    the field has one
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

#include "render/geodesic_dome.h"
#include "render/radiance_field.h"

namespace omnilux {

class LightBasis {
 public:
  // `bright_groups`: the largest SurfacePatch::group of the field's bright patches at
  // `bright_threshold`, the importance threshold every object's split uses (one
  // threshold, so that one region is one component for all).
  LightBasis(const Eigen::Vector3d& centre, int dim_frequency, std::uint32_t bright_groups,
             std::optional<std::uint32_t> table_primitive, float bright_threshold);

  std::size_t size() const { return size_; }
  std::size_t bright_count() const { return bright_; }
  std::size_t dim_count() const { return dim_.size(); }
  bool has_table() const { return table_primitive_.has_value(); }
  const Eigen::Vector3d& centre() const { return centre_; }
  float bright_threshold() const { return bright_threshold_; }

  // The component of light leaving a field hit (a surface point or the distant
  // environment in the hit's direction).
  std::uint16_t of_hit(const FieldHit& hit) const;
  // The component of a bright patch: its group's, or for a patch of no group the dim
  // bin of where it is.
  std::uint16_t of_patch(const SurfacePatch& patch) const;
  // The dim bin of a direction (unit or not) from the centre.
  std::uint16_t of_direction(const Eigen::Vector3f& d) const;

 private:
  Eigen::Vector3d centre_;
  std::size_t bright_ = 0;
  std::size_t size_ = 0;
  std::optional<std::uint32_t> table_primitive_;
  float bright_threshold_;
  std::vector<Eigen::Vector3f> dim_;  // the bins' directions
  // Nearest bin per cell of a cube map over the directions, kCubeCells² cells a face.
  static constexpr int kCubeCells = 32;
  std::vector<std::uint16_t> cube_;
};

// A sum split over a basis: parts[k] is what component k gave; the sum itself is their
// total. Sums add to it; reset() zeroes it (only the parts touched since, so that a
// split of many components stays cheap for sums that touch few).
class LightSplit {
 public:
  void reset(std::size_t size) {
    if (parts_.size() != size) {
      parts_.assign(size, Eigen::Vector3d::Zero());
      used_.assign(size, 0);
      touched_.clear();
      return;
    }
    for (std::uint16_t k : touched_) parts_[k].setZero(), used_[k] = 0;
    touched_.clear();
  }
  void add(std::uint16_t component, const Eigen::Vector3d& value) {
    if (!used_[component]) used_[component] = 1, touched_.push_back(component);
    parts_[component] += value;
  }
  const std::vector<Eigen::Vector3d>& parts() const { return parts_; }
  // The components with a part, in the order they were first added.
  const std::vector<std::uint16_t>& touched() const { return touched_; }

 private:
  std::vector<Eigen::Vector3d> parts_;
  std::vector<std::uint8_t> used_;
  std::vector<std::uint16_t> touched_;
};

}  // namespace omnilux
