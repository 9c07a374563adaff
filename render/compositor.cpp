#include "render/compositor.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "core/error.h"

namespace omnilux {
namespace {

// out = table[ratio code][frame code], byte by byte. A gather of bytes does not
// vectorise and the loop is bound by its loads (three per byte), so the 16-bit indices
// are built 16 at a time by interleaving the two codes in SSE2 registers and read back
// from a small buffer (two loads per byte; faster than the plain loop, see
// docs/benchmarks.md, "Trials behind the code").
void apply_shadow(const std::uint8_t* table, const std::uint8_t* code, const std::uint8_t* in, std::uint8_t* out,
                  std::size_t n) {
  std::size_t i = 0;
#if defined(__SSE2__)
  alignas(16) std::uint16_t index[16];
  for (; i + 16 <= n; i += 16) {
    const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(code + i));
    const __m128i c = _mm_loadu_si128(reinterpret_cast<const __m128i*>(in + i));
    _mm_store_si128(reinterpret_cast<__m128i*>(index), _mm_unpacklo_epi8(c, q));  // q << 8 | c
    _mm_store_si128(reinterpret_cast<__m128i*>(index + 8), _mm_unpackhi_epi8(c, q));
#pragma GCC unroll 16
    for (int j = 0; j < 16; ++j) out[i + j] = table[index[j]];
  }
#endif
#pragma GCC unroll 8
  for (; i < n; ++i) out[i] = table[(static_cast<unsigned>(code[i]) << 8) | in[i]];
}

}  // namespace

Compositor::Compositor(const Layers& layers, ResponseLut response)
    : size_(layers.size()), bounds_(layers.bounds), response_(std::move(response)), layers_(layers) {
  layers.check();
  shadow_table_.resize(256 * 256);
  for (int q = 0; q < 256; ++q) {
    const float ratio = static_cast<float>(q) / 255.f;
    for (int code = 0; code < 256; ++code) {
      shadow_table_[q * 256 + code] =
          q == 255 ? static_cast<std::uint8_t>(code) : response_.encode(ratio * response_.to_linear(static_cast<std::uint8_t>(code)));
    }
  }
  codes_.assign(static_cast<std::size_t>(bounds_.area()) * 3, 255);
  row_runs_.reserve(static_cast<std::size_t>(bounds_.height) + 1);
  const int frame_step = size_.width * 3;
  for (int y = 0; y < bounds_.height; ++y) {
    row_runs_.push_back(static_cast<std::uint32_t>(runs_.size()));
    const float* c = layers.coverage.ptr<float>(bounds_.y + y) + bounds_.x;
    const cv::Vec3f* s = layers.shadow_ratio.ptr<cv::Vec3f>(bounds_.y + y) + bounds_.x;
    const cv::Vec3f* r = layers.object_radiance.ptr<cv::Vec3f>(bounds_.y + y) + bounds_.x;
    for (int x = 0; x < bounds_.width; ++x) {
      const float coverage = std::clamp(c[x], 0.f, 1.f);
      std::uint8_t* code = &codes_[(static_cast<std::size_t>(y) * bounds_.width + x) * 3];
      RunKind kind = RunKind::kCopy;
      if (coverage >= 1) {
        kind = RunKind::kObject;
        for (int k = 0; k < 3; ++k) code[k] = response_.encode(layers.photometric_scale[2 - k] * std::max(0.f, r[x][k]));
      } else if (coverage > 0) {
        // A rim pixel: copied, then blended with the frame's codes.
        blend_offset_.push_back(static_cast<std::uint32_t>((bounds_.y + y) * frame_step + (bounds_.x + x) * 3));
        for (int k = 0; k < 3; ++k) {
          // Layers are B, G, R; photometric_scale is R, G, B.
          const float ratio = std::clamp(s[x][k], 0.f, 1.f);
          blend_a_.push_back((1 - coverage) * ratio);
          blend_b_.push_back(coverage * layers.photometric_scale[2 - k] * std::max(0.f, r[x][k]));
        }
      } else {
        for (int k = 0; k < 3; ++k) {
          code[k] = static_cast<std::uint8_t>(std::lround(std::clamp(s[x][k], 0.f, 1.f) * 255.f));
          if (code[k] != 255) kind = RunKind::kShadow;
        }
      }
      if (coverage > 0) ++covered_pixels_;
      const auto byte = static_cast<std::uint32_t>(x * 3);
      if (runs_.size() > row_runs_.back() && runs_.back().kind == kind) {
        runs_.back().end = byte + 3;
      } else {
        runs_.push_back({byte, byte + 3, kind});
      }
    }
  }
  row_runs_.push_back(static_cast<std::uint32_t>(runs_.size()));
}

void Compositor::composite(const cv::Mat& frame, cv::Mat& out) const {
  if (frame.type() != CV_8UC3 || frame.size() != size_) {
    throw Error(ErrorCode::kInvalidArgument, "Compositor: the frame must be CV_8UC3 of " + std::to_string(size_.width) +
                                                 " x " + std::to_string(size_.height) + " pixels");
  }
  if (!frame.isContinuous()) {
    throw Error(ErrorCode::kInvalidArgument, "Compositor: the frame must be continuous");
  }
  const bool in_place = out.data == frame.data;
  if (!in_place) out.create(size_, CV_8UC3);
  // The bounds, run by run. Out of place, everything between two runs that change the
  // frame (the rest of a row and the start of the next, the rows outside the bounds) is
  // one copy: a few large copies, not a handful per row.
  const std::uint8_t* table = shadow_table_.data();
  const std::size_t span = static_cast<std::size_t>(bounds_.width) * 3;
  const std::size_t row_bytes = static_cast<std::size_t>(size_.width) * 3;
  std::size_t copied_to = 0;  // bytes of the frame before this are in `out`
  auto copy_up_to = [&](std::size_t offset) {
    if (!in_place && offset > copied_to) std::memcpy(out.data + copied_to, frame.data + copied_to, offset - copied_to);
    copied_to = std::max(copied_to, offset);
  };
  for (int y = 0; y < bounds_.height; ++y) {
    const std::size_t row_start = static_cast<std::size_t>(bounds_.y + y) * row_bytes + static_cast<std::size_t>(bounds_.x) * 3;
    const std::uint8_t* in = frame.data + row_start;
    std::uint8_t* o = out.data + row_start;
    const std::uint8_t* code = codes_.data() + y * span;
    for (std::uint32_t r = row_runs_[y]; r < row_runs_[y + 1]; ++r) {
      const Run& run = runs_[r];
      if (run.kind == RunKind::kCopy) continue;
      copy_up_to(row_start + run.begin);
      if (run.kind == RunKind::kObject) {
        std::memcpy(o + run.begin, code + run.begin, run.end - run.begin);
      } else {
        apply_shadow(table, code + run.begin, in + run.begin, o + run.begin, run.end - run.begin);
      }
      copied_to = row_start + run.end;
    }
  }
  copy_up_to(row_bytes * static_cast<std::size_t>(size_.height));
  // Blend pass over the rim pixels (copy runs, so `out` holds the frame's codes there,
  // in place or not).
  const std::array<float, 256>& lin = response_.to_linear_table();
  std::uint8_t* o = out.data;
  const std::size_t n = blend_offset_.size();
  constexpr std::size_t kChunk = 256;
  float linear[kChunk * 3];
  for (std::size_t start = 0; start < n; start += kChunk) {
    const std::size_t m = std::min(kChunk, n - start);
    for (std::size_t i = 0; i < m; ++i) {
      const std::uint8_t* p = o + blend_offset_[start + i];
      linear[3 * i] = lin[p[0]];
      linear[3 * i + 1] = lin[p[1]];
      linear[3 * i + 2] = lin[p[2]];
    }
    const float* a = blend_a_.data() + 3 * start;
    const float* b = blend_b_.data() + 3 * start;
    for (std::size_t i = 0; i < 3 * m; ++i) linear[i] = a[i] * linear[i] + b[i];  // vectorised
    for (std::size_t i = 0; i < m; ++i) {
      std::uint8_t* p = o + blend_offset_[start + i];
      p[0] = response_.encode(linear[3 * i]);
      p[1] = response_.encode(linear[3 * i + 1]);
      p[2] = response_.encode(linear[3 * i + 2]);
    }
  }
}

cv::Mat Compositor::composite_linear(const cv::Mat& frame) const {
  if (frame.type() != CV_8UC3 || frame.size() != size_) {
    throw Error(ErrorCode::kInvalidArgument, "Compositor: the frame must be CV_8UC3 of the layers' size");
  }
  cv::Mat out(size_, CV_32FC3);
  const std::array<float, 256>& lin = response_.to_linear_table();
  const cv::Vec3f scale(layers_.photometric_scale[2], layers_.photometric_scale[1], layers_.photometric_scale[0]);
  for (int y = 0; y < size_.height; ++y) {
    const cv::Vec3b* in = frame.ptr<cv::Vec3b>(y);
    cv::Vec3f* o = out.ptr<cv::Vec3f>(y);
    const float* c = layers_.coverage.ptr<float>(y);
    const cv::Vec3f* s = layers_.shadow_ratio.ptr<cv::Vec3f>(y);
    const cv::Vec3f* r = layers_.object_radiance.ptr<cv::Vec3f>(y);
    for (int x = 0; x < size_.width; ++x) {
      const float coverage = std::clamp(c[x], 0.f, 1.f);
      for (int k = 0; k < 3; ++k) {
        o[x][k] = (1 - coverage) * std::clamp(s[x][k], 0.f, 1.f) * lin[in[x][k]] +
                  coverage * scale[k] * std::max(0.f, r[x][k]);
      }
    }
  }
  return out;
}

}  // namespace omnilux
