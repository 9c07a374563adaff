// omnilux calibrate: Tsai calibration of the viewport camera from one image of the
// board, or from world ↔ pixel correspondences in Willson's format.
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "app/rig_inputs.h"
#include "cli/cli_checks.h"
#include "cli/command.h"
#include "config/loader.h"
#include "core/error.h"
#include "core/strings.h"
#include "drivers/recording.h"
#include "pipeline/calibration/board_calibration.h"
#include "pipeline/calibration/multiview_calibration.h"
#include "pipeline/calibration/willson_files.h"

namespace omnilux {
namespace {

// "ncx=576,nfx=576,dx=0.023,dy=0.023,cx=288,cy=192": every key is required but cx, cy
// (default: the middle of the image).
struct SensorSpec {
  double ncx = 0, nfx = 0, dx = 0, dy = 0;
  std::optional<double> cx, cy;
};

Result<SensorSpec> parse_sensor(const std::string& text) {
  SensorSpec s;
  std::map<std::string, double*> required = {{"ncx", &s.ncx}, {"nfx", &s.nfx}, {"dx", &s.dx}, {"dy", &s.dy}};
  std::map<std::string, bool> seen;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t end = std::min(text.find(',', start), text.size());
    const std::string item = text.substr(start, end - start);
    start = end + 1;
    if (item.empty()) continue;
    const size_t eq = item.find('=');
    if (eq == std::string::npos) return fail(ErrorCode::kInvalidArgument, "--sensor: '" + item + "' is not KEY=VALUE");
    const std::string key = item.substr(0, eq);
    double value = 0;
    try {
      size_t used = 0;
      value = std::stod(item.substr(eq + 1), &used);
      if (used != item.size() - eq - 1) throw std::invalid_argument("trailing");
    } catch (const std::exception&) {
      return fail(ErrorCode::kInvalidArgument, "--sensor: " + key + ": '" + item.substr(eq + 1) + "' is not a number");
    }
    if (key == "cx") {
      s.cx = value;
    } else if (key == "cy") {
      s.cy = value;
    } else if (auto it = required.find(key); it != required.end()) {
      if (!(value > 0)) return fail(ErrorCode::kInvalidArgument, "--sensor: " + key + ": must be positive");
      *it->second = value;
    } else {
      return fail(ErrorCode::kInvalidArgument,
                  "--sensor: unknown key '" + key + "' (keys: ncx, nfx, dx, dy, cx, cy)");
    }
    seen[key] = true;
  }
  for (const auto& [key, _] : required) {
    if (!seen[key]) return fail(ErrorCode::kInvalidArgument, "--sensor: " + key + " is missing");
  }
  return s;
}

// "9x9:0.025" (rows x cols : pitch in metres): the dot diameter keeps the config's
// ratio to the pitch.
Status apply_board_spec(const std::string& text, BoardOptions& board) {
  int rows = 0, cols = 0;
  double pitch = 0;
  char x = 0, colon = 0;
  char rest = 0;
  if (std::sscanf(text.c_str(), "%d%c%d%c%lf%c", &rows, &x, &cols, &colon, &pitch, &rest) != 5 ||
      (x != 'x' && x != 'X') || colon != ':') {
    return fail(ErrorCode::kInvalidArgument, "--board: '" + text + "' is not ROWSxCOLS:PITCH_M, as 9x9:0.025");
  }
  const double ratio = board.dot_diameter_m / board.pitch_m, marker_ratio = board.marker_diameter_m / board.pitch_m;
  board.rows = rows;
  board.cols = cols;
  board.pitch_m = pitch;
  board.dot_diameter_m = ratio * pitch;
  board.marker_diameter_m = marker_ratio * pitch;
  return {};
}

class CalibrateCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--image", images_,
                   "Image of the board on the table; given three or more times, views of the board at different "
                   "tilts, from which the intrinsics are calibrated together (the pose from --pose-from)");
    app.add_option("--recording", recording_,
                   "Recording (omnilux record --calibration-views N): its calibration views and its calibration "
                   "frame, the pose view, calibrated together as several --image");
    app.add_option("--camera", camera_, "--recording: the viewport camera (default: the recording's only one)");
    app.add_option("--pose-from", pose_from_,
                   "Several --image: the image of the board lying on the table, whose pose is the world's (default: "
                   "the last --image)");
    app.add_flag("--drop-inconsistent", drop_inconsistent_,
                 "Several --image: leave out views that do not share the others' intrinsics, the worst first");
    app.add_option("--points", points_, "Correspondences, one 'xw yw zw Xf Yf' per line (Willson's format)");
    app.add_option("--out", out_, "Calibration JSON to write (f, kappa1, cx, cy, sx, R, T, rms_px, verdict, ...)");
    app.add_option("--board", board_spec_, "Board ROWSxCOLS:PITCH_M, as 9x9:0.025 (default: the config's [board])");
    app.add_option("--pattern", pattern_, names_text(kBoardPatternNames))->check(one_of(kBoardPatternNames));
    app.add_option("--marker", marker_, names_text(kBoardMarkerNames) + ": how the grid's orientation is fixed")
        ->check(one_of(kBoardMarkerNames));
    app.add_option("--config", config_, "Rig config whose [board] section gives the board");
    app.add_option("--sensor", sensor_,
                   "Camera constants ncx=..,nfx=..,dx=..,dy=..[,cx=..,cy=..] (default: dx = dy = 1, f in pixels)");
    app.add_option("--image-size", image_size_, "--points: WIDTHxHEIGHT of the image (its middle is the start centre)");
    app.add_option("--overlay", overlay_, "--image: PNG with detected dots, reprojected dots and the world axes");
    app.add_option("--stages", stages_, "basic (f, Tz, kappa1), no-centre, or full (the image centre too)")
        ->check(CLI::IsMember({"basic", "no-centre", "full"}));
    centre_prior_option_ = app.add_option("--centre-prior", centre_prior_,
                   "How the full stage holds the image centre near its start: estimated (a Gaussian prior whose "
                   "sigma the points estimate), none (free: Willson's full optimisation), or sigma "
                   "(--centre-prior-px)")
        ->check(CLI::IsMember({"estimated", "none", "sigma"}));
    app.add_option("--centre-prior-px", centre_prior_px_,
                   "The sigma (px) of --centre-prior sigma, which it implies: for a lens whose centre is known "
                   "that well")
        ->check(CLI::PositiveNumber);
    cost_option_ = app.add_option("--cost", cost_, "pixels (image plane) or sensor (Willson's undistorted sensor plane)")
        ->check(CLI::IsMember({"pixels", "sensor"}));
    app.add_flag("--no-bias-correction", no_bias_correction_,
                 "--image: keep the centroids of the imaged dots (no perspective-bias correction)");
    app.add_flag("--force", force_, "Write the JSON even when the verdict is ill-conditioned");
    app.footer(
        "omnilux calibrate --image board.png --board 9x9:0.025 --out viewport.json [--overlay out.png]\n"
        "omnilux calibrate --image tilt1.png --image tilt2.png --image tilt3.png --image table.png --board 9x9:0.025 "
        "--out viewport.json\n"
        "omnilux calibrate --points cc_cd.dat --sensor ncx=576,nfx=576,dx=0.023,dy=0.023,cx=288,cy=192 --out c.json");
  }

  int run() override {
    if (int(!images_.empty()) + int(!points_.empty()) + int(!recording_.empty()) != 1 || out_.empty()) {
      std::fprintf(stderr,
                   "omnilux calibrate: give --out and one of --image, --points and --recording (see --help)\n");
      return 2;
    }
    if (!camera_.empty() && recording_.empty()) {
      std::fprintf(stderr, "omnilux calibrate: --camera applies to --recording\n");
      return 2;
    }
    if (!recording_.empty()) {
      if (!pose_from_.empty()) {
        std::fprintf(stderr, "omnilux calibrate: --recording: the pose is its calibration frame's (no --pose-from)\n");
        return 2;
      }
      const Status loaded = load_recording_views();
      if (!loaded.ok()) return report(loaded.error());
    }
    TsaiCalibrationOptions tsai;
    if (stages_ == "basic") tsai.stages = TsaiStages::kBasic;
    if (stages_ == "no-centre") tsai.stages = TsaiStages::kNoCentre;
    if (stages_ == "full") tsai.stages = TsaiStages::kFull;
    if (centre_prior_.empty()) centre_prior_ = centre_prior_px_ > 0 ? "sigma" : "estimated";
    tsai.centre_prior = *centre_prior_from_name(centre_prior_);
    tsai.centre_prior_px = centre_prior_px_;
    if (tsai.centre_prior == CentrePrior::kSigma && tsai.stages != TsaiStages::kFull) {
      std::fprintf(stderr,
                   "omnilux calibrate: --centre-prior sigma / --centre-prior-px follows the full stage; it cannot "
                   "end at --stages %s\n",
                   stages_.c_str());
      return 2;
    }
    if (tsai.centre_prior == CentrePrior::kSigma && !(centre_prior_px_ > 0)) {
      std::fprintf(stderr, "omnilux calibrate: --centre-prior sigma needs --centre-prior-px\n");
      return 2;
    }
    if (tsai.centre_prior != CentrePrior::kSigma && centre_prior_px_ > 0) {
      std::fprintf(stderr, "omnilux calibrate: --centre-prior-px applies only with --centre-prior sigma\n");
      return 2;
    }
    if (cost_ == "sensor") tsai.cost = TsaiCost::kUndistortedSensor;
    if (images_.size() == 2) {
      std::fprintf(stderr, "omnilux calibrate: --image: two views; give one, or three or more at different tilts\n");
      return 2;
    }
    if (!pose_from_.empty() && std::find(images_.begin(), images_.end(), pose_from_) == images_.end()) {
      std::fprintf(stderr, "omnilux calibrate: --pose-from: '%s' is not one of the --image files\n", pose_from_.c_str());
      return 2;
    }
    if (images_.size() >= 3 &&
        (stages_ == "basic" || centre_prior_option_->count() > 0 || centre_prior_px_ > 0 || cost_option_->count() > 0)) {
      std::fprintf(stderr,
                   "omnilux calibrate: several --image views fit every parameter in image pixels; --stages basic, "
                   "--centre-prior and --cost apply to one view\n");
      return 2;
    }
    if (images_.size() < 3 && (!pose_from_.empty() || drop_inconsistent_)) {
      std::fprintf(stderr, "omnilux calibrate: --pose-from and --drop-inconsistent need three or more --image views\n");
      return 2;
    }
    if (images_.size() == 1) image_ = images_.front();
    try {
      if (images_.size() >= 3) return run_views();
      return image_.empty() ? run_points(tsai) : run_image(tsai);
    } catch (const Error& e) {
      // Multi-view errors name their view.
      return report(fail(e.code(), images_.size() >= 3 ? e.what() : (image_.empty() ? points_ : image_) + ": " + e.what()));
    }
  }

 private:
  static int report(const Failure& f) {
    std::fprintf(stderr, "omnilux calibrate: %s\n", f.message.c_str());
    return exit_status(f.code);
  }

  // Starting intrinsics for an image of width × height (0: unknown, then `middle`).
  Result<TsaiIntrinsics> initial(int width, int height, const Eigen::Vector2d& middle) const {
    TsaiIntrinsics k;
    if (!sensor_.empty()) {
      Result<SensorSpec> s = parse_sensor(sensor_);
      if (!s.ok()) return s.error();
      k = TsaiIntrinsics::from_sensor(s->ncx, s->nfx, s->dx, s->dy, width, height);
      k.cx = s->cx.value_or(middle.x());
      k.cy = s->cy.value_or(middle.y());
    } else {
      k = TsaiIntrinsics::from_sensor(1, 1, 1, 1, width, height);
      k.cx = middle.x();
      k.cy = middle.y();
    }
    return k;
  }

  int finish(const TsaiCalibration& calibration, nlohmann::json extra) const {
    const CalibrationReport& r = calibration.report;
    if (!calibration.camera) {
      return report(fail(ErrorCode::kInvalidInput, "ill-conditioned: " + r.reason));
    }
    const bool ill = r.verdict == CalibrationVerdict::kIllConditioned;
    nlohmann::json json = calibration_report_to_json(r);
    for (auto& [key, value] : extra.items()) json[key] = value;
    if (!ill || force_) {
      const Status saved = save_tsai_camera(out_, *calibration.camera, json);
      if (!saved.ok()) return report(saved.error());
    }
    const TsaiCamera& c = *calibration.camera;
    std::printf("f %.6g, kappa1 %.6g, centre (%.3f, %.3f), sx %.6g, T (%.6g, %.6g, %.6g)\n", c.intrinsics.f,
                c.intrinsics.kappa1, c.intrinsics.cx, c.intrinsics.cy, c.intrinsics.sx, c.T.x(), c.T.y(), c.T.z());
    std::printf("%d points, RMS %.4f px, max %.4f px, tilt %.1f deg, f uncertainty %.3g %%: %s (%s)%s%s\n",
                r.point_count, r.rms_px, r.max_px, r.tilt_deg, 100 * r.f_rel_uncertainty,
                std::string(verdict_name(r.verdict)).c_str(), r.reason.c_str(), ill && !force_ ? "" : " -> ",
                ill && !force_ ? "" : out_.c_str());
    if (ill) {
      return report(fail(ErrorCode::kInvalidInput,
                         "ill-conditioned: " + r.reason + (force_ ? "" : "; nothing written (--force writes it)")));
    }
    return 0;
  }

  int run_points(const TsaiCalibrationOptions& tsai) const {
    Result<CalibrationPoints> points = load_willson_points(points_);
    if (!points.ok()) return report(points.error());
    int width = 0, height = 0;
    Eigen::Vector2d middle;
    if (!image_size_.empty()) {
      char x = 0, rest = 0;
      if (std::sscanf(image_size_.c_str(), "%d%c%d%c", &width, &x, &height, &rest) != 3 || x != 'x' || width <= 0 ||
          height <= 0) {
        return report(fail(ErrorCode::kInvalidArgument, "--image-size: '" + image_size_ + "' is not WIDTHxHEIGHT"));
      }
      middle = {0.5 * (width - 1), 0.5 * (height - 1)};
    } else {
      // No image: the middle of the measured pixels' extent.
      Eigen::Vector2d lo = points->front().pixel, hi = lo;
      for (const CalibrationPoint& p : *points) {
        lo = lo.cwiseMin(p.pixel);
        hi = hi.cwiseMax(p.pixel);
      }
      middle = 0.5 * (lo + hi);
    }
    Result<TsaiIntrinsics> k = initial(width, height, middle);
    if (!k.ok()) return report(k.error());
    const TsaiCalibration calibration = calibrate_tsai(*points, *k, tsai);
    return finish(calibration, {{"source", {{"points", points_}}}});
  }

  // The board of --config, --board, --pattern and --marker.
  Result<BoardOptions> board_options() const {
    BoardOptions board;
    if (!config_.empty()) {
      Result<RigConfig> rig = load_config(config_);
      if (!rig.ok()) return rig.error();
      board = rig->board;
    }
    if (!board_spec_.empty()) {
      const Status s = apply_board_spec(board_spec_, board);
      if (!s.ok()) return s.error();
    }
    if (!pattern_.empty()) board.pattern = value_of(kBoardPatternNames, pattern_).value();
    if (!marker_.empty()) board.marker = value_of(kBoardMarkerNames, marker_).value();
    if (const Problems p = board.validate(); !p.empty()) {
      return fail(ErrorCode::kInvalidArgument, "board." + p.front().field + ": " + p.front().message);
    }
    return board;
  }

  static Result<cv::Mat> read_image(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) return fail(ErrorCode::kInvalidInput, path + ": no such file");
    const cv::Mat image = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
    if (image.empty()) return fail(ErrorCode::kInvalidInput, path + ": not a readable image");
    return image;
  }

  int run_image(const TsaiCalibrationOptions& tsai) const {
    Result<BoardOptions> board_or = board_options();
    if (!board_or.ok()) return report(board_or.error());
    const BoardOptions& board = *board_or;
    Result<cv::Mat> image_or = read_image(image_);
    if (!image_or.ok()) return report(image_or.error());
    const cv::Mat& image = *image_or;
    Result<TsaiIntrinsics> k =
        initial(image.cols, image.rows, Eigen::Vector2d(0.5 * (image.cols - 1), 0.5 * (image.rows - 1)));
    if (!k.ok()) return report(k.error());
    BoardCalibrationOptions options;
    options.tsai = tsai;
    options.correct_centre_bias = !no_bias_correction_;
    const BoardCalibration result = calibrate_board_image(image, board, *k, options);
    std::vector<double> bias;
    for (const Eigen::Vector2d& b : result.centre_bias_px) bias.push_back(b.norm());
    std::sort(bias.begin(), bias.end());
    nlohmann::json extra = {
        {"source", {{"image", image_}}},
        {"board",
         {{"rows", board.rows},
          {"cols", board.cols},
          {"pitch_m", board.pitch_m},
          {"orientation", std::string(orientation_name(result.detection.orientation))},
          {"blobs_found", result.detection.blobs_found}}},
        {"centre_bias_px",
         {{"corrected", !bias.empty()},
          {"median", bias.empty() ? 0.0 : bias[bias.size() / 2]},
          {"max", bias.empty() ? 0.0 : bias.back()}}}};
    if (!overlay_.empty()) {
      if (!cv::imwrite(overlay_, draw_calibration_overlay(image, result, board))) {
        return report(fail(ErrorCode::kIo, overlay_ + ": cannot write the overlay"));
      }
    }
    std::printf("%s: %zu features, orientation by %s\n", image_.c_str(), result.detection.features.size(),
                std::string(orientation_name(result.detection.orientation)).c_str());
    return finish(result.calibration, extra);
  }

  // Several views: the intrinsics from all of them, the pose from --pose-from's.
  int run_views() const {
    Result<BoardOptions> board = board_options();
    if (!board.ok()) return report(board.error());
    std::vector<BoardImageView> views = recorded_views_;
    if (views.empty()) {
      for (const std::string& path : images_) {
        Result<cv::Mat> image = read_image(path);
        if (!image.ok()) return report(image.error());
        views.push_back({path, *image});
      }
    }
    const cv::Mat& first = views.front().image;
    Result<TsaiIntrinsics> k =
        initial(first.cols, first.rows, Eigen::Vector2d(0.5 * (first.cols - 1), 0.5 * (first.rows - 1)));
    if (!k.ok()) return report(k.error());
    MultiViewOptions options;
    options.drop_inconsistent = drop_inconsistent_;
    options.estimate_centre = stages_ != "no-centre";  // --stages no-centre holds it at the middle (or --sensor's)
    const BoardViewsCalibration result =
        calibrate_board_views(views, *board, *k, options, !no_bias_correction_, /*with_leave_one_out=*/true);
    const MultiViewCalibration& c = result.calibration;
    const std::string pose_view = pose_from_.empty() ? images_.back() : pose_from_;
    const ViewFit* pose = nullptr;
    for (const ViewFit& v : c.views) {
      if (v.name == pose_view) pose = &v;
    }
    for (const ViewFit& v : c.views) {
      std::printf("%s: %d points, RMS %.3f px (alone %.3f px, f %.1f px), tilt %.1f deg%s%s\n", v.name.c_str(),
                  v.point_count, v.rms_px, v.single_view_rms_px, v.single_view_f_px, v.tilt_deg,
                  v.consistent ? "" : ", INCONSISTENT", v.name == pose_view ? ", the pose view" : "");
    }
    for (const ViewFit& v : c.dropped) {
      std::printf("%s: left out (RMS %.3f px in the joint fit, %.3f px alone)\n", v.name.c_str(), v.rms_px,
                  v.single_view_rms_px);
    }
    const TsaiIntrinsics& in = c.intrinsics;
    const LeaveOneOut& loo = *result.leave_one_out;
    std::printf("%zu views, %d points: f %.6g (+-%.3g %%), kappa1 %.6g, centre (%.3f, %.3f) +-(%.2f, %.2f) px, sx %.6g\n",
                c.views.size(), c.point_count, in.f, 100 * c.f_rel_uncertainty, in.kappa1, in.cx, in.cy,
                c.cx_sigma_px, c.cy_sigma_px, in.sx);
    std::printf("RMS %.4f px (OpenCV's start %.4f px); leave-one-out f spread %.3g %% (jackknife sigma %.3g %%): %s (%s)\n",
                c.rms_px, c.opencv_rms_px, 100 * loo.spread_rel, 100 * loo.stddev_rel,
                std::string(verdict_name(c.verdict)).c_str(), c.reason.c_str());
    if (pose == nullptr) {
      return report(fail(ErrorCode::kInvalidInput,
                         pose_view + ": the pose view was left out as inconsistent; nothing written"));
    }
    nlohmann::json json = multiview_report_to_json(c);
    json["pose_from"] = pose_view;
    nlohmann::json loo_f = nlohmann::json::array();
    for (double f : loo.f_px) loo_f.push_back(std::isfinite(f) ? nlohmann::json(f) : nlohmann::json(nullptr));
    json["leave_one_out"] = {{"f_px", loo_f}, {"spread_rel", loo.spread_rel}, {"stddev_rel", loo.stddev_rel}};
    json["board"] = {{"rows", board->rows}, {"cols", board->cols}, {"pitch_m", board->pitch_m}};
    const bool ill = c.verdict == CalibrationVerdict::kIllConditioned;
    if (ill && !force_) {
      return report(fail(ErrorCode::kInvalidInput, "ill-conditioned: " + c.reason + "; nothing written (--force writes it)"));
    }
    if (const Status saved = save_tsai_camera(out_, pose->camera, json); !saved.ok()) return report(saved.error());
    std::printf("-> %s (the pose of %s)\n", out_.c_str(), pose_view.c_str());
    if (ill) return report(fail(ErrorCode::kInvalidInput, "ill-conditioned: " + c.reason));
    return 0;
  }

  CLI::Option* centre_prior_option_ = nullptr;
  CLI::Option* cost_option_ = nullptr;
  // --recording: the viewport's calibration views, then its calibration frame (the pose
  // view, last), as if each were an --image.
  Status load_recording_views() {
    Result<Recording> recording = Recording::open(recording_);
    if (!recording.ok()) return recording.error();
    std::string camera = camera_;
    if (camera.empty()) {
      for (const RecordedCamera& c : recording->manifest().cameras) {
        if (c.role != CameraRole::kViewport) continue;
        if (!camera.empty()) {
          return fail(ErrorCode::kInvalidArgument,
                      recording_ + ": several viewport cameras ('" + camera + "', '" + c.name + "'): give --camera");
        }
        camera = c.name;
      }
    }
    Result<std::vector<BoardImage>> views = recorded_calibration_views(*recording, camera);
    if (!views.ok()) return views.error();
    Result<BoardImage> table = recorded_calibration_frame(*recording, camera);
    if (!table.ok()) return table.error();
    if (views->size() < 2) {
      return fail(ErrorCode::kInvalidInput,
                  fmt::format("{}: camera '{}' has {} calibration view(s); the intrinsics need at least 2 besides the "
                              "calibration frame (omnilux record --calibration-views N)",
                              recording_, camera, views->size()));
    }
    views->push_back(std::move(*table));
    images_.clear();
    recorded_views_.clear();
    for (BoardImage& v : *views) {
      images_.push_back(v.source);
      recorded_views_.push_back({v.source, std::move(v.bgr)});
    }
    return {};
  }

  std::vector<BoardImageView> recorded_views_;
  std::string recording_, camera_;
  std::vector<std::string> images_;
  std::string pose_from_;
  bool drop_inconsistent_ = false;
  std::string image_, points_, out_, board_spec_, pattern_, marker_, config_, sensor_, image_size_, overlay_;
  std::string stages_ = "full", cost_ = "pixels";
  std::string centre_prior_;  // empty: sigma with --centre-prior-px, else estimated
  double centre_prior_px_ = 0;
  bool no_bias_correction_ = false, force_ = false;
};

}  // namespace

std::unique_ptr<Command> make_calibrate_command() { return std::make_unique<CalibrateCommand>(); }

}  // namespace omnilux
