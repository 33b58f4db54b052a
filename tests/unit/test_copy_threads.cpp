// copy_on_threads, equal_on_threads and finite_on_threads (core/copy_threads.hpp): the same bytes as
// std::memcpy, the same answer as std::memcmp == 0 and as a serial std::isfinite pass, for every size
// around the serial threshold and the part boundaries, on 1, 2, 3 and 5 threads; the bytes around the
// target untouched.
#include <catch2/catch.hpp>
#include <omp.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "core/copy_threads.hpp"

using namespace peritherm;

TEST_CASE("copy_on_threads copies exactly the bytes asked for", "[core][threads]") {
  const int saved = omp_get_max_threads();
  const std::size_t MiB = std::size_t(1) << 20;
  std::vector<std::size_t> sizes = {0, 1, 63, 64, 65, MiB - 1, MiB, MiB + 1, MiB + 63, 3 * MiB + 7, 6480000};
  for (int threads : {1, 2, 3, 5}) {
    omp_set_num_threads(threads);
    for (std::size_t bytes : sizes)
      for (std::size_t offset : {std::size_t(0), std::size_t(3)}) {  // an unaligned start too
        std::vector<std::uint8_t> src(bytes + 16), dst(bytes + 16, 0xA5);
        for (std::size_t i = 0; i < src.size(); ++i) src[i] = static_cast<std::uint8_t>((i * 2654435761u) >> 13);
        copy_on_threads(dst.data() + offset, src.data() + offset, bytes);
        bool same = true, guard = true;
        for (std::size_t i = 0; i < dst.size(); ++i) {
          const bool inside = i >= offset && i < offset + bytes;
          if (inside) same = same && dst[i] == src[i];
          else guard = guard && dst[i] == 0xA5;
        }
        INFO("threads " << threads << ", bytes " << bytes << ", offset " << offset);
        CHECK(same);
        CHECK(guard);
      }
  }
  omp_set_num_threads(saved);
}

TEST_CASE("equal_on_threads finds one changed byte anywhere, and nothing in equal arrays", "[core][threads]") {
  const int saved = omp_get_max_threads();
  const std::size_t MiB = std::size_t(1) << 20;
  for (int threads : {1, 2, 3, 5}) {
    omp_set_num_threads(threads);
    for (std::size_t bytes : {std::size_t(0), std::size_t(1), MiB - 1, MiB, MiB + 65, std::size_t(3240000)}) {
      std::vector<std::uint8_t> a(bytes + 1), b;
      for (std::size_t i = 0; i < a.size(); ++i) a[i] = static_cast<std::uint8_t>(i * 7 + 3);
      b = a;
      b[bytes] ^= 0xFF;  // past the compared range: must not count
      INFO("threads " << threads << ", bytes " << bytes);
      CHECK(equal_on_threads(a.data(), b.data(), bytes));
      if (bytes == 0) continue;
      // the first, the last, and bytes at and around the parts' 64-byte boundaries
      std::vector<std::size_t> at = {0, bytes - 1, bytes / 2};
      for (int p = 1; p < threads; ++p) {
        const std::size_t lines = (bytes + 63) / 64, per = (lines + threads - 1) / threads * 64;
        for (std::size_t q : {p * per - 1, p * per})
          if (q < bytes) at.push_back(q);
      }
      for (std::size_t q : at) {
        b = a;
        b[q] ^= 0x01;
        INFO("changed byte " << q);
        CHECK_FALSE(equal_on_threads(a.data(), b.data(), bytes));
      }
    }
  }
  omp_set_num_threads(saved);
}

TEST_CASE("finite_on_threads finds one NaN or infinity anywhere, and nothing in a finite array", "[core][threads]") {
  const int saved = omp_get_max_threads();
  const std::size_t kSerialDoubles = (std::size_t(1) << 20) / sizeof(double);
  const double bad[] = {std::nan(""), HUGE_VAL, -HUGE_VAL};
  for (int threads : {1, 2, 3, 5}) {
    omp_set_num_threads(threads);
    for (std::size_t n : {std::size_t(0), std::size_t(1), kSerialDoubles - 1, kSerialDoubles, kSerialDoubles + 9,
                          std::size_t(810000)}) {
      std::vector<double> x(n + 1);
      for (std::size_t i = 0; i < n; ++i) x[i] = 1e300 * ((i % 7) - 3.0);  // large, finite, both signs
      x[n] = std::nan("");  // past the checked range: must not count
      INFO("threads " << threads << ", n " << n);
      CHECK(finite_on_threads(x.data(), n));
      if (n == 0) continue;
      // the first, the last, the middle, and the doubles at and around the parts' boundaries
      std::vector<std::size_t> at = {0, n - 1, n / 2};
      const std::size_t bytes = sizeof(double) * n, lines = (bytes + 63) / 64;
      for (int p = 1; p < threads; ++p) {
        const std::size_t per = (lines + threads - 1) / threads * 64 / sizeof(double);
        for (std::size_t q : {p * per - 1, p * per})
          if (q < n) at.push_back(q);
      }
      for (std::size_t q : at)
        for (double b : bad) {
          const double keep = x[q];
          x[q] = b;
          INFO("bad value " << b << " at " << q);
          CHECK_FALSE(finite_on_threads(x.data(), n));
          x[q] = keep;
        }
    }
  }
  omp_set_num_threads(saved);
}
