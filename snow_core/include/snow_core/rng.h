#pragma once
/// @file rng.h
/// @brief Counter-seeded random streams: one independent stream per (seed, stage, package), so a
/// run is reproducible for a seed whatever the thread count (docs/design.md "Conventions").

#include <cmath>
#include <cstdint>

namespace snow {

/// SplitMix64 finaliser: a bijective 64-bit mixer, used to derive stream seeds.
inline uint64_t splitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

/// xoshiro256** generator. Small (32 bytes), so every package owns its own stream.
class Rng {
 public:
  Rng() : Rng(0, 0, 0) {}
  /// The stream of package @a id in stage @a stage of a run with seed @a seed.
  Rng(uint64_t seed, uint64_t stage, uint64_t id) {
    uint64_t h = splitMix64(splitMix64(splitMix64(seed) ^ stage) ^ id);
    for (auto& w : s_) w = h = splitMix64(h);
  }
  uint64_t next() {
    const uint64_t r = rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return r;
  }
  /// Uniform in [0, 1).
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }
  /// Uniform in [a, b).
  double uniform(double a, double b) { return a + (b - a) * uniform(); }
  /// Standard normal (Box-Muller, one value per call).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  static uint64_t rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
};

}  // namespace snow
