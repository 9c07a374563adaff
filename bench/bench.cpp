#include "bench/bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>
#include <thread>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/log.h"
#include "omnilux/build_config.h"

namespace omnilux::bench {

Timing time_runs(int repeats, const std::function<void()>& fn) {
  using Clock = std::chrono::steady_clock;
  fn();  // warm-up: caches, allocations, lazy initialisation
  std::vector<double> ms;
  ms.reserve(static_cast<std::size_t>(std::max(repeats, 1)));
  for (int i = 0; i < std::max(repeats, 1); ++i) {
    const auto start = Clock::now();
    fn();
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
  }
  std::sort(ms.begin(), ms.end());
  const std::size_t n = ms.size();
  Timing t;
  t.runs = static_cast<int>(n);
  t.min_ms = ms.front();
  t.max_ms = ms.back();
  t.median_ms = n % 2 ? ms[n / 2] : 0.5 * (ms[n / 2 - 1] + ms[n / 2]);
  return t;
}

namespace {

std::string first_line_with(const char* file, const std::string& prefix) {
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(prefix, 0) == 0) return line;
  }
  return {};
}

std::string after_colon(const std::string& line) {
  const auto colon = line.find(':');
  if (colon == std::string::npos) return {};
  const auto begin = line.find_first_not_of(" \t", colon + 1);
  return begin == std::string::npos ? std::string() : line.substr(begin);
}

std::string format_number(double v) {
  std::ostringstream s;
  if (v != 0 && (std::fabs(v) < 1e-3 || std::fabs(v) >= 1e6)) s << std::scientific << std::setprecision(3) << v;
  else s << std::setprecision(4) << v;
  return s.str();
}

std::string format_json_value(const nlohmann::json& v) {
  if (v.is_number()) return format_number(v.get<double>());
  if (v.is_string()) return v.get<std::string>();
  return v.dump();
}

std::string format_object(const nlohmann::json& obj) {
  std::string out;
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    if (!out.empty()) out += " ";
    out += it.key() + "=" + format_json_value(it.value());
  }
  return out;
}

}  // namespace

nlohmann::json machine_info() {
  nlohmann::json m;
  m["cpu"] = after_colon(first_line_with("/proc/cpuinfo", "model name"));
  m["cores"] = std::thread::hardware_concurrency();
  const std::string mem = after_colon(first_line_with("/proc/meminfo", "MemTotal"));
  m["memory_gib"] = mem.empty() ? 0.0 : std::round(std::stod(mem) / (1024.0 * 1024.0) * 10) / 10;
  m["compiler"] = __VERSION__;
  m["build_type"] = OMNILUX_BENCH_BUILD_TYPE;
  m["omnilux"] = OMNILUX_VERSION;
  const std::time_t now = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  m["date"] = stamp;
  return m;
}

nlohmann::json Report::to_json() const {
  nlohmann::json rows = nlohmann::json::array();
  for (const Row& r : rows_) {
    rows.push_back({{"method", r.method}, {"params", r.params}, {"time_ms", r.time_ms}, {"error", r.error}});
  }
  return {{"stage", stage_}, {"machine", machine_info()}, {"rows", rows}};
}

std::string Report::table() const {
  std::vector<std::array<std::string, 4>> cells;
  cells.push_back({"method", "params", "time_ms", "error"});
  for (const Row& r : rows_) cells.push_back({r.method, format_object(r.params), format_number(r.time_ms), format_object(r.error)});
  std::array<std::size_t, 4> width{};
  for (const auto& c : cells) {
    for (std::size_t i = 0; i < 4; ++i) width[i] = std::max(width[i], c[i].size());
  }
  std::ostringstream out;
  out << "stage " << stage_ << "\n";
  for (std::size_t row = 0; row < cells.size(); ++row) {
    for (std::size_t i = 0; i < 4; ++i) {
      out << std::left << std::setw(static_cast<int>(width[i]) + 2) << cells[row][i];
    }
    out << "\n";
    if (row == 0) out << std::string(width[0] + width[1] + width[2] + width[3] + 8, '-') << "\n";
  }
  if (!summary_.empty()) out << "\n" << summary_;
  return out.str();
}

void Report::write_plot(const std::string& png_file) const {
  struct Point {
    double log_time;
    double log_error;
    std::string method;
  };
  std::vector<Point> points;
  bool measured = false;
  for (const Row& r : rows_) {
    if (!r.error.contains(plot_error_) || !r.error[plot_error_].is_number()) continue;
    measured = true;
    const double e = r.error[plot_error_].get<double>();
    if (!(e > 0) || !(r.time_ms > 0)) continue;  // log axes: nothing to draw for zero
    points.push_back({std::log10(r.time_ms), std::log10(e), r.method});
  }
  if (!measured) {
    throw Error(ErrorCode::kInvalidInput, "bench " + stage_ + ": no row has the error '" + plot_error_ + "' to plot");
  }
  if (points.empty()) {
    // Log axes cannot draw an error of 0 (a capture with no mismatched tag): the rows are
    // in the JSON, and no plot is the honest picture of them.
    module_logger("bench")->warn("bench {}: no row has a positive error '{}': no plot written to {}", stage_,
                                 plot_error_, png_file);
    return;
  }
  auto [tmin, tmax] = std::minmax_element(points.begin(), points.end(),
                                          [](const Point& a, const Point& b) { return a.log_time < b.log_time; });
  auto [emin, emax] = std::minmax_element(points.begin(), points.end(),
                                          [](const Point& a, const Point& b) { return a.log_error < b.log_error; });
  // Whole decades around the data, at least one wide.
  const double x0 = std::floor(tmin->log_time), x1 = std::max(std::ceil(tmax->log_time), x0 + 1);
  const double y0 = std::floor(emin->log_error), y1 = std::max(std::ceil(emax->log_error), y0 + 1);

  const int w = 960, h = 640, left = 90, right = 220, top = 40, bottom = 70;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  auto px = [&](double lt) { return left + static_cast<int>((lt - x0) / (x1 - x0) * (w - left - right)); };
  auto py = [&](double le) { return h - bottom - static_cast<int>((le - y0) / (y1 - y0) * (h - top - bottom)); };
  const cv::Scalar axis(60, 60, 60), grid(225, 225, 225);
  for (double d = x0; d <= x1 + 1e-9; d += 1) {
    cv::line(img, {px(d), top}, {px(d), h - bottom}, grid, 1);
    cv::putText(img, "1e" + std::to_string(static_cast<int>(d)), {px(d) - 18, h - bottom + 22},
                cv::FONT_HERSHEY_SIMPLEX, 0.45, axis, 1, cv::LINE_AA);
  }
  for (double d = y0; d <= y1 + 1e-9; d += 1) {
    cv::line(img, {left, py(d)}, {w - right, py(d)}, grid, 1);
    cv::putText(img, "1e" + std::to_string(static_cast<int>(d)), {left - 50, py(d) + 5}, cv::FONT_HERSHEY_SIMPLEX,
                0.45, axis, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {left, top}, {w - right, h - bottom}, axis, 1);
  cv::putText(img, "time_ms (log)", {left + (w - left - right) / 2 - 50, h - 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55,
              axis, 1, cv::LINE_AA);
  cv::putText(img, plot_error_ + " (log)", {10, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55, axis, 1, cv::LINE_AA);
  cv::putText(img, "bench " + stage_, {w - right + 15, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.55, axis, 1, cv::LINE_AA);

  static const cv::Scalar palette[] = {{200, 90, 30}, {40, 40, 210}, {40, 160, 40}, {160, 40, 160},
                                       {20, 140, 200}, {120, 120, 20}, {90, 90, 90}, {200, 40, 120}};
  std::map<std::string, cv::Scalar> colour;
  for (const Point& p : points) {
    if (!colour.count(p.method)) colour[p.method] = palette[colour.size() % std::size(palette)];
  }
  for (const Point& p : points) {
    cv::circle(img, {px(p.log_time), py(p.log_error)}, 5, colour[p.method], cv::FILLED, cv::LINE_AA);
  }
  int legend_y = 60;
  for (const auto& [method, c] : colour) {
    cv::circle(img, {w - right + 22, legend_y - 4}, 5, c, cv::FILLED, cv::LINE_AA);
    cv::putText(img, method, {w - right + 34, legend_y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, axis, 1, cv::LINE_AA);
    legend_y += 22;
  }
  if (!cv::imwrite(png_file, img)) throw Error(ErrorCode::kIo, png_file + ": cannot write the plot");
}

}  // namespace omnilux::bench
