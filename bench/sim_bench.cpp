// omnilux bench sim: the simulator's cost per frame for each camera kind (viewport
// background, viewport calibration frame, fisheye) on the default lab or --scene, and
// what the n × n supersampling buys: each row's error is the mean relative difference
// of its radiance image from a reference rendered with many more rays per pixel, in the
// same run. The light bake (once per scene) and the sensor (once per live frame, from
// the cached radiance) are rows of their own.
#include <chrono>
#include <cmath>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "bench/stages.h"
#include "sim/image_renderer.h"
#include "sim/rig_cameras.h"
#include "sim/scene_loader.h"
#include "sim/sim_bracket.h"
#include "sim/sim_rig.h"

namespace omnilux::bench {
namespace {

// Mean over pixels of |a - ref| / (ref + floor), green channel; the floor keeps black
// pixels (outside the fisheye's circle) from dividing by zero.
double mean_relative_error(const cv::Mat& a, const cv::Mat& ref) {
  constexpr double kFloor = 1e-3;
  double sum = 0;
  for (int y = 0; y < ref.rows; ++y) {
    for (int x = 0; x < ref.cols; ++x) {
      const double r = ref.at<cv::Vec3f>(y, x)[1];
      sum += std::abs(a.at<cv::Vec3f>(y, x)[1] - r) / (r + kFloor);
    }
  }
  return sum / static_cast<double>(ref.total());
}

// The same over the pixels on a light's edge (the reference's brightest neighbour over
// the renderer's edge contrast times the pixel, or the pixel over that times its
// darkest): what a sub-pixel fit to a lamp's outline sees.
double edge_relative_error(const cv::Mat& a, const cv::Mat& ref) {
  constexpr double kFloor = 1e-3;
  const float kContrast = static_cast<float>(RadianceRenderOptions{}.edge_contrast);
  cv::Mat green, hi, lo;
  cv::extractChannel(ref, green, 1);
  cv::dilate(green, hi, cv::Mat());
  cv::erode(green, lo, cv::Mat());
  double sum = 0;
  int count = 0;
  for (int y = 0; y < ref.rows; ++y) {
    for (int x = 0; x < ref.cols; ++x) {
      const float r = green.at<float>(y, x);
      if (!(hi.at<float>(y, x) > kContrast * r || r > kContrast * lo.at<float>(y, x))) continue;
      sum += std::abs(a.at<cv::Vec3f>(y, x)[1] - r) / (r + kFloor);
      ++count;
    }
  }
  return count > 0 ? sum / count : 0.0;
}

struct Kind {
  std::string name;
  int width = 0;
  int height = 0;
  bool board = false;
  PixelRayFunction ray_of;
};

}  // namespace

Report run_sim_bench(const Options& options) {
  Report report("sim");
  report.set_plot_error("mean_rel_error");
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 1 : 3);
  SceneOptions scene = options.scene_file.empty() ? builtin_lab_scene() : load_scene(options.scene_file).value();
  if (options.quick) scene = scaled_scene(std::move(scene), 0.25);

  // Once: building the scene (paint and bake) is what every run pays first.
  const auto t0 = std::chrono::steady_clock::now();
  auto rig = std::make_unique<SimRig>(scene);
  const double build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const BakeStats& bake = rig->scene().bake_stats();
  report.add({"scene-build", {{"scene", scene.name}, {"panels", rig->scene().panels().size()}}, build_ms, {}});
  report.add({"light-bake", {{"scene", scene.name}, {"cells", bake.cells}, {"rays", bake.rays}}, bake.seconds * 1e3, {}});

  const TsaiCamera& viewport = rig->viewport_camera();
  const std::string tag = rig->position_tags().front();
  const FisheyeCamera& fisheye = rig->fisheye_camera(tag);
  const double half_fov = scene.fisheye.fov_deg * std::numbers::pi / 360;
  auto viewport_ray = [&viewport](const Eigen::Vector2d& px) -> std::optional<Ray> {
    return viewport.ray_through_pixel(px);
  };
  auto fisheye_ray = [&fisheye, half_fov](const Eigen::Vector2d& px) -> std::optional<Ray> {
    const std::optional<double> theta = fisheye.theta_of_pixel(px);
    if (!theta || *theta > half_fov) return std::nullopt;
    return fisheye.ray(px);
  };
  const std::vector<Kind> kinds = {
      {"viewport", scene.viewport.width, scene.viewport.height, false, viewport_ray},
      {"calibration", scene.viewport.width, scene.viewport.height, true, viewport_ray},
      {"fisheye", scene.fisheye.width, scene.fisheye.height, false, fisheye_ray},
  };
  const int reference_ss = options.quick ? 6 : 8;
  const int reference_edge_ss = 4 * reference_ss;
  // n × n everywhere, then the scene's default: 2 × 2 and 8 × 8 on the lights' edges.
  const std::vector<std::pair<int, int>> samplings = {{1, 0}, {2, 0}, {4, 0}, {2, 8}};
  for (const Kind& kind : kinds) {
    RadianceRenderOptions r{.width = kind.width,
                            .height = kind.height,
                            .supersampling = reference_ss,
                            .edge_supersampling = reference_edge_ss,
                            .board = kind.board,
                            .seed = 99};
    const cv::Mat reference = render_radiance(rig->scene(), kind.ray_of, r);
    for (const auto& [ss, edge_ss] : samplings) {
      r.supersampling = ss;
      r.edge_supersampling = edge_ss;
      r.seed = 1;
      cv::Mat image;
      const Timing t = time_runs(repeats, [&] { image = render_radiance(rig->scene(), kind.ray_of, r); });
      report.add({kind.name + "-radiance",
                  {{"width", kind.width},
                   {"height", kind.height},
                   {"supersampling", ss},
                   {"edge_supersampling", edge_ss},
                   {"reference", std::to_string(reference_ss) + "/" + std::to_string(reference_edge_ss)}},
                  t.median_ms,
                  {{"mean_rel_error", mean_relative_error(image, reference)},
                   {"edge_rel_error", edge_relative_error(image, reference)}}});
    }
  }

  // The sensor on a cached radiance image: the cost of every live frame of the sim backend.
  const Timing vp = time_runs(repeats * 5, [&] {
    (void)rig->viewport_frame(1, {sim_live_exposure_us(*rig), scene.viewport.gain}, false, scene.viewport.pixel_format);
  });
  report.add({"viewport-sensor", {{"width", scene.viewport.width}, {"height", scene.viewport.height}}, vp.median_ms, {}});
  const Timing fe = time_runs(repeats * 5, [&] {
    (void)rig->fisheye_frame(tag, 1, {scene.fisheye.min_exposure_us, scene.fisheye.gain}, scene.fisheye.pixel_format);
  });
  report.add({"fisheye-sensor", {{"width", scene.fisheye.width}, {"height", scene.fisheye.height}}, fe.median_ms, {}});
  return report;
}

}  // namespace omnilux::bench
