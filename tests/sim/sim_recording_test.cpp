// A simulated recording reads back through drivers/recording, its brackets are the true
// radiance through the documented sensor model, and a seed fixes every byte.
#include <gtest/gtest.h>

#include <cmath>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/exr_io.h"
#include "drivers/recording.h"
#include "sim/sensor.h"
#include "sim/sim_bracket.h"
#include "sim/sim_recording.h"
#include "sim/sim_rig.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  explicit TempDir(const std::string& name)
      : path_(fs::temp_directory_path() / ("omnilux_sim_" + name + "_" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
  }
  ~TempDir() { fs::remove_all(path_); }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// An eighth of the lab's pixels per axis and a coarse bake: a whole recording in about
// a second.
SceneOptions tiny_lab(int seed = 1) {
  SceneOptions o = scaled_scene(SceneOptions{}, 0.125);
  o.seed = seed;
  o.frames = 2;
  o.lighting.cell_m = 0.3;
  o.lighting.hemisphere_samples = 4;
  o.lighting.table_hemisphere_samples = 4;
  o.lighting.table_cell_m = 0.1;
  return o;
}

// The S-curve response by hand (DESIGN: the fisheye's default): y = x^(1/γ), then
// v = (1 - s) y + s y² (3 - 2y).
double s_curve(double x, double gamma, double s) {
  const double y = std::pow(std::clamp(x, 0.0, 1.0), 1 / gamma);
  return (1 - s) * y + s * y * y * (3 - 2 * y);
}

std::string file_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(SimRecording, ReadsBackWithEveryFrameAndTruthFile) {
  TempDir dir("readback");
  const SimRig rig(tiny_lab());
  ASSERT_TRUE(write_sim_recording(rig, dir.path(), {}));
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec) << rec.error().message;
  const RecordingManifest& m = rec->manifest();
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kCalibration).size(), 1u);
  EXPECT_EQ(m.frames_of("viewport", FrameRole::kViewport).size(), 2u);
  for (const char* tag : {"C1", "C2"}) {
    // The lab lists no bracket: each position has the one the daemon plans.
    const SimBracket planned = sim_fisheye_bracket(rig, tag);
    EXPECT_TRUE(planned.planned);
    const auto bracket = m.frames_of("fisheye", FrameRole::kBracket, tag);
    ASSERT_EQ(bracket.size(), planned.exposures_us.size()) << tag;
    for (std::size_t k = 0; k < bracket.size(); ++k) {
      EXPECT_EQ(m.frames[bracket[k]].exposure_us, planned.exposures_us[k]);
    }
  }
  std::set<std::string> truth;
  for (const TruthFile& t : m.truth) truth.insert(t.file);
  for (const char* name : {"truth/truth.json", "truth/fisheye_C1.exr", "truth/fisheye_C2.exr",
                           "truth/viewport_background.exr", "truth/viewport_calibration.exr",
                           "truth/table_irradiance.exr"}) {
    EXPECT_TRUE(truth.count(name)) << name;
  }
}

TEST(SimRecording, BracketIsTrueRadianceThroughTheResponseWithinQuantisation) {
  SceneOptions o = tiny_lab();
  o.fisheye.sensor.noise = false;
  TempDir dir("bracket");
  const SimRig rig(o);
  ASSERT_TRUE(write_sim_recording(rig, dir.path(), {}));
  Result<Recording> rec = Recording::open(dir.path());
  ASSERT_TRUE(rec) << rec.error().message;
  std::ifstream truth_in(dir.path() / "truth" / "truth.json");
  const nlohmann::json truth = nlohmann::json::parse(truth_in);
  const nlohmann::json& sensor = truth["fisheye"]["sensor"];
  ASSERT_EQ(sensor["response"]["curve"], "s_curve");
  const double gamma = sensor["response"]["gamma"], s = sensor["response"]["s_strength"];
  const double sensitivity = sensor["sensitivity"], gain = truth["fisheye"]["gain"];

  // Float radiance and float signal: a code may land one step off at a rounding edge.
  constexpr int kQuantisationTolCodes = 1;
  for (const char* tag : {"C1", "C2"}) {
    Result<ExrImage> radiance = read_exr(dir.path() / "truth" / ("fisheye_" + std::string(tag) + ".exr"));
    ASSERT_TRUE(radiance) << radiance.error().message;
    const ExrPlane* factor = radiance->plane("lens_factor");
    ASSERT_NE(factor, nullptr);
    const RecordingManifest& m = rec->manifest();
    for (std::size_t index : m.frames_of("fisheye", FrameRole::kBracket, tag)) {
      const RecordedFrame& frame = m.frames[index];
      Result<cv::Mat> image = rec->load_image(frame);
      ASSERT_TRUE(image) << image.error().message;
      ASSERT_EQ(image->type(), CV_8UC3);  // rgb8
      int worst = 0, saturated = 0, black = 0;
      for (int y = 0; y < image->rows; ++y) {
        for (int x = 0; x < image->cols; ++x) {
          const cv::Vec3f l = radiance->bgr.at<cv::Vec3f>(y, x);
          const cv::Vec3b code = image->at<cv::Vec3b>(y, x);  // R, G, B
          for (int c = 0; c < 3; ++c) {
            const double signal = l[2 - c] * factor->values.at<float>(y, x) * frame.exposure_us * 1e-6 * gain *
                                  sensitivity;
            const int expected = static_cast<int>(std::lround(255 * s_curve(signal, gamma, s)));
            worst = std::max(worst, std::abs(expected - code[c]));
            saturated += expected == 255;
            black += expected == 0;
          }
        }
      }
      EXPECT_LE(worst, kQuantisationTolCodes) << tag << " at " << frame.exposure_us << " us";
      // The check means something only when the codes span the range.
      EXPECT_LT(saturated + black, 3 * image->rows * image->cols) << tag << " at " << frame.exposure_us << " us";
    }
  }
}

TEST(SimRecording, NoiseIsCentredOnTheTrueSignalAndAsLargeAsTheModelSays) {
  const SimRig rig(tiny_lab());
  const std::string tag = "C1";
  const FisheyeSimOptions& f = rig.options().fisheye;
  const std::vector<double> bracket = sim_fisheye_bracket(rig, tag).exposures_us;
  const double exposure = bracket[bracket.size() / 2];
  SensorOptions quiet = f.sensor;
  quiet.noise = false;
  const cv::Mat& radiance = rig.fisheye_radiance(tag);
  const cv::Mat noisy = rig.fisheye_frame(tag, 7, {exposure, f.gain}, PixelFormat::kBgr8);
  const cv::Mat clean = expose(radiance, rig.fisheye_factor(tag), quiet, {exposure, f.gain}, 0);
  // Mid-range codes only: there the noise is not clipped.
  double sum = 0, sum2 = 0;
  int n = 0;
  for (int i = 0; i < clean.rows * clean.cols * 3; ++i) {
    const int c = clean.data[i];
    if (c < 40 || c > 215) continue;
    const double d = static_cast<double>(noisy.data[i]) - c;
    sum += d;
    sum2 += d * d;
    ++n;
  }
  ASSERT_GT(n, 1000);
  const double mean = sum / n, rms = std::sqrt(sum2 / n);
  // Shot noise of 12000 e- at a few tenths of full scale is ~1 % of full scale, a few
  // codes after the response's slope; the mean of n differences is within 4 standard errors of 0.
  EXPECT_LT(std::abs(mean), 4 * rms / std::sqrt(n) + 0.05);
  EXPECT_GT(rms, 0.5);
  EXPECT_LT(rms, 8.0);
}

TEST(SimRecording, SameSeedSameBytesOtherSeedOtherBytes) {
  TempDir a("seed_a"), b("seed_b"), c("seed_c");
  {
    const SimRig rig(tiny_lab(5));
    ASSERT_TRUE(write_sim_recording(rig, a.path(), {}));
  }
  {
    const SimRig rig(tiny_lab(5));
    ASSERT_TRUE(write_sim_recording(rig, b.path(), {}));
  }
  {
    const SimRig rig(tiny_lab(6));
    ASSERT_TRUE(write_sim_recording(rig, c.path(), {}));
  }
  int files = 0, differing = 0;
  for (const auto& entry : fs::recursive_directory_iterator(a.path())) {
    if (!entry.is_regular_file()) continue;
    const fs::path rel = fs::relative(entry.path(), a.path());
    EXPECT_EQ(file_bytes(entry.path()), file_bytes(b.path() / rel)) << rel;
    if (rel.extension() == ".png" && file_bytes(entry.path()) != file_bytes(c.path() / rel)) ++differing;
    ++files;
  }
  EXPECT_GT(files, 15);
  EXPECT_GT(differing, 0);
}

}  // namespace
}  // namespace omnilux
