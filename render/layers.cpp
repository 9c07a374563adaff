#include "render/layers.h"

#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "core/checks.h"
#include "core/error.h"
#include "core/exr_io.h"
#include "core/json_file.h"

namespace omnilux {

Layers Layers::empty(cv::Size size) {
  Layers layers;
  layers.object_radiance = cv::Mat::zeros(size, CV_32FC3);
  layers.coverage = cv::Mat::zeros(size, CV_32FC1);
  layers.shadow_ratio = cv::Mat(size, CV_32FC3, cv::Scalar(1, 1, 1));
  return layers;
}

void Layers::check() const {
  if (coverage.type() != CV_32FC1 || object_radiance.type() != CV_32FC3 || shadow_ratio.type() != CV_32FC3) {
    throw Error(ErrorCode::kInvalidArgument, "Layers: object_radiance and shadow_ratio must be CV_32FC3, coverage CV_32FC1");
  }
  if (object_radiance.size() != coverage.size() || shadow_ratio.size() != coverage.size()) {
    throw Error(ErrorCode::kInvalidArgument, "Layers: the three layers must have the same size");
  }
  if ((bounds & cv::Rect(0, 0, coverage.cols, coverage.rows)) != bounds) {
    throw Error(ErrorCode::kInvalidArgument, "Layers: bounds leave the image");
  }
}

void Layers::update_bounds(float coverage_tolerance, float ratio_tolerance) {
  int x0 = coverage.cols, y0 = coverage.rows, x1 = -1, y1 = -1;
  for (int y = 0; y < coverage.rows; ++y) {
    const float* c = coverage.ptr<float>(y);
    const cv::Vec3f* s = shadow_ratio.ptr<cv::Vec3f>(y);
    for (int x = 0; x < coverage.cols; ++x) {
      const bool changed = c[x] > coverage_tolerance || std::abs(s[x][0] - 1) > ratio_tolerance ||
                           std::abs(s[x][1] - 1) > ratio_tolerance || std::abs(s[x][2] - 1) > ratio_tolerance;
      if (!changed) continue;
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  }
  bounds = x1 < 0 ? cv::Rect() : cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
}

Status save_layers(const std::filesystem::path& exr_file, const Layers& layers) {
  try {
    layers.check();
  } catch (const Error& e) {
    return fail(e.code(), exr_file.string() + ": " + e.what());
  }
  ExrImage image;
  image.bgr = layers.object_radiance;
  image.planes.push_back({"coverage", layers.coverage});
  std::vector<cv::Mat> s;
  cv::split(layers.shadow_ratio, s);
  image.planes.push_back({"shadow.B", s[0]});
  image.planes.push_back({"shadow.G", s[1]});
  image.planes.push_back({"shadow.R", s[2]});
  if (Status st = write_exr(exr_file, image); !st) return st;
  nlohmann::json meta = {{"photometric_scale_rgb", layers.photometric_scale},
                         {"bounds", {layers.bounds.x, layers.bounds.y, layers.bounds.width, layers.bounds.height}}};
  std::filesystem::path json_file = exr_file;
  json_file.replace_extension(".json");
  std::ofstream out(json_file);
  out << meta.dump(2) << "\n";
  if (!out) return fail(ErrorCode::kIo, json_file.string() + ": cannot write");
  return {};
}

Result<Layers> load_layers(const std::filesystem::path& exr_file) {
  Result<ExrImage> image = read_exr(exr_file);
  if (!image) return image.error();
  Layers layers;
  layers.object_radiance = image->bgr;
  const ExrPlane* coverage = image->plane("coverage");
  const ExrPlane* b = image->plane("shadow.B");
  const ExrPlane* g = image->plane("shadow.G");
  const ExrPlane* r = image->plane("shadow.R");
  if (!coverage || !b || !g || !r) {
    return fail(ErrorCode::kInvalidInput, exr_file.string() + ": layers need the planes coverage, shadow.R, shadow.G, shadow.B");
  }
  layers.coverage = coverage->values;
  cv::merge(std::vector<cv::Mat>{b->values, g->values, r->values}, layers.shadow_ratio);
  std::filesystem::path json_file = exr_file;
  json_file.replace_extension(".json");
  std::ifstream in(json_file);
  if (!in) return fail(ErrorCode::kNotFound, json_file.string() + ": missing (photometric scale and bounds)");
  in.close();
  Result<nlohmann::json> meta = read_json_file(json_file);
  if (!meta) return meta.error();
  try {
    const std::array<double, 3> scale = json_numbers_n<3>(json_required(*meta, "", "photometric_scale_rgb"),
                                                          "photometric_scale_rgb", check::kPhotometricScale);
    for (std::size_t c = 0; c < 3; ++c) layers.photometric_scale[c] = static_cast<float>(scale[c]);
    const nlohmann::json& bounds = json_required(*meta, "", "bounds");
    if (!bounds.is_array() || bounds.size() != 4) throw JsonFieldError{"bounds", "must be an array of 4 integers"};
    std::array<int, 4> box{};
    for (std::size_t i = 0; i < 4; ++i) {
      box[i] = static_cast<int>(json_integer(bounds[i], json_index("bounds", i), 0, check::kMaxImageSidePx));
    }
    layers.bounds = cv::Rect(box[0], box[1], box[2], box[3]);
    layers.check();
  } catch (const JsonFieldError& e) {
    return fail(ErrorCode::kInvalidInput, json_file.string() + ": " + e.text());
  } catch (const Error& e) {
    return fail(ErrorCode::kInvalidInput, json_file.string() + ": " + e.what());
  }
  return layers;
}

}  // namespace omnilux
