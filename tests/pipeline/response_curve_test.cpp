#include "pipeline/hdr/response_curve.h"

#include <cmath>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <unistd.h>

#include "core/error.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

ResponseCurve sample_curve() {
  const SensorLevels levels{8, 4, 250};
  std::vector<std::vector<double>> g(3, std::vector<double>(256));
  for (int c = 0; c < 3; ++c) {
    for (int z = 0; z < 256; ++z) g[c][z] = 2.2 * std::log((z + 1.0 + c) / 128.0);
  }
  return ResponseCurve::recovered(levels, g);
}

TEST(HatWeight, ExactlyZeroAtBlackAndSaturationAndOneAtMid) {
  const SensorLevels lv{8, 0, 255};
  EXPECT_EQ(hat_weight(0, lv), 0.0);
  EXPECT_EQ(hat_weight(255, lv), 0.0);
  EXPECT_EQ(hat_weight(-3, lv), 0.0);
  EXPECT_EQ(hat_weight(300, lv), 0.0);
  EXPECT_DOUBLE_EQ(hat_weight(127.5, lv), 1.0);
  EXPECT_GT(hat_weight(1, lv), 0.0);
  EXPECT_GT(hat_weight(254, lv), 0.0);
  const SensorLevels pedestal{12, 256, 4000};
  EXPECT_EQ(hat_weight(256, pedestal), 0.0);
  EXPECT_EQ(hat_weight(100, pedestal), 0.0);
  EXPECT_EQ(hat_weight(4000, pedestal), 0.0);
}

TEST(ResponseCurve, LinearIsAnchoredAndClamped) {
  const ResponseCurve c = ResponseCurve::linear(SensorLevels{12, 100, 4000}, 1);
  EXPECT_DOUBLE_EQ(c.exposure(0, 2050), 1.0);
  EXPECT_DOUBLE_EQ(c.exposure(0, 100), 0.0);
  EXPECT_DOUBLE_EQ(c.exposure(0, 50), 0.0) << "below black clamps to black";
  EXPECT_DOUBLE_EQ(c.exposure(0, 4095), c.exposure(0, 4000)) << "above saturation clamps to saturation";
  EXPECT_DOUBLE_EQ(c.exposure(0, 1075), 0.5);
}

TEST(ResponseCurve, RecoveredInterpolatesBetweenKnots) {
  // 12-bit data with 256 knots: values between knots interpolate g.
  std::vector<double> g(256);
  for (int k = 0; k < 256; ++k) g[k] = 0.01 * k;
  const ResponseCurve c = ResponseCurve::recovered(SensorLevels{12, 0, 4095}, {g});
  EXPECT_DOUBLE_EQ(c.knot_value(255), 4095.0);
  const double between = 0.5 * (c.knot_value(10) + c.knot_value(11));
  EXPECT_NEAR(std::log(c.exposure(0, between)), 0.105, 1e-12);
}

// The stand-in curve decodes sRGB: anchored at mid-range, the ratio of two codes that of
// their decoded values.
TEST(ResponseCurve, SrgbDecodesAndIsAnchored) {
  constexpr double kTol = 1e-9;     // tabulated at every DN: exact but for rounding
  constexpr double kMidTol = 1e-4;  // mid-range falls between two DNs, where the log is interpolated
  const auto decode = [](double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); };
  const ResponseCurve c = ResponseCurve::srgb(SensorLevels{8, 0, 255}, 3);
  EXPECT_EQ(c.channels(), 3);
  EXPECT_NEAR(c.exposure(1, 127.5), 1.0, kMidTol);
  EXPECT_NEAR(c.exposure(2, 200) / c.exposure(2, 20), decode(200 / 255.0) / decode(20 / 255.0), kTol);
  EXPECT_GT(c.exposure(0, 0), 0) << "black is floored, not zero";
  EXPECT_THROW(ResponseCurve::srgb(SensorLevels{8, 10, 10}, 1), Error);
}

TEST(ResponseCurve, RejectsInconsistentTables) {
  EXPECT_THROW(ResponseCurve::recovered(SensorLevels{}, {{0.0, 1.0}, {0.0, 1.0}}), Error) << "two channels";
  EXPECT_THROW(ResponseCurve::recovered(SensorLevels{}, {{0.0}}), Error) << "one knot";
  EXPECT_THROW(ResponseCurve::recovered(SensorLevels{}, {{0.0, NAN}}), Error);
  EXPECT_THROW(ResponseCurve::linear(SensorLevels{8, 10, 10}, 3), Error);
}

TEST(ResponseCurve, JsonRoundTrip) {
  for (const ResponseCurve& curve : {sample_curve(), ResponseCurve::linear(SensorLevels{12, 64, 4095}, 3)}) {
    const std::string text = response_to_json(curve);
    const Result<ResponseCurve> back = response_from_json(text, "mem");
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_EQ(*back, curve);
  }
  // Small: one line per channel.
  const std::string text = response_to_json(sample_curve());
  EXPECT_LT(std::count(text.begin(), text.end(), '\n'), 24);
}

TEST(ResponseCurve, SaveAndLoad) {
  const fs::path file = fs::path(::testing::TempDir()) / ("omnilux_curve_" + std::to_string(::getpid()) + ".json");
  ASSERT_TRUE(save_response(file, sample_curve()).ok());
  const Result<ResponseCurve> back = load_response(file);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(*back, sample_curve());
  fs::remove(file);
  EXPECT_EQ(load_response(file).error().code, ErrorCode::kNotFound);
}

TEST(ResponseCurve, JsonErrorsNameTheFileAndField) {
  auto error = [](const std::string& text) {
    const Result<ResponseCurve> r = response_from_json(text, "curve.json");
    EXPECT_FALSE(r.ok());
    if (r.ok()) return std::string();
    EXPECT_EQ(r.error().code, ErrorCode::kInvalidInput);
    EXPECT_EQ(r.error().message.rfind("curve.json: ", 0), 0U) << r.error().message;
    return r.error().message;
  };
  std::string good = response_to_json(sample_curve());
  EXPECT_NE(error("{").find("not JSON"), std::string::npos);
  EXPECT_NE(error("[]").find("object"), std::string::npos);
  EXPECT_NE(error(R"({"format": "other"})").find("format"), std::string::npos);
  EXPECT_NE(error(R"({"format": "omnilux-response", "version": 2})").find("version"), std::string::npos);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  EXPECT_NE(error(replaced("\"bit_depth\": 8", "\"bit_depth\": 4")).find("bit_depth"), std::string::npos);
  EXPECT_NE(error(replaced("\"saturation_level\": 250.0", "\"saturation_level\": 300")).find("saturation_level"),
            std::string::npos);
  EXPECT_NE(error(replaced("\"model\": \"recovered\"", "\"model\": \"film\"")).find("model"), std::string::npos);
  EXPECT_NE(error(replaced("\"G\",", "")).find("channels"), std::string::npos);
  EXPECT_NE(error(replaced("\"model\"", "\"modul\"")).find("curve.json: model: missing"), std::string::npos);
  // A falling table is not a response.
  ResponseCurve falling = ResponseCurve::recovered(SensorLevels{}, {{0.0, 1.0, 0.5}});
  EXPECT_NE(error(response_to_json(falling)).find("non-decreasing"), std::string::npos);
}

TEST(ResolveLevels, FromOptionsAndContainer) {
  HdrOptions o;
  EXPECT_EQ(resolve_levels(o, 8), (SensorLevels{8, 0, 255}));
  EXPECT_EQ(resolve_levels(o, 16), (SensorLevels{16, 0, 65535}));
  o.bit_depth = 12;
  o.black_level = 64;
  EXPECT_EQ(resolve_levels(o, 16), (SensorLevels{12, 64, 4095}));
  EXPECT_THROW(resolve_levels(o, 8), Error) << "12 bits do not fit an 8-bit container";
  o.saturation_level = 5000;
  EXPECT_THROW(resolve_levels(o, 16), Error);
}

TEST(HdrOptions, ValidateNamesTheField) {
  EXPECT_TRUE(HdrOptions{}.validate().empty());
  auto fields = [](const HdrOptions& o) {
    std::vector<std::string> out;
    for (const Problem& p : o.validate()) out.push_back(p.field);
    return out;
  };
  HdrOptions o;
  o.response = ResponseMode::kFile;
  EXPECT_EQ(fields(o), std::vector<std::string>{"response_file"});
  o = HdrOptions{};
  o.response_file = "x.json";
  EXPECT_EQ(fields(o), std::vector<std::string>{"response_file"});
  o = HdrOptions{};
  o.lambda = 0;
  o.samples = 3;
  o.bit_depth = 7;
  EXPECT_EQ(fields(o), (std::vector<std::string>{"lambda", "samples", "bit_depth"}));
  o = HdrOptions{};
  o.black_level = 100;
  o.saturation_level = 50;
  EXPECT_EQ(fields(o), std::vector<std::string>{"saturation_level"});
  o = HdrOptions{};
  o.bit_depth = 8;
  o.saturation_level = 300;
  EXPECT_EQ(fields(o), std::vector<std::string>{"saturation_level"});
  o = HdrOptions{};
  o.threads = -1;
  o.max_step_stops = 0;
  o.plan_dark_fraction = 0.9;
  EXPECT_EQ(fields(o), (std::vector<std::string>{"threads", "max_step_stops", "plan_bright_fraction"}));
}

}  // namespace
}  // namespace omnilux
