#include "render/environment_map.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/exr_io.h"

namespace omnilux {

Eigen::Vector3d latlong_direction(const Eigen::Vector2d& pixel, cv::Size size) {
  const double phi = 2 * std::numbers::pi * (pixel.x() + 0.5) / size.width;
  const double theta = std::numbers::pi * (pixel.y() + 0.5) / size.height;
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

Eigen::Vector2d latlong_pixel(const Eigen::Vector3d& direction, cv::Size size) {
  const Eigen::Vector3d d = direction.normalized();
  double phi = std::atan2(d.y(), d.x());
  if (phi < 0) phi += 2 * std::numbers::pi;
  const double theta = std::acos(std::clamp(d.z(), -1.0, 1.0));
  double col = phi / (2 * std::numbers::pi) * size.width - 0.5;
  if (col >= size.width - 0.5) col -= size.width;
  return {col, theta / std::numbers::pi * size.height - 0.5};
}

double latlong_pixel_solid_angle(int row, cv::Size size) {
  const double top = std::numbers::pi * row / size.height;
  const double bottom = std::numbers::pi * (row + 1) / size.height;
  return 2 * std::numbers::pi / size.width * (std::cos(top) - std::cos(bottom));
}

EnvironmentMap::EnvironmentMap(cv::Mat bgr) : bgr_(std::move(bgr)) {
  if (bgr_.type() != CV_32FC3 || bgr_.empty() || bgr_.cols != 2 * bgr_.rows) {
    throw Error(ErrorCode::kInvalidArgument, "EnvironmentMap: needs a CV_32FC3 image twice as wide as high, got " +
                                                 std::to_string(bgr_.cols) + " x " + std::to_string(bgr_.rows));
  }
}

EnvironmentMap EnvironmentMap::load(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(ErrorCode::kNotFound, path.string() + ": not found");
  cv::Mat image;
  if (path.extension() == ".exr") {
    Result<ExrImage> exr = read_exr(path);
    if (!exr) exr.error().raise();
    image = exr->bgr;
  } else {
    image = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
    if (image.empty()) throw Error(ErrorCode::kInvalidInput, path.string() + ": cannot read the environment map");
    if (image.channels() != 3) throw Error(ErrorCode::kInvalidInput, path.string() + ": needs 3 channels");
    if (image.depth() != CV_32F) image.convertTo(image, CV_32F);
  }
  if (image.cols != 2 * image.rows) {
    throw Error(ErrorCode::kInvalidInput, path.string() + ": a latitude-longitude map is twice as wide as high, this one is " +
                                              std::to_string(image.cols) + " x " + std::to_string(image.rows));
  }
  return EnvironmentMap(image);
}

Eigen::Vector3f EnvironmentMap::radiance(const Eigen::Vector3d& direction) const {
  const Eigen::Vector2d p = latlong_pixel(direction, bgr_.size());
  const int w = bgr_.cols, h = bgr_.rows;
  const double y = std::clamp(p.y(), 0.0, h - 1.0);
  const int x0 = static_cast<int>(std::floor(p.x()));
  const int y0 = std::min(static_cast<int>(std::floor(y)), h - 1);
  const double fx = p.x() - x0, fy = y - y0;
  const int y1 = std::min(y0 + 1, h - 1);
  auto at = [&](int x, int row) {
    const cv::Vec3f& v = bgr_.at<cv::Vec3f>(row, ((x % w) + w) % w);
    return Eigen::Vector3f(v[2], v[1], v[0]);
  };
  const Eigen::Vector3f top = static_cast<float>(1 - fx) * at(x0, y0) + static_cast<float>(fx) * at(x0 + 1, y0);
  const Eigen::Vector3f bottom = static_cast<float>(1 - fx) * at(x0, y1) + static_cast<float>(fx) * at(x0 + 1, y1);
  return static_cast<float>(1 - fy) * top + static_cast<float>(fy) * bottom;
}

Sh9 EnvironmentMap::sh9() const {
  // Each pixel is a patch of constant radiance: its coefficients are L times the exact
  // integral of Y_lm over the patch, ∫∫ Y_lm sin θ dθ dφ. Every Y_lm of bands 0-2 is a
  // product of a function of θ and one of φ, so the integral is a product of closed
  // forms per row and per column (a midpoint rule would leave an error of order
  // (π/H)² in band 2: 3% of L20 for a constant map of 16 rows).
  const int w = bgr_.cols, h = bgr_.rows;
  constexpr double kPi = std::numbers::pi;
  struct Column {
    double p0, pc, ps, p2c, p2s;  // ∫ 1, cos φ, sin φ, cos 2φ, sin 2φ dφ
  };
  std::vector<Column> columns(static_cast<std::size_t>(w));
  for (int c = 0; c < w; ++c) {
    const double a = 2 * kPi * c / w, b = 2 * kPi * (c + 1) / w;
    columns[c] = {b - a, std::sin(b) - std::sin(a), std::cos(a) - std::cos(b), (std::sin(2 * b) - std::sin(2 * a)) / 2,
                  (std::cos(2 * a) - std::cos(2 * b)) / 2};
  }
  // Basis constants as in sh9_basis.
  constexpr double k0 = 0.282095, k1 = 0.488603, k2 = 1.092548, k3 = 0.315392, k4 = 0.546274;
  Sh9 sh;
  for (int r = 0; r < h; ++r) {
    const double a = kPi * r / h, b = kPi * (r + 1) / h;
    const double ca = std::cos(a), cb = std::cos(b), sa = std::sin(a), sb = std::sin(b);
    const double t0 = ca - cb;                                            // ∫ sin θ
    const double tc = (sb * sb - sa * sa) / 2;                            // ∫ cos θ sin θ
    const double ts = (b - a) / 2 - (std::sin(2 * b) - std::sin(2 * a)) / 4;  // ∫ sin² θ
    const double tcc = (ca * ca * ca - cb * cb * cb) / 3;                 // ∫ cos² θ sin θ
    const double tsc = (sb * sb * sb - sa * sa * sa) / 3;                 // ∫ sin² θ cos θ
    const double tss = t0 - tcc;                                          // ∫ sin³ θ
    const cv::Vec3f* row = bgr_.ptr<cv::Vec3f>(r);
    for (int c = 0; c < w; ++c) {
      const Column& p = columns[c];
      const Eigen::Vector3d L(row[c][2], row[c][1], row[c][0]);
      const double basis[9] = {k0 * t0 * p.p0,        k1 * ts * p.ps,  k1 * tc * p.p0,
                               k1 * ts * p.pc,        k2 / 2 * tss * p.p2s, k2 * tsc * p.ps,
                               k3 * (3 * tcc - t0) * p.p0, k2 * tsc * p.pc, k4 * tss * p.p2c};
      for (int k = 0; k < 9; ++k) sh.coefficients[k] += L * basis[k];
    }
  }
  return sh;
}

}  // namespace omnilux
