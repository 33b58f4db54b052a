// copy_on_threads (core/copy_threads.hpp): the same bytes as std::memcpy for every size around its
// serial threshold and its part boundaries, on 1, 2, 3 and 5 threads; the bytes around the target
// untouched.
#include <catch2/catch.hpp>
#include <omp.h>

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
