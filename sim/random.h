// Counter-based random numbers: every value is a pure function of (seed, stream,
// index), so a render is the same for a seed whatever the number of threads and the
// order they run in, and any pixel's noise can be recomputed alone.
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <utility>

namespace omnilux::sim {

// SplitMix64's finaliser (Steele, Lea & Flood 2014): a bijective 64-bit mix.
constexpr std::uint64_t mix(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

constexpr std::uint64_t hash(std::uint64_t a, std::uint64_t b) { return mix(mix(a) ^ (b * 0xD6E8FEB86659FD93ull)); }
constexpr std::uint64_t hash(std::uint64_t a, std::uint64_t b, std::uint64_t c) { return hash(hash(a, b), c); }

// Uniform in [0, 1) with 53 random bits.
constexpr double to_unit(std::uint64_t bits) { return static_cast<double>(bits >> 11) * 0x1.0p-53; }

// A stream of values for one key: draw k gives the same value every time.
class RandomStream {
 public:
  constexpr explicit RandomStream(std::uint64_t key) : key_(key) {}
  constexpr std::uint64_t bits(std::uint64_t k) const { return hash(key_, k); }
  constexpr double uniform(std::uint64_t k) const { return to_unit(bits(k)); }
  double uniform(std::uint64_t k, double lo, double hi) const { return lo + (hi - lo) * uniform(k); }
  // Standard normal by Box–Muller from draws 2k and 2k + 1.
  double normal(std::uint64_t k) const {
    const double u1 = 1.0 - uniform(2 * k);  // in (0, 1]: log stays finite
    const double u2 = uniform(2 * k + 1);
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }
  // Two independent standard normals (both outputs of Box–Muller) from draws 2k, 2k + 1.
  std::pair<double, double> normal_pair(std::uint64_t k) const {
    const double u1 = 1.0 - uniform(2 * k);
    const double u2 = uniform(2 * k + 1);
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double phi = 2.0 * std::numbers::pi * u2;
    return {r * std::cos(phi), r * std::sin(phi)};
  }
  // An integer in [0, n), n > 0.
  std::uint64_t below(std::uint64_t k, std::uint64_t n) const {
    return static_cast<std::uint64_t>(uniform(k) * static_cast<double>(n)) % n;
  }

 private:
  std::uint64_t key_;
};

}  // namespace omnilux::sim
