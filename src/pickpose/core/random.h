// pickpose/core/random.h: a deterministic random generator with its own distributions.
//
// The standard library's distributions are implementation-defined, so the same seed could give
// different scenes on another compiler. Rng (PCG32, O'Neill 2014) and its distributions are
// defined here bit for bit: the same seed gives the same numbers on every platform.
#pragma once

#include <cmath>
#include <cstdint>

namespace pickpose {

class Rng {
 public:
  explicit Rng(std::uint64_t seed = 0x853c49e6748fea9bULL, std::uint64_t stream = 0xda3e39cb94b95bdbULL) {
    state_ = 0;
    inc_ = (stream << 1u) | 1u;
    Next();
    state_ += seed;
    Next();
  }
  // Seed for item `index` of a run seeded with `seed` (e.g. scene index), independent streams.
  static Rng ForItem(std::uint64_t seed, std::uint64_t index) { return Rng(seed, index * 2 + 1); }

  std::uint32_t Next() {
    const std::uint64_t old = state_;
    state_ = old * 6364136223846793005ULL + inc_;
    const auto xorshifted = static_cast<std::uint32_t>(((old >> 18u) ^ old) >> 27u);
    const auto rot = static_cast<std::uint32_t>(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((-rot) & 31u));
  }
  // Uniform in [0, 1) with 53 random bits.
  double Uniform() {
    const std::uint64_t hi = Next() >> 5, lo = Next() >> 6;  // 27 + 26 bits
    return (static_cast<double>(hi) * 67108864.0 + static_cast<double>(lo)) / 9007199254740992.0;
  }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n) without modulo bias (Lemire's method with rejection). n > 0.
  std::uint32_t Below(std::uint32_t n) {
    std::uint64_t m = static_cast<std::uint64_t>(Next()) * n;
    auto low = static_cast<std::uint32_t>(m);
    if (low < n) {
      const std::uint32_t threshold = (-n) % n;
      while (low < threshold) {
        m = static_cast<std::uint64_t>(Next()) * n;
        low = static_cast<std::uint32_t>(m);
      }
    }
    return static_cast<std::uint32_t>(m >> 32);
  }
  // Standard normal by the Box-Muller transform (one value per call, no cached state).
  double Normal() {
    double u1 = Uniform();
    while (u1 <= 0.0) u1 = Uniform();
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  double Normal(double mean, double sigma) { return mean + sigma * Normal(); }

 private:
  std::uint64_t state_;
  std::uint64_t inc_;
};

}  // namespace pickpose
