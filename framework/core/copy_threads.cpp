#include "core/copy_threads.hpp"

#include <omp.h>

#include <algorithm>
#include <cstring>

namespace peritherm {

namespace {
constexpr std::size_t kSerial = std::size_t(1) << 20;

// How many parts of whole 64-byte lines (the last takes the rest) and their size: at most one a
// thread; 1 below kSerial, with one thread or inside a parallel region.
int parts_of(std::size_t bytes, std::size_t& per) {
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  if (bytes < kSerial || threads <= 1) {
    per = bytes;
    return 1;
  }
  const std::size_t lines = (bytes + 63) / 64;
  const int parts = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(threads), lines));
  per = (lines + parts - 1) / parts * 64;
  return parts;
}
}  // namespace

void copy_on_threads(void* dst, const void* src, std::size_t bytes) {
  std::size_t per = 0;
  const int parts = parts_of(bytes, per);
  auto* d = static_cast<unsigned char*>(dst);
  const auto* s = static_cast<const unsigned char*>(src);
  if (parts == 1) {
    if (bytes) std::memcpy(d, s, bytes);
    return;
  }
#pragma omp parallel for schedule(static) num_threads(parts)
  for (int p = 0; p < parts; ++p) {
    const std::size_t a = std::min(bytes, static_cast<std::size_t>(p) * per);
    const std::size_t b = std::min(bytes, a + per);
    if (b > a) std::memcpy(d + a, s + a, b - a);
  }
}

bool equal_on_threads(const void* x, const void* y, std::size_t bytes) {
  std::size_t per = 0;
  const int parts = parts_of(bytes, per);
  const auto* u = static_cast<const unsigned char*>(x);
  const auto* v = static_cast<const unsigned char*>(y);
  if (parts == 1) return bytes == 0 || std::memcmp(u, v, bytes) == 0;
  bool same = true;
#pragma omp parallel for schedule(static) num_threads(parts) reduction(&& : same)
  for (int p = 0; p < parts; ++p) {
    const std::size_t a = std::min(bytes, static_cast<std::size_t>(p) * per);
    const std::size_t b = std::min(bytes, a + per);
    same = same && (b <= a || std::memcmp(u + a, v + a, b - a) == 0);
  }
  return same;
}

}  // namespace peritherm
