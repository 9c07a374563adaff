#include "sim/board_print.h"

#include <algorithm>
#include <cmath>

namespace omnilux {

BoardPrint::BoardPrint(const SimBoardOptions& options) : options_(options) {
  const BoardOptions& b = options.board;
  const double p = b.pitch_m;
  const double radius = b.dot_diameter_m / 2;
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  if (b.pattern == BoardPattern::kAsymmetricCircles) {
    // OpenCV's layout, then centred and with y flipped so that row 0 is at +y.
    std::vector<Eigen::Vector2d> raw;
    for (int r = 0; r < b.rows; ++r) {
      for (int c = 0; c < b.cols; ++c) raw.emplace_back((2 * c + r % 2) * p, -r * p);
    }
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& q : raw) mean += q;
    mean /= static_cast<double>(raw.size());
    grid_origin_ = -mean;
    for (const auto& q : raw) features_.emplace_back(q.x() - mean.x(), q.y() - mean.y(), 0.0);
  } else {
    grid_origin_ = Eigen::Vector2d::Zero();
    for (int r = 0; r < b.rows; ++r) {
      for (int c = 0; c < b.cols; ++c) {
        features_.emplace_back((c - (b.cols - 1) / 2.0) * p, ((b.rows - 1) / 2.0 - r) * p, 0.0);
      }
    }
  }
  radii_.assign(features_.size(), radius);
  if (b.marker == BoardMarker::kCorner && !radii_.empty()) radii_[0] = radius * options.marker_scale;
  for (const auto& f : features_) {
    lo = lo.cwiseMin(f.head<2>());
    hi = hi.cwiseMax(f.head<2>());
  }
  // A chessboard's outer squares reach one pitch beyond its inner corners; dots reach a
  // radius beyond their centres (the marker's, at most).
  reach_ = b.pattern == BoardPattern::kChessboard ? p : *std::max_element(radii_.begin(), radii_.end());
  half_size_ = (hi - lo) / 2 + Eigen::Vector2d::Constant(reach_ + options.margin_m);
}

std::optional<float> BoardPrint::reflectance(double x, double y) const {
  if (std::abs(x) > half_size_.x() || std::abs(y) > half_size_.y()) return std::nullopt;
  const BoardOptions& b = options_.board;
  const float white = static_cast<float>(b.albedo), black = static_cast<float>(options_.dot_albedo);
  const double p = b.pitch_m;
  if (b.pattern == BoardPattern::kChessboard) {
    const double gx = x / p + (b.cols + 1) / 2.0, gy = y / p + (b.rows + 1) / 2.0;
    if (gx < 0 || gy < 0 || gx >= b.cols + 1 || gy >= b.rows + 1) return white;
    const int sx = static_cast<int>(gx), sy = static_cast<int>(gy);
    return (sx + sy) % 2 == 0 ? black : white;
  }
  auto on_dot = [&](int r, int c) {
    if (r < 0 || r >= b.rows || c < 0 || c >= b.cols) return false;
    const std::size_t i = static_cast<std::size_t>(r) * b.cols + c;
    const double dx = x - features_[i].x(), dy = y - features_[i].y();
    return dx * dx + dy * dy <= radii_[i] * radii_[i];
  };
  if (b.pattern == BoardPattern::kSymmetricCircles) {
    // Dots are smaller than half the pitch apart (validate()), so only the nearest
    // grid position can hold the point.
    const int c = static_cast<int>(std::lround(x / p + (b.cols - 1) / 2.0));
    const int r = static_cast<int>(std::lround((b.rows - 1) / 2.0 - y / p));
    return on_dot(r, c) ? black : white;
  }
  // Asymmetric: rows one pitch apart, dots two pitches apart within a row.
  const double gx = (x - grid_origin_.x()) / p, gy = -(y - grid_origin_.y()) / p;
  const int r0 = static_cast<int>(std::lround(gy));
  for (int r = r0 - 1; r <= r0 + 1; ++r) {
    const int parity = ((r % 2) + 2) % 2;
    const int c = static_cast<int>(std::lround((gx - parity) / 2.0));
    if (on_dot(r, c)) return black;
  }
  return white;
}

}  // namespace omnilux
