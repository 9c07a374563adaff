#include "pipeline/hdr/hdr_merge.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "pipeline/hdr/hdr_cfa.h"

namespace omnilux {
namespace {

// What one band of rows needs; shared read-only by the threads.
struct Job {
  std::vector<const cv::Mat*> frames;  // sorted by exposure
  std::vector<float> inv_dt;           // 1 / Δt in 1/s, per frame
  std::vector<float> pair_scale;       // per frame: 1, 1 / Δt, 1, 1 / Δt (two samples' sums)
  const float* table = nullptr;        // [channel][level]: weight, weight · X
  const float* exposure = nullptr;     // X[channel][level]
  int levels = 0;
  float black = 0;
  float saturation = 0;
  int colour[2][2] = {{0, 0}, {0, 0}};  // CFA colour per site parity
};

// 1 / Δt (1/s) beyond which merged values could overflow a float.
constexpr double kMaxInverseExposure = 1e30;

struct Counts {
  std::size_t clipped = 0;
  std::size_t dark = 0;
};

// The value and flags of a channel without any weighted sample (see hdr_merge.h).
template <class T>
float fallback(const Job& job, const T* const* rows, int index, int channel, std::uint8_t& flags) {
  const int n = static_cast<int>(job.frames.size());
  const float* x = job.exposure + std::size_t(channel) * job.levels;
  auto level = [&](int j) { return std::min<int>(rows[j][index], job.levels - 1); };
  if (rows[0][index] >= job.saturation) {
    flags |= kHdrClipped;
    return x[level(0)] * job.inv_dt[0];
  }
  if (rows[n - 1][index] <= job.black) {
    flags |= kHdrDark;
    return x[level(n - 1)] * job.inv_dt[n - 1];
  }
  // A gap in the bracket: black in the shorter frames, saturated in the longer ones.
  // The shortest saturated frame gives the tightest lower bound.
  flags |= kHdrClipped | kHdrDark;
  int j = 0;
  while (j < n - 1 && rows[j][index] < job.saturation) ++j;
  return x[level(j)] * job.inv_dt[j];
}

// The samples of a block of one row. 8-bit samples are read as 64-bit words and split
// by shifts: a load per sample beside the table's made the loads the loop's bound. Wider
// samples are read one by one, which is faster for them (their table index is clamped
// anyway; docs/benchmarks.md, "Trials behind the code").
template <class T, int n>
class BlockSamples {
 public:
  explicit BlockSamples(const T* row) : row_(row) {}
  T operator[](int k) const { return row_[k]; }

 private:
  const T* row_;
};

template <int n>
class BlockSamples<std::uint8_t, n> {
 public:
  explicit BlockSamples(const std::uint8_t* row) {
    for (int q = 0; q < n / 8; ++q) std::memcpy(&word_[q], row + 8 * q, 8);
  }
  std::uint8_t operator[](int k) const { return std::uint8_t(word_[k / 8] >> (8 * (k % 8))); }

 private:
  static_assert(std::endian::native == std::endian::little);
  static_assert(n % 8 == 0, "8-bit blocks are whole words");
  std::uint64_t word_[n / 8];
};

// The merged value of each sample of one row: each frame adds a table entry {w, w·X}
// times {1, 1/Δt} to the sample's sums (Σw, Σw·X/Δt), and the value is their quotient;
// a sample without weight goes to `weightless(i)`. With SSE2, two samples share a
// register and a block of samples is summed at once: a single sum would wait on its own
// previous add for every frame (the add's latency, not the loads, bounds a one-sample
// loop). The quotients are taken from the registers, so no sums go through memory. One
// table load per sample and frame is then the bound. Gathers (AVX2, AVX-512), byte-plane
// lookups (AVX-512 VBMI), skipping weightless blocks and two-frame tables were tried and
// are not faster, or not by enough for what they cost (docs/benchmarks.md, "Trials
// behind the code").
template <class T, int period>
struct SampleSums {
  const T* const* rows;      // per frame
  const float* pair_scale;   // per frame: 1, 1 / Δt, 1, 1 / Δt
  int frames;
  std::size_t last;          // the largest table index
  const float* const* tables;  // per sample position mod `period`

  const float* at(const float* table, T sample) const {
    std::size_t z = sample;
    if constexpr (sizeof(T) > 1) z = std::min(z, last);  // 8-bit samples are always in the table
    return table + 2 * z;
  }

  template <class Weightless>
  void scalar(int i, float* out, Weightless& weightless) const {
    const float* t = tables[i % period];
    float w = 0;
    float wx = 0;
    for (int j = 0; j < frames; ++j) {
      const float* e = at(t, rows[j][i]);
      w += e[0];
      wx += e[1] * pair_scale[4 * j + 1];
    }
    quotient(i, w, wx, out, weightless);
  }

  template <class Weightless>
  static void quotient(int i, float w, float wx, float* out, Weightless& weightless) {
    if (w > 0) {
      out[i] = wx / w;
    } else {
      weightless(i);
    }
  }

  // Samples [0, count) into out[0, count).
  template <class Weightless>
  void run(int count, float* out, Weightless&& weightless) const {
    int i = 0;
#if defined(__SSE2__)
    // Blocks of whole periods, so that the k-th sample of every block has the same table.
    // 8-bit: 24 samples (8 colour pixels) or 16, which spreads a block's setup and its
    // divisions over twice the samples of 12; wider samples, which take a register each,
    // spill at that size.
    constexpr int kBlock = sizeof(T) == 1 ? (period == 3 ? 24 : 16) : (period == 3 ? 12 : 8);
    constexpr int kPairs = kBlock / 2;
    for (; i + kBlock <= count; i += kBlock) {
      __m128 acc[kPairs];
#pragma GCC unroll 16
      for (int k = 0; k < kPairs; ++k) acc[k] = _mm_setzero_ps();
      for (int j = 0; j < frames; ++j) {
        const T* r = rows[j] + i;  // one base register, constant offsets
        const __m128 scale = _mm_loadu_ps(pair_scale + 4 * j);
        const BlockSamples<T, kBlock> b(r);
#pragma GCC unroll 16
        for (int k = 0; k < kPairs; ++k) {
          const auto* lo = reinterpret_cast<const __m64*>(at(tables[(2 * k) % period], b[2 * k]));
          const auto* hi = reinterpret_cast<const __m64*>(at(tables[(2 * k + 1) % period], b[2 * k + 1]));
          const __m128 e = _mm_loadh_pi(_mm_loadl_pi(_mm_setzero_ps(), lo), hi);
          acc[k] = _mm_add_ps(acc[k], _mm_mul_ps(e, scale));
        }
      }
      // Four quotients per division; a group with a weightless sample goes the scalar way.
#pragma GCC unroll 8
      for (int q = 0; q < kPairs / 2; ++q) {
        const __m128 sum_w = _mm_shuffle_ps(acc[2 * q], acc[2 * q + 1], _MM_SHUFFLE(2, 0, 2, 0));
        const __m128 sum = _mm_shuffle_ps(acc[2 * q], acc[2 * q + 1], _MM_SHUFFLE(3, 1, 3, 1));
        if (_mm_movemask_ps(_mm_cmpgt_ps(sum_w, _mm_setzero_ps())) == 0xF) {
          _mm_storeu_ps(out + i + 4 * q, _mm_div_ps(sum, sum_w));
        } else {
          alignas(16) float w[4], s[4];
          _mm_store_ps(w, sum_w);
          _mm_store_ps(s, sum);
          for (int k = 0; k < 4; ++k) quotient(i + 4 * q + k, w[k], s[k], out, weightless);
        }
      }
    }
#endif
    for (; i < count; ++i) scalar(i, out, weightless);
  }
};

// Merges rows [y0, y1). Channels: NC = 3 colour, NC = 1 mono (channel 0) or, with
// `raw`, a CFA mosaic whose channel follows the site. The fallback is taken only for the
// rare samples that had no weight.
template <class T, int NC, bool raw>
Counts merge_rows(const Job& job, int y0, int y1, cv::Mat& out, cv::Mat& mask) {
  const int n = static_cast<int>(job.frames.size());
  const int cols = job.frames[0]->cols;
  const int samples = cols * NC;
  const int last = job.levels - 1;
  std::vector<const T*> rows(n);
  std::vector<float> grey(NC == 1 && !raw ? cols : 0);  // mono: the value before it is spread to B, G, R
  Counts counts;
  for (int y = y0; y < y1; ++y) {
    for (int j = 0; j < n; ++j) rows[j] = job.frames[j]->ptr<T>(y);
    // Table per sample position mod NC (colour) or per site parity (CFA).
    constexpr int kPeriod = NC == 3 ? 3 : (raw ? 2 : 1);
    const float* tables[kPeriod];
    for (int k = 0; k < kPeriod; ++k) {
      const int channel = raw ? job.colour[y & 1][k] : k;
      tables[k] = job.table + 2 * std::size_t(channel) * job.levels;
    }
    const SampleSums<T, kPeriod> frame_sums{rows.data(), job.pair_scale.data(), n, std::size_t(last), tables};

    float* o = (NC == 3 || raw) ? out.ptr<float>(y) : grey.data();
    std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    std::fill(m, m + cols, std::uint8_t{0});
    bool flagged = false;
    frame_sums.run(samples, o, [&](int i) {
      const int channel = raw ? job.colour[y & 1][i & 1] : (NC == 3 ? i % 3 : 0);
      o[i] = fallback(job, rows.data(), i, channel, m[i / NC]);
      flagged = true;
    });
    if constexpr (NC == 1 && !raw) {
      float* rgb = out.ptr<float>(y);
      for (int x = 0; x < cols; ++x) rgb[3 * x] = rgb[3 * x + 1] = rgb[3 * x + 2] = grey[x];
    }
    if (flagged) {
      for (int x = 0; x < cols; ++x) {
        counts.clipped += (m[x] & kHdrClipped) != 0;
        counts.dark += (m[x] & kHdrDark) != 0;
      }
    }
  }
  return counts;
}

using RowsFn = Counts (*)(const Job&, int, int, cv::Mat&, cv::Mat&);

RowsFn pick_kernel(int depth, int channels, bool raw) {
  if (depth == CV_8U) {
    if (raw) return merge_rows<std::uint8_t, 1, true>;
    return channels == 3 ? merge_rows<std::uint8_t, 3, false> : merge_rows<std::uint8_t, 1, false>;
  }
  if (raw) return merge_rows<std::uint16_t, 1, true>;
  return channels == 3 ? merge_rows<std::uint16_t, 3, false> : merge_rows<std::uint16_t, 1, false>;
}

}  // namespace

HdrMerger::HdrMerger(ResponseCurve curve, const HdrOptions& options)
    : curve_(std::move(curve)), cfa_(options.cfa), threads_(options.threads) {
  const bool snr = options.merge_weight == MergeWeight::kSnr;
  const SensorLevels& lv = curve_.levels();
  levels_ = lv.max_value() + 2;  // the extra entry stands for values beyond bit_depth: saturated
  exposure_.resize(std::size_t(curve_.channels()) * levels_);
  table_.resize(2 * exposure_.size());
  for (int c = 0; c < curve_.channels(); ++c) {
    for (int z = 0; z < levels_; ++z) {
      const double zz = z;
      const double x = curve_.exposure(c, zz);
      const double w = z > lv.max_value() ? 0.0 : hat_weight(zz, lv) * (snr ? x : 1.0);
      const std::size_t i = std::size_t(c) * levels_ + z;
      table_[2 * i] = float(w);
      table_[2 * i + 1] = float(w * x);
      exposure_[i] = float(x);
    }
  }
}

HdrImage HdrMerger::merge(const std::vector<BracketFrame>& frames) const {
  const std::vector<BracketFrame> sorted = sorted_bracket(frames);
  const cv::Mat& first = sorted[0].image;
  const bool raw = cfa_ != CfaPattern::kNone;
  const int bits = container_bits(first);
  if (curve_.levels().bit_depth > bits) {
    throw Error(ErrorCode::kInvalidInput, "the response is for " + std::to_string(curve_.levels().bit_depth) +
                                              "-bit data but the frames are " + std::to_string(bits) + "-bit");
  }
  if (raw && first.channels() != 1) {
    throw Error(ErrorCode::kInvalidInput, "cfa is set but the frames have " + std::to_string(first.channels()) +
                                              " channels, not one");
  }
  const int needed = raw ? 3 : first.channels();
  if (curve_.channels() != needed) {
    throw Error(ErrorCode::kInvalidInput, "the response has " + std::to_string(curve_.channels()) +
                                              " channels but the frames need " + std::to_string(needed));
  }
  if (raw && (first.rows < 2 || first.cols < 2)) {
    throw Error(ErrorCode::kInvalidInput, "a CFA mosaic needs at least 2 x 2 pixels");
  }

  Job job;
  for (const BracketFrame& f : sorted) {
    job.frames.push_back(&f.image);
    const double inv = 1e6 / f.exposure_us;
    if (!(inv <= kMaxInverseExposure)) {
      throw Error(ErrorCode::kInvalidInput, f.name + ": exposure_us " + std::to_string(f.exposure_us) + " is too short");
    }
    job.inv_dt.push_back(float(inv));
    job.pair_scale.insert(job.pair_scale.end(), {1.0F, float(inv), 1.0F, float(inv)});
  }
  job.table = table_.data();
  job.exposure = exposure_.data();
  job.levels = levels_;
  job.black = float(curve_.levels().black_level);
  job.saturation = float(curve_.levels().saturation_level);
  if (raw) {
    for (int y = 0; y < 2; ++y) {
      for (int x = 0; x < 2; ++x) job.colour[y][x] = cfa_colour(cfa_, y, x);
    }
  }

  HdrImage result;
  cv::Mat out(first.size(), raw ? CV_32FC1 : CV_32FC3);
  result.mask.create(first.size(), CV_8UC1);
  const RowsFn kernel = pick_kernel(first.depth(), first.channels(), raw);

  const int rows = first.rows;
  // Bands of rows on OpenCV's pool (TBB here), whose threads persist: a thread started
  // per merge is a noticeable share of a small merge. With all cores (threads 0) there
  // are more bands than threads, handed out as threads come free, so one that loses its
  // core for a while (a shared host, the live compositor beside a rebuild) holds up an
  // eighth of the merge, not half. A set thread count is that many bands, so that no
  // more run at once.
  constexpr int kBandsPerCore = 8;
  const int cores = static_cast<int>(std::max(1U, std::thread::hardware_concurrency()));
  const int bands = std::clamp(threads_ > 0 ? threads_ : cores * kBandsPerCore, 1, std::max(1, rows));
  std::vector<Counts> counts(bands);
  cv::parallel_for_(
      cv::Range(0, bands),
      [&](const cv::Range& range) {
        for (int b = range.start; b < range.end; ++b) {
          const int y0 = static_cast<int>(std::int64_t(rows) * b / bands);
          const int y1 = static_cast<int>(std::int64_t(rows) * (b + 1) / bands);
          counts[b] = kernel(job, y0, y1, out, result.mask);
        }
      },
      bands);
  for (const Counts& c : counts) {
    result.clipped_pixels += c.clipped;
    result.dark_pixels += c.dark;
  }

  if (raw) {
    result.radiance = demosaic_bilinear(out, cfa_);
    // An interpolated pixel inherits the flags of the sites it was made from, bit by bit
    // (a dilation is a max, not an or).
    cv::Mat combined = cv::Mat::zeros(result.mask.size(), CV_8UC1);
    for (const std::uint8_t bit : {std::uint8_t{kHdrClipped}, std::uint8_t{kHdrDark}}) {
      cv::Mat plane = (result.mask & bit);
      cv::dilate(plane, plane, cv::Mat::ones(3, 3, CV_8U));
      combined |= plane;
    }
    result.mask = combined;
    result.clipped_pixels = static_cast<std::size_t>(cv::countNonZero(result.mask & kHdrClipped));
    result.dark_pixels = static_cast<std::size_t>(cv::countNonZero(result.mask & kHdrDark));
  } else {
    result.radiance = out;
  }
  return result;
}

HdrImage merge_bracket(const std::vector<BracketFrame>& frames, const ResponseCurve& curve,
                       const HdrOptions& options) {
  return HdrMerger(curve, options).merge(frames);
}

}  // namespace omnilux
