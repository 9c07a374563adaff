#include "render/response_lut.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace omnilux {

ResponseLut::ResponseLut(std::array<float, 256> to_linear, std::string name)
    : name_(std::move(name)), to_linear_(to_linear), encode_(kEncodeSteps + 1) {
  // encode_[k] is the code whose linear value is nearest (k / kEncodeSteps)²: walk the
  // codes upwards, moving on when the midpoint to the next code is passed.
  int code = 0;
  for (int k = 0; k <= kEncodeSteps; ++k) {
    const float root = static_cast<float>(k) / kEncodeSteps;
    const float x = root * root;
    while (code < 255 && x > 0.5f * (to_linear_[code] + to_linear_[code + 1])) ++code;
    encode_[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(code);
  }
}

ResponseLut ResponseLut::srgb() {
  std::array<float, 256> t{};
  for (int c = 0; c < 256; ++c) {
    const double v = c / 255.0;
    t[c] = static_cast<float>(v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4));
  }
  return ResponseLut(t, "srgb");
}

ResponseLut ResponseLut::gamma(double gamma) {
  if (!(gamma > 0)) throw Error(ErrorCode::kInvalidArgument, "ResponseLut::gamma: gamma must be positive");
  std::array<float, 256> t{};
  for (int c = 0; c < 256; ++c) t[c] = static_cast<float>(std::pow(c / 255.0, gamma));
  return ResponseLut(t, "gamma");
}

ResponseLut ResponseLut::linear() {
  std::array<float, 256> t{};
  for (int c = 0; c < 256; ++c) t[c] = static_cast<float>(c / 255.0);
  return ResponseLut(t, "linear");
}

ResponseLut ResponseLut::from_table(const std::vector<double>& linear_of_code, std::string name) {
  if (linear_of_code.size() != 256) {
    throw Error(ErrorCode::kInvalidArgument,
                "ResponseLut: a response table needs 256 entries, got " + std::to_string(linear_of_code.size()));
  }
  std::array<float, 256> t{};
  for (int c = 0; c < 256; ++c) {
    if (!std::isfinite(linear_of_code[c]) || (c > 0 && linear_of_code[c] < linear_of_code[c - 1])) {
      throw Error(ErrorCode::kInvalidArgument, "ResponseLut: the response table decreases at code " + std::to_string(c));
    }
    t[c] = static_cast<float>(linear_of_code[c]);
  }
  return ResponseLut(t, std::move(name));
}

}  // namespace omnilux
