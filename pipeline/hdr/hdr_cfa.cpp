#include "pipeline/hdr/hdr_cfa.h"

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace omnilux {
namespace {

// Colours of the 2 x 2 block, [row][column].
struct Block {
  int c[2][2];
};

Block block_of(CfaPattern pattern) {
  switch (pattern) {
    case CfaPattern::kRg: return {{{2, 1}, {1, 0}}};
    case CfaPattern::kGb: return {{{1, 0}, {2, 1}}};
    case CfaPattern::kGr: return {{{1, 2}, {0, 1}}};
    case CfaPattern::kBg: return {{{0, 1}, {1, 2}}};
    case CfaPattern::kNone: break;
  }
  throw Error(ErrorCode::kInvalidArgument, "no colour filter array");
}

template <class T>
void gather(const cv::Mat& mosaic, const Block& b, cv::Mat& out) {
  // Offsets of each colour's site in the block; green takes the first in raster order.
  int dy[3] = {-1, -1, -1}, dx[3] = {-1, -1, -1};
  for (int y = 1; y >= 0; --y) {
    for (int x = 1; x >= 0; --x) {
      dy[b.c[y][x]] = y;
      dx[b.c[y][x]] = x;
    }
  }
  for (int y = 0; y < out.rows; ++y) {
    auto* o = out.ptr<cv::Vec<T, 3>>(y);
    for (int x = 0; x < out.cols; ++x) {
      for (int c = 0; c < 3; ++c) o[x][c] = mosaic.at<T>(2 * y + dy[c], 2 * x + dx[c]);
    }
  }
}

}  // namespace

const std::vector<std::pair<std::string, CfaPattern>>& cfa_pattern_names() {
  static const std::vector<std::pair<std::string, CfaPattern>> names = {
      {"none", CfaPattern::kNone}, {"rg", CfaPattern::kRg}, {"gb", CfaPattern::kGb},
      {"gr", CfaPattern::kGr},     {"bg", CfaPattern::kBg}};
  return names;
}

std::optional<CfaPattern> parse_cfa_pattern(std::string_view name) {
  for (const auto& [n, pattern] : cfa_pattern_names()) {
    if (n == name) return pattern;
  }
  return std::nullopt;
}

int cfa_colour(CfaPattern pattern, int y, int x) { return block_of(pattern).c[y & 1][x & 1]; }

cv::Mat cfa_half_size_bgr(const cv::Mat& mosaic, CfaPattern pattern) {
  if (mosaic.channels() != 1) throw Error(ErrorCode::kInvalidInput, "a CFA mosaic has one channel");
  if (mosaic.rows < 2 || mosaic.cols < 2) throw Error(ErrorCode::kInvalidInput, "a CFA mosaic needs 2 x 2 pixels");
  const Block b = block_of(pattern);
  cv::Mat out(mosaic.rows / 2, mosaic.cols / 2, CV_MAKETYPE(mosaic.depth(), 3));
  if (mosaic.depth() == CV_8U) {
    gather<std::uint8_t>(mosaic, b, out);
  } else if (mosaic.depth() == CV_16U) {
    gather<std::uint16_t>(mosaic, b, out);
  } else {
    throw Error(ErrorCode::kInvalidInput, "a CFA mosaic is 8- or 16-bit");
  }
  return out;
}

cv::Mat demosaic_bilinear(const cv::Mat& mosaic, CfaPattern pattern) {
  CV_Assert(mosaic.type() == CV_32FC1);
  const Block b = block_of(pattern);
  // Red and blue sites sit on a square lattice of pitch 2: the 3 x 3 tent. Green sites
  // form a quincunx: the cross.
  const cv::Mat tent = (cv::Mat_<float>(3, 3) << 1, 2, 1, 2, 4, 2, 1, 2, 1);
  const cv::Mat cross = (cv::Mat_<float>(3, 3) << 0, 1, 0, 1, 4, 1, 0, 1, 0);
  std::vector<cv::Mat> channels(3);
  cv::Mat samples(mosaic.size(), CV_32FC1), present(mosaic.size(), CV_32FC1);
  for (int c = 0; c < 3; ++c) {
    for (int y = 0; y < mosaic.rows; ++y) {
      const float* m = mosaic.ptr<float>(y);
      float* s = samples.ptr<float>(y);
      float* p = present.ptr<float>(y);
      for (int x = 0; x < mosaic.cols; ++x) {
        const bool here = b.c[y & 1][x & 1] == c;
        s[x] = here ? m[x] : 0.0F;
        p[x] = here ? 1.0F : 0.0F;
      }
    }
    const cv::Mat& kernel = c == 1 ? cross : tent;
    cv::Mat num, den;
    cv::filter2D(samples, num, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    cv::filter2D(present, den, CV_32F, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
    // Every 3 x 3 window inside an image of at least 2 x 2 holds a site of each colour,
    // so den > 0; the guard keeps a degenerate input finite anyway.
    cv::max(den, 1e-12F, den);
    cv::divide(num, den, channels[c]);
  }
  cv::Mat out;
  cv::merge(channels, out);
  return out;
}

}  // namespace omnilux
