// The cheap light-change detector behind the rebuild trigger: the mean log-radiance of a
// low-resolution metering frame from a fisheye camera, compared with its value after the
// last rebuild. A change past [map] light_change_threshold (natural log units: 0.2 is
// about 22 %) that persists over consecutive meterings asks for a rebuild.
#pragma once

#include <functional>
#include <optional>

#include <opencv2/core.hpp>

namespace omnilux {

struct MeteringOptions {
  int size_px = 64;                // the frame is averaged down to this width
  double dark_level = 0.02;        // normalised pixel values at or below: too noisy
  double saturation_level = 0.98;  // at or above: clipped
  double min_valid_fraction = 0.05;  // fewer valid pixels than this: no reading
};

// Maps a normalised pixel value in [0, 1] to linear relative radiance.
using Linearize = std::function<double(double)>;
// The sRGB decoding curve: the stand-in until a recovered response is known.
double srgb_to_linear(double v);

// Mean over the valid pixels of ln(linear(luma) / (exposure_s · gain)) of an 8-bit BGR
// image. nullopt when the exposure or gain is not positive or too few pixels are valid.
std::optional<double> mean_log_radiance(const cv::Mat& bgr8, double exposure_us, double gain,
                                        const MeteringOptions& options = {}, const Linearize& linearize = srgb_to_linear);

class LightChangeDetector {
 public:
  // `confirmations`: consecutive readings past the threshold before a change is reported,
  // so a person passing the lens does not cost a rebuild.
  explicit LightChangeDetector(double threshold, int confirmations = 2);

  // Takes a reading; true when the light has changed. The first reading sets the baseline.
  bool update(double mean_log_radiance);
  // The light a new map was built under.
  void rebase(double mean_log_radiance);
  // Forgets the baseline: the next reading sets it.
  void reset();

  std::optional<double> baseline() const { return baseline_; }
  std::optional<double> last() const { return last_; }
  double threshold() const { return threshold_; }

 private:
  double threshold_;
  int confirmations_;
  int streak_ = 0;
  std::optional<double> baseline_;
  std::optional<double> last_;
};

}  // namespace omnilux
