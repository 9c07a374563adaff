// omnilux hdr from the command line: a plain folder merged into EXR + preview, and bad
// folders reported in one line naming the file.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/exr_io.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/response_curve.h"
#include "sim/synthetic/hdr_synthetic.h"
#include "tests/daemon/cli_run.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

using testing_cli::CliRun;
using testing_cli::run;

bool one_line(const std::string& s) { return !s.empty() && s.find('\n') == s.size() - 1; }

class HdrCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("omnilux-hdr-cli-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "bracket");
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A synthetic 8-bit bracket written as PNGs with exposures.txt.
  void write_bracket(const std::vector<double>& exposures_us) {
    const cv::Mat radiance = synthetic_radiance(96, 64, 3.0, 1.0, 21);
    const auto frames = shoot_bracket(radiance, exposures_us, SyntheticCamera{}, 22);
    std::ofstream list(dir_ / "bracket" / "exposures.txt");
    for (size_t k = 0; k < frames.size(); ++k) {
      const std::string name = "f" + std::to_string(k) + ".png";
      ASSERT_TRUE(cv::imwrite((dir_ / "bracket" / name).string(), frames[k].image));
      list << name << " " << exposures_us[k] * 1e-6 << "\n";
    }
  }

  fs::path dir_;
};

TEST_F(HdrCli, MergesAFolderIntoExrWithMaskAndPreviewAndSavesTheCurve) {
  write_bracket({500, 2000, 8000, 32000});
  const std::string out = (dir_ / "fev1.exr").string(), curve = (dir_ / "curve.json").string();
  const CliRun r = run({"hdr", "--bracket", (dir_ / "bracket").string(), "--out", out, "--save-response", curve});
  ASSERT_EQ(r.status, 0) << r.err;
  Result<ExrImage> exr = read_exr(out);
  ASSERT_TRUE(exr.ok()) << exr.error().message;
  EXPECT_EQ(exr->bgr.size(), cv::Size(96, 64));
  ASSERT_NE(exr->plane("mask"), nullptr);
  EXPECT_FALSE(cv::imread((dir_ / "fev1.png").string()).empty()) << "the preview sits beside the EXR";
  ASSERT_TRUE(load_response(curve).ok());
  // The saved curve merges the same bracket to the same image.
  const std::string again = (dir_ / "again.exr").string();
  ASSERT_EQ(run({"hdr", "--bracket", (dir_ / "bracket").string(), "--out", again, "--response", curve, "--half",
                 "--no-preview"})
                .status,
            0);
  Result<ExrImage> half = read_exr(again);
  ASSERT_TRUE(half.ok());
  cv::Mat ratio;
  cv::divide(half->bgr + 1e-3, exr->bgr + 1e-3, ratio);
  double lo = 0, hi = 0;
  cv::minMaxLoc(ratio.reshape(1), &lo, &hi);
  // Half floats keep 11 significant bits: 2^-11 relative, doubled for the rounding of both.
  constexpr double kHalfRelTol = 1e-3;
  EXPECT_GT(lo, 1 - kHalfRelTol);
  EXPECT_LT(hi, 1 + kHalfRelTol);
  EXPECT_FALSE(fs::exists(dir_ / "again.png"));
}

TEST_F(HdrCli, MissingImageIsOneLineNamingTheFileAndExitsTwo) {
  write_bracket({500, 2000});
  {
    std::ofstream list(dir_ / "bracket" / "exposures.txt", std::ios::app);
    list << "gone.png 0.01\n";
  }
  const CliRun r = run({"hdr", "--bracket", (dir_ / "bracket").string(), "--out", (dir_ / "x.exr").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(one_line(r.err)) << r.err;
  EXPECT_NE(r.err.find("gone.png"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "x.exr"));
}

TEST_F(HdrCli, ZeroExposureNamesTheLineOfExposuresTxt) {
  write_bracket({500, 2000});
  {
    std::ofstream list(dir_ / "bracket" / "exposures.txt");
    list << "f0.png 0.0005\nf1.png 0\n";
  }
  const CliRun r = run({"hdr", "--bracket", (dir_ / "bracket").string(), "--out", (dir_ / "x.exr").string()});
  EXPECT_EQ(r.status, 2);
  EXPECT_TRUE(one_line(r.err)) << r.err;
  EXPECT_NE(r.err.find("exposures.txt:2"), std::string::npos) << r.err;
}

TEST_F(HdrCli, FolderWithoutExposureListAndNoFolderExitTwo) {
  const CliRun empty = run({"hdr", "--bracket", (dir_ / "bracket").string(), "--out", (dir_ / "x.exr").string()});
  EXPECT_EQ(empty.status, 2);
  EXPECT_TRUE(one_line(empty.err)) << empty.err;
  EXPECT_NE(empty.err.find("exposures.txt"), std::string::npos) << empty.err;
  const CliRun none = run({"hdr", "--bracket", (dir_ / "nowhere").string(), "--out", (dir_ / "x.exr").string()});
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(none.err.find("nowhere"), std::string::npos) << none.err;
  EXPECT_EQ(run({"hdr", "--out", (dir_ / "x.exr").string()}).status, 2) << "--bracket is required";
}

}  // namespace
}  // namespace omnilux
