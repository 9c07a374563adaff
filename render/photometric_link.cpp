#include "render/photometric_link.h"

#include <algorithm>
#include <numbers>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "render/light_integrator.h"
#include "render/map_radiance_field.h"

namespace omnilux {

Eigen::Vector3d map_table_irradiance(const RadianceMap& map, const Eigen::Vector3d& point, int dome_frequency) {
  const MapRadianceField field(map);
  const ObjectScene none({});
  const LightIntegrator integrator(field, none, dome_frequency, {});
  return integrator.irradiance(point, Eigen::Vector3d::UnitZ(), false);
}

Result<PhotometricLink> photometric_link_from_board(const cv::Mat& frame, const ResponseLut& response,
                                                    const TsaiCamera& viewport, const Eigen::Vector2d& half_extent_m,
                                                    double albedo, const Eigen::Vector3d& board_irradiance) {
  if (frame.type() != CV_8UC3) return fail(ErrorCode::kInvalidArgument, "photometric link: the frame is not 8-bit BGR");
  if (!(board_irradiance.minCoeff() > 0)) {
    return fail(ErrorCode::kInvalidInput, "photometric link: the map gives no light on the board (E <= 0)");
  }
  std::vector<cv::Point> outline;
  for (const auto& [sx, sy] : {std::pair{-1, -1}, std::pair{1, -1}, std::pair{1, 1}, std::pair{-1, 1}}) {
    const Eigen::Vector2d px = viewport.project(Eigen::Vector3d(sx * half_extent_m.x(), sy * half_extent_m.y(), 0));
    if (!px.allFinite()) return fail(ErrorCode::kInvalidInput, "photometric link: the board is behind the viewport camera");
    outline.emplace_back(static_cast<int>(std::lround(px.x())), static_cast<int>(std::lround(px.y())));
  }
  cv::Mat mask = cv::Mat::zeros(frame.size(), CV_8UC1);
  cv::fillConvexPoly(mask, outline, cv::Scalar(255));
  std::array<std::vector<std::uint8_t>, 3> codes;
  for (int y = 0; y < frame.rows; ++y) {
    const cv::Vec3b* row = frame.ptr<cv::Vec3b>(y);
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < frame.cols; ++x) {
      if (!m[x]) continue;
      for (int c = 0; c < 3; ++c) codes[c].push_back(row[x][2 - c]);  // R, G, B
    }
  }
  PhotometricLink link;
  link.pixels = static_cast<int>(codes[0].size());
  if (link.pixels < kMinBoardPixels) {
    return fail(ErrorCode::kInvalidInput, "photometric link: the board covers " + std::to_string(link.pixels) +
                                              " pixels of the viewport (at least " + std::to_string(kMinBoardPixels) +
                                              " needed)");
  }
  link.board_irradiance = board_irradiance;
  for (int c = 0; c < 3; ++c) {
    auto& v = codes[c];
    const auto at = v.begin() + static_cast<std::ptrdiff_t>(kBoardWhitePercentile * (v.size() - 1));
    std::nth_element(v.begin(), at, v.end());
    if (*at == 255 || *at == 0) {
      return fail(ErrorCode::kInvalidInput, std::string("photometric link: the board's white is ") +
                                                (*at == 0 ? "black" : "saturated") + " in the viewport frame");
    }
    link.board_linear[c] = response.to_linear(*at);
    link.scale[c] = static_cast<float>(link.board_linear[c] / (albedo * board_irradiance[c] / std::numbers::pi));
  }
  return link;
}

}  // namespace omnilux
