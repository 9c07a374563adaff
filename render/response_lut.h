// The viewport camera's response as lookup tables: 8-bit code → linear value and back.
//
// The compositor works in linear light (the shadow ratio multiplies irradiance, not
// gamma-coded values) but reads and writes 8-bit frames, so it linearises every code
// through to_linear() and re-encodes through encode(), which is the nearest code of a
// linear value: a 65536-entry table indexed by sqrt(linear) over [0, 1], so that the
// steep start of gamma-like curves (code 1 of a 2.2 gamma is 5e-6 linear) keeps its
// resolution; values above 1 saturate.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace omnilux {

class ResponseLut {
 public:
  // The sRGB transfer function (IEC 61966-2-1), the default of most cameras.
  static ResponseLut srgb();
  // v = x^(1/gamma).
  static ResponseLut gamma(double gamma);
  // Linear: code / 255.
  static ResponseLut linear();
  // From the linear value of each of the 256 codes (non-decreasing, from 0 to 1, as a
  // recovered response curve normalised to its saturation). Throws omnilux::Error
  // (kInvalidArgument) when it has the wrong size or decreases.
  static ResponseLut from_table(const std::vector<double>& linear_of_code, std::string name = "table");

  const std::string& name() const { return name_; }
  float to_linear(std::uint8_t code) const { return to_linear_[code]; }
  const std::array<float, 256>& to_linear_table() const { return to_linear_; }
  // Nearest code of a linear value; values <= 0 give the code of 0, >= 1 saturate.
  std::uint8_t encode(float linear) const {
    if (!(linear > 0)) return encode_[0];
    if (linear >= 1) return encode_.back();
    return encode_[static_cast<std::size_t>(std::sqrt(linear) * kEncodeSteps + 0.5f)];
  }

  static constexpr int kEncodeSteps = 65535;

 private:
  ResponseLut(std::array<float, 256> to_linear, std::string name);

  std::string name_;
  std::array<float, 256> to_linear_{};
  std::vector<std::uint8_t> encode_;  // kEncodeSteps + 1 entries
};

}  // namespace omnilux
