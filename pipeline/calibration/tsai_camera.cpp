#include "pipeline/calibration/tsai_camera.h"

#include <cmath>
#include <fstream>
#include <limits>
#include <numbers>
#include <optional>
#include <sstream>

#include <Eigen/Geometry>
#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/json_file.h"

namespace omnilux {
namespace {

bool positive_finite(double v) { return std::isfinite(v) && v > 0; }

}  // namespace

TsaiIntrinsics TsaiIntrinsics::from_sensor(double ncx, double nfx, double dx, double dy, int width, int height) {
  TsaiIntrinsics k;
  k.ncx = ncx;
  k.nfx = nfx;
  k.dx = dx;
  k.dy = dy;
  k.dpx = nfx > 0 ? dx * ncx / nfx : 0.0;  // validate() reports nfx <= 0
  k.dpy = dy;
  k.width = width;
  k.height = height;
  k.cx = width > 0 ? 0.5 * (width - 1) : 0.0;
  k.cy = height > 0 ? 0.5 * (height - 1) : 0.0;
  return k;
}

Problems TsaiIntrinsics::validate() const {
  Problems problems;
  if (!positive_finite(f)) problems.push_back({"f", "must be a positive number"});
  if (!std::isfinite(kappa1)) problems.push_back({"kappa1", "must be a finite number"});
  if (!std::isfinite(cx)) problems.push_back({"cx", "must be a finite number"});
  if (!std::isfinite(cy)) problems.push_back({"cy", "must be a finite number"});
  if (!positive_finite(sx)) problems.push_back({"sx", "must be a positive number"});
  if (!positive_finite(dx)) problems.push_back({"dx", "must be a positive number"});
  if (!positive_finite(dy)) problems.push_back({"dy", "must be a positive number"});
  if (!positive_finite(dpx)) problems.push_back({"dpx", "must be a positive number"});
  if (!positive_finite(dpy)) problems.push_back({"dpy", "must be a positive number"});
  if (!positive_finite(ncx)) problems.push_back({"ncx", "must be a positive number"});
  if (!positive_finite(nfx)) problems.push_back({"nfx", "must be a positive number"});
  if (width < 0) problems.push_back({"width", "must not be negative"});
  if (height < 0) problems.push_back({"height", "must not be negative"});
  if (width > 0 && height > 0 && problems.empty()) {
    // With an image size, a camera that images it: f no longer than the longest lens,
    // and a distortion that keeps the image's corner on its own side of the centre
    // (|κ1| rd² < 1 there; strong barrel lenses reach about 0.5).
    const double size = std::max(width, height);
    if (f / dpy > kMaxFocalImageRatio * size) {
      problems.push_back({"f", fmt::format("{:g} px is more than {:g} times the {} x {} image (a field of view under "
                                           "0.3°)",
                                           f / dpy, kMaxFocalImageRatio, width, height)});
    }
    const double corner2 = std::pow(0.5 * width * dpx / sx, 2) + std::pow(0.5 * height * dpy, 2);
    if (!(std::abs(kappa1) * corner2 < 1)) {
      problems.push_back({"kappa1", fmt::format("{:g} distorts the image's corner by more than its radius", kappa1)});
    }
  }
  return problems;
}

double distorted_radius_ratio(double s, bool* clamped) {
  if (clamped) *clamped = false;
  if (s == 0) return 1.0;
  // Beyond the maximum barrel-distortion radius, Rd = sqrt(-1 / (3 κ1)), i.e. for
  // s < -4/27, Ru = Rd (1 + κ1 Rd²) has no positive root.
  constexpr double kBarrelLimit = -4.0 / 27.0;
  if (s <= kBarrelLimit) {
    if (clamped) *clamped = s < kBarrelLimit;
    return 1.0 / std::sqrt(-3.0 * s);
  }
  double g;
  // Below this |s| the series g = 1 - s + 3s² - 12s³ + O(s⁴) starts within 55 s⁴ < 4e-4
  // of the root, and Newton's convergence factor 3 s g / (3 s g² + 1) is below 0.2: three
  // steps (the last one below) reach rounding without Cardan's cube roots and
  // trigonometry, which cost ten times as much. Lens distortion at the image's corner
  // is |s| of a few percent.
  constexpr double kSeriesBelow = 0.05;
  if (std::abs(s) < kSeriesBelow) {
    g = 1.0 - s + 3.0 * s * s - 12.0 * s * s * s;
    for (int i = 0; i < 2; ++i) g -= (s * g * g * g + g - 1.0) / (3.0 * s * g * g + 1.0);
  } else {
    // g³ + p g + q = 0 with p = 1/s, q = -1/s (Cardan: Q = p/3, R = -q/2).
    const double Q = 1.0 / (3.0 * s);
    const double R = 1.0 / (2.0 * s);
    const double D = Q * Q * Q + R * R;
    if (D >= 0) {
      // One real root (s > 0): u v = -Q, and R > 0, so R + sqrt(D) does not cancel.
      const double u = std::cbrt(R + std::sqrt(D));
      g = u - Q / u;
    } else {
      // Three real roots (-4/27 < s < 0): the smaller positive one is the physical one.
      const double S = std::cbrt(std::hypot(R, std::sqrt(-D)));
      const double t = std::atan2(std::sqrt(-D), R) / 3.0;
      g = S * (std::sqrt(3.0) * std::sin(t) - std::cos(t));
    }
  }
  // One Newton step on h(g) = s g³ + g - 1 takes either start to rounding; skipped at
  // the double root (s = -4/27), where h' vanishes and the root is ill-conditioned.
  const double dh = 3.0 * s * g * g + 1.0;
  constexpr double kMinSlope = 1e-8;
  if (std::abs(dh) > kMinSlope) g -= (s * g * g * g + g - 1.0) / dh;
  return g;
}

Eigen::Vector2d distort_sensor(const Eigen::Vector2d& undistorted, double kappa1, bool* clamped) {
  const double ru2 = undistorted.squaredNorm();
  return undistorted * distorted_radius_ratio(kappa1 * ru2, clamped);
}

Eigen::Vector2d undistort_sensor(const Eigen::Vector2d& distorted, double kappa1) {
  return distorted * (1.0 + kappa1 * distorted.squaredNorm());
}

Eigen::Vector2d TsaiCamera::sensor_from_pixel(const Eigen::Vector2d& pixel) const {
  const TsaiIntrinsics& k = intrinsics;
  return {k.dpx * (pixel.x() - k.cx) / k.sx, k.dpy * (pixel.y() - k.cy)};
}

Eigen::Vector2d TsaiCamera::pixel_from_sensor(const Eigen::Vector2d& sensor) const {
  const TsaiIntrinsics& k = intrinsics;
  return {sensor.x() * k.sx / k.dpx + k.cx, sensor.y() / k.dpy + k.cy};
}

Eigen::Vector2d TsaiCamera::project(const Eigen::Vector3d& world) const {
  const Eigen::Vector3d c = R * world + T;
  if (!(c.z() > 0)) {
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    return {kNaN, kNaN};
  }
  const Eigen::Vector2d undistorted = intrinsics.f / c.z() * c.head<2>();
  return pixel_from_sensor(distort_sensor(undistorted, intrinsics.kappa1));
}

Ray TsaiCamera::ray_through_pixel(const Eigen::Vector2d& pixel) const {
  const Eigen::Vector2d u = undistort_sensor(sensor_from_pixel(pixel), intrinsics.kappa1);
  const Eigen::Vector3d direction_camera = Eigen::Vector3d(u.x(), u.y(), intrinsics.f).normalized();
  return Ray{centre(), R.transpose() * direction_camera};
}

TsaiCamera look_at_camera(const Eigen::Vector3d& position, const Eigen::Vector3d& target,
                          const Eigen::Vector3d& up, double focal_px, int width, int height, double kappa1) {
  if (!positive_finite(focal_px)) throw Error(ErrorCode::kInvalidArgument, "look_at_camera: focal_px must be positive");
  if (width <= 0 || height <= 0) {
    throw Error(ErrorCode::kInvalidArgument, "look_at_camera: width and height must be positive");
  }
  const Eigen::Vector3d forward = target - position;
  const double distance = forward.norm();
  if (!(distance > 0)) throw Error(ErrorCode::kInvalidArgument, "look_at_camera: position equals target");
  const Eigen::Vector3d z = forward / distance;
  const Eigen::Vector3d right = z.cross(up);
  // |z × up| = |up| sin(angle): below this sine the image's x axis is undefined.
  constexpr double kMinSine = 1e-9;
  if (!(right.norm() > kMinSine * up.norm())) {
    throw Error(ErrorCode::kInvalidArgument, "look_at_camera: up is parallel to the view direction");
  }
  const Eigen::Vector3d x = right.normalized();
  const Eigen::Vector3d y = z.cross(x);  // image rows grow downwards, against `up`
  TsaiCamera camera;
  camera.intrinsics = TsaiIntrinsics::from_sensor(width, width, 1.0, 1.0, width, height);
  camera.intrinsics.f = focal_px;
  camera.intrinsics.kappa1 = kappa1;
  camera.R.row(0) = x.transpose();
  camera.R.row(1) = y.transpose();
  camera.R.row(2) = z.transpose();
  camera.T = -camera.R * position;
  return camera;
}

Eigen::Matrix3d rotation_from_rpy(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

Eigen::Vector3d rpy_from_rotation(const Eigen::Matrix3d& R) {
  // Willson's solve_RPY_transform (after Paul, Robot Manipulators, p. 70).
  const double rz = std::atan2(R(1, 0), R(0, 0));
  const double sg = std::sin(rz), cg = std::cos(rz);
  const double ry = std::atan2(-R(2, 0), R(0, 0) * cg + R(1, 0) * sg);
  const double rx = std::atan2(R(0, 2) * sg - R(1, 2) * cg, R(1, 1) * cg - R(0, 1) * sg);
  return {rx, ry, rz};
}

nlohmann::json tsai_camera_to_json(const TsaiCamera& camera) {
  const TsaiIntrinsics& k = camera.intrinsics;
  nlohmann::json j;
  j["f"] = k.f;
  j["kappa1"] = k.kappa1;
  j["cx"] = k.cx;
  j["cy"] = k.cy;
  j["sx"] = k.sx;
  j["R"] = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) j["R"].push_back({camera.R(r, 0), camera.R(r, 1), camera.R(r, 2)});
  j["T"] = {camera.T.x(), camera.T.y(), camera.T.z()};
  j["sensor"] = {{"ncx", k.ncx}, {"nfx", k.nfx}, {"dx", k.dx}, {"dy", k.dy}, {"dpx", k.dpx}, {"dpy", k.dpy}};
  j["image_size"] = {k.width, k.height};
  return j;
}

namespace {

// Reads JSON numbers out of an object, naming the file and the key when one is wrong.
class JsonReader {
 public:
  explicit JsonReader(const std::string& source) : source_(source) {}

  Failure failure(const std::string& key, const std::string& reason) const {
    return fail(ErrorCode::kInvalidInput, source_ + ": " + key + ": " + reason);
  }

  bool number(const nlohmann::json& object, const std::string& key, const std::string& path, double& out,
              std::optional<Failure>& error) const {
    const auto it = object.find(key);
    if (it == object.end()) {
      error = failure(path, "missing");
      return false;
    }
    if (!it->is_number() || !std::isfinite(it->get<double>())) {
      error = failure(path, "must be a finite number");
      return false;
    }
    out = it->get<double>();
    return true;
  }

  bool vector(const nlohmann::json& value, const std::string& path, int size, double* out,
              std::optional<Failure>& error) const {
    if (!value.is_array() || static_cast<int>(value.size()) != size) {
      error = failure(path, "must be an array of " + std::to_string(size) + " numbers");
      return false;
    }
    for (int i = 0; i < size; ++i) {
      if (!value[i].is_number() || !std::isfinite(value[i].get<double>())) {
        error = failure(path + "[" + std::to_string(i) + "]", "must be a finite number");
        return false;
      }
      out[i] = value[i].get<double>();
    }
    return true;
  }

 private:
  std::string source_;
};

}  // namespace

Result<TsaiCamera> tsai_camera_from_json(const nlohmann::json& json, const std::string& source) {
  const JsonReader reader(source);
  if (!json.is_object()) return reader.failure("(top level)", "must be a JSON object");
  std::optional<Failure> error;
  TsaiCamera camera;
  TsaiIntrinsics& k = camera.intrinsics;
  if (!reader.number(json, "f", "f", k.f, error) || !reader.number(json, "kappa1", "kappa1", k.kappa1, error) ||
      !reader.number(json, "cx", "cx", k.cx, error) || !reader.number(json, "cy", "cy", k.cy, error) ||
      !reader.number(json, "sx", "sx", k.sx, error)) {
    return *error;
  }
  const auto r_it = json.find("R");
  if (r_it == json.end()) return reader.failure("R", "missing");
  if (!r_it->is_array() || r_it->size() != 3) return reader.failure("R", "must be 3 rows of 3 numbers");
  for (int r = 0; r < 3; ++r) {
    double row[3];
    if (!reader.vector((*r_it)[r], "R[" + std::to_string(r) + "]", 3, row, error)) return *error;
    camera.R.row(r) << row[0], row[1], row[2];
  }
  const auto t_it = json.find("T");
  if (t_it == json.end()) return reader.failure("T", "missing");
  if (!reader.vector(*t_it, "T", 3, camera.T.data(), error)) return *error;

  if (const auto s_it = json.find("sensor"); s_it != json.end()) {
    if (!s_it->is_object()) return reader.failure("sensor", "must be an object");
    if (!reader.number(*s_it, "ncx", "sensor.ncx", k.ncx, error) ||
        !reader.number(*s_it, "nfx", "sensor.nfx", k.nfx, error) ||
        !reader.number(*s_it, "dx", "sensor.dx", k.dx, error) || !reader.number(*s_it, "dy", "sensor.dy", k.dy, error) ||
        !reader.number(*s_it, "dpx", "sensor.dpx", k.dpx, error) ||
        !reader.number(*s_it, "dpy", "sensor.dpy", k.dpy, error)) {
      return *error;
    }
  }
  if (const auto i_it = json.find("image_size"); i_it != json.end()) {
    double size[2];
    if (!reader.vector(*i_it, "image_size", 2, size, error)) return *error;
    if (size[0] < 0 || size[1] < 0 || size[0] != std::floor(size[0]) || size[1] != std::floor(size[1])) {
      return reader.failure("image_size", "must be two non-negative integers");
    }
    k.width = static_cast<int>(size[0]);
    k.height = static_cast<int>(size[1]);
  }
  const Problems problems = k.validate();
  if (!problems.empty()) {
    const std::string field = problems.front().field;
    const bool in_sensor = field == "ncx" || field == "nfx" || field == "dx" || field == "dy" || field == "dpx" ||
                           field == "dpy";
    return reader.failure((in_sensor ? "sensor." : "") + field, problems.front().message);
  }
  // A rotation read from a file written with 17 significant digits is orthonormal to
  // about 1e-15; hand-written files get some slack, not a shear.
  constexpr double kOrthonormalTolerance = 1e-6;
  if ((camera.R * camera.R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > kOrthonormalTolerance) {
    return reader.failure("R", "is not orthonormal");
  }
  if (camera.R.determinant() < 0) return reader.failure("R", "is a reflection (determinant -1), not a rotation");
  return camera;
}

Status save_tsai_camera(const std::string& path, const TsaiCamera& camera) {
  return save_tsai_camera(path, camera, nlohmann::json::object());
}

Status save_tsai_camera(const std::string& path, const TsaiCamera& camera, const nlohmann::json& extra) {
  nlohmann::json j = tsai_camera_to_json(camera);
  if (extra.is_object()) {
    for (const auto& [key, value] : extra.items()) j[key] = value;
  }
  std::ofstream out(path);
  if (!out) return fail(ErrorCode::kIo, path + ": cannot open for writing");
  out << j.dump(2) << '\n';
  if (!out) return fail(ErrorCode::kIo, path + ": write failed");
  return {};
}

Result<TsaiCamera> load_tsai_camera(const std::string& path) {
  Result<nlohmann::json> json = read_json_file(path);
  if (!json) return json.error();
  return tsai_camera_from_json(*json, path);
}

}  // namespace omnilux
