// The simulated rig's fisheye served through the GigE Vision fake camera: a bracket
// taken through the Aravis backend over loopback and merged with the HDR merge gives the
// sim's true radiance back. The fake camera renders each frame at the exposure and gain
// its registers hold when it fills the buffer, so a frame tagged with another exposure
// than the one it was exposed with, bytes reordered on the way, or a bracket the backend
// assembled from stale frames all show as radiance off by a factor.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>

#include "drivers/aravis/aravis_camera.h"
#include "sim/sim_aravis.h"

namespace omnilux {
namespace {

using namespace std::chrono_literals;

// The default lab at a 64 × 64 fisheye: the frames are a few GVSP packets each.
constexpr double kScale = 1.0 / 16;

TEST(AravisSim, BracketThroughTheGigEVisionFakeMergesToTheSimsTrueRadiance) {
  const SimFisheyeSource sim(kScale);
  ASSERT_EQ(sim.pixel_format(), PixelFormat::kRgb8);
  Result<std::unique_ptr<AravisGvFakeServer>> server = AravisGvFakeServer::start("GVSIM", 0, 3);
  ASSERT_TRUE(server.ok()) << server.error().message;
  (*server)->set_trigger_frequency(100);
  sim.serve(**server);

  CameraOptions options = aravis_fake_fisheye_options((*server)->device_id(), sim.width(), sim.height(), 100);
  options.pixel_format = sim.pixel_format();
  options.gain = sim.gain();
  auto camera = make_aravis_camera(options);
  Status s = camera->open_and_configure();
  ASSERT_TRUE(s.ok()) << s.error().message;
  BracketOptions bracket;
  bracket.frame_timeout = 3000ms;  // a triggered frame is due within 20 ms; a loaded CI machine adds a second
  Result<std::vector<Frame>> frames = camera->capture_bracket(sim.exposures_us(), bracket);
  ASSERT_TRUE(frames.ok()) << frames.error().message;
  ASSERT_EQ(frames->size(), sim.exposures_us().size());
  EXPECT_GE(sim.frames_served(), static_cast<int>(frames->size()));
  for (const Frame& f : *frames) {
    ASSERT_EQ(f.pixel_format, PixelFormat::kRgb8);
    ASSERT_EQ(f.image.size(), cv::Size(sim.width(), sim.height()));
    EXPECT_DOUBLE_EQ(f.gain, sim.gain());
  }

  const HdrErrorStats e = sim.merge_error(*frames);
  // The lab's bracket (planned, as the daemon plans it) spans its range: lamps may clip in
  // the shortest frame, deep shadow may stay black in the longest; the rest of the image
  // circle is measured.
  constexpr double kMinMeasuredFraction = 0.9;
  EXPECT_GE(e.measured_fraction, kMinMeasuredFraction);
  // A code z carries ±0.5 of rounding, which through the S-curve's gamma of 2.2 is about
  // ±1.1 / z of the signal: under 1 % above code 110, where the merge weight peaks and
  // most pixels have a frame. The worst 1 % are the dim pixels the plan lets stay below
  // code 20 in its longest frame (hdr.plan_dark_outliers, 1 %), at the rim of the image
  // circle where the lens falloff is strongest, down to about code 10: ±11 %. A frame
  // tagged with its neighbour's exposure would be off by 300 %.
  constexpr double kMedianRelTol = 0.01;
  constexpr double kP99RelTol = 0.12;
  EXPECT_LT(e.median, kMedianRelTol);
  EXPECT_LT(e.p99, kP99RelTol);
  std::printf("HDR through Aravis against the truth: relative error median %.4f, p99 %.4f, max %.4f over %zu "
              "channel samples (%.1f %% of the image circle)\n",
              e.median, e.p99, e.max, e.samples, 100 * e.measured_fraction);
  camera->close();
}

}  // namespace
}  // namespace omnilux
