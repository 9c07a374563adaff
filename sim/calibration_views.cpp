#include "sim/calibration_views.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "core/error.h"

namespace omnilux {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
constexpr double kMinTiltDeg = 20;
constexpr double kMaxTiltDeg = 45;
// The in-plane rotation stays within this: a square grid without a marker is labelled by
// convention (+x the board edge closest to the image's +u), which then finds the
// board's own axes at every tilt of the range.
constexpr double kMaxInPlaneDeg = 25;
// The dots' bounding box spans this much of the image along the side that binds...
constexpr double kMinFill = 0.68;
constexpr double kMaxFill = 0.82;
// ... centred within this fraction of the image's width and height of its centre.
constexpr double kMaxOffset = 0.05;
// The fit of distance and position converges to a fraction of a pixel well within this.
constexpr int kFitIterations = 12;
// Directions around each dot (or corner) whose extreme points must be in view.
constexpr int kRimDirections = 8;

// Successive view parameters from additive recurrences (irrational steps): no two views
// alike, none periodic.
constexpr double kGoldenAngleDeg = 137.50776405003785;
constexpr double kPlasticStep = 0.7548776662466927;  // 1/ρ, ρ the plastic number
constexpr double kSilverStep = 0.41421356237309503;  // √2 − 1
constexpr double kGoldenStep = 0.6180339887498949;

double fraction(double x) { return x - std::floor(x); }

// 0, 1, ½, ¼, ¾, ⅛, ...: the two ends, then the van der Corput sequence (base 2).
double spread(int index) {
  if (index <= 1) return index;
  double value = 0, weight = 0.5;
  for (unsigned n = static_cast<unsigned>(index - 1); n != 0; n >>= 1, weight /= 2) {
    if (n & 1u) value += weight;
  }
  return value;
}

}  // namespace

double calibration_view_tilt_deg(int index) { return kMinTiltDeg + (kMaxTiltDeg - kMinTiltDeg) * spread(index); }

BoardPose calibration_view_pose(const TsaiCamera& viewport, const BoardPrint& board, int index) {
  if (index < 0) {
    throw Error(ErrorCode::kInvalidArgument, "calibration view " + std::to_string(index) + ": views count from 0");
  }
  const TsaiIntrinsics& k = viewport.intrinsics;
  if (k.width <= 0 || k.height <= 0) {
    throw Error(ErrorCode::kInvalidArgument, "calibration_view_pose: the viewport's image size is not known");
  }
  const double width = k.width, height = k.height;
  const double tilt = calibration_view_tilt_deg(index) * kDeg;
  const double axis_angle = (30 + index * kGoldenAngleDeg) * kDeg;
  const double in_plane = kMaxInPlaneDeg * (2 * fraction(0.3 + index * kPlasticStep) - 1) * kDeg;
  const double fill = kMinFill + (kMaxFill - kMinFill) * fraction(0.2 + index * kSilverStep);
  const double offset_angle = (75 - index * kGoldenAngleDeg) * kDeg;
  const double offset = kMaxOffset * std::sqrt(fraction(0.5 + index * kGoldenStep));

  // camera_from_board: square-on (+x along +u, +y up the image, +z towards the camera),
  // turned in its plane, then tilted about an axis in the image plane.
  Eigen::Matrix3d facing;
  facing << 1, 0, 0, 0, -1, 0, 0, 0, -1;
  const Eigen::Vector3d axis(std::cos(axis_angle), std::sin(axis_angle), 0);
  const Eigen::Matrix3d camera_from_board = Eigen::AngleAxisd(tilt, axis).toRotationMatrix() * facing *
                                            Eigen::AngleAxisd(in_plane, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  BoardPose pose;
  pose.rotation = viewport.R.transpose() * camera_from_board;

  std::vector<Eigen::Vector3d> rim;
  double extent = 0;
  for (const Eigen::Vector3d& f : board.features()) {
    for (int d = 0; d < kRimDirections; ++d) {
      const double a = 2 * std::numbers::pi * d / kRimDirections;
      rim.push_back(f + board.reach() * Eigen::Vector3d(std::cos(a), std::sin(a), 0));
      extent = std::max(extent, rim.back().head<2>().norm());
    }
  }

  const double fx = viewport.focal_px_x(), fy = viewport.focal_px_y();
  const Eigen::Vector2d target(k.cx + offset * width * std::cos(offset_angle),
                               k.cy + offset * height * std::sin(offset_angle));
  // Start square-on at the distance where the dots' diameter fills `fill` of the height.
  const double start = fy * 2 * extent / (fill * height);
  Eigen::Vector3d centre((target.x() - k.cx) / fx * start, (target.y() - k.cy) / fy * start, start);
  for (int iteration = 0; iteration < kFitIterations; ++iteration) {
    pose.translation = viewport.centre() + viewport.R.transpose() * centre;
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(INFINITY), hi = Eigen::Vector2d::Constant(-INFINITY);
    for (const Eigen::Vector3d& p : rim) {
      const Eigen::Vector2d px = viewport.project(pose.to_world(p));
      lo = lo.cwiseMin(px);
      hi = hi.cwiseMax(px);
    }
    // The image of the board shrinks as the distance grows; the centre moves with it.
    const double size = std::max((hi.x() - lo.x()) / width, (hi.y() - lo.y()) / height);
    centre *= size / fill;
    const Eigen::Vector2d middle = (lo + hi) / 2;
    centre.x() += (target.x() - middle.x()) / fx * centre.z();
    centre.y() += (target.y() - middle.y()) / fy * centre.z();
  }
  pose.translation = viewport.centre() + viewport.R.transpose() * centre;
  return pose;
}

}  // namespace omnilux
