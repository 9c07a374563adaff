#include "runtime/prometheus.h"

#include <cmath>

#include <fmt/format.h>

namespace omnilux {

namespace {
std::string number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  return fmt::format("{}", v);
}
}  // namespace

std::string PrometheusWriter::escape(const std::string& value) {
  std::string out;
  out.reserve(value.size());
  for (char c : value) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '"') {
      out += "\\\"";
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

void PrometheusWriter::family(const std::string& name, const std::string& type, const std::string& help) {
  current_ = "omnilux_" + name;
  text_ += "# HELP " + current_ + " " + help + "\n";
  text_ += "# TYPE " + current_ + " " + type + "\n";
}

void PrometheusWriter::sample(double value, const MetricLabels& labels, const std::string& suffix) {
  text_ += current_ + suffix;
  if (!labels.empty()) {
    text_ += "{";
    for (std::size_t i = 0; i < labels.size(); ++i) {
      if (i) text_ += ",";
      text_ += labels[i].first + "=\"" + escape(labels[i].second) + "\"";
    }
    text_ += "}";
  }
  text_ += " " + number(value) + "\n";
}

void PrometheusWriter::gauge(const std::string& name, const std::string& help, double value) {
  family(name, "gauge", help);
  sample(value);
}

void PrometheusWriter::counter(const std::string& name, const std::string& help, double value) {
  family(name, "counter", help);
  sample(value);
}

void PrometheusWriter::histogram(const std::string& name, const std::string& help, std::span<const double> bounds,
                                 std::span<const std::uint64_t> cumulative, std::uint64_t count, double sum) {
  family(name, "histogram", help);
  for (std::size_t i = 0; i < bounds.size() && i < cumulative.size(); ++i) {
    sample(static_cast<double>(cumulative[i]), {{"le", number(bounds[i])}}, "_bucket");
  }
  sample(static_cast<double>(count), {{"le", "+Inf"}}, "_bucket");
  sample(sum, {}, "_sum");
  sample(static_cast<double>(count), {}, "_count");
}

}  // namespace omnilux
