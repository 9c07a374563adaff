#include "sim/synthetic/synthetic_board.h"

#include <cmath>
#include <numbers>
#include <random>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace omnilux {
namespace {

double deg_to_rad(double deg) { return deg * std::numbers::pi / 180.0; }

// Ink coverage of the board at board-plane point (x, y): 1 on a dot or black square.
class BoardInk {
 public:
  BoardInk(const BoardOptions& board, double margin_pitches) : board_(board), features_(board_layout(board)) {
    const Eigen::Vector3d& first = features_.front().world;
    origin_ = first.head<2>();  // feature (0, 0)
    double x_min = 1e300, x_max = -1e300, y_min = 1e300, y_max = -1e300;
    for (const BoardFeature& f : features_) {
      x_min = std::min(x_min, f.world.x());
      x_max = std::max(x_max, f.world.x());
      y_min = std::min(y_min, f.world.y());
      y_max = std::max(y_max, f.world.y());
    }
    const double margin = margin_pitches * board.pitch_m;
    extent_min_ = {x_min - margin, y_min - margin};
    extent_max_ = {x_max + margin, y_max + margin};
  }

  bool on_board(double x, double y) const {
    return x >= extent_min_.x() && x <= extent_max_.x() && y >= extent_min_.y() && y <= extent_max_.y();
  }

  bool inked(double x, double y) const {
    const double p = board_.pitch_m;
    const double u = x - origin_.x(), v = y - origin_.y();
    switch (board_.pattern) {
      case BoardPattern::kSymmetricCircles: return near_dot(static_cast<int>(std::lround(v / p)),
                                                            static_cast<int>(std::lround(u / p)), x, y);
      case BoardPattern::kAsymmetricCircles: {
        const int r0 = static_cast<int>(std::lround(v / (0.5 * p)));
        for (int r = r0 - 1; r <= r0 + 1; ++r) {
          const int c = static_cast<int>(std::lround(u / p - 0.5 * (((r % 2) + 2) % 2)));
          if (near_dot(r, c, x, y)) return true;
        }
        return false;
      }
      case BoardPattern::kChessboard: {
        // Inner corners at the feature positions: squares span [-1, cols] × [-1, rows].
        const double cu = std::floor(u / p), cv = std::floor(v / p);
        if (cu < -1 || cu > board_.cols - 1 || cv < -1 || cv > board_.rows - 1) return false;
        return ((static_cast<long>(cu) + static_cast<long>(cv)) & 1) == 0;
      }
    }
    return false;
  }

 private:
  bool near_dot(int r, int c, double x, double y) const {
    if (r < 0 || r >= board_.rows || c < 0 || c >= board_.cols) return false;
    const BoardFeature& f = features_[static_cast<size_t>(r) * board_.cols + c];
    const double dx = x - f.world.x(), dy = y - f.world.y();
    return dx * dx + dy * dy <= 0.25 * f.diameter_m * f.diameter_m;
  }

  BoardOptions board_;
  std::vector<BoardFeature> features_;
  Eigen::Vector2d origin_, extent_min_, extent_max_;
};

}  // namespace

TsaiCamera board_viewing_camera(double tilt_deg, double distance_m, double focal_px, int width, int height,
                                double kappa1, double azimuth_deg) {
  const double t = deg_to_rad(tilt_deg), a = deg_to_rad(azimuth_deg);
  const Eigen::Vector3d position0(0.0, -distance_m * std::sin(t), distance_m * std::cos(t));
  const Eigen::Vector3d up0(0.0, std::cos(t), std::sin(t));  // perpendicular to the view direction
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return look_at_camera(turn * position0, Eigen::Vector3d::Zero(), turn * up0, focal_px, width, height, kappa1);
}

CalibrationPoints synthetic_points(const TsaiCamera& camera, const std::vector<BoardFeature>& features, double noise_px,
                                   uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  CalibrationPoints points;
  points.reserve(features.size());
  for (const BoardFeature& f : features) {
    Eigen::Vector2d pixel = camera.project(f.world);
    if (noise_px > 0) pixel += noise_px * Eigen::Vector2d(noise(rng), noise(rng));
    points.push_back({f.world, pixel});
  }
  return points;
}

cv::Mat render_board_image(const TsaiCamera& camera, const BoardOptions& board, const BoardRenderOptions& options) {
  const int width = camera.intrinsics.width, height = camera.intrinsics.height;
  if (width <= 0 || height <= 0) throw Error(ErrorCode::kInvalidArgument, "render_board_image: the camera has no image size");
  if (options.supersampling < 1) throw Error(ErrorCode::kInvalidArgument, "render_board_image: supersampling < 1");
  const BoardInk ink(board, options.margin_pitches);
  const int n = options.supersampling;
  cv::Mat image(height, width, CV_32F);
  for (int v = 0; v < height; ++v) {
    float* row = image.ptr<float>(v);
    for (int u = 0; u < width; ++u) {
      double sum = 0;
      for (int j = 0; j < n; ++j) {
        for (int i = 0; i < n; ++i) {
          // Sample positions spread over the pixel's square, centred on (u, v).
          const Eigen::Vector2d pixel(u - 0.5 + (i + 0.5) / n, v - 0.5 + (j + 0.5) / n);
          const Ray ray = camera.ray_through_pixel(pixel);
          double level = options.table;
          if (ray.direction.z() != 0) {
            const double t = -ray.origin.z() / ray.direction.z();
            if (t > 0) {
              const Eigen::Vector3d hit = ray.at(t);
              if (ink.on_board(hit.x(), hit.y())) level = ink.inked(hit.x(), hit.y()) ? options.ink : options.paper;
            }
          }
          sum += level;
        }
      }
      row[u] = static_cast<float>(sum / (n * n));
    }
  }
  if (options.blur_sigma_px > 0) cv::GaussianBlur(image, image, cv::Size(0, 0), options.blur_sigma_px);
  if (options.noise_sigma > 0) {
    cv::Mat noise(image.size(), CV_32F);
    cv::RNG rng(options.seed);
    rng.fill(noise, cv::RNG::NORMAL, 0.0, options.noise_sigma);
    image += noise;
  }
  cv::Mat out;
  image.convertTo(out, CV_8U, 255.0);
  return out;
}

}  // namespace omnilux
