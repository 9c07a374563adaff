// A one-line progress bar for long commands (`omnilux record`), drawn only on a terminal:
// piped or redirected output stays free of carriage returns and escape codes.
#pragma once

#include <cstdio>
#include <string>

namespace omnilux {

class ProgressBar {
 public:
  // Draws to `out` when `enabled` (callers pass isatty(fileno(out))); `total` steps.
  ProgressBar(std::FILE* out, bool enabled, int total, int width = 30);
  ~ProgressBar();  // ends the line if anything was drawn
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;

  // Advances by `steps` and redraws with `label` ("fisheye C1 4000 us").
  void advance(const std::string& label, int steps = 1);
  // Ends the bar's line so that other output starts on a fresh one.
  void finish();

  int done() const { return done_; }
  bool enabled() const { return enabled_; }

  // "[#########-----]  9/15  label", the text drawn after "\r".
  static std::string render(int done, int total, int width, const std::string& label);

 private:
  std::FILE* out_;
  bool enabled_;
  int total_;
  int width_;
  int done_ = 0;
  bool drawn_ = false;
  std::size_t last_length_ = 0;
};

}  // namespace omnilux
