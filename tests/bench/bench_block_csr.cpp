// Cost of the 2x2-block sparse product y = K x (linear_pcg's K and the finest level of
// sa_amg, block_csr.hpp) on a PD-stencil matrix of the paper's plates.
//
//   bench_block_csr [NX NY M] [--repeat R]     default 450 150 6 (Fig. 5c: 67.5k nodes, m = 6)
//
// The matrix: an NX x NY grid, every node coupled to the nodes within M grid spacings
// (m = 6: 112 neighbours), each bond's block c e e^T / |xi| and the node's own block minus
// their sum (K of the linearised PMB force, docs/theory.md), 1 bond in 50 broken (its block
// left out of both rows). Prints, for Eigen's row-major product and the block forms (fp64,
// symmetric blocks; fp32 blocks), the mean time of R products after one warm-up, and whether
// the fp64 block product equals Eigen's bit for bit (it must: block_csr.hpp). Threads:
// OMP_NUM_THREADS.
#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <vector>

#include "block_csr.hpp"

using peritherm::linear::BlockCsr2;
using peritherm::linear::BlockCsr2f;
using clk = std::chrono::steady_clock;

namespace {
template <class F>
double mean_ms(int repeat, F&& f) {
  f();  // warm-up (first touch of y)
  const auto t0 = clk::now();
  for (int k = 0; k < repeat; ++k) f();
  return std::chrono::duration<double, std::milli>(clk::now() - t0).count() / repeat;
}
}  // namespace

int main(int argc, char** argv) {
  long nx = 450, ny = 150;
  int m = 6, repeat = 50;
  std::vector<const char*> pos;
  for (int a = 1; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::atoi(argv[++a]);
    else pos.push_back(argv[a]);
  }
  if (pos.size() == 3) nx = std::atol(pos[0]), ny = std::atol(pos[1]), m = std::atoi(pos[2]);
  else if (!pos.empty()) {
    std::fprintf(stderr, "usage: bench_block_csr [NX NY M] [--repeat R]\n");
    return 2;
  }
  if (nx < 1 || ny < 1 || m < 1 || repeat < 1) {
    std::fprintf(stderr, "bench_block_csr: NX, NY, M and R must be positive\n");
    return 2;
  }
  const long N = nx * ny;
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> broken(0, 49);
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(static_cast<std::size_t>(N) * 4 * (3 * m * m + 1));
  long bonds = 0;
  for (long j = 0; j < ny; ++j)
    for (long i = 0; i < nx; ++i) {
      const long n = j * nx + i;
      double a = 0, b = 0, d = 0;
      for (int dj = -m; dj <= m; ++dj)
        for (int di = -m; di <= m; ++di) {
          const int r2 = di * di + dj * dj;
          if (r2 == 0 || r2 > m * m) continue;
          const long i2 = i + di, j2 = j + dj;
          if (i2 < 0 || i2 >= nx || j2 < 0 || j2 >= ny) continue;
          const long n2 = j2 * nx + i2;
          // the bond's state from its lower-numbered end, so both rows agree
          std::mt19937 bond_rng(static_cast<unsigned>(std::min(n, n2) * 131 + std::max(n, n2)));
          if (broken(bond_rng) == 0) continue;
          const double L = std::sqrt(double(r2)), ex = di / L, ey = dj / L;
          const double xx = ex * ex / L, xy = ex * ey / L, yy = ey * ey / L;
          t.emplace_back(2 * n, 2 * n2, -xx), t.emplace_back(2 * n, 2 * n2 + 1, -xy);
          t.emplace_back(2 * n + 1, 2 * n2, -xy), t.emplace_back(2 * n + 1, 2 * n2 + 1, -yy);
          a += xx, b += xy, d += yy, ++bonds;
        }
      t.emplace_back(2 * n, 2 * n, a), t.emplace_back(2 * n, 2 * n + 1, b);
      t.emplace_back(2 * n + 1, 2 * n, b), t.emplace_back(2 * n + 1, 2 * n + 1, d);
    }
  BlockCsr2::SpMat A(2 * N, 2 * N);
  A.setFromTriplets(t.begin(), t.end());
  A.makeCompressed();
  t.clear();
  t.shrink_to_fit();
  BlockCsr2 B;
  B.assign(A);
  BlockCsr2f F;
  F.assign(A);
  Eigen::VectorXd x(2 * N), ye, yb, yf;
  std::uniform_real_distribution<double> U(-1, 1);
  for (Eigen::Index k = 0; k < x.size(); ++k) x[k] = U(rng);
  const double te = mean_ms(repeat, [&] { ye.noalias() = A * x; });
  const double tb = mean_ms(repeat, [&] { B.multiply(x, yb); });
  const double tf = mean_ms(repeat, [&] { F.multiply(x, yf); });
  long differ = 0;
  for (Eigen::Index k = 0; k < ye.size(); ++k) differ += ye[k] != yb[k];
  std::printf("bench_block_csr: %ld x %ld nodes, m = %d, %ld half-bonds (%.1f a node), %d thread(s), %d products\n",
              nx, ny, m, bonds, double(bonds) / N, omp_get_max_threads(), repeat);
  std::printf("  Eigen row-major        %8.3f ms\n", te);
  std::printf("  block fp64 (%s) %8.3f ms  (%.2fx Eigen)  entries unlike Eigen's: %ld\n",
              B.symmetric_blocks() ? "3 values" : "4 values", tb, te / tb, differ);
  std::printf("  block fp32 (%s) %8.3f ms\n", F.symmetric_blocks() ? "3 values" : "4 values", tf);
  return differ == 0 ? 0 : 1;
}
