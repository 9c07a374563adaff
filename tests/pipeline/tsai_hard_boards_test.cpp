// Single-view Tsai calibration on boards with the errors real photographs have: lens
// distortion beyond κ1 of either sign, a board that is not quite flat, dot-centre noise
// of 0.3–1 px, an image centre 40 px off the middle, at 5–40° of tilt. The default
// calibration must return a camera whose f is within its stated uncertainty, or say
// that it is ill-conditioned (falling back to the fixed centre, or returning none), and
// never a collapsed camera.
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "core/error.h"
#include "pipeline/calibration/board_layout.h"
#include "pipeline/calibration/tsai_calibration.h"
#include "sim/synthetic/synthetic_board.h"

namespace omnilux {
namespace {

constexpr int kWidth = 1280, kHeight = 960;
constexpr double kFocalPx = 1400, kDistanceM = 0.45;
// A returned f farther than this many of its stated sigmas from the truth, with a
// verdict that trusts it, is a calibration that lies about itself. Three sigmas: the
// cases below draw few seeds, so a one-in-a-few-hundred miss would be a real defect.
constexpr double kCoverSigmas = 3.0;
// A trusted camera (not ill-conditioned) is within this factor of the truth whatever its
// sigma; an ill-conditioned one may be farther off (a bent board at 40° halves f), but
// never at the physical region's edge (f below 0.1 or above 100 image widths: the
// calibration's bounds are 0.05 and 200, and a result within a factor 2 of them counts
// as collapsed).
constexpr double kTrustedFactor = 3.0;
constexpr double kCollapsedBelowWidths = 0.1, kCollapsedAboveWidths = 100;
constexpr int kSeeds = 3;
const double kTilts[] = {5, 10, 20, 30, 40};

struct HardCase {
  std::string name;
  double k1 = 0, k2 = 0;      // radial distortion in normalised coordinates, beyond Tsai's κ1
  double bend_m = 0;          // the board's sag at its corners (z = bend (x² + y²) / r_max²)
  double noise_px = 0.1;
  Eigen::Vector2d centre_offset_px = Eigen::Vector2d::Zero();
};

// The features' images through a camera with OpenCV-style forward distortion (k1, k2),
// of a board bent out of its plane; the calibration is given the flat board.
CalibrationPoints hard_points(const TsaiCamera& camera, const HardCase& c, uint64_t seed) {
  const std::vector<BoardFeature> layout = board_layout(BoardOptions{});
  double r_max2 = 0;
  for (const BoardFeature& f : layout) r_max2 = std::max(r_max2, f.world.head<2>().squaredNorm());
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, c.noise_px);
  CalibrationPoints points;
  for (const BoardFeature& f : layout) {
    Eigen::Vector3d bent = f.world;
    bent.z() = c.bend_m * f.world.head<2>().squaredNorm() / r_max2;
    const Eigen::Vector3d x = camera.R * bent + camera.T;
    const Eigen::Vector2d n(x.x() / x.z(), x.y() / x.z());
    const double r2 = n.squaredNorm();
    const Eigen::Vector2d d = n * (1 + c.k1 * r2 + c.k2 * r2 * r2);
    const Eigen::Vector2d pixel(kFocalPx * d.x() + camera.intrinsics.cx + noise(rng),
                                kFocalPx * d.y() + camera.intrinsics.cy + noise(rng));
    points.push_back({f.world, pixel});
  }
  return points;
}

// The calibration as `omnilux calibrate --image` runs it: the centre starts in the middle.
TsaiCalibration calibrate_default(const CalibrationPoints& points) {
  TsaiIntrinsics initial = TsaiIntrinsics::from_sensor(kWidth, kWidth, 1.0, 1.0, kWidth, kHeight);
  initial.cx = 0.5 * (kWidth - 1);
  initial.cy = 0.5 * (kHeight - 1);
  TsaiCalibrationOptions options;
  options.camera_side = PlaneSide::kAbove;
  return calibrate_tsai(points, initial, options);
}

std::vector<HardCase> hard_cases() {
  return {
      {"barrel beyond kappa1", -0.12, 0.05, 0, 0.2, {}},
      {"pincushion beyond kappa1", 0.10, -0.04, 0, 0.2, {}},
      {"bent board (2 mm)", 0, 0, 0.002, 0.2, {}},
      {"dot noise 0.3 px", 0, 0, 0, 0.3, {}},
      {"dot noise 1 px", 0, 0, 0, 1.0, {}},
      {"centre 40 px off", 0, 0, 0, 0.3, {40.0, -25.0}},
      {"distortion and centre", -0.08, 0.03, 0, 0.5, {30.0, 20.0}},
      {"distortion and bend", -0.08, 0.03, 0.0015, 0.5, {}},
      {"bend and centre", 0, 0, 0.0015, 0.5, {30.0, 20.0}},
  };
}

TEST(TsaiHardBoards, ConvergeWithinTheStatedUncertaintyOrSayIllConditionedNeverCollapse) {
  int returned = 0, ill = 0, undetermined = 0;
  for (const HardCase& c : hard_cases()) {
    for (double tilt : kTilts) {
      for (int seed = 1; seed <= kSeeds; ++seed) {
        TsaiCamera truth = board_viewing_camera(tilt, kDistanceM, kFocalPx, kWidth, kHeight, 0.0, 12.0);
        truth.intrinsics.cx += c.centre_offset_px.x();
        truth.intrinsics.cy += c.centre_offset_px.y();
        const CalibrationPoints points = hard_points(truth, c, static_cast<uint64_t>(seed));
        const std::string what = fmt::format("{}, tilt {}°, seed {}", c.name, tilt, seed);
        TsaiCalibration result;
        try {
          result = calibrate_default(points);
        } catch (const Error& e) {
          ADD_FAILURE() << what << ": " << e.what();
          continue;
        }
        const CalibrationReport& r = result.report;
        if (!result.camera) {
          ++undetermined;
          EXPECT_EQ(r.verdict, CalibrationVerdict::kIllConditioned) << what;
          EXPECT_FALSE(r.reason.empty()) << what;
          continue;
        }
        ++returned;
        const TsaiCamera& camera = *result.camera;
        const double f = camera.focal_px_y();
        EXPECT_GT(f, kCollapsedBelowWidths * kWidth) << what;
        EXPECT_LT(f, kCollapsedAboveWidths * kWidth) << what;
        EXPECT_GT(camera.T.z(), 0) << what;
        EXPECT_GE(camera.intrinsics.cx, 0) << what;
        EXPECT_LE(camera.intrinsics.cx, kWidth - 1) << what;
        EXPECT_GE(camera.intrinsics.cy, 0) << what;
        EXPECT_LE(camera.intrinsics.cy, kHeight - 1) << what;
        // The reported tilt is the returned camera's.
        const double tilt_of_camera =
            std::acos(std::min(1.0, std::abs(camera.R(2, 2)))) * 180.0 / 3.14159265358979323846;
        EXPECT_NEAR(r.tilt_deg, tilt_of_camera, 1e-9) << what;
        if (r.verdict == CalibrationVerdict::kIllConditioned) {
          ++ill;
          continue;
        }
        EXPECT_GT(f, kFocalPx / kTrustedFactor) << what;
        EXPECT_LT(f, kFocalPx * kTrustedFactor) << what;
        const double error = std::abs(f / kFocalPx - 1);
        EXPECT_LE(error, kCoverSigmas * r.f_rel_uncertainty)
            << what << ": f " << f << " px, stated ±" << 100 * r.f_rel_uncertainty << " %, " << r.reason;
      }
    }
  }
  RecordProperty("returned", returned);
  RecordProperty("ill_conditioned", ill);
  RecordProperty("undetermined", undetermined);
  // A calibration that refuses every view passes the checks above vacuously. At 5° and
  // 10°, and under 1 px of noise, one view is rightly ill-conditioned; from 20° on most
  // views are trusted: at least this fraction of all of them.
  constexpr double kMinTrustedFraction = 0.3;
  const int total = static_cast<int>(hard_cases().size() * std::size(kTilts)) * kSeeds;
  EXPECT_GE(returned - ill, kMinTrustedFraction * total) << returned << " returned, " << ill << " ill-conditioned";
}

// Tilted little, f trades against Tz along a flat valley; without the physical region
// the full stage ran along it to f = 1e12 px on real photographs. It must stop inside.
TEST(TsaiHardBoards, AFlatValleyNeverEndsAtAnOrthographicCamera) {
  HardCase c{"weak perspective", -0.12, 0.05, 0, 0.5, {}};
  for (double tilt : {3.0, 5.0, 8.0}) {
    for (int seed = 1; seed <= 5; ++seed) {
      TsaiCamera truth = board_viewing_camera(tilt, 1.5, 3.0 * kFocalPx, kWidth, kHeight, 0.0, 30.0);
      const TsaiCalibration result = calibrate_default(hard_points(truth, c, static_cast<uint64_t>(seed)));
      const std::string what = fmt::format("tilt {}°, seed {}", tilt, seed);
      if (!result.camera) {
        EXPECT_EQ(result.report.verdict, CalibrationVerdict::kIllConditioned) << what;
        continue;
      }
      EXPECT_LT(result.camera->focal_px_y(), kCollapsedAboveWidths * kWidth) << what;
      EXPECT_GT(result.camera->T.z(), 0.01) << what;
    }
  }
}

}  // namespace
}  // namespace omnilux
