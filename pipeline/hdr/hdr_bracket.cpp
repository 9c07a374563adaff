#include "pipeline/hdr/hdr_bracket.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/log.h"

namespace omnilux {
namespace {

namespace fs = std::filesystem;

bool supported_type(int type) {
  return type == CV_8UC1 || type == CV_8UC3 || type == CV_16UC1 || type == CV_16UC3;
}

std::optional<double> parse_number(std::string_view s) {
  double v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

bool is_image_file(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  static const std::vector<std::string> known = {".png", ".tif", ".tiff", ".jpg", ".jpeg", ".pgm", ".ppm", ".bmp"};
  return std::find(known.begin(), known.end(), ext) != known.end();
}

Result<cv::Mat> read_image(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return fail(ErrorCode::kNotFound, file.string() + ": no such image");
  cv::Mat image = cv::imread(file.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (image.empty()) return fail(ErrorCode::kInvalidInput, file.string() + ": not a readable image");
  if (image.channels() == 4) cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
  if (!supported_type(image.type())) {
    return fail(ErrorCode::kInvalidInput, file.string() + ": unsupported pixel type (need 8- or 16-bit, 1 or 3 channels)");
  }
  return image;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

// Lines without comments and blanks, with their 1-based numbers.
std::vector<std::pair<int, std::string>> content_lines(std::istream& in) {
  std::vector<std::pair<int, std::string>> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.erase(hash);
    line = trim(line);
    if (!line.empty()) out.emplace_back(number, line);
  }
  return out;
}

}  // namespace

std::optional<double> parse_seconds(const std::string& text) {
  std::optional<double> v;
  const auto slash = text.find('/');
  if (slash == std::string::npos) {
    v = parse_number(text);
  } else {
    const auto num = parse_number(std::string_view(text).substr(0, slash));
    const auto den = parse_number(std::string_view(text).substr(slash + 1));
    if (num && den && *den != 0) v = *num / *den;
  }
  if (!v || !std::isfinite(*v) || !(*v > 0)) return std::nullopt;
  return v;
}

int container_bits(const cv::Mat& image) { return image.depth() == CV_8U ? 8 : 16; }

std::vector<BracketFrame> sorted_bracket(const std::vector<BracketFrame>& frames) {
  if (frames.empty()) throw Error(ErrorCode::kInvalidInput, "the bracket has no frames");
  auto label = [&](std::size_t i) {
    return frames[i].name.empty() ? "frame " + std::to_string(i) : frames[i].name;
  };
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const BracketFrame& f = frames[i];
    if (f.image.empty()) throw Error(ErrorCode::kInvalidInput, label(i) + ": empty image");
    if (!supported_type(f.image.type())) {
      throw Error(ErrorCode::kInvalidInput, label(i) + ": unsupported pixel type (need 8- or 16-bit, 1 or 3 channels)");
    }
    if (f.image.size() != frames[0].image.size()) {
      throw Error(ErrorCode::kInvalidInput, label(i) + ": size " + std::to_string(f.image.cols) + " x " +
                                                std::to_string(f.image.rows) + " differs from " + label(0) + "'s " +
                                                std::to_string(frames[0].image.cols) + " x " +
                                                std::to_string(frames[0].image.rows));
    }
    if (f.image.type() != frames[0].image.type()) {
      throw Error(ErrorCode::kInvalidInput, label(i) + ": pixel type differs from " + label(0) + "'s");
    }
    if (!(f.exposure_us > 0) || !std::isfinite(f.exposure_us)) {
      throw Error(ErrorCode::kInvalidInput, label(i) + ": exposure_us must be positive and finite (is " +
                                                std::to_string(f.exposure_us) + ")");
    }
  }
  std::vector<BracketFrame> sorted = frames;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const BracketFrame& a, const BracketFrame& b) { return a.exposure_us < b.exposure_us; });
  return sorted;
}

Result<std::vector<BracketFrame>> read_bracket_folder(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return fail(ErrorCode::kNotFound, dir.string() + ": no such folder");
  std::vector<std::pair<fs::path, double>> entries;  // image, seconds
  const fs::path listed = dir / "exposures.txt";
  const fs::path times = dir / "shutter_times.txt";
  if (fs::is_regular_file(listed, ec)) {
    std::ifstream in(listed);
    for (const auto& [number, line] : content_lines(in)) {
      const std::string where = listed.string() + ":" + std::to_string(number) + ": ";
      std::istringstream fields(line);
      std::string name, seconds, extra;
      fields >> name >> seconds >> extra;
      if (seconds.empty() || !extra.empty()) {
        return fail(ErrorCode::kInvalidInput, where + "expected 'FILENAME SECONDS'");
      }
      const auto s = parse_seconds(seconds);
      if (!s) return fail(ErrorCode::kInvalidInput, where + "exposure '" + seconds + "' must be a positive time in seconds");
      for (const auto& [file, _] : entries) {
        if (file == dir / name) return fail(ErrorCode::kInvalidInput, where + name + " is listed twice");
      }
      entries.emplace_back(dir / name, *s);
    }
    if (entries.empty()) return fail(ErrorCode::kInvalidInput, listed.string() + ": lists no image");
  } else if (fs::is_regular_file(times, ec)) {
    std::vector<fs::path> images;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_regular_file() && is_image_file(e.path())) images.push_back(e.path());
    }
    std::sort(images.begin(), images.end());
    std::ifstream in(times);
    const auto lines = content_lines(in);
    if (lines.size() != images.size()) {
      return fail(ErrorCode::kInvalidInput, times.string() + ": " + std::to_string(lines.size()) + " times for " +
                                                std::to_string(images.size()) + " images in the folder");
    }
    for (std::size_t i = 0; i < lines.size(); ++i) {
      const auto s = parse_seconds(lines[i].second);
      if (!s) {
        return fail(ErrorCode::kInvalidInput, times.string() + ":" + std::to_string(lines[i].first) + ": exposure '" +
                                                  lines[i].second + "' must be a positive time in seconds");
      }
      entries.emplace_back(images[i], *s);
    }
  } else {
    return fail(ErrorCode::kNotFound, dir.string() + ": no exposures.txt (one 'FILENAME SECONDS' per line)");
  }

  // Frames at one exposure are averaged by the merge: less noise, no more range. Say
  // so, since a folder that lists one exposure twice is as often a slip as a choice.
  for (std::size_t i = 0; i < entries.size(); ++i) {
    for (std::size_t k = 0; k < i; ++k) {
      if (entries[k].second == entries[i].second) {
        module_logger("pipeline")->warn("{}: {} and {} have the same exposure ({} s): they are averaged, and add no range",
                       dir.string(), entries[k].first.filename().string(), entries[i].first.filename().string(),
                       entries[i].second);
        break;
      }
    }
  }
  std::vector<BracketFrame> frames;
  for (const auto& [file, seconds] : entries) {
    Result<cv::Mat> image = read_image(file);
    if (!image.ok()) return image.error();
    frames.push_back({std::move(*image), seconds * 1e6, file.filename().string()});
  }
  return frames;
}

}  // namespace omnilux
