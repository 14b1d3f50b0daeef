// Two lanes of doubles and of 64-bit integers, for the learners' SIMD maths
// (GCC's and Clang's vector extensions: SSE2 on x86-64, NEON on arm64,
// scalar code elsewhere). Internal to the learn module.
#pragma once

#include <cstdint>
#include <cstring>

namespace keepout {

using V2d = double __attribute__((vector_size(16)));
using V2i = std::int64_t __attribute__((vector_size(16)));

// two neighbouring doubles of a Param (16-byte aligned: Param is 32)
inline V2d load2(const double* p) {
  V2d v;
  std::memcpy(&v, __builtin_assume_aligned(p, 16), sizeof v);
  return v;
}
inline void store2(double* p, V2d v) { std::memcpy(__builtin_assume_aligned(p, 16), &v, sizeof v); }

}  // namespace keepout
