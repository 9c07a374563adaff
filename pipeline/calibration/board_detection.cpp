#include "pipeline/calibration/board_detection.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include <Eigen/Dense>
#include <fmt/format.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace omnilux {
namespace {

[[noreturn]] void reject(const std::string& reason) { throw Error(ErrorCode::kInvalidInput, "board: " + reason); }

cv::Mat grey8_of(const cv::Mat& image) {
  if (image.empty()) reject("the image is empty");
  cv::Mat grey;
  switch (image.channels()) {
    case 1: grey = image; break;
    case 3: cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY); break;
    case 4: cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY); break;
    default: reject(fmt::format("{} channels: expected grey or colour", image.channels()));
  }
  if (grey.depth() == CV_8U) return grey;
  if (grey.depth() != CV_16U) reject("unsupported pixel type: expected 8 or 16 bits");
  double hi = 0;
  cv::minMaxLoc(grey, nullptr, &hi);
  cv::Mat out;
  grey.convertTo(out, CV_8U, hi > 0 ? 255.0 / hi : 1.0);
  return out;
}

// Dark blobs on a light board: OpenCV's default detector (whose centres the
// circle-grids references are), with the area limit scaled to the image; and a wider
// threshold range with looser shape filters, tried when the first finds no grid:
// low-contrast prints and dots seen at 80° from the normal (inertia ratio cos 80° ≈
// 0.17) must still pass.
cv::Ptr<cv::SimpleBlobDetector> dot_detector(const cv::Mat& grey, bool wide) {
  cv::SimpleBlobDetector::Params p;
  p.maxArea = static_cast<float>(grey.total()) / 16.0F;
  if (wide) {
    p.minThreshold = 10;
    p.maxThreshold = 245;
    p.thresholdStep = 7;
    p.minArea = 10;
    p.minInertiaRatio = 0.05F;
    p.minConvexity = 0.8F;
  }
  return cv::SimpleBlobDetector::create(p);
}

// Distance between nearest features in the board plane.
double nearest_spacing(const std::vector<BoardFeature>& layout) {
  double best = 1e300;
  for (size_t i = 0; i < layout.size(); ++i) {
    for (size_t j = i + 1; j < layout.size(); ++j) best = std::min(best, (layout[i].world - layout[j].world).norm());
  }
  return best;
}

// Intensity-weighted centroids of the dots' darkness (see the header). `pixels[i]` is
// the image of layout[i] under some symmetry of the layout, which keeps distances, so
// the neighbourhoods are right whichever symmetry the detector's order used.
void refine_dots(const cv::Mat& grey, const std::vector<BoardFeature>& layout, const BoardOptions& board,
                 const BoardDetectionOptions& options, std::vector<Eigen::Vector2d>& pixels, std::vector<double>& areas,
                 std::vector<double>& plane_areas) {
  const double nn = nearest_spacing(layout);
  const double window = 0.5 * nn;  // half way to the nearest neighbour: never reaches its dot
  double r_max = 0.5 * board.dot_diameter_m;
  for (const BoardFeature& f : layout) r_max = std::max(r_max, 0.5 * f.diameter_m);
  const double r_min = 0.5 * board.dot_diameter_m;
  const double paper_from = 0.5 * (r_max + window);  // the ring between the dot and the window's edge
  const double ink_to = 0.5 * r_min;                 // the dot's core
  areas.assign(layout.size(), 0.0);
  plane_areas.assign(layout.size(), 0.0);

  // Local affine maps board plane → image from each dot's neighbours.
  std::vector<Eigen::Matrix2d> affine(layout.size());
  for (size_t i = 0; i < layout.size(); ++i) {
    Eigen::Matrix2d pw = Eigen::Matrix2d::Zero(), ww = Eigen::Matrix2d::Zero();
    for (size_t j = 0; j < layout.size(); ++j) {
      const Eigen::Vector2d dw = (layout[j].world - layout[i].world).head<2>();
      if (j == i || dw.norm() > 1.5 * nn) continue;
      const Eigen::Vector2d dp = pixels[j] - pixels[i];
      pw += dp * dw.transpose();
      ww += dw * dw.transpose();
    }
    affine[i] = pw * ww.inverse();
  }

  std::vector<float> core;
  for (int iteration = 0; iteration < options.refine_iterations; ++iteration) {
    for (size_t i = 0; i < layout.size(); ++i) {
      const Eigen::Matrix2d& A = affine[i];
      if (!(std::abs(A.determinant()) > 1e-12)) continue;
      const Eigen::Matrix2d A_inv = A.inverse();
      const Eigen::Vector2d c = pixels[i];
      const double hx = window * A.row(0).norm(), hy = window * A.row(1).norm();
      const int x0 = std::max(0, static_cast<int>(std::floor(c.x() - hx)));
      const int x1 = std::min(grey.cols - 1, static_cast<int>(std::ceil(c.x() + hx)));
      const int y0 = std::max(0, static_cast<int>(std::floor(c.y() - hy)));
      const int y1 = std::min(grey.rows - 1, static_cast<int>(std::ceil(c.y() + hy)));
      core.clear();
      struct Sample {
        int x, y;
        float value;
      };
      std::vector<Sample> inside;
      // The paper level as a plane a + b·dx + c·dy fitted to the ring: a board lit from
      // one side is brighter on that side, and a single level would weigh the darker
      // side's paper as ink and pull the centroid towards it.
      Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
      Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
      int ring_count = 0;
      for (int y = y0; y <= y1; ++y) {
        const std::uint8_t* row = grey.ptr<std::uint8_t>(y);
        for (int x = x0; x <= x1; ++x) {
          const double r = (A_inv * (Eigen::Vector2d(x, y) - c)).norm();
          if (r > window) continue;
          const float v = row[x];
          inside.push_back({x, y, v});
          if (r >= paper_from) {
            const Eigen::Vector3d basis(1.0, x - c.x(), y - c.y());
            normal += basis * basis.transpose();
            rhs += basis * v;
            ++ring_count;
          }
          if (r <= ink_to) core.push_back(v);
        }
      }
      if (ring_count < 3 || core.empty()) continue;
      const Eigen::LDLT<Eigen::Matrix3d> solve(normal);
      if (solve.info() != Eigen::Success) continue;
      const Eigen::Vector3d plane = solve.solve(rhs);
      std::nth_element(core.begin(), core.begin() + core.size() / 2, core.end());
      const double ink = core[core.size() / 2];
      if (!(plane[0] - ink > 2)) continue;  // no contrast: keep the building block's centre
      double sw = 0, sx = 0, sy = 0;
      for (const Sample& s : inside) {
        const double paper = plane[0] + plane[1] * (s.x - c.x()) + plane[2] * (s.y - c.y());
        if (!(paper - ink > 0)) continue;
        const double w = std::clamp((paper - s.value) / (paper - ink), 0.0, 1.0);
        sw += w;
        sx += w * s.x;
        sy += w * s.y;
      }
      if (sw <= 0) continue;
      pixels[i] = {sx / sw, sy / sw};
      areas[i] = sw;
      plane_areas[i] = sw / std::abs(A.determinant());  // m²: comparable across the board under perspective
    }
  }
}

// The permutations of the layout's features that a rotation by k · 90° of the board
// plane, after an optional mirror x → -x, maps onto itself; `mirrored` says which.
struct Symmetry {
  std::vector<size_t> perm;  // feature perm[i] is where feature i goes
  bool mirrored = false;
};

std::vector<Symmetry> layout_symmetries(const std::vector<BoardFeature>& layout, double spacing) {
  std::vector<Symmetry> out;
  const double tol = 1e-6 * spacing;
  for (int mirror = 0; mirror < 2; ++mirror) {
    for (int k = 0; k < 4; ++k) {
      Symmetry s;
      s.mirrored = mirror == 1;
      bool ok = true;
      for (size_t i = 0; i < layout.size() && ok; ++i) {
        Eigen::Vector2d p = layout[i].world.head<2>();
        if (mirror) p.x() = -p.x();
        for (int t = 0; t < k; ++t) p = Eigen::Vector2d(-p.y(), p.x());
        ok = false;
        for (size_t j = 0; j < layout.size(); ++j) {
          if ((layout[j].world.head<2>() - p).norm() < tol) {
            s.perm.push_back(j);
            ok = true;
            break;
          }
        }
      }
      if (ok) out.push_back(std::move(s));
    }
  }
  return out;
}

// Homography board plane → image of an assignment, and its Jacobian at the origin.
struct Fit {
  Eigen::Matrix2d jacobian;
  double rms_px = 0;
};

Fit fit_assignment(const std::vector<BoardFeature>& layout, const std::vector<Eigen::Vector2d>& pixel_of_feature) {
  std::vector<cv::Point2d> world, image;
  for (size_t j = 0; j < layout.size(); ++j) {
    world.emplace_back(layout[j].world.x(), layout[j].world.y());
    image.emplace_back(pixel_of_feature[j].x(), pixel_of_feature[j].y());
  }
  const cv::Mat H = cv::findHomography(world, image, 0);
  if (H.empty()) reject("the detected features do not fit a plane's image");
  Eigen::Matrix3d h;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) h(r, c) = H.at<double>(r, c);
  }
  Fit fit;
  const double w = h(2, 2);
  for (int r = 0; r < 2; ++r) {
    for (int c = 0; c < 2; ++c) fit.jacobian(r, c) = (h(r, c) * w - h(r, 2) * h(2, c)) / (w * w);
  }
  double sum = 0;
  for (size_t j = 0; j < layout.size(); ++j) {
    const Eigen::Vector3d q = h * Eigen::Vector3d(layout[j].world.x(), layout[j].world.y(), 1.0);
    sum += (q.head<2>() / q.z() - pixel_of_feature[j]).squaredNorm();
  }
  fit.rms_px = std::sqrt(sum / layout.size());
  return fit;
}

}  // namespace

std::string_view orientation_name(BoardOrientation orientation) {
  switch (orientation) {
    case BoardOrientation::kConvention: return "convention";
    case BoardOrientation::kMarker: return "marker";
    case BoardOrientation::kUnique: return "unique";
  }
  return "?";
}

CalibrationPoints BoardDetection::points() const {
  CalibrationPoints points;
  points.reserve(features.size());
  for (const DetectedFeature& f : features) points.push_back({f.feature.world, f.pixel});
  return points;
}

BoardDetection detect_board(const cv::Mat& image, const BoardOptions& board, const BoardDetectionOptions& options) {
  if (const Problems problems = board.validate(); !problems.empty()) {
    reject(problems.front().field + ": " + problems.front().message);
  }
  const cv::Mat grey = grey8_of(image);
  const std::vector<BoardFeature> layout = board_layout(board);
  const size_t n = layout.size();
  const cv::Size pattern(board.cols, board.rows);
  const std::string name =
      fmt::format("{} x {} {}", board.rows, board.cols,
                  board.pattern == BoardPattern::kChessboard ? "chessboard (inner corners)"
                  : board.pattern == BoardPattern::kAsymmetricCircles ? "asymmetric circle grid"
                                                                      : "circle grid");
  BoardDetection detection;
  std::vector<cv::Point2f> found;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<double> areas(n, 0.0), plane_areas(n, 0.0);
  if (board.pattern == BoardPattern::kChessboard) {
    if (!cv::findChessboardCornersSB(grey, pattern, found, cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY)) {
      reject(fmt::format("no {} in the image: is it partly outside the image, occluded or too blurred?", name));
    }
  } else {
    const int kind = board.pattern == BoardPattern::kAsymmetricCircles ? cv::CALIB_CB_ASYMMETRIC_GRID
                                                                       : cv::CALIB_CB_SYMMETRIC_GRID;
    // The grid search's time grows steeply with the blobs it is given: a textured or
    // noisy image has thousands, and a search among them runs far longer than a
    // calibration may before it fails. A board among that many blobs is not one the
    // search finds anyway; a scene with the board and some clutter stays below this
    // many per dot.
    constexpr std::size_t kMaxBlobsPerDot = 4;
    const std::size_t max_blobs = kMaxBlobsPerDot * n;
    bool ok = false;
    std::size_t most = 0;  // the largest count of a pass
    for (bool wide : {false, true}) {
      if (options.stop.stop_requested()) throw Error(ErrorCode::kCancelled, "board: the detection was cancelled");
      const cv::Ptr<cv::SimpleBlobDetector> detector = dot_detector(grey, wide);
      std::vector<cv::KeyPoint> these;
      detector->detect(grey, these);
      most = std::max(most, these.size());
      detection.blobs_found = static_cast<int>(these.size());
      if (these.size() < n || these.size() > max_blobs) continue;
      if (options.stop.stop_requested()) throw Error(ErrorCode::kCancelled, "board: the detection was cancelled");
      // The blobs of this pass, searched as they are (without a detector findCirclesGrid
      // takes the points, instead of detecting again at each attempt).
      std::vector<cv::Point2f> centres;
      centres.reserve(these.size());
      for (const cv::KeyPoint& k : these) centres.push_back(k.pt);
      ok = cv::findCirclesGrid(centres, pattern, found, kind, cv::Ptr<cv::FeatureDetector>());
      if (!ok) ok = cv::findCirclesGrid(centres, pattern, found, kind | cv::CALIB_CB_CLUSTERING, cv::Ptr<cv::FeatureDetector>());
      if (ok) break;
    }
    if (!ok) {
      if (most < n) {
        reject(fmt::format("found {} dots of the {}'s {}: is the board partly outside the image, occluded or too "
                           "blurred?",
                           most, name, n));
      }
      if (most > max_blobs) {
        reject(fmt::format("no {} found: {} dot-like blobs, too many to be the board's {} dots and a little else "
                           "(at most {} are searched): is the image noise or a texture?",
                           name, most, n, max_blobs));
      }
      reject(fmt::format("found {} dot-like blobs but no {} among them", most, name));
    }
  }
  for (const cv::Point2f& p : found) pixels.emplace_back(p.x, p.y);
  const std::vector<Eigen::Vector2d> coarse = pixels;
  if (board.pattern != BoardPattern::kChessboard && options.refine) refine_dots(grey, layout, board, options, pixels, areas, plane_areas);

  // Every assignment the layout's symmetry allows; keep the right-handed ones.
  const double spacing = nearest_spacing(layout);
  struct Candidate {
    std::vector<size_t> point_of_feature;  // detected index of each feature
    Fit fit;
  };
  std::vector<Candidate> right_handed;
  double worst_rms = 0;
  for (const Symmetry& s : layout_symmetries(layout, spacing)) {
    Candidate c;
    c.point_of_feature.assign(n, 0);
    for (size_t i = 0; i < n; ++i) c.point_of_feature[s.perm[i]] = i;
    std::vector<Eigen::Vector2d> pixel_of_feature(n);
    for (size_t j = 0; j < n; ++j) pixel_of_feature[j] = pixels[c.point_of_feature[j]];
    c.fit = fit_assignment(layout, pixel_of_feature);
    worst_rms = std::max(worst_rms, c.fit.rms_px);
    // z towards the camera: +x then +y turn clockwise in the image (v grows downwards).
    if (c.fit.jacobian.determinant() < 0) right_handed.push_back(std::move(c));
  }
  // A plane's image of the grid is a homography up to lens distortion: far off means
  // the building block's order does not match the layout.
  const double image_spacing = std::sqrt(std::abs(right_handed.empty() ? 1.0 : right_handed[0].fit.jacobian.determinant())) * spacing;
  constexpr double kOrderRmsFraction = 0.25;  // of the image spacing; barrel distortion stays far below
  if (!right_handed.empty() && right_handed[0].fit.rms_px > kOrderRmsFraction * image_spacing) {
    reject(fmt::format("the detected {} does not match the board's layout (homography RMS {:.1f} px)", name,
                       right_handed[0].fit.rms_px));
  }
  if (right_handed.empty()) {
    reject(fmt::format("the {} is mirrored: no labelling of its features puts the board's z axis towards the camera",
                       name));
  }

  const Candidate* chosen = nullptr;
  if (board.marker == BoardMarker::kCorner) {
    // The marker is the largest of the four corner dots, in the board plane.
    const size_t corners[4] = {0, static_cast<size_t>(board.cols - 1), n - board.cols, n - 1};
    std::vector<double> corner_areas;
    for (size_t k : corners) corner_areas.push_back(plane_areas[k] * 1e6);
    std::vector<double> sorted = corner_areas;
    std::sort(sorted.begin(), sorted.end());
    // (marker / dot)² is 2.3 for the default board.
    constexpr double kMarkerAreaRatio = 1.3;
    if (!(sorted[3] > kMarkerAreaRatio * sorted[2])) {
      reject(fmt::format("marker = \"corner\", but no corner dot is clearly the largest (areas {:.0f}, {:.0f}, "
                         "{:.0f}, {:.0f} mm²)",
                         corner_areas[0], corner_areas[1], corner_areas[2], corner_areas[3]));
    }
    const size_t marker = corners[std::max_element(corner_areas.begin(), corner_areas.end()) - corner_areas.begin()];
    for (const Candidate& c : right_handed) {
      if (c.point_of_feature[0] == marker) chosen = &c;
    }
    if (chosen == nullptr) reject("the marker dot cannot be row 0, column 0 of a right-handed board frame");
    detection.orientation = BoardOrientation::kMarker;
  } else {
    double best = -2;
    for (const Candidate& c : right_handed) {
      const Eigen::Vector2d x_dir = c.fit.jacobian.col(0).normalized();
      if (x_dir.x() > best) {
        best = x_dir.x();
        chosen = &c;
      }
    }
    detection.orientation = right_handed.size() == 1 ? BoardOrientation::kUnique : BoardOrientation::kConvention;
  }

  for (size_t j = 0; j < n; ++j) {
    const size_t i = chosen->point_of_feature[j];
    detection.features.push_back({layout[j], pixels[i], coarse[i], areas[i]});
  }
  return detection;
}

Eigen::Vector2d circle_centre_bias(const TsaiCamera& camera, const BoardFeature& dot) {
  // The imaged disk's area centroid from its projected outline (shoelace formula).
  constexpr int kOutline = 256;
  const double r = 0.5 * dot.diameter_m;
  const Eigen::Vector2d centre = camera.project(dot.world);
  double area = 0, cx = 0, cy = 0;
  Eigen::Vector2d prev = camera.project(dot.world + Eigen::Vector3d(r, 0, 0)) - centre;
  for (int k = 1; k <= kOutline; ++k) {
    const double t = 2 * std::numbers::pi * k / kOutline;
    const Eigen::Vector2d next = camera.project(dot.world + Eigen::Vector3d(r * std::cos(t), r * std::sin(t), 0)) - centre;
    const double cross = prev.x() * next.y() - next.x() * prev.y();
    area += cross;
    cx += (prev.x() + next.x()) * cross;
    cy += (prev.y() + next.y()) * cross;
    prev = next;
  }
  if (!(std::abs(area) > 0)) return Eigen::Vector2d::Zero();
  return Eigen::Vector2d(cx, cy) / (3 * area);
}

}  // namespace omnilux
