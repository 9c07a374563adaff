#include "pipeline/hdr/hdr_options.h"

#include <cmath>

namespace omnilux {

Problems HdrOptions::validate() const {
  Problems problems;
  if (response == ResponseMode::kFile && response_file.empty()) {
    problems.push_back({"response_file", "response = \"file\" needs a curve file"});
  }
  if (response != ResponseMode::kFile && !response_file.empty()) {
    problems.push_back({"response_file", "only used with response = \"file\""});
  }
  if (!(lambda > 0) || !std::isfinite(lambda)) problems.push_back({"lambda", "must be positive"});
  if (samples < 10 || samples > 100000) problems.push_back({"samples", "must be in [10, 100000]"});
  if (bit_depth != 0 && (bit_depth < 8 || bit_depth > 16)) {
    problems.push_back({"bit_depth", "must be 0 (the container's) or in [8, 16]"});
  }
  if (!(black_level >= 0) || !std::isfinite(black_level)) {
    problems.push_back({"black_level", "must be non-negative"});
  }
  if (!(saturation_level >= 0) || !std::isfinite(saturation_level)) {
    problems.push_back({"saturation_level", "must be non-negative (0: the largest value)"});
  } else if (saturation_level > 0 && saturation_level <= black_level) {
    problems.push_back({"saturation_level", "must be above black_level"});
  } else if (bit_depth != 0 && saturation_level > std::ldexp(1.0, bit_depth) - 1) {
    problems.push_back({"saturation_level", "exceeds the largest value of bit_depth"});
  }
  if (bit_depth != 0 && black_level >= std::ldexp(1.0, bit_depth) - 1) {
    problems.push_back({"black_level", "must be below the largest value of bit_depth"});
  }
  if (threads < 0) problems.push_back({"threads", "must be non-negative (0: all cores)"});
  if (!(max_step_stops > 0 && max_step_stops <= 8)) {
    problems.push_back({"max_step_stops", "must be in (0, 8] stops"});
  }
  if (!(plan_dark_fraction > 0 && plan_dark_fraction < 1)) {
    problems.push_back({"plan_dark_fraction", "must be in (0, 1)"});
  }
  if (!(plan_bright_fraction > 0 && plan_bright_fraction < 1)) {
    problems.push_back({"plan_bright_fraction", "must be in (0, 1)"});
  } else if (plan_bright_fraction <= plan_dark_fraction) {
    problems.push_back({"plan_bright_fraction", "must be above plan_dark_fraction"});
  }
  if (!(plan_dark_outliers >= 0 && plan_dark_outliers < 0.5)) {
    problems.push_back({"plan_dark_outliers", "must be in [0, 0.5)"});
  }
  if (!(plan_bright_outliers >= 0 && plan_bright_outliers < 0.5)) {
    problems.push_back({"plan_bright_outliers", "must be in [0, 0.5)"});
  }
  return problems;
}

}  // namespace omnilux
