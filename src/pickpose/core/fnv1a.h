// pickpose/core/fnv1a.h: 64-bit FNV-1a, the checksum of pickpose's binary files (PPF model
// databases; the weights files of learn/ and keypoints/ use the same function).
//
// Not cryptographic: it catches truncation and bit flips (storage faults, half-copied files), not
// tampering. Incremental: Fnv1a h; h.Add(a, n); h.Add(b, m); equals one Add over a then b.
#pragma once

#include <cstddef>
#include <cstdint>

namespace pickpose {

struct Fnv1a {
  std::uint64_t value = 1469598103934665603ULL;  // the FNV-64 offset basis
  void Add(const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) {
      value ^= p[i];
      value *= 1099511628211ULL;  // the FNV-64 prime
    }
  }
};

}  // namespace pickpose
