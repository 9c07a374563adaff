// Writes the Prometheus text exposition format (version 0.0.4): one HELP and TYPE line
// per metric family, then its samples. Names are prefixed with "omnilux_".
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace omnilux {

using MetricLabels = std::vector<std::pair<std::string, std::string>>;

class PrometheusWriter {
 public:
  // Starts a family; `type` is "gauge", "counter" or "histogram".
  void family(const std::string& name, const std::string& type, const std::string& help);
  // A sample of the current family (or, with `suffix`, of its _bucket/_sum/_count).
  void sample(double value, const MetricLabels& labels = {}, const std::string& suffix = "");

  // Shorthands: a family with one unlabelled sample.
  void gauge(const std::string& name, const std::string& help, double value);
  void counter(const std::string& name, const std::string& help, double value);
  // A histogram from cumulative bucket counts (`bounds` ascending, +Inf added).
  void histogram(const std::string& name, const std::string& help, std::span<const double> bounds,
                 std::span<const std::uint64_t> cumulative, std::uint64_t count, double sum);

  const std::string& text() const { return text_; }

  // A label value with backslash, quote and newline escaped.
  static std::string escape(const std::string& value);

 private:
  std::string text_;
  std::string current_;
};

}  // namespace omnilux
