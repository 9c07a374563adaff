// The calibration board as printed: a white card lying on the table, centred on the
// world origin in the plane z = 0, with its features (dot centres or chessboard inner
// corners) known exactly.
//
// Feature (row r, column c) of a symmetric grid or chessboard lies at
//   x = (c - (cols - 1) / 2) · pitch,   y = ((rows - 1) / 2 - r) · pitch,
// so row 0 is the edge at +y and column 0 the edge at -x; the corner marker, when
// present, is feature (0, 0). An asymmetric grid follows OpenCV's layout
// ((2c + r mod 2) · pitch, r · pitch), centred on the origin, with y flipped likewise.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "sim/scene_options.h"

namespace omnilux {

// Where the card is in the world: world = rotation · board + translation, the board's
// frame as above (x, y in the printed face, z out of it; right-handed). Lying on the
// table the two frames are one (the identity); held in the air for a calibration view,
// sim/calibration_views.h gives the pose.
struct BoardPose {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // world_from_board: the board's axes, as columns
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();   // the board's origin (its centre) in the world

  Eigen::Vector3d to_world(const Eigen::Vector3d& board_point) const { return rotation * board_point + translation; }
  Eigen::Vector3d to_board(const Eigen::Vector3d& world_point) const {
    return rotation.transpose() * (world_point - translation);
  }
};

class BoardPrint {
 public:
  explicit BoardPrint(const SimBoardOptions& options);

  // World positions of the features, row by row (index r · cols + c).
  const std::vector<Eigen::Vector3d>& features() const { return features_; }
  // Half extents of the card in x and y.
  Eigen::Vector2d half_size() const { return half_size_; }
  // How far the print reaches beyond a feature: a dot's radius (the marker's, at most),
  // a chessboard's outer squares one pitch beyond its inner corners.
  double reach() const { return reach_; }
  // Reflectance of the print at world (x, y) on z = 0, or nullopt outside the card.
  std::optional<float> reflectance(double x, double y) const;

 private:
  SimBoardOptions options_;
  std::vector<Eigen::Vector3d> features_;
  std::vector<double> radii_;  // per feature: dot radius (the marker's is larger)
  Eigen::Vector2d half_size_;
  double reach_ = 0;
  Eigen::Vector2d grid_origin_;  // asymmetric layout: world position of OpenCV's (0, 0)
};

}  // namespace omnilux
