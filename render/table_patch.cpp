#include "render/table_patch.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/error.h"
#include "pipeline/map/radiance_map.h"

namespace omnilux {

Eigen::Vector3f TablePatch::radiance_at(const Eigen::Vector3d& point) const {
  if (image.empty() || !camera) return radiance;
  const Eigen::Vector2d pixel = camera->project(point);
  if (!pixel.allFinite()) return radiance;
  return sample_rgb(image, image_mask, pixel).value_or(radiance);
}

TablePatch table_patch_from_frame(const cv::Mat& frame, const ResponseLut& response, const std::array<float, 3>& scale,
                                  const TsaiCamera& viewport, const std::array<double, 4>& extent_m) {
  if (frame.type() != CV_8UC3 || frame.empty()) {
    throw Error(ErrorCode::kInvalidArgument, "table_patch_from_frame: the frame must be a CV_8UC3 image");
  }
  for (float s : scale) {
    if (!(s > 0) || !std::isfinite(s)) {
      throw Error(ErrorCode::kInvalidArgument,
                  "table_patch_from_frame: the photometric scale must be positive, not " + std::to_string(s));
    }
  }
  TablePatch table;
  const bool unbounded = std::all_of(extent_m.begin(), extent_m.end(), [](double v) { return v == 0; });
  table.min_m = unbounded ? Eigen::Vector2d::Constant(-kUnboundedTableHalfM) : Eigen::Vector2d(extent_m[0], extent_m[1]);
  table.max_m = unbounded ? Eigen::Vector2d::Constant(kUnboundedTableHalfM) : Eigen::Vector2d(extent_m[2], extent_m[3]);
  table.camera = viewport;
  table.image.create(frame.size(), CV_32FC3);
  table.image_mask.create(frame.size(), CV_8UC1);
  std::array<std::vector<float>, 3> seen;
  for (int y = 0; y < frame.rows; ++y) {
    const cv::Vec3b* in = frame.ptr<cv::Vec3b>(y);
    cv::Vec3f* out = table.image.ptr<cv::Vec3f>(y);
    std::uint8_t* mask = table.image_mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < frame.cols; ++x) {
      out[x] = cv::Vec3f(0, 0, 0);
      mask[x] = 0;
      const Ray ray = viewport.ray_through_pixel({x, y});
      if (!(ray.direction.z() < 0)) continue;
      const Eigen::Vector3d p = ray.at(-ray.origin.z() / ray.direction.z());
      if (p.x() < table.min_m.x() || p.y() < table.min_m.y() || p.x() > table.max_m.x() || p.y() > table.max_m.y()) {
        continue;
      }
      const cv::Vec3b code = in[x];
      if (std::min({code[0], code[1], code[2]}) == 0 || std::max({code[0], code[1], code[2]}) == 255) continue;
      for (int c = 0; c < 3; ++c) {
        const float v = response.to_linear(code[c]) / scale[2 - c];  // B, G, R against R, G, B
        out[x][c] = v;
        seen[2 - c].push_back(v);
      }
      mask[x] = 255;
    }
  }
  for (int c = 0; c < 3; ++c) {
    std::vector<float>& v = seen[c];
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    table.radiance[c] = v[v.size() / 2];
  }
  return table;
}

}  // namespace omnilux
