// The camera response: digital number (DN) -> relative exposure X = E·Δt, per channel,
// with the sensor levels that bound the usable range and the merge weight.
//
// Scale: X is anchored to 1 at the middle of the usable range, (black + saturation) / 2,
// in every channel (Debevec & Malik fix g at mid-range to 0). Radiance merged with a
// curve is therefore relative: X per second of exposure.
#pragma once

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "core/result.h"
#include "pipeline/hdr/hdr_options.h"

namespace omnilux {

// The usable range of samples.
struct SensorLevels {
  int bit_depth = 8;             // significant bits; samples are 0 .. 2^bit_depth - 1
  double black_level = 0;        // DN; weight 0 at and below
  double saturation_level = 255; // DN; weight 0 at and above

  bool operator==(const SensorLevels&) const = default;

  int max_value() const { return (1 << bit_depth) - 1; }
  double mid() const { return 0.5 * (black_level + saturation_level); }
};

// The levels that `options` give for samples in a container of `container_bits` (8 or
// 16). Throws Error(kInvalidInput) when they do not fit the container.
SensorLevels resolve_levels(const HdrOptions& options, int container_bits);

// Debevec & Malik's hat: 0 at and below black, 1 at mid-range, 0 at and above
// saturation, linear in between. Exactly zero at both ends, unlike OpenCV's triangle
// weights (which give 1 to 0 and 255: opencv/opencv#24966).
inline double hat_weight(double z, const SensorLevels& levels) {
  const double half = 0.5 * (levels.saturation_level - levels.black_level);
  const double d = std::min(z - levels.black_level, levels.saturation_level - z);
  return d <= 0 ? 0.0 : d / half;
}

class ResponseCurve {
 public:
  enum class Model {
    kLinear,     // X = (z - black) / (mid - black), clamped to [black, saturation]
    kRecovered,  // X = exp(g(z)), g tabulated at knots spread evenly over [0, max_value]
  };

  ResponseCurve() = default;

  static ResponseCurve linear(const SensorLevels& levels, int channels);
  // log_exposure[c][k]: g at DN k · max_value / (knots - 1), for channel c (B, G, R or
  // one mono channel). Throws Error(kInvalidArgument) on inconsistent tables.
  static ResponseCurve recovered(const SensorLevels& levels, std::vector<std::vector<double>> log_exposure);
  // The sRGB decoding curve from black to saturation, in every channel: what most
  // cameras' 8-bit output is near, the stand-in for a response not recovered yet
  // (bracket planning before the first bracket). Tabulated at every DN up to 12 bits,
  // at 4096 knots beyond.
  static ResponseCurve srgb(const SensorLevels& levels, int channels);

  Model model() const { return model_; }
  const SensorLevels& levels() const { return levels_; }
  int channels() const { return channels_; }
  int knots() const;
  const std::vector<std::vector<double>>& log_exposure() const { return log_exposure_; }
  double knot_value(int k) const;  // the DN of knot k

  // Relative exposure X >= 0 of DN z in `channel`; z is clamped to [black, saturation],
  // so a saturated sample gives the value at saturation (a lower bound).
  double exposure(int channel, double z) const;

  bool operator==(const ResponseCurve&) const = default;

 private:
  Model model_ = Model::kLinear;
  SensorLevels levels_;
  int channels_ = 1;
  std::vector<std::vector<double>> log_exposure_;
};

// The small JSON file of a curve: {"format": "omnilux-response", "version": 1, "model",
// "bit_depth", "black_level", "saturation_level", "channels": ["B","G","R"],
// "log_exposure": [[...], ...]} (log_exposure only for recovered curves).
std::string response_to_json(const ResponseCurve& curve);
// Fails with kInvalidInput naming `source` and the field that is wrong.
Result<ResponseCurve> response_from_json(const std::string& text, const std::string& source);
Status save_response(const std::filesystem::path& path, const ResponseCurve& curve);
Result<ResponseCurve> load_response(const std::filesystem::path& path);

}  // namespace omnilux
