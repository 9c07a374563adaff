#include "pipeline/map/map_debug.h"

#include <cmath>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

#include "pipeline/hdr/hdr_preview.h"

namespace omnilux {
namespace {

cv::Point to_point(const Eigen::Vector2d& p) {
  return {static_cast<int>(std::lround(p.x())), static_cast<int>(std::lround(p.y()))};
}

void draw_features(cv::Mat& img, const std::vector<Feature>& features) {
  for (const auto& f : features) {
    const cv::Scalar colour = f.kind == FeatureKind::kCorner ? cv::Scalar(0, 255, 0) : cv::Scalar(0, 0, 255);
    cv::circle(img, to_point(f.pixel), 3, colour, 1, cv::LINE_AA);
  }
}

// Each image's file, for both the writer and the reader.
template <class Images, class Fn>
void for_each_file(Images& images, Fn&& fn) {
  fn("debug_fev1.png", images.fev1);
  fn("debug_fev2.png", images.fev2);
  fn("debug_features_fev1.png", images.features1);
  fn("debug_features_fev2.png", images.features2);
  fn("debug_mesh_fev1.png", images.wireframe);
}

}  // namespace

MapDebugImages draw_map_debug(const RadianceMap& map, const MapBuildTrace& trace) {
  MapDebugImages out;
  out.fev1 = tonemap_preview(map.fev1_radiance);
  out.fev2 = tonemap_preview(trace.fev2_radiance);
  out.features1 = out.fev1.clone();
  out.features2 = out.fev2.clone();
  out.wireframe = out.fev1.clone();
  draw_features(out.features1, trace.features1);
  draw_features(out.features2, trace.features2);
  for (const auto& m : trace.matches) {
    // The match's disparity, drawn on both: from here to where the other view saw it.
    const auto& p1 = trace.features1[m.feature1].pixel;
    const auto& p2 = trace.features2[m.feature2].pixel;
    cv::line(out.features1, to_point(p1), to_point(p2), cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
    cv::line(out.features2, to_point(p2), to_point(p1), cv::Scalar(0, 255, 255), 1, cv::LINE_AA);
  }
  if (map.fev1) {
    for (std::size_t t = 0; t < map.triangles.size(); ++t) {
      if (map.triangle_source[t] != TriangleSource::kStereo) continue;
      std::vector<cv::Point> pts;
      for (int k = 0; k < 3; ++k) {
        if (auto p = map.fev1->project_world(map.vertices[map.triangles[t][k]])) pts.push_back(to_point(*p));
      }
      if (pts.size() != 3) continue;
      // Colour by confidence: green trusted, red contradicted by FEV2.
      const double c = map.triangle_confidence[t];
      cv::polylines(out.wireframe, pts, true, cv::Scalar(0, 255 * c, 255 * (1 - c)), 1, cv::LINE_AA);
    }
  }
  return out;
}

void write_map_debug(const std::filesystem::path& dir, const MapDebugImages& images) {
  for_each_file(images, [&](const char* name, const cv::Mat& image) {
    if (image.empty()) return;
    const std::filesystem::path path = dir / name;
    if (!cv::imwrite(path.string(), image)) throw Error(ErrorCode::kIo, path.string() + ": cannot be written");
  });
}

MapDebugImages read_map_debug(const std::filesystem::path& dir) {
  MapDebugImages images;
  for_each_file(images, [&](const char* name, cv::Mat& image) {
    std::error_code ec;
    const std::filesystem::path path = dir / name;
    if (std::filesystem::is_regular_file(path, ec)) image = cv::imread(path.string(), cv::IMREAD_COLOR);
  });
  return images;
}

}  // namespace omnilux
