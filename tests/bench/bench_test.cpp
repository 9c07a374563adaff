#include "bench/bench.h"

#include <gtest/gtest.h>

#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"

namespace omnilux::bench {
namespace {

Report sample_report() {
  Report r("hdr");
  r.add({"omnilux", {{"width", 1280}}, 12.5, {{"rel_error_median", 0.004}}});
  r.add({"opencv-debevec", {{"width", 1280}}, 410.0, {{"rel_error_median", 0.006}}});
  r.set_plot_error("rel_error_median");
  return r;
}

TEST(BenchReport, JsonHasTheDocumentedShape) {
  const nlohmann::json j = sample_report().to_json();
  EXPECT_EQ(j["stage"], "hdr");
  ASSERT_TRUE(j["machine"].is_object());
  EXPECT_TRUE(j["machine"].contains("cpu"));
  EXPECT_GE(j["machine"]["cores"].get<int>(), 1);
  ASSERT_EQ(j["rows"].size(), 2u);
  const auto& row = j["rows"][1];
  EXPECT_EQ(row["method"], "opencv-debevec");
  EXPECT_EQ(row["params"]["width"], 1280);
  EXPECT_DOUBLE_EQ(row["time_ms"].get<double>(), 410.0);
  EXPECT_DOUBLE_EQ(row["error"]["rel_error_median"].get<double>(), 0.006);
}

TEST(BenchReport, TableListsEveryRow) {
  const std::string t = sample_report().table();
  EXPECT_NE(t.find("omnilux"), std::string::npos);
  EXPECT_NE(t.find("opencv-debevec"), std::string::npos);
  EXPECT_NE(t.find("width=1280"), std::string::npos);
  EXPECT_NE(t.find("rel_error_median=0.006"), std::string::npos);
}

TEST(BenchReport, PlotIsAReadablePng) {
  const auto file = std::filesystem::temp_directory_path() / "omnilux-bench-plot.png";
  sample_report().write_plot(file.string());
  const cv::Mat img = cv::imread(file.string());
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.cols, 960);
  // Something besides the white background was drawn.
  EXPECT_LT(cv::mean(img)[0], 254.0);
  std::filesystem::remove(file);
}

TEST(BenchReport, PlotWithoutThatErrorIsAnError) {
  Report r = sample_report();
  r.set_plot_error("psnr_db");
  EXPECT_THROW(r.write_plot("/tmp/never-written.png"), Error);
}

TEST(BenchReport, PlotOfErrorsThatAreAllZeroIsNotWritten) {
  Report r("capture");
  r.set_plot_error("exposure_mismatch");
  r.add({"omnilux", {}, 50.0, {{"exposure_mismatch", 0}}});
  const auto file = std::filesystem::temp_directory_path() / "omnilux-bench-zero-plot.png";
  std::filesystem::remove(file);
  r.write_plot(file.string());
  EXPECT_FALSE(std::filesystem::exists(file));
}

TEST(BenchTiming, RunsWarmUpPlusRepeatsAndOrdersTheSpread) {
  int calls = 0;
  const Timing t = time_runs(5, [&] { ++calls; });
  EXPECT_EQ(calls, 6);
  EXPECT_EQ(t.runs, 5);
  EXPECT_LE(t.min_ms, t.median_ms);
  EXPECT_LE(t.median_ms, t.max_ms);
}

}  // namespace
}  // namespace omnilux::bench
