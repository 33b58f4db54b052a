#include "core/copy_threads.hpp"

#include <omp.h>

#include <algorithm>
#include <cstring>

namespace peritherm {

void copy_on_threads(void* dst, const void* src, std::size_t bytes) {
  constexpr std::size_t kSerial = std::size_t(1) << 20;
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  if (bytes < kSerial || threads <= 1) {
    if (bytes) std::memcpy(dst, src, bytes);
    return;
  }
  // parts of whole 64-byte lines (the last takes the rest), at most one a thread
  const std::size_t lines = (bytes + 63) / 64;
  const int parts = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(threads), lines));
  const std::size_t per = (lines + parts - 1) / parts * 64;
  auto* d = static_cast<unsigned char*>(dst);
  const auto* s = static_cast<const unsigned char*>(src);
#pragma omp parallel for schedule(static) num_threads(parts)
  for (int p = 0; p < parts; ++p) {
    const std::size_t a = std::min(bytes, static_cast<std::size_t>(p) * per);
    const std::size_t b = std::min(bytes, a + per);
    if (b > a) std::memcpy(d + a, s + a, b - a);
  }
}

}  // namespace peritherm
