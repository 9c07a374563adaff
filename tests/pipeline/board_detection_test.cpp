#include "pipeline/calibration/board_detection.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "pipeline/calibration/board_calibration.h"
#include "sim/synthetic/synthetic_board.h"
#include "tests/test_data.h"

namespace omnilux {
namespace {

using ::testing::HasSubstr;

// Refined centres of a clean, antialiased rendering match the imaged ellipses' centres
// to a few hundredths of a pixel (the renderer's 4 × 4 supersampling quantises the
// edge; the noise-free centroid has no other error).
constexpr double kCleanCentreTolPx = 0.03;
// Blur, low contrast and noise leave the centroid unbiased, but noisier.
constexpr double kDegradedCentreTolPx = 0.08;
// The circle-grids data set: the bar against OpenCV's reference centres
// (centroids of binarised contours). Measured: 0.038 px (symmetric) and 0.036 px
// (asymmetric) with the paper level a fitted plane; 0.113 and 0.073 px with one level
// per dot, which the symmetric set's lit-from-one-side photographs pulled sideways.
constexpr double kReferenceMedianTolPx = 0.1;

// 1280 × 960, f = 1400 px, from 0.45 m: the default board spans about half the image.
TsaiCamera camera_at(double tilt_deg, double azimuth_deg = 12.0, double kappa1 = 0.0) {
  return board_viewing_camera(tilt_deg, 0.45, 1400.0, 1280, 960, kappa1, azimuth_deg);
}

TsaiIntrinsics pixel_constants() { return TsaiIntrinsics::from_sensor(1280, 1280, 1.0, 1.0, 1280, 960); }

// Median over features of |refined - (projection + bias)|: the error of the centroid as
// an estimate of the imaged ellipse's centre.
double median_centre_error(const BoardDetection& d, const TsaiCamera& truth, bool with_bias = true) {
  std::vector<double> e;
  for (const DetectedFeature& f : d.features) {
    Eigen::Vector2d expected = truth.project(f.feature.world);
    if (with_bias) expected += circle_centre_bias(truth, f.feature);
    e.push_back((f.pixel - expected).norm());
  }
  std::nth_element(e.begin(), e.begin() + e.size() / 2, e.end());
  return e[e.size() / 2];
}

std::string detection_error(const cv::Mat& image, const BoardOptions& board) {
  try {
    (void)detect_board(image, board);
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidInput);
    return e.what();
  }
  return "";
}

TEST(BoardDetection, DefaultBoardSubpixelCentresAndWorldFrame) {
  const TsaiCamera truth = camera_at(40);
  const BoardOptions board;
  const BoardDetection d = detect_board(render_board_image(truth, board), board);
  ASSERT_EQ(d.features.size(), 81U);
  EXPECT_EQ(d.orientation, BoardOrientation::kConvention);
  EXPECT_EQ(d.blobs_found, 81);
  EXPECT_LE(median_centre_error(d, truth), kCleanCentreTolPx);
  // Labels: every feature is the one the truth projects there (same world frame).
  for (const DetectedFeature& f : d.features) {
    EXPECT_LT((f.pixel - truth.project(f.feature.world)).norm(), 1.0) << f.feature.row << "," << f.feature.col;
  }
}

TEST(BoardDetection, ConventionPutsXRightwardsWhateverTheBoardsTurn) {
  // Turned by 90° (or 180°), the square grid looks the same: the convention relabels it
  // so that +x points right in the image and the frame stays right-handed.
  const BoardOptions board;
  for (double azimuth : {90.0, 180.0, 250.0}) {
    const TsaiCamera truth = camera_at(35, azimuth);
    const BoardDetection d = detect_board(render_board_image(truth, board), board);
    const Eigen::Vector2d& origin = d.features[40].pixel;  // the centre dot
    const Eigen::Vector2d x_dir = (d.features[44].pixel - origin).normalized();
    const Eigen::Vector2d y_dir = (d.features[76].pixel - origin).normalized();
    EXPECT_GT(x_dir.x(), std::cos(45.5 * 3.14159265 / 180)) << azimuth;
    EXPECT_LT(x_dir.x() * y_dir.y() - x_dir.y() * y_dir.x(), 0) << "right-handed, z towards the camera";
  }
}

TEST(BoardDetection, MarkerFixesTheOrientation) {
  BoardOptions board;
  board.marker = BoardMarker::kCorner;
  for (double azimuth : {0.0, 100.0, 200.0}) {
    const TsaiCamera truth = camera_at(35, azimuth);
    const BoardDetection d = detect_board(render_board_image(truth, board), board);
    EXPECT_EQ(d.orientation, BoardOrientation::kMarker);
    for (const DetectedFeature& f : d.features) {
      ASSERT_LT((f.pixel - truth.project(f.feature.world)).norm(), 1.0) << azimuth;
    }
  }
  // A board without a marker is an error when the config says it has one.
  const TsaiCamera truth = camera_at(35);
  EXPECT_THAT(detection_error(render_board_image(truth, BoardOptions{}), board), HasSubstr("marker"));
}

TEST(BoardDetection, MirroredImageStillGivesARightHandedFrame) {
  // A mirrored image of a symmetric grid is the image of the same grid from a mirrored
  // camera: the labels change so that z still points towards the camera. (Some barrel
  // distortion, as real lenses have: it is what fixes the image centre in one view.)
  const TsaiCamera truth = camera_at(40, 12, -4e-8);
  const BoardOptions board;
  cv::Mat mirrored;
  cv::flip(render_board_image(truth, board), mirrored, 1);
  const BoardCalibration c = calibrate_board_image(mirrored, board, pixel_constants());
  ASSERT_TRUE(c.calibration.camera.has_value());
  EXPECT_GT(c.calibration.camera->centre().z(), 0);
  EXPECT_NEAR(c.calibration.camera->focal_px_y(), truth.focal_px_y(), 0.01 * truth.focal_px_y());
  EXPECT_EQ(c.calibration.report.verdict, CalibrationVerdict::kOk) << c.calibration.report.reason;
}

TEST(BoardDetection, PerspectiveBiasIsPredictedAndRemoved) {
  // At 60° the nearer half of each dot images larger: the ellipse's centroid moves
  // towards the camera. The detector sees that bias, and the calibration removes it.
  const TsaiCamera truth = camera_at(60, 0);
  const BoardOptions board;
  const BoardDetection d = detect_board(render_board_image(truth, board), board);
  double largest = 0;
  for (const DetectedFeature& f : d.features) largest = std::max(largest, circle_centre_bias(truth, f.feature).norm());
  EXPECT_GT(largest, 0.05) << "the bias is worth correcting";
  EXPECT_LT(median_centre_error(d, truth, true), 0.5 * median_centre_error(d, truth, false));

  BoardCalibrationOptions uncorrected;
  uncorrected.correct_centre_bias = false;
  const BoardCalibration with = calibrate_board(d, board, pixel_constants());
  const BoardCalibration without = calibrate_board(d, board, pixel_constants(), uncorrected);
  ASSERT_TRUE(with.calibration.camera && without.calibration.camera);
  EXPECT_EQ(with.centre_bias_px.size(), 81U);
  EXPECT_TRUE(without.centre_bias_px.empty());
  EXPECT_LT(with.calibration.report.rms_px, without.calibration.report.rms_px);
  const double f = truth.focal_px_y();
  EXPECT_LT(std::abs(with.calibration.camera->focal_px_y() - f), std::abs(without.calibration.camera->focal_px_y() - f));
}

TEST(BoardDetection, StrongBarrelDistortion) {
  // κ1 = -2e-7 px⁻²: about 30 px of displacement at the board's outer dots at 45°.
  const TsaiCamera truth = camera_at(45, 12, -2e-7);
  const BoardOptions board;
  const BoardCalibration c = calibrate_board_image(render_board_image(truth, board), board, pixel_constants());
  EXPECT_LE(median_centre_error(c.detection, truth), kCleanCentreTolPx);
  ASSERT_TRUE(c.calibration.camera.has_value());
  EXPECT_NEAR(c.calibration.camera->intrinsics.kappa1, truth.intrinsics.kappa1, 0.05 * std::abs(truth.intrinsics.kappa1));
}

TEST(BoardDetection, BlurAndLowContrast) {
  const TsaiCamera truth = camera_at(40);
  const BoardOptions board;
  BoardRenderOptions blurred;
  blurred.blur_sigma_px = 2.5;
  EXPECT_LE(median_centre_error(detect_board(render_board_image(truth, board, blurred), board), truth),
            kDegradedCentreTolPx);
  BoardRenderOptions faint;
  // A fifth of the range between ink and paper, with a little noise.
  faint.paper = 0.6;
  faint.ink = 0.4;
  faint.table = 0.5;
  faint.noise_sigma = 0.003;
  faint.seed = 7;
  EXPECT_LE(median_centre_error(detect_board(render_board_image(truth, board, faint), board), truth),
            kDegradedCentreTolPx);
}

TEST(BoardDetection, PartlyOutsideOrOccludedSaysHowManyDotsWereFound) {
  const BoardOptions board;
  // Shifted so that the board's left columns leave the image.
  TsaiCamera shifted = camera_at(30, 0);
  shifted.intrinsics.cx -= 430;
  EXPECT_THAT(detection_error(render_board_image(shifted, board), board),
              ::testing::AllOf(HasSubstr("found "), HasSubstr("dots of the 9 x 9 circle grid's 81")));
  // Three dots covered by white paper.
  const TsaiCamera truth = camera_at(30);
  cv::Mat image = render_board_image(truth, board);
  for (const Eigen::Vector3d& w : {Eigen::Vector3d(-0.1, -0.1, 0), Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.05, 0.075, 0)}) {
    const Eigen::Vector2d p = truth.project(w);
    cv::circle(image, cv::Point2d(p.x(), p.y()), 30, cv::Scalar(217), cv::FILLED);
  }
  EXPECT_THAT(detection_error(image, board), HasSubstr("found 78 dots of the 9 x 9 circle grid's 81"));
}

TEST(BoardDetection, SecondDotPatternInTheBackground) {
  // A 3 × 4 grid of smaller dots on the table beside the board.
  const TsaiCamera truth = camera_at(30);
  const BoardOptions board;
  cv::Mat image = render_board_image(truth, board);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) cv::circle(image, cv::Point(40 + 30 * c, 700 + 30 * r), 7, cv::Scalar(20), cv::FILLED, cv::LINE_AA);
  }
  const BoardDetection d = detect_board(image, board);
  EXPECT_GT(d.blobs_found, 81);
  EXPECT_LE(median_centre_error(d, truth), kCleanCentreTolPx);
}

TEST(BoardDetection, AsymmetricGridAndChessboard) {
  const TsaiCamera truth = camera_at(35);
  BoardOptions asymmetric;
  asymmetric.pattern = BoardPattern::kAsymmetricCircles;
  asymmetric.rows = 11;
  asymmetric.cols = 4;
  asymmetric.pitch_m = 0.04;
  asymmetric.dot_diameter_m = 0.012;
  const BoardDetection a = detect_board(render_board_image(truth, asymmetric), asymmetric);
  ASSERT_EQ(a.features.size(), 44U);
  EXPECT_LE(median_centre_error(a, truth), kCleanCentreTolPx);
  for (const DetectedFeature& f : a.features) ASSERT_LT((f.pixel - truth.project(f.feature.world)).norm(), 1.0);

  BoardOptions chess;
  chess.pattern = BoardPattern::kChessboard;
  chess.rows = 6;
  chess.cols = 8;
  const BoardDetection c = detect_board(render_board_image(truth, chess), chess);
  ASSERT_EQ(c.features.size(), 48U);
  for (const DetectedFeature& f : c.features) {
    EXPECT_LT((f.pixel - truth.project(f.feature.world)).norm(), 0.1) << f.feature.row << "," << f.feature.col;
  }
}

TEST(BoardDetection, NearlyFrontoParallelBoardIsIllConditioned) {
  const TsaiCamera truth = camera_at(0.3);
  const BoardOptions board;
  const BoardCalibration c = calibrate_board_image(render_board_image(truth, board), board, pixel_constants());
  EXPECT_EQ(c.calibration.report.verdict, CalibrationVerdict::kIllConditioned) << c.calibration.report.reason;
}

// OpenCV's test images with its findCirclesGrid centres (circle-grids/README.md).
class CircleGrids : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto root = testing::test_data_dir();
    if (!root) GTEST_SKIP() << testing::kNoTestData;
    root_ = *root / "circle-grids";
  }

  // Median over the reference centres of the distance to the nearest detected centre,
  // over every image of the set that has a reference.
  void check(const std::string& folder, const std::string& prefix, const std::string& corners, BoardPattern pattern,
             double tolerance_px) {
    std::vector<double> distances;
    int images = 0;
    for (int k = 1; k <= 20; ++k) {
      const std::filesystem::path png = root_ / folder / (prefix + std::to_string(k) + ".png");
      const std::filesystem::path dat = root_ / folder / (corners + std::to_string(k) + ".dat");
      if (!std::filesystem::exists(png) || !std::filesystem::exists(dat)) continue;
      cv::FileStorage fs(dat.string(), cv::FileStorage::READ);
      cv::Mat reference;
      fs["corners"] >> reference;
      if (reference.empty()) continue;
      BoardOptions board;
      board.pattern = pattern;
      board.rows = reference.rows;
      board.cols = reference.cols;
      board.pitch_m = 0.02;
      board.dot_diameter_m = pattern == BoardPattern::kAsymmetricCircles ? 0.006 : 0.01;
      const cv::Mat image = cv::imread(png.string(), cv::IMREAD_GRAYSCALE);
      BoardDetection d;
      try {
        d = detect_board(image, board);
      } catch (const Error& e) {
        ADD_FAILURE() << png << ": " << e.what();
        continue;
      }
      ++images;
      const cv::Mat ref = reference.reshape(2, static_cast<int>(reference.total()));
      for (int i = 0; i < ref.rows; ++i) {
        const cv::Vec2f r = ref.at<cv::Vec2f>(i);
        double best = 1e9;
        for (const DetectedFeature& f : d.features) best = std::min(best, (f.pixel - Eigen::Vector2d(r[0], r[1])).norm());
        distances.push_back(best);
      }
    }
    ASSERT_GT(images, 0);
    std::sort(distances.begin(), distances.end());
    const double median = distances[distances.size() / 2];
    RecordProperty("median_px", std::to_string(median));
    std::printf("%s: %d images, median %.4f px, 90th percentile %.4f px from OpenCV's centres\n", folder.c_str(),
                images, median, distances[distances.size() * 9 / 10]);
    EXPECT_LE(median, tolerance_px);
  }

  std::filesystem::path root_;
};

TEST_F(CircleGrids, SymmetricWithinATenthOfAPixelOfOpenCvsCentres) {
  check("circles", "circles", "circles_corners", BoardPattern::kSymmetricCircles, kReferenceMedianTolPx);
}

TEST_F(CircleGrids, AsymmetricWithinATenthOfAPixelOfOpenCvsCentres) {
  check("asymmetric_circles", "acircles", "acircles_corners", BoardPattern::kAsymmetricCircles,
        kReferenceMedianTolPx);
}

}  // namespace
}  // namespace omnilux
