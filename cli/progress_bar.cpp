#include "cli/progress_bar.h"

#include <algorithm>

#include <fmt/format.h>

namespace omnilux {

ProgressBar::ProgressBar(std::FILE* out, bool enabled, int total, int width)
    : out_(out), enabled_(enabled && out != nullptr), total_(std::max(total, 0)), width_(std::max(width, 1)) {}

ProgressBar::~ProgressBar() { finish(); }

std::string ProgressBar::render(int done, int total, int width, const std::string& label) {
  const int clamped = std::clamp(done, 0, std::max(total, 0));
  // An empty task is complete.
  const int filled = total > 0 ? static_cast<int>(static_cast<long long>(clamped) * width / total) : width;
  const int digits = static_cast<int>(std::to_string(std::max(total, 0)).size());
  return fmt::format("[{}{}] {:>{}}/{}  {}", std::string(static_cast<std::size_t>(filled), '#'),
                     std::string(static_cast<std::size_t>(width - filled), '-'), clamped, digits, total, label);
}

void ProgressBar::advance(const std::string& label, int steps) {
  done_ = std::min(done_ + std::max(steps, 0), total_);
  if (!enabled_) return;
  std::string line = render(done_, total_, width_, label);
  // Blank out what a longer previous label left behind.
  const std::size_t length = line.size();
  if (length < last_length_) line.append(last_length_ - length, ' ');
  last_length_ = length;
  std::fprintf(out_, "\r%s", line.c_str());
  std::fflush(out_);
  drawn_ = true;
}

void ProgressBar::finish() {
  if (!drawn_) return;
  std::fputc('\n', out_);
  std::fflush(out_);
  drawn_ = false;
}

}  // namespace omnilux
