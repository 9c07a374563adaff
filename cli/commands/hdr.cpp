// omnilux hdr: response recovery and HDR merge of one shutter bracket, or the plan of a
// bracket from a metering frame.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <set>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "app/recorded_bracket.h"
#include "cli/cli_checks.h"
#include "cli/command.h"
#include "config/loader.h"
#include "core/error.h"
#include "core/exr_io.h"
#include "core/log.h"
#include "drivers/recording.h"
#include "pipeline/hdr/bracket_planner.h"
#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_cfa.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/hdr_preview.h"
#include "pipeline/hdr/response_recovery.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

struct LoadedBracket {
  std::vector<BracketFrame> frames;
  std::optional<CfaPattern> cfa;  // from a recording's Bayer pixel format
  std::string description;
};

// A recording's bracket as merge input: each frame's applied exposure (the manifest's
// exposure_us, times its applied gain when known), images in the merge's layout (colour
// as B, G, R; Bayer as the mosaic).
Result<LoadedBracket> load_recording_bracket(const fs::path& dir, std::string camera, std::string position) {
  Result<Recording> recording = Recording::open(dir);
  if (!recording.ok()) return recording.error();
  const RecordingManifest& m = recording->manifest();
  const std::string where = (dir / kManifestFile).string() + ": ";
  if (camera.empty()) {
    std::set<std::string> with_brackets;
    for (const RecordedFrame& f : m.frames) {
      if (f.role == FrameRole::kBracket) with_brackets.insert(f.camera);
    }
    if (with_brackets.size() != 1) {
      return fail(ErrorCode::kInvalidInput, where + std::to_string(with_brackets.size()) +
                                                " cameras have brackets: choose one with --camera");
    }
    camera = *with_brackets.begin();
  }
  if (position.empty()) {
    std::set<std::string> positions;
    for (const RecordedFrame& f : m.frames) {
      if (f.role == FrameRole::kBracket && f.camera == camera) positions.insert(f.position);
    }
    if (positions.size() != 1) {
      return fail(ErrorCode::kInvalidInput, where + "camera '" + camera + "' has brackets at " +
                                                std::to_string(positions.size()) +
                                                " positions: choose one with --position");
    }
    position = *positions.begin();
  }
  Result<RecordedBracket> bracket = load_recorded_bracket(*recording, camera, position);
  if (!bracket.ok()) return bracket.error();
  LoadedBracket out;
  if (bracket->cfa != CfaPattern::kNone) out.cfa = bracket->cfa;
  out.description = "recording " + dir.string() + ", camera " + camera + ", position " + position;
  out.frames = std::move(bracket->frames);
  return out;
}

Result<LoadedBracket> load_bracket(const fs::path& dir, const std::string& camera, const std::string& position) {
  std::error_code ec;
  if (fs::exists(dir / kManifestFile, ec)) return load_recording_bracket(dir, camera, position);
  if (!camera.empty() || !position.empty()) {
    return fail(ErrorCode::kInvalidInput, dir.string() + ": --camera and --position need a recording (manifest.json)");
  }
  Result<std::vector<BracketFrame>> frames = read_bracket_folder(dir);
  if (!frames.ok()) return frames.error();
  return LoadedBracket{std::move(*frames), std::nullopt, "folder " + dir.string()};
}

// The colour image and mask channel of the EXR file.
ExrImage exr_of(const HdrImage& hdr) {
  ExrImage image;
  image.bgr = hdr.radiance;
  cv::Mat mask;
  hdr.mask.convertTo(mask, CV_32F);
  image.planes.push_back({"mask", mask});
  return image;
}

class HdrCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--bracket", bracket_, "A recording (manifest.json) or a folder of images with exposures.txt");
    app.add_option("--out", out_, "OpenEXR file to write: radiance R, G, B and a 'mask' channel");
    app.add_option("--response", response_, "Response curve JSON to use instead of recovering one");
    app.add_option("--save-response", save_response_, "Write the response curve used to this JSON file");
    app.add_option("--preview", preview_, "Tone-mapped PNG preview (default: --out with .png)");
    app.add_flag("--no-preview", no_preview_, "Write no preview");
    app.add_flag("--half", half_, "Store half floats instead of 32-bit floats");
    app.add_flag("--linear", linear_, "Linear sensor: black and saturation levels only");
    app.add_option("--config", config_, "Rig config whose [hdr] section gives the defaults");
    app.add_option("--camera", camera_, "Recording: the fisheye camera (default: the only one with brackets)");
    app.add_option("--position", position_, "Recording: the capture position, C1 or C2 (default: the only one)");
    app.add_option("--lambda", lambda_, "Smoothness weight of the response recovery");
    app.add_option("--samples", samples_, "Pixel locations sampled for recovery");
    app.add_option("--bit-depth", bit_depth_, "Significant bits of the samples (12 for 12-bit data in 16-bit images)");
    app.add_option("--black-level", black_level_, "DN at and below which a sample is black");
    app.add_option("--saturation-level", saturation_level_, "DN at and above which a sample is saturated");
    app.add_option("--cfa", cfa_, "Bayer pattern of raw frames: rg, gb, gr, bg (a recording's pixel format says it)")
        ->check(CLI::IsMember({"none", "rg", "gb", "gr", "bg"}));
    app.add_option("--merge-weight", merge_weight_, names_text(kMergeWeightNames) + " (snr: hat × exposure)")
        ->check(one_of(kMergeWeightNames));
    app.add_option("--threads", threads_, "Merge threads (0: all cores)");
    app.add_option("--plan", plan_, "Plan a bracket from this metering image instead of merging");
    app.add_option("--metering-exposure-us", metering_exposure_us_, "Exposure of the metering image, µs");
    app.add_option("--roi", roi_, "Region of interest for planning: an 8-bit mask image, non-zero inside");
    app.add_option("--min-exposure-us", limits_.min_exposure_us, "Planning: the camera's shortest exposure, µs");
    app.add_option("--max-exposure-us", limits_.max_exposure_us, "Planning: the camera's longest exposure, µs");
    app.add_option("--max-frames", limits_.max_frames, "Planning: the most frames a bracket may have");
    app.add_option("--max-gain", limits_.max_gain,
                   "Planning: how far the gain may be raised over the metering image's past the longest exposure");
    app.footer(
        "Merge: omnilux hdr --bracket DIR --out fev1.exr [--response curve.json] [--save-response curve.json]\n"
        "Plan:  omnilux hdr --plan metering.png --metering-exposure-us 2000 [--response curve.json | --linear]\n"
        "A plain folder lists its images in exposures.txt, one 'FILENAME SECONDS' per line.");
  }

  int run() override {
    Result<HdrOptions> options = effective_options();
    if (!options.ok()) return report(options.error());
    if (!plan_.empty()) return run_plan(*options);
    if (bracket_.empty() || out_.empty()) {
      std::fprintf(stderr, "omnilux hdr: --bracket and --out are required (or --plan; see --help)\n");
      return 2;
    }
    return run_merge(*options);
  }

 private:
  static int report(const Failure& f) {
    std::fprintf(stderr, "omnilux hdr: %s\n", f.message.c_str());
    return exit_status(f.code);
  }

  Result<HdrOptions> effective_options() const {
    HdrOptions o;
    if (!config_.empty()) {
      Result<RigConfig> rig = load_config(config_);
      if (!rig.ok()) return rig.error();
      o = rig->hdr;
      if (!o.response_file.empty()) o.response_file = resolve_config_path(config_, o.response_file).string();
    }
    if (!response_.empty()) {
      o.response = ResponseMode::kFile;
      o.response_file = response_;
    } else if (linear_) {
      o.response = ResponseMode::kLinear;
      o.response_file.clear();
    }
    if (lambda_) o.lambda = *lambda_;
    if (samples_) o.samples = *samples_;
    if (bit_depth_) o.bit_depth = *bit_depth_;
    if (black_level_) o.black_level = *black_level_;
    if (saturation_level_) o.saturation_level = *saturation_level_;
    if (threads_) o.threads = *threads_;
    if (merge_weight_) o.merge_weight = value_of(kMergeWeightNames, *merge_weight_).value();
    if (cfa_) o.cfa = parse_cfa_pattern(*cfa_).value_or(CfaPattern::kNone);
    const Problems problems = o.validate();
    if (!problems.empty()) {
      return fail(ErrorCode::kInvalidInput, "hdr." + problems.front().field + ": " + problems.front().message);
    }
    return o;
  }

  // The response for frames of `bits`-bit containers with `channels` curve channels.
  Result<ResponseCurve> fixed_response(const HdrOptions& o, int bits, int channels) const {
    if (o.response == ResponseMode::kFile) return load_response(o.response_file);
    try {
      return ResponseCurve::linear(resolve_levels(o, bits), channels);
    } catch (const Error& e) {
      return fail(e.code(), std::string("hdr: ") + e.what());
    }
  }

  int run_merge(HdrOptions o) const {
    Result<LoadedBracket> loaded = load_bracket(bracket_, camera_, position_);
    if (!loaded.ok()) return report(loaded.error());
    if (loaded->cfa) {
      if (cfa_ && o.cfa != *loaded->cfa) {
        return report(fail(ErrorCode::kInvalidInput, "--cfa " + *cfa_ + " contradicts the recording's pixel format"));
      }
      o.cfa = *loaded->cfa;
    }
    const std::vector<BracketFrame>& frames = loaded->frames;
    const auto log = module_logger("daemon");
    try {
      const cv::Mat& first = frames.front().image;
      const int channels = o.cfa != CfaPattern::kNone ? 3 : first.channels();
      ResponseCurve curve;
      if (o.response == ResponseMode::kRecover) {
        RecoveryReport r;
        curve = recover_response(frames, o, &r);
        log->info("response recovered: {} samples per channel, RMS residual {:.3f} (ln), {} outliers dropped",
                  r.samples, r.rms_residual.empty() ? 0.0 : r.rms_residual[0], r.outliers.empty() ? 0 : r.outliers[0]);
      } else {
        Result<ResponseCurve> fixed = fixed_response(o, container_bits(first), channels);
        if (!fixed.ok()) return report(fixed.error());
        curve = *fixed;
      }
      if (!save_response_.empty()) {
        const Status saved = save_response(save_response_, curve);
        if (!saved.ok()) return report(saved.error());
      }
      const HdrImage hdr = merge_bracket(frames, curve, o);
      const Status written = write_exr(out_, exr_of(hdr), half_ ? ExrPixelType::kHalf : ExrPixelType::kFloat);
      if (!written.ok()) return report(written.error());
      std::string preview;
      if (!no_preview_) {
        preview = preview_.empty() ? fs::path(out_).replace_extension(".png").string() : preview_;
        if (!cv::imwrite(preview, tonemap_preview(hdr.radiance))) {
          return report(fail(ErrorCode::kIo, preview + ": cannot write the preview"));
        }
      }
      const double pixels = double(hdr.mask.total());
      std::printf("%s: %zu frames, %.6g to %.6g µs, %d x %d -> %s%s%s\n", loaded->description.c_str(), frames.size(),
                  std::min_element(frames.begin(), frames.end(), by_exposure)->exposure_us,
                  std::max_element(frames.begin(), frames.end(), by_exposure)->exposure_us, first.cols, first.rows,
                  out_.c_str(), preview.empty() ? "" : ", ", preview.c_str());
      std::printf("clipped %zu pixels (%.2f %%), dark %zu pixels (%.2f %%)\n", hdr.clipped_pixels,
                  100 * hdr.clipped_pixels / pixels, hdr.dark_pixels, 100 * hdr.dark_pixels / pixels);
      return 0;
    } catch (const Error& e) {
      return report(fail(e.code(), bracket_ + ": " + e.what()));
    }
  }

  int run_plan(const HdrOptions& o) const {
    if (!(metering_exposure_us_ > 0)) {
      return report(fail(ErrorCode::kInvalidArgument, "--plan needs --metering-exposure-us (positive, µs)"));
    }
    cv::Mat meter = cv::imread(plan_, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
    if (meter.empty()) return report(fail(ErrorCode::kInvalidInput, plan_ + ": not a readable image"));
    cv::Mat roi;
    if (!roi_.empty()) {
      roi = cv::imread(roi_, cv::IMREAD_GRAYSCALE);
      if (roi.empty()) return report(fail(ErrorCode::kInvalidInput, roi_ + ": not a readable image"));
    }
    if (o.response == ResponseMode::kRecover) {
      return report(fail(ErrorCode::kInvalidArgument, "planning needs a known response: --response FILE or --linear"));
    }
    const int channels = o.cfa != CfaPattern::kNone ? 3 : meter.channels();
    Result<ResponseCurve> curve = fixed_response(o, meter.depth() == CV_8U ? 8 : 16, channels);
    if (!curve.ok()) return report(curve.error());
    try {
      const BracketPlan plan = plan_bracket(meter, metering_exposure_us_, *curve, o, limits_, roi);
      for (double e : plan.exposures_us) std::printf("%.6g\n", e);
      auto note = [](bool on, const char* text) {
        if (on) std::fprintf(stderr, "note: %s\n", text);
      };
      if (plan.gain > 1) std::fprintf(stderr, "note: every frame at %.3g times the metering image's gain\n", plan.gain);
      note(plan.short_end_unknown, "the metering image saturates: meter again at the shortest exposure");
      note(plan.long_end_unknown, "the metering image is black: meter again at the longest exposure");
      note(plan.short_end_limited, "the shortest exposure the camera allows still saturates");
      note(plan.long_end_limited, "the longest exposure the camera allows still leaves black pixels");
      note(plan.frames_limited, "--max-frames forced steps wider than max_step_stops");
      return 0;
    } catch (const Error& e) {
      return report(fail(e.code(), plan_ + ": " + e.what()));
    }
  }

  static bool by_exposure(const BracketFrame& a, const BracketFrame& b) { return a.exposure_us < b.exposure_us; }

  std::string bracket_, out_, response_, save_response_, preview_, config_, camera_, position_, plan_, roi_;
  bool no_preview_ = false, half_ = false, linear_ = false;
  std::optional<double> lambda_, black_level_, saturation_level_;
  std::optional<int> samples_, bit_depth_, threads_;
  std::optional<std::string> cfa_, merge_weight_;
  double metering_exposure_us_ = 0;
  ExposureLimits limits_;
};

}  // namespace

std::unique_ptr<Command> make_hdr_command() { return std::make_unique<HdrCommand>(); }

}  // namespace omnilux
