// omnilux bench hdr: response recovery and HDR merge against OpenCV's photo module
// (CalibrateDebevec/MergeDebevec, CalibrateRobertson/MergeRobertson), on synthetic
// brackets with known truth (an 8-bit gamma camera, a 12-bit linear one) and on the real
// Memorial Church bracket.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <opencv2/photo.hpp>

#include "bench/stages.h"
#include "core/error.h"
#include "pipeline/hdr/hdr_bracket.h"
#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/response_curve.h"
#include "pipeline/hdr/response_recovery.h"
#include "sim/synthetic/hdr_synthetic.h"

namespace omnilux::bench {
namespace {

// Five exposures two stops apart: the bracket the issue sizes the merge for.
const std::vector<double> kExposuresUs = {250, 1000, 4000, 16000, 64000};
// A sample counts as well exposed (for errors against truth) when its best frame's hat
// weight is at least this.
constexpr float kWellExposed = 0.2F;
constexpr std::uint32_t kSeed = 20240611;

double median_of(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Median |a / b - 1| where weight >= kWellExposed (or everywhere without weight).
double rel_error_median(const cv::Mat& a, const cv::Mat& b, const cv::Mat& weight) {
  std::vector<double> e;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    const float* pw = weight.empty() ? nullptr : weight.ptr<float>(y);
    for (int i = 0; i < a.cols * 3; ++i) {
      if ((pw == nullptr || pw[i] >= kWellExposed) && pb[i] > 0 && std::isfinite(pa[i])) {
        e.push_back(std::abs(double(pa[i]) / pb[i] - 1));
      }
    }
  }
  return median_of(e);
}

// Median |r / median(r) - 1| of the ratio r = a / b where both are positive and finite:
// agreement up to the unknown scale of relative radiance.
double agreement_median(const cv::Mat& a, const cv::Mat& b) {
  std::vector<double> r;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    for (int i = 0; i < a.cols * 3; ++i) {
      if (pa[i] > 0 && pb[i] > 0 && std::isfinite(pa[i]) && std::isfinite(pb[i])) r.push_back(double(pa[i]) / pb[i]);
    }
  }
  const double m = median_of(r);
  for (double& v : r) v = std::abs(v / m - 1);
  return median_of(r);
}

// OpenCV's response (256 x 1, CV_32FC3: X per level) as values per channel.
std::vector<std::vector<double>> opencv_curve(const cv::Mat& response) {
  std::vector<std::vector<double>> x(3, std::vector<double>(256));
  for (int z = 0; z < 256; ++z) {
    for (int c = 0; c < 3; ++c) x[c][z] = response.at<cv::Vec3f>(z)[c];
  }
  return x;
}

std::vector<std::vector<double>> omnilux_curve(const ResponseCurve& curve) {
  std::vector<std::vector<double>> x(3, std::vector<double>(256));
  for (int z = 0; z < 256; ++z) {
    for (int c = 0; c < 3; ++c) x[c][z] = curve.exposure(c, z);
  }
  return x;
}

// The true response as OpenCV takes it, and as an omnilux curve.
cv::Mat opencv_response_of(const SyntheticCamera& camera) {
  cv::Mat r(256, 1, CV_32FC3);
  for (int z = 0; z < 256; ++z) r.at<cv::Vec3f>(z) = cv::Vec3f::all(float(camera.relative_exposure(std::max(z, 1))));
  return r;
}

ResponseCurve omnilux_response_of(const SyntheticCamera& camera) {
  std::vector<double> g(256);
  for (int z = 0; z < 256; ++z) g[z] = std::log(camera.relative_exposure(std::max(z, 1)));
  return ResponseCurve::recovered(SensorLevels{8, 0, 255}, std::vector<std::vector<double>>(3, g));
}

// Median over the well-exposed levels of |X / X_true - 1|, after the scale that makes
// the median ratio one (the methods anchor their curves differently).
double curve_error(const std::vector<std::vector<double>>& x, const SyntheticCamera& camera) {
  std::vector<double> ratios;
  const SensorLevels levels{8, 0, 255};
  for (int c = 0; c < 3; ++c) {
    for (int z = 0; z < 256; ++z) {
      if (hat_weight(z, levels) >= kWellExposed) ratios.push_back(x[c][z] / camera.relative_exposure(z));
    }
  }
  const double m = median_of(ratios);
  for (double& r : ratios) r = std::abs(r / m - 1);
  return median_of(ratios);
}

// Agreement of two curves up to scale, per channel (OpenCV's anchors at 128).
double curve_agreement(const std::vector<std::vector<double>>& a, const std::vector<std::vector<double>>& b) {
  std::vector<double> e;
  const SensorLevels levels{8, 0, 255};
  for (int c = 0; c < 3; ++c) {
    std::vector<double> r;
    for (int z = 0; z < 256; ++z) {
      if (hat_weight(z, levels) >= kWellExposed && b[c][z] > 0) r.push_back(a[c][z] / b[c][z]);
    }
    const double m = median_of(r);
    for (double v : r) e.push_back(std::abs(v / m - 1));
  }
  return median_of(e);
}

struct CvBracket {
  std::vector<cv::Mat> images;
  std::vector<float> times;  // seconds
};

CvBracket cv_bracket(const std::vector<BracketFrame>& frames) {
  CvBracket b;
  for (const BracketFrame& f : frames) {
    b.images.push_back(f.image);
    b.times.push_back(float(f.exposure_us * 1e-6));
  }
  return b;
}

nlohmann::json params(const char* stage, const char* dataset, const cv::Size& size, std::size_t frames) {
  return {{"stage", stage}, {"dataset", dataset}, {"width", size.width}, {"height", size.height}, {"frames", frames}};
}

// OpenCV's two merges of a bracket with a given response, timed and against the truth.
void add_opencv_merge_rows(Report& report, const nlohmann::json& row_params, const CvBracket& cvb,
                           const cv::Mat& response, const cv::Mat& truth, const cv::Mat& weight, int repeats) {
  cv::Mat merged;
  double t =
      median_time_ms(repeats, [&] { cv::createMergeDebevec()->process(cvb.images, merged, cvb.times, response); });
  report.add({"opencv-debevec", row_params, t, {{"rel_error_median", rel_error_median(merged, truth, weight)}}});
  t = median_time_ms(repeats, [&] { cv::createMergeRobertson()->process(cvb.images, merged, cvb.times, response); });
  report.add({"opencv-robertson", row_params, t, {{"rel_error_median", rel_error_median(merged, truth, weight)}}});
}

void bench_sim(Report& report, const cv::Size& size, int repeats) {
  const SyntheticCamera camera;
  const cv::Mat radiance = synthetic_radiance(size.width, size.height, 3.0, 1.0, kSeed);
  const std::vector<BracketFrame> frames = shoot_bracket(radiance, kExposuresUs, camera, kSeed);
  const cv::Mat truth = synthetic_merge_truth(radiance, camera);
  const cv::Mat weight = best_exposure_weight(radiance, kExposuresUs, camera);
  const CvBracket cvb = cv_bracket(frames);
  const HdrOptions options;

  // Response recovery, each method from the same bracket.
  ResponseCurve ours;
  double t = median_time_ms(repeats, [&] { ours = recover_response(frames, options); });
  report.add({"omnilux", params("response", "sim", size, frames.size()), t,
              {{"rel_error_median", curve_error(omnilux_curve(ours), camera)}}});
  cv::Mat debevec, robertson;
  t = median_time_ms(repeats, [&] { cv::createCalibrateDebevec()->process(cvb.images, debevec, cvb.times); });
  report.add({"opencv-debevec", params("response", "sim", size, frames.size()), t,
              {{"rel_error_median", curve_error(opencv_curve(debevec), camera)}}});
  t = median_time_ms(repeats, [&] { cv::createCalibrateRobertson()->process(cvb.images, robertson, cvb.times); });
  report.add({"opencv-robertson", params("response", "sim", size, frames.size()), t,
              {{"rel_error_median", curve_error(opencv_curve(robertson), camera)}}});

  // Merge with the true response, so that the rows measure the merge alone.
  const HdrMerger merger(omnilux_response_of(camera), options);
  const cv::Mat true_response = opencv_response_of(camera);
  HdrImage hdr;
  t = median_time_ms(repeats, [&] { hdr = merger.merge(frames); });
  report.add({"omnilux", params("merge", "sim", size, frames.size()), t,
              {{"rel_error_median", rel_error_median(hdr.radiance, truth, weight)}}});
  add_opencv_merge_rows(report, params("merge", "sim", size, frames.size()), cvb, true_response, truth, weight,
                        repeats);
}

// A machine-vision sensor: 12-bit, linear, a black level of 64 DN, in 16-bit frames.
// omnilux merges them with the linear response (black and saturation levels only);
// OpenCV's merges take 8-bit images only, so its rows merge the same frames cut to their
// top 8 bits, with the true response of those levels.
void bench_sim_12bit(Report& report, const cv::Size& size, int repeats) {
  SyntheticCamera camera;
  camera.response = SyntheticResponseKind::kLinear;
  camera.bit_depth = 12;
  camera.black_level = 64;
  const cv::Mat radiance = synthetic_radiance(size.width, size.height, 3.0, 1.0, kSeed);
  const std::vector<BracketFrame> frames = shoot_bracket(radiance, kExposuresUs, camera, kSeed);
  const cv::Mat truth = synthetic_merge_truth(radiance, camera);
  const cv::Mat weight = best_exposure_weight(radiance, kExposuresUs, camera);
  HdrOptions options;
  options.response = ResponseMode::kLinear;
  options.bit_depth = camera.bit_depth;
  options.black_level = camera.black_level;
  const HdrMerger merger(ResponseCurve::linear(resolve_levels(options, 16), 3), options);
  HdrImage hdr;
  const double t = median_time_ms(repeats, [&] { hdr = merger.merge(frames); });
  report.add({"omnilux", params("merge", "sim-12bit-linear", size, frames.size()), t,
              {{"rel_error_median", rel_error_median(hdr.radiance, truth, weight)}}});

  constexpr int kCut = 4;  // 12 -> 8 bits
  CvBracket cvb = cv_bracket(frames);
  for (cv::Mat& image : cvb.images) image.convertTo(image, CV_8U, 1.0 / (1 << kCut));
  // Level z of the cut frames holds 12-bit values around z·16 (convertTo rounds); below
  // the black level the response is held at a small positive value, as OpenCV takes its
  // log: an eightieth of the first level above black (z = 5: X = 0.008).
  constexpr double kMinResponse = 1e-4;
  cv::Mat response(256, 1, CV_32FC3);
  for (int z = 0; z < 256; ++z) {
    const double x = camera.relative_exposure(double(z << kCut));
    response.at<cv::Vec3f>(z) = cv::Vec3f::all(float(std::max(x, kMinResponse)));
  }
  add_opencv_merge_rows(report, params("merge", "sim-12bit-linear", size, frames.size()), cvb, response, truth, weight,
                        repeats);
}

// The real bracket: agreement with OpenCV's Debevec pipeline on the same images, and
// self-consistency (the HDR of the odd frames against that of the even ones, each
// with the method's curve from all frames), which needs no truth.
void bench_memorial(Report& report, const std::filesystem::path& dir, int repeats) {
  Result<std::vector<BracketFrame>> read = read_bracket_folder(dir);
  if (!read.ok()) throw Error(read.error().code, read.error().message);
  const std::vector<BracketFrame>& frames = *read;
  std::vector<BracketFrame> odd, even;
  for (std::size_t i = 0; i < frames.size(); ++i) (i % 2 ? odd : even).push_back(frames[i]);
  const cv::Size size = frames[0].image.size();
  const CvBracket all = cv_bracket(frames), cv_odd = cv_bracket(odd), cv_even = cv_bracket(even);
  const HdrOptions options;

  cv::Mat debevec_curve, robertson_curve;
  ResponseCurve ours;
  const double t_ours = median_time_ms(repeats, [&] { ours = recover_response(frames, options); });
  const double t_deb =
      median_time_ms(repeats, [&] { cv::createCalibrateDebevec()->process(all.images, debevec_curve, all.times); });
  const double t_rob = median_time_ms(
      repeats, [&] { cv::createCalibrateRobertson()->process(all.images, robertson_curve, all.times); });
  const auto reference = opencv_curve(debevec_curve);
  report.add({"omnilux", params("response", "memorial", size, frames.size()), t_ours,
              {{"agreement_median", curve_agreement(omnilux_curve(ours), reference)}}});
  report.add({"opencv-debevec", params("response", "memorial", size, frames.size()), t_deb,
              {{"agreement_median", 0.0}}});
  report.add({"opencv-robertson", params("response", "memorial", size, frames.size()), t_rob,
              {{"agreement_median", curve_agreement(opencv_curve(robertson_curve), reference)}}});

  const HdrMerger merger(ours, options);
  HdrImage hdr;
  cv::Mat deb, rob;
  const double m_ours = median_time_ms(repeats, [&] { hdr = merger.merge(frames); });
  const double m_deb = median_time_ms(
      repeats, [&] { cv::createMergeDebevec()->process(all.images, deb, all.times, debevec_curve); });
  const double m_rob = median_time_ms(
      repeats, [&] { cv::createMergeRobertson()->process(all.images, rob, all.times, robertson_curve); });
  cv::Mat a, b;
  const double self_ours = agreement_median(merger.merge(odd).radiance, merger.merge(even).radiance);
  cv::createMergeDebevec()->process(cv_odd.images, a, cv_odd.times, debevec_curve);
  cv::createMergeDebevec()->process(cv_even.images, b, cv_even.times, debevec_curve);
  const double self_deb = agreement_median(a, b);
  cv::createMergeRobertson()->process(cv_odd.images, a, cv_odd.times, robertson_curve);
  cv::createMergeRobertson()->process(cv_even.images, b, cv_even.times, robertson_curve);
  const double self_rob = agreement_median(a, b);
  report.add({"omnilux", params("merge", "memorial", size, frames.size()), m_ours,
              {{"agreement_median", agreement_median(hdr.radiance, deb)}, {"odd_even_median", self_ours}}});
  report.add({"opencv-debevec", params("merge", "memorial", size, frames.size()), m_deb,
              {{"agreement_median", 0.0}, {"odd_even_median", self_deb}}});
  report.add({"opencv-robertson", params("merge", "memorial", size, frames.size()), m_rob,
              {{"agreement_median", agreement_median(rob, deb)}, {"odd_even_median", self_rob}}});
}

}  // namespace

Report run_hdr_bench(const Options& options) {
  Report report("hdr");
  report.set_plot_error("rel_error_median");
  const int repeats = options.repeats > 0 ? options.repeats : (options.quick ? 2 : 5);
  std::vector<cv::Size> sizes = {{512, 768}, {1280, 960}, {1920, 1080}};
  if (options.quick) sizes.resize(1);
  for (const cv::Size& size : sizes) bench_sim(report, size, repeats);
  bench_sim_12bit(report, {1280, 960}, repeats);
  if (const char* data = std::getenv("OMNILUX_TEST_DATA"); data != nullptr && *data != '\0') {
    bench_memorial(report, std::filesystem::path(data) / "hdr-memorial", repeats);
  }
  return report;
}

}  // namespace omnilux::bench
