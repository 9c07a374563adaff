// omnilux calibrate from the command line: Willson's points, a rendered board image,
// and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "pipeline/calibration/board_detection.h"
#include "pipeline/calibration/tsai_camera.h"
#include "sim/synthetic/synthetic_board.h"
#include "tests/daemon/cli_run.h"
#include "tests/test_data.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

using testing_cli::CliRun;
using testing_cli::run;

// An image of uniform noise, the same on every run: thousands of dot-like blobs and no board.
cv::Mat noise_image(int width, int height) {
  constexpr std::uint64_t kNoiseSeed = 20240613;
  cv::theRNG().state = kNoiseSeed;
  cv::Mat image(height, width, CV_8UC3);
  cv::randu(image, cv::Scalar::all(0), cv::Scalar::all(256));
  return image;
}

nlohmann::json read_json(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

class CalibrateCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("omnilux-calibrate-cli-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(CalibrateCli, WillsonPointsWithHisCameraConstants) {
  const auto root = testing::test_data_dir();
  if (!root) GTEST_SKIP() << testing::kNoTestData;
  const std::string points = (*root / "tsai-willson/cc_cd.dat").string();
  const fs::path out = dir_ / "viewport.json";
  const CliRun r = run({"calibrate", "--points", points, "--sensor", "ncx=576,nfx=576,dx=0.023,dy=0.023,cx=288,cy=192",
                        "--centre-prior", "none", "--out", out.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = read_json(out);
  for (const char* key : {"f", "kappa1", "cx", "cy", "sx", "R", "T", "rms_px", "verdict"}) {
    EXPECT_TRUE(j.contains(key)) << key;
  }
  // cc_cpcc.dat: Willson's full optimisation (a free centre); the image-plane cost lands
  // within 1 % of his f.
  constexpr double kWillsonF = 257.13342658, kWillsonFRel = 0.01;
  EXPECT_NEAR(j["f"].get<double>(), kWillsonF, kWillsonFRel * kWillsonF);
  EXPECT_EQ(j["R"].size(), 3U);

  // The default holds the centre with a prior the points estimate: it moves f by less
  // than f's own uncertainty from these points.
  const fs::path estimated_out = dir_ / "estimated.json";
  ASSERT_EQ(run({"calibrate", "--points", points, "--sensor", "ncx=576,nfx=576,dx=0.023,dy=0.023,cx=288,cy=192",
                 "--out", estimated_out.string()})
                .status,
            0);
  const nlohmann::json estimated = read_json(estimated_out);
  EXPECT_EQ(estimated["report"]["centre_prior"], "estimated");
  EXPECT_GT(estimated["report"]["centre_prior_px"].get<double>(), 0.0);
  const double f_sigma = j["report"]["f_rel_uncertainty"].get<double>() * j["f"].get<double>();
  EXPECT_NEAR(estimated["f"].get<double>(), j["f"].get<double>(), f_sigma);
}

TEST_F(CalibrateCli, CentrePriorHoldsTheCentreNearItsStart) {
  const auto root = testing::test_data_dir();
  if (!root) GTEST_SKIP() << testing::kNoTestData;
  const std::string points = (*root / "tsai-willson/cc_cd.dat").string();
  const std::string sensor = "ncx=576,nfx=576,dx=0.023,dy=0.023,cx=288,cy=192";
  auto calibrate = [&](const std::string& prior_px) {
    const fs::path out = dir_ / ("prior-" + prior_px + ".json");
    std::vector<std::string> args = {"calibrate", "--points", points, "--sensor", sensor, "--out", out.string()};
    // Willson's coplanar f trades against Tz and the centre: leaving out a row of the
    // grid moves f by 10 % and more, so the verdict is ill-conditioned (f to ±12 %, the
    // truth 5 % from the published f); --force writes it for the comparison.
    args.push_back("--force");
    if (prior_px.empty()) {
      args.insert(args.end(), {"--centre-prior", "none"});
    } else {
      args.insert(args.end(), {"--centre-prior-px", prior_px});
    }
    const CliRun r = run(args);
    EXPECT_TRUE(fs::exists(out)) << r.err;
    return read_json(out);
  };
  const nlohmann::json free = calibrate(""), loose = calibrate("20"), tight = calibrate("1");
  EXPECT_FALSE(free["report"].contains("centre_prior_px"));
  EXPECT_EQ(tight["report"]["centre_prior_px"].get<double>(), 1.0);
  // Willson's centre is 33 px from the start: the tighter the prior, the nearer the start
  // the centre, and the worse the fit.
  auto offset = [](const nlohmann::json& j) {
    return std::hypot(j["cx"].get<double>() - 288.0, j["cy"].get<double>() - 192.0);
  };
  EXPECT_LT(offset(loose), offset(free));
  EXPECT_LT(offset(tight), offset(loose));
  EXPECT_GT(tight["rms_px"].get<double>(), free["rms_px"].get<double>());
}

TEST_F(CalibrateCli, BoardImageWithOverlay) {
  const TsaiCamera truth = board_viewing_camera(45, 0.45, 1400.0, 1280, 960, -4e-8, 12.0);  // κ1 fixes the centre
  const fs::path image = dir_ / "board.png", out = dir_ / "viewport.json", overlay = dir_ / "overlay.png";
  ASSERT_TRUE(cv::imwrite(image.string(), render_board_image(truth, BoardOptions{})));
  const CliRun r = run({"calibrate", "--image", image.string(), "--board", "9x9:0.025", "--out", out.string(),
                        "--overlay", overlay.string()});
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = read_json(out);
  // Noise-free rendering: f to a fraction of a percent.
  constexpr double kRenderedFRel = 0.005;
  EXPECT_NEAR(j["f"].get<double>(), 1400.0, kRenderedFRel * 1400.0);
  EXPECT_EQ(j["verdict"], "ok");
  EXPECT_EQ(j["board"]["orientation"], "convention");
  EXPECT_TRUE(j["centre_bias_px"]["corrected"].get<bool>());
  const cv::Mat drawn = cv::imread(overlay.string());
  EXPECT_EQ(drawn.size(), cv::Size(1280, 960));
}

TEST_F(CalibrateCli, SeveralViewsGiveTheIntrinsicsAndTheTableViewsPose) {
  // Three tilted views and the board on the table, one 1280 × 960 camera.
  const double tilts[] = {30, 40, 25, 15};
  const double azimuths[] = {60, 170, 280, 12};
  std::vector<std::string> args = {"calibrate", "--board", "9x9:0.025"};
  TsaiCamera table;
  for (int i = 0; i < 4; ++i) {
    TsaiCamera truth = board_viewing_camera(tilts[i], 0.45, 1400.0, 1280, 960, -4e-8, azimuths[i]);
    const fs::path image = dir_ / ("view" + std::to_string(i) + ".png");
    ASSERT_TRUE(cv::imwrite(image.string(), render_board_image(truth, BoardOptions{})));
    args.insert(args.end(), {"--image", image.string()});
    table = truth;
  }
  const fs::path out = dir_ / "viewport.json";
  args.insert(args.end(), {"--out", out.string()});
  const CliRun r = run(args);
  ASSERT_EQ(r.status, 0) << r.err;
  const nlohmann::json j = read_json(out);
  // Noise-free renderings: the views together pin f tighter than one view at 45°.
  constexpr double kRenderedFRel = 0.003;
  EXPECT_NEAR(j["f"].get<double>(), 1400.0, kRenderedFRel * 1400.0);
  EXPECT_TRUE(j["report"]["multi_view"].get<bool>());
  EXPECT_EQ(j["report"]["views"].size(), 4u);
  EXPECT_EQ(j["pose_from"], (dir_ / "view3.png").string());
  EXPECT_EQ(j["leave_one_out"]["f_px"].size(), 4u);
  // The file is a camera the daemon loads through cameras[].intrinsics_file: the table view's pose.
  const Result<TsaiCamera> camera = load_tsai_camera(out.string());
  ASSERT_TRUE(camera.ok()) << camera.error().message;
  constexpr double kPoseRel = 0.005;  // of the camera's distance, from rendered dots
  EXPECT_LT((camera->centre() - table.centre()).norm(), kPoseRel * table.centre().norm());
  // Two views, a --pose-from that is not a view, and a view given twice are refused.
  EXPECT_EQ(run({"calibrate", "--image", args[4], "--image", args[6], "--out", out.string()}).status, 2);
  EXPECT_EQ(run({"calibrate", "--image", args[4], "--image", args[6], "--image", args[8], "--pose-from", "x.png",
                 "--out", out.string()})
                .status,
            2);
  const CliRun twice =
      run({"calibrate", "--image", args[4], "--image", args[4], "--image", args[8], "--out", out.string()});
  EXPECT_EQ(twice.status, 2);
  EXPECT_NE(twice.err.find("given twice"), std::string::npos) << twice.err;
}

TEST_F(CalibrateCli, BadInputExitsTwoWithOneLine) {
  const fs::path blank = dir_ / "blank.png";
  ASSERT_TRUE(cv::imwrite(blank.string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(200))));
  const CliRun none = run({"calibrate", "--image", blank.string(), "--out", (dir_ / "v.json").string()});
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.err.find("found 0 dots"), std::string::npos) << none.err;
  EXPECT_EQ(none.err.find('\n'), none.err.size() - 1) << none.err;
  EXPECT_FALSE(fs::exists(dir_ / "v.json"));
  EXPECT_EQ(run({"calibrate", "--points", "x.dat", "--sensor", "ncx=1", "--out", "v.json"}).status, 2);
  EXPECT_EQ(run({"calibrate", "--image", blank.string(), "--board", "9by9", "--out", "v.json"}).status, 2);
  EXPECT_EQ(run({"calibrate", "--out", "v.json"}).status, 2);
  const CliRun prior_after_basic = run({"calibrate", "--image", blank.string(), "--stages", "basic",
                                        "--centre-prior-px", "5", "--out", (dir_ / "v.json").string()});
  EXPECT_EQ(prior_after_basic.status, 2);
  EXPECT_NE(prior_after_basic.err.find("--centre-prior-px"), std::string::npos) << prior_after_basic.err;
  EXPECT_FALSE(fs::exists(dir_ / "v.json"));
  const CliRun px_without_sigma = run({"calibrate", "--image", blank.string(), "--centre-prior", "none",
                                       "--centre-prior-px", "5", "--out", (dir_ / "v.json").string()});
  EXPECT_EQ(px_without_sigma.status, 2);
  EXPECT_NE(px_without_sigma.err.find("only with --centre-prior sigma"), std::string::npos) << px_without_sigma.err;
  const CliRun sigma_without_px = run({"calibrate", "--image", blank.string(), "--centre-prior", "sigma", "--out",
                                       (dir_ / "v.json").string()});
  EXPECT_EQ(sigma_without_px.status, 2);
  EXPECT_NE(sigma_without_px.err.find("needs --centre-prior-px"), std::string::npos) << sigma_without_px.err;
}

// Noise holds far more blobs than a board and some clutter: the search among them is not
// tried, and the reason names the file and the count.
TEST_F(CalibrateCli, AnImageOfNoiseFailsWithTheBlobCountAndNoSearch) {
  const fs::path noise = dir_ / "noise.png";
  ASSERT_TRUE(cv::imwrite(noise.string(), noise_image(640, 480)));
  const CliRun r = run({"calibrate", "--image", noise.string(), "--board", "9x9:0.025", "--out",
                        (dir_ / "v.json").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find(noise.string() + ": board: no 9 x 9 circle grid found: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("dot-like blobs, too many to be the board's 81 dots"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "v.json"));
}

TEST(BoardDetectionBounds, AStopRequestCancelsTheDetection) {
  std::stop_source source;
  source.request_stop();
  BoardDetectionOptions options;
  options.stop = source.get_token();
  try {
    detect_board(noise_image(320, 240), BoardOptions{}, options);
    ADD_FAILURE() << "not cancelled";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCancelled) << e.what();
  }
}

}  // namespace
}  // namespace omnilux
