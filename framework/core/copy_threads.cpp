#include "core/copy_threads.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>

namespace peritherm {

namespace {
constexpr std::size_t kSerial = std::size_t(1) << 20;

// f(a, b) -> bool on the parts [a, b) of [0, bytes): whole 64-byte lines (the last takes the rest),
// at most one a thread, each on its own thread; one part [0, bytes) below kSerial, with one thread or
// inside a parallel region. True if every part's f was.
template <class F>
bool on_parts(std::size_t bytes, F&& f) {
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  if (bytes < kSerial || threads <= 1) return f(std::size_t(0), bytes);
  const std::size_t lines = (bytes + 63) / 64;
  const int parts = static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(threads), lines));
  const std::size_t per = (lines + parts - 1) / parts * 64;
  bool all = true;
#pragma omp parallel for schedule(static) num_threads(parts) reduction(&& : all)
  for (int p = 0; p < parts; ++p) {
    const std::size_t a = std::min(bytes, static_cast<std::size_t>(p) * per);
    all = all && f(a, std::min(bytes, a + per));
  }
  return all;
}
}  // namespace

void copy_on_threads(void* dst, const void* src, std::size_t bytes) {
  auto* d = static_cast<unsigned char*>(dst);
  const auto* s = static_cast<const unsigned char*>(src);
  on_parts(bytes, [&](std::size_t a, std::size_t b) {
    if (b > a) std::memcpy(d + a, s + a, b - a);
    return true;
  });
}

bool equal_on_threads(const void* x, const void* y, std::size_t bytes) {
  const auto* u = static_cast<const unsigned char*>(x);
  const auto* v = static_cast<const unsigned char*>(y);
  return on_parts(bytes, [&](std::size_t a, std::size_t b) { return b <= a || std::memcmp(u + a, v + a, b - a) == 0; });
}

bool finite_on_threads(const double* x, std::size_t n) {
  return on_parts(sizeof(double) * n, [&](std::size_t a, std::size_t b) {
    bool ok = true;  // one branch-free pass over the part (the parts are whole doubles: 64-byte lines)
    for (std::size_t i = a / sizeof(double); i < b / sizeof(double); ++i) ok &= std::fabs(x[i]) < HUGE_VAL;
    return ok;
  });
}

}  // namespace peritherm
