// omnilux bench capture: time per shutter bracket through the Aravis backend, on Aravis's
// in-process fake camera and on its GigE Vision fake camera over loopback at several
// packet-loss ratios, against a free-running peer that tags frames by latency instead of
// triggering them. Errors: frames lost on the way (per bracket) and bracket frames whose
// pixels say another exposure than their tag. Last, the simulated lab's fisheye served by
// the GigE Vision fake: its bracket through the backend, merged, against the sim's true
// radiance.
#include <algorithm>
#include <cmath>
#include <cstring>

#include <fmt/format.h>

#include "bench/stages.h"
#include "core/error.h"
#include "drivers/aravis/aravis_camera.h"
#include "drivers/aravis/aravis_fake.h"
#include "drivers/camera.h"
#include "sim/sim_aravis.h"

namespace omnilux::bench {
namespace {

constexpr double kTriggerHz = 100;  // the GigE Vision fake's sensor rate: 10 ms frames
constexpr double kFakeSensorHz = 25;  // Aravis's in-process fake: its default AcquisitionFrameRate
constexpr int kWidth = 128, kHeight = 64;

std::vector<double> bracket_exposures(int n) {
  std::vector<double> e;
  for (int i = 0; i < n; ++i) e.push_back(250.0 * std::pow(2.0, i));  // one stop apart from 250 µs
  return e;
}

CameraOptions fisheye(const std::string& device, double frame_rate_hz) {
  return aravis_fake_fisheye_options(device, kWidth, kHeight, frame_rate_hz);
}

// The GigE Vision fake writes the exposure it used into the first four bytes of each
// frame and a scene proportional to it elsewhere: the truth of every frame it sends.
void fill_with_truth(const AravisFakeFrame& f) {
  for (int y = 0; y < f.height; ++y) {
    for (int x = 0; x < f.width; ++x) {
      f.data[y * f.width + x] =
          static_cast<unsigned char>(std::min(255.0, (0.5 + 0.02 * x + 0.01 * y) * f.exposure_us / 1000.0));
    }
  }
  const auto truth = static_cast<std::uint32_t>(f.exposure_us);
  std::memcpy(f.data, &truth, sizeof truth);
}

double embedded_truth_us(const Frame& f) {
  std::uint32_t truth = 0;
  std::memcpy(&truth, f.image.ptr(0), sizeof truth);
  return truth;
}

struct Tally {
  int brackets = 0;
  int failed = 0;
  int frames = 0;
  int mismatched = 0;
  std::string last_error;
};

// `latency_frames`: frames a bracket may spend per exposure beyond the one it keeps, by
// design (0 with a software trigger, where every frame is taken with control per frame).
Row measure(const std::string& method, nlohmann::json params, Camera& camera, int n, int repeats, bool ramp,
            double frame_rate_hz, int latency_frames) {
  const std::vector<double> exposures = bracket_exposures(n);
  BracketOptions bracket;
  bracket.frame_timeout = std::chrono::milliseconds(3000);
  Tally tally;
  const AravisTransportStats before = aravis_transport_stats(camera);
  const CameraStats stats_before = camera.stats();
  const Timing t = time_runs(repeats, [&] {
    Result<std::vector<Frame>> frames = camera.capture_bracket(exposures, bracket);
    ++tally.brackets;
    if (!frames.ok()) {
      ++tally.failed;
      tally.last_error = frames.error().message;
      return;
    }
    for (const Frame& f : *frames) {
      ++tally.frames;
      const bool ok = ramp ? aravis_ramp_mismatches(f) == 0 : std::abs(embedded_truth_us(f) - f.exposure_us) <= 0.5;
      tally.mismatched += !ok;
    }
  });
  const AravisTransportStats after = aravis_transport_stats(camera);
  const CameraStats stats_after = camera.stats();
  Row row;
  row.method = method;
  params["exposures"] = n;
  const double period_ms = 1000.0 / frame_rate_hz;
  params["frame_period_ms"] = period_ms;
  row.params = std::move(params);
  row.time_ms = t.median_ms;
  // The bracket's duration in frame periods, against what the method promises: N + the
  // exposure latency with per-frame control, N · (latency + 2) when free-running (each
  // change waits for the frame in flight, the latency, then the frame it keeps).
  row.error["frame_periods"] = t.median_ms / period_ms;
  row.error["bound_frame_periods"] = latency_frames == 0 ? n : n * (latency_frames + 2);
  const double brackets = std::max(tally.brackets, 1);
  row.error["frames_lost"] = static_cast<double>(after.lost_buffers - before.lost_buffers) / brackets;
  row.error["exposure_mismatch"] = tally.mismatched;
  row.error["frames_discarded"] = static_cast<double>(stats_after.discarded - stats_before.discarded) / brackets;
  row.error["brackets_failed"] = tally.failed;
  if (!tally.last_error.empty()) row.error["last_failure"] = tally.last_error;
  return row;
}

Failure setup_failure(const std::string& what, const Failure& f) {
  return fail(f.code, "bench capture: " + what + ": " + f.message);
}

// The lab's fisheye bracket through the GigE Vision fake, each bracket merged with the
// sim's own response; the errors are the worst over the brackets (the warm-up's too).
// Time per bracket includes the fake camera's rendering of each frame from the rig's
// radiance, which is rendered once, before.
Row measure_sim(AravisGvFakeServer& server, double scale, int repeats) {
  const SimFisheyeSource sim(scale);
  sim.serve(server);
  CameraOptions options = aravis_fake_fisheye_options(server.device_id(), sim.width(), sim.height(), kTriggerHz);
  options.pixel_format = sim.pixel_format();
  options.gain = sim.gain();
  AravisOptions aravis;
  aravis.trigger_timeout = std::chrono::milliseconds(200);
  auto camera = make_aravis_camera(options, aravis);
  if (Status s = camera->open_and_configure(); !s) setup_failure("the simulated lab", s.error()).raise();
  // Streaming before the timing, as the other GigE Vision rows: the row times brackets,
  // not the stream's start.
  if (Status s = camera->start(); !s) setup_failure("the simulated lab", s.error()).raise();
  BracketOptions bracket;
  bracket.frame_timeout = std::chrono::milliseconds(3000);
  int failed = 0;
  std::string last_error;
  std::vector<std::vector<Frame>> brackets;
  const Timing t = time_runs(repeats, [&] {
    Result<std::vector<Frame>> frames = camera->capture_bracket(sim.exposures_us(), bracket);
    if (!frames.ok()) {
      ++failed;
      last_error = frames.error().message;
      return;
    }
    brackets.push_back(std::move(frames).value());
  });
  camera->close();
  server.set_fill({});
  // Merged after the timing: the row times the capture alone.
  HdrErrorStats worst;
  for (const std::vector<Frame>& frames : brackets) {
    const HdrErrorStats e = sim.merge_error(frames);
    worst.median = std::max(worst.median, e.median);
    worst.p99 = std::max(worst.p99, e.p99);
    worst.max = std::max(worst.max, e.max);
    worst.measured_fraction = e.measured_fraction;
  }
  Row row;
  row.method = "aravis-gv-sim";
  row.params = {{"loss", 0.0},
                {"trigger_hz", kTriggerHz},
                {"frame", fmt::format("{}x{} {}", sim.width(), sim.height(), pixel_format_name(sim.pixel_format()))},
                {"exposures", sim.exposures_us().size()},
                {"scene", "lab.toml (built in), noiseless"}};
  row.time_ms = t.median_ms;
  row.error["hdr_rel_error_median"] = worst.median;
  row.error["hdr_rel_error_p99"] = worst.p99;
  row.error["hdr_rel_error_max"] = worst.max;
  row.error["measured_fraction"] = worst.measured_fraction;
  row.error["frame_periods"] = t.median_ms * kTriggerHz / 1000.0;
  row.error["brackets_failed"] = failed;
  if (!last_error.empty()) row.error["last_failure"] = last_error;
  return row;
}

}  // namespace

Report run_capture_bench(const Options& options) {
  Report report("capture");
  report.set_plot_error("exposure_mismatch");
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 3 : 15);
  const std::vector<int> sizes = options.quick ? std::vector<int>{5} : std::vector<int>{3, 5, 7};

  // In-process fake: triggered, at its default sensor rate.
  {
    auto camera = make_aravis_camera(fisheye(kAravisFakeDeviceId, kFakeSensorHz));
    if (Status s = camera->open_and_configure(); !s) setup_failure("the in-process fake", s.error()).raise();
    if (Status s = camera->start(); !s) setup_failure("the in-process fake", s.error()).raise();
    for (int n : sizes) {
      report.add(measure("aravis-fake", {{"loss", 0.0}, {"trigger_hz", kFakeSensorHz}, {"frame", "128x64 mono8"}},
                         *camera, n, repeats, true, kFakeSensorHz, 0));
    }
  }

  // GigE Vision over loopback, triggered, at 0, 1 and 5 % packet loss; and free-running.
  Result<std::unique_ptr<AravisGvFakeServer>> server = AravisGvFakeServer::start("GVBENCH", 0, 11);
  if (!server.ok()) setup_failure("the GigE Vision fake", server.error()).raise();
  (*server)->set_trigger_frequency(kTriggerHz);
  (*server)->set_fill(fill_with_truth);
  for (bool triggered : {true, false}) {
    AravisOptions aravis;
    aravis.use_software_trigger = triggered;
    // GVSP frames missing a packet wait for the stream's frame retention; a triggered
    // frame that never shows is retried after this long.
    aravis.trigger_timeout = std::chrono::milliseconds(200);
    aravis.max_consecutive_lost = 20;
    auto camera = make_aravis_camera(fisheye((*server)->device_id(), kTriggerHz), aravis);
    if (Status s = camera->open_and_configure(); !s) setup_failure("the GigE Vision fake", s.error()).raise();
    if (Status s = camera->start(); !s) setup_failure("the GigE Vision fake", s.error()).raise();
    const std::vector<double> losses = triggered ? std::vector<double>{0.0, 0.01, 0.05} : std::vector<double>{0.0};
    for (double loss : losses) {
      (*server)->set_packet_loss(loss);
      for (int n : sizes) {
        nlohmann::json params = {{"loss", loss}, {"trigger_hz", kTriggerHz}, {"frame", "128x64 mono8"}};
        if (!triggered) params["latency_frames"] = aravis.exposure_latency_frames;
        report.add(measure(triggered ? "aravis-gv-fake" : "aravis-gv-fake-freerun", params, *camera, n, repeats, false,
                           kTriggerHz, triggered ? 0 : aravis.exposure_latency_frames));
      }
    }
    (*server)->set_packet_loss(0);
    camera->close();
  }

  // The simulated lab through the GigE Vision fake, merged against its truth.
  for (double scale : options.quick ? std::vector<double>{1.0 / 16} : std::vector<double>{1.0 / 16, 1.0 / 8}) {
    report.add(measure_sim(**server, scale, repeats));
  }
  return report;
}

}  // namespace omnilux::bench
