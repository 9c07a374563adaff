#include "render/probe.h"

#include <fstream>
#include <limits>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/checks.h"
#include "core/error.h"
#include "render/environment_map.h"

namespace omnilux {

ExrImage render_probe(const RadianceField& field, const Eigen::Vector3d& at, const ProbeOptions& options) {
  if (options.width < 2 || options.width % 2 != 0) {
    throw Error(ErrorCode::kInvalidArgument, "render_probe: width must be even and positive");
  }
  if (options.samples_per_axis < 1) throw Error(ErrorCode::kInvalidArgument, "render_probe: samples_per_axis < 1");
  for (int i = 0; i < 3; ++i) {
    if (auto why = check::violation(at[i], check::kCoordinateM)) {
      throw Error(ErrorCode::kInvalidArgument, "render_probe: the point's " + std::string(1, "xyz"[i]) + " " + *why);
    }
  }
  const cv::Size size(options.width, options.width / 2);
  const int n = options.samples_per_axis;
  ExrImage image;
  image.bgr = cv::Mat(size, CV_32FC3);
  cv::Mat distance(size, CV_32FC1);
  std::vector<Ray> rays(static_cast<std::size_t>(size.width) * n * n);
  std::vector<FieldHit> hits(rays.size());
  std::vector<Eigen::Vector3f> radiance(rays.size());
  for (int row = 0; row < size.height; ++row) {
    for (int col = 0; col < size.width; ++col) {
      for (int sy = 0; sy < n; ++sy) {
        for (int sx = 0; sx < n; ++sx) {
          const Eigen::Vector2d p(col - 0.5 + (sx + 0.5) / n, row - 0.5 + (sy + 0.5) / n);
          rays[(static_cast<std::size_t>(col) * n + sy) * n + sx] = Ray{at, latlong_direction(p, size)};
        }
      }
    }
    field.trace(rays, hits, radiance);
    cv::Vec3f* out = image.bgr.ptr<cv::Vec3f>(row);
    float* d = distance.ptr<float>(row);
    for (int col = 0; col < size.width; ++col) {
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      double dist = 0;
      for (int k = 0; k < n * n; ++k) {
        const std::size_t i = static_cast<std::size_t>(col) * n * n + k;
        sum += radiance[i];
        dist += hits[i].distance;  // one infinite ray makes the mean infinite: the pixel sees the distance
      }
      sum /= static_cast<float>(n * n);
      out[col] = cv::Vec3f(sum.z(), sum.y(), sum.x());
      d[col] = static_cast<float>(dist / (n * n));
    }
  }
  image.planes.push_back({"distance_m", distance});
  return image;
}

Status write_sh9_json(const std::filesystem::path& path, const Sh9& sh, const Eigen::Vector3d& at) {
  nlohmann::json j = sh.to_json();
  j["at_m"] = {at.x(), at.y(), at.z()};
  j["frame"] = "world (board) frame, z up; real SH basis of Ramamoorthi & Hanrahan 2001, irradiance by their Eq. 13";
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) return fail(ErrorCode::kIo, path.string() + ": cannot write the SH9 coefficients");
  return {};
}

}  // namespace omnilux
