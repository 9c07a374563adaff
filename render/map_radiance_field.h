// The measured radiance map as a radiance field: rays are cast with Embree against the
// map's mesh (stereo, band and ground triangles); a hit takes the map's texture there
// (FEV1's compensated radiance in the direction from C1, the paper's Section III-B),
// or, where FEV1 has no valid pixel, on the band below its horizon the radiance it last
// saw in that column (RadianceMap::horizon_radiance, tabulated by azimuth), elsewhere
// the mesh's vertex radiance; a ray that leaves the mesh takes FEV1's radiance in its
// own direction (the distant-environment fallback).
//
// Optionally the table top, which the fisheye looking up never sees, is a rectangle
// of z = 0 with the radiance of render/table_patch.h (the viewport's image of it,
// through the photometric link): what the underside of an object on the table sees.
#pragma once

#include <memory>
#include <optional>

#include "pipeline/map/radiance_map.h"
#include "render/radiance_field.h"
#include "render/table_patch.h"

namespace omnilux {

// Bright pixels are pooled in square blocks of this many pixels per 256 of FEV1's width.
inline constexpr int kBrightPatchBlockPx = 1;

// FEV1's connected bright regions (8-connected valid pixels whose largest channel is
// above `threshold`), labelled 1 .. count, 0 elsewhere (CV_32SC1); `count` is set when
// given. The groups of bright_patches(threshold).
cv::Mat bright_region_labels(const RadianceMap& map, float threshold, int* count = nullptr);

class MapRadianceField : public RadianceField {
 public:
  // Keeps a reference to `map`, which must outlive the field. Throws omnilux::Error
  // (kInvalidInput) when the map is inconsistent.
  explicit MapRadianceField(const RadianceMap& map, std::optional<TablePatch> table = std::nullopt);
  ~MapRadianceField() override;

  const RadianceMap& map() const { return map_; }
  bool has_table() const { return table_.has_value(); }

  void intersect(std::span<const Ray> rays, std::span<FieldHit> hits) const override;
  void radiance(std::span<const FieldHit> hits, std::span<Eigen::Vector3f> radiance) const override;
  // FEV1's pixels above the threshold, each traced from C1 to the mesh: a patch of the
  // area the pixel's solid angle covers there, so the patches carry the flux FEV1
  // measured however thin the source (a 2.5 cm tube lamp is a few pixels across and
  // falls between the nodes of any practical dome). Pixels are pooled in blocks of
  // kBrightPatchBlockPx (scaled to FEV1's width over 256) to bound the count; nullopt
  // when the map has no FEV1 image.
  std::optional<std::vector<SurfacePatch>> bright_patches(float threshold) const override;

  // The hit's primitive is the map's triangle index, or table_primitive() for the table.
  std::uint32_t table_primitive() const { return static_cast<std::uint32_t>(map_.triangles.size()); }

 private:
  struct Impl;
  const RadianceMap& map_;
  std::optional<TablePatch> table_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace omnilux
