// Cost of the per-step crack-tip search (crack::TipFinder, the union-find behind
// time.analysis_seconds in steps where bonds broke) on a paper-scale plate.
//
//   bench_crack_tip [--repeat R]                      synthetic cracks, 405k nodes
//   bench_crack_tip --raw FILE NX NY DX [--repeat R]  a damage field written as NX*NY
//                                                     doubles (node n = j*NX + i)
//
// The synthetic fields are those of docs/performance.md: an oscillating crack band
// (wavelength 5.7 mm, amplitude 0.3 mm, 3 cells thick, damage 0.45) from the notch
// to x_tip, a Y-branch, and isolated damaged nodes scattered over the plate
// (1 in 2000). Prints the tip (x, y, damaged nodes, to 17 digits: a change of the
// search must leave it the same), the time of the first search and the mean of
// the searches after it (--repeat).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

#include "crack_analysis.hpp"
#include "grid/grid.hpp"

using namespace peritherm;
using clk = std::chrono::steady_clock;

namespace {

double seconds_since(clk::time_point t0) { return std::chrono::duration<double>(clk::now() - t0).count(); }

// The first search of a fresh process (its buffers' first touch) and the mean of
// `repeat` searches after it.
void report(const char* name, const Grid& g, const std::vector<double>& D, int repeat) {
  crack::TipFinder finder;  // as CrackAnalysis::on_step searches: one finder for the whole run
  auto t0 = clk::now();
  crack::Tip t = finder(g, D, 0.35);
  const double first = seconds_since(t0);
  t0 = clk::now();
  for (int r = 0; r < repeat; ++r) t = finder(g, D, 0.35);
  const double mean = seconds_since(t0) / repeat;
  std::printf("| %s | %zu | %zu | %.17g | %.17g | %.3f | %.3f |\n", name, g.size(), t.damaged_nodes, t.x, t.y,
              1e3 * first, 1e3 * mean);
}

}  // namespace

int main(int argc, char** argv) {
  int repeat = 20;
  std::string raw;
  int rnx = 0, rny = 0;
  double rdx = 0;
  for (int a = 1; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::atoi(argv[++a]);
    else if (!std::strcmp(argv[a], "--raw") && a + 4 < argc) {
      raw = argv[++a];
      rnx = std::atoi(argv[++a]);
      rny = std::atoi(argv[++a]);
      rdx = std::atof(argv[++a]);
    } else {
      std::fprintf(stderr, "usage: bench_crack_tip [--repeat R] [--raw FILE NX NY DX]\n");
      return 2;
    }
  }
  if (repeat < 1) {
    std::fprintf(stderr, "bench_crack_tip: --repeat must be >= 1\n");
    return 2;
  }
  std::printf("| field | nodes | damaged nodes | tip x (m) | tip y (m) | first search (ms) | then (ms) |\n"
              "|---|---:|---:|---:|---:|---:|---:|\n");
  if (!raw.empty()) {
    if (rnx < 1 || rny < 1 || !(rdx > 0)) {
      std::fprintf(stderr, "bench_crack_tip: --raw needs NX, NY >= 1 and DX > 0\n");
      return 2;
    }
    const Grid g = Grid::rectangle(rnx * rdx, rny * rdx, rdx, 0.0, -0.5 * rny * rdx);
    if (g.nx != rnx || g.ny != rny) {
      std::fprintf(stderr, "bench_crack_tip: grid %d x %d, expected %d x %d\n", g.nx, g.ny, rnx, rny);
      return 1;
    }
    std::vector<double> D(g.size());
    std::ifstream in(raw, std::ios::binary);
    if (!in.read(reinterpret_cast<char*>(D.data()), static_cast<std::streamsize>(sizeof(double) * D.size()))) {
      std::fprintf(stderr, "bench_crack_tip: %s does not hold %zu doubles\n", raw.c_str(), D.size());
      return 1;
    }
    report(raw.c_str(), g, D, repeat);
    return 0;
  }
  const double dx = 0.2e-3 / 6, L = 30e-3, w = 15e-3;
  const Grid g = Grid::rectangle(L, w, dx, 0.0, -w / 2);
  std::srand(12345);
  for (double x_tip : {5e-3, 20e-3}) {
    std::vector<double> D(g.size(), 0.0);
    for (std::size_t n = 0; n < D.size(); ++n)
      if (std::rand() % 2000 == 0) D[n] = 0.4;
    for (int i = 0; i < g.nx && g.x(i) <= x_tip; ++i) {
      const double yc = 0.3e-3 * std::sin(2 * M_PI * g.x(i) / 5.7e-3);
      for (int j = 0; j < g.ny; ++j) {
        const double y = g.y(j);
        if (std::abs(y - yc) <= 1.5 * dx) D[g.index(i, j)] = 0.45;
        // a Y-branch from x = 3 mm: a second arm drifting up
        if (g.x(i) > 3e-3 && std::abs(y - yc - 0.2 * (g.x(i) - 3e-3)) <= 1.5 * dx) D[g.index(i, j)] = 0.45;
      }
    }
    char name[64];
    std::snprintf(name, sizeof name, "synthetic, tip at %.0f mm", x_tip * 1e3);
    report(name, g, D, repeat);
  }
  return 0;
}
