// Speed-against-error benchmarks: `omnilux bench STAGE --json FILE [--plot FILE.png]`.
//
// A stage measures omnilux's methods and their peers in the same run, on the same
// inputs, and reports one row per (method, parameters): the median wall time and the
// errors against truth. Timing lives here, never in unit tests.
#pragma once

#include <array>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace omnilux::bench {

struct Options {
  std::string json_file;   // empty: no JSON file
  std::string plot_file;   // empty: no plot
  std::string scene_file;  // sim scene; empty: the default lab
  std::string scenes_dir;  // bench scenes: the folder of scene files; empty: the built-in default
  bool quick = false;      // a reduced run (fewer sizes and repeats) for CI
  int repeats = 0;         // timed runs per row; 0: the stage's default
};

struct Row {
  std::string method;
  nlohmann::json params = nlohmann::json::object();
  double time_ms = 0;
  nlohmann::json error = nlohmann::json::object();
};

// Wall times of repeated runs of one measured operation.
struct Timing {
  double median_ms = 0;
  double min_ms = 0;
  double max_ms = 0;
  int runs = 0;
};

// Runs `fn` once to warm up, then `repeats` times, and returns the spread of the timed
// runs (steady clock).
Timing time_runs(int repeats, const std::function<void()>& fn);
inline double median_time_ms(int repeats, const std::function<void()>& fn) {
  return time_runs(repeats, fn).median_ms;
}

// The machine a run was measured on: CPU model, cores, memory, compiler, build type.
nlohmann::json machine_info();

class Report {
 public:
  explicit Report(std::string stage) : stage_(std::move(stage)) {}

  void add(Row row) { rows_.push_back(std::move(row)); }
  const std::string& stage() const { return stage_; }
  const std::vector<Row>& rows() const { return rows_; }

  // The error the plot puts on its vertical axis (time is on the horizontal one).
  void set_plot_error(std::string key) { plot_error_ = std::move(key); }
  const std::string& plot_error() const { return plot_error_; }

  // {"stage": S, "machine": {...}, "rows": [{"method", "params", "time_ms", "error"}]}
  nlohmann::json to_json() const;
  // A text the stage prints after its rows (a digest of them).
  void set_summary(std::string text) { summary_ = std::move(text); }
  const std::string& summary() const { return summary_; }

  // A fixed-width table, one line per row, for the terminal, then the summary.
  std::string table() const;
  // Log-log scatter of time against the plot error, one colour per method, as PNG.
  // Throws omnilux::Error when the file cannot be written or no row has the error; when
  // every row's error is 0 (nothing on log axes) it warns and writes no file.
  void write_plot(const std::string& png_file) const;

 private:
  std::string stage_;
  std::vector<Row> rows_;
  std::string plot_error_;
  std::string summary_;
};

struct Stage {
  std::string name;
  std::string summary;
  std::function<Report(const Options&)> run;
};

// Every stage the binary can run (bench/stages.cpp).
const std::vector<Stage>& stages();

}  // namespace omnilux::bench
