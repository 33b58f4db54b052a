// CPU mechanics throughput: PMB force evaluation (bonds per second per core)
// at 1 and 2 threads, and NCG iteration rate, on quench-like plates of about
// 100k and 400k nodes (m = 6; delta = 0.4 mm and 0.2 mm, 30 mm x 15 mm).
//
//   bench_mechanics [--quick] [--threads 1,2] [--iterations N]
//
// A bond here is one (node, offset) evaluation of Eq. 7 (each pair is
// evaluated from both ends, as the kernel does).
#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "grid/grid.hpp"
#include "ncg_solver.hpp"
#include "pmb_model.hpp"
#include "run/material.hpp"

using namespace peritherm;
using clk = std::chrono::steady_clock;

static double seconds_since(clk::time_point t) { return std::chrono::duration<double>(clk::now() - t).count(); }

int main(int argc, char** argv) {
  bool quick = false;
  std::vector<int> threads = {1, 2};
  long ncg_iters = 20;
  for (int a = 1; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--quick")) quick = true;
    else if (!std::strcmp(argv[a], "--iterations") && a + 1 < argc) ncg_iters = std::atol(argv[++a]);
    else if (!std::strcmp(argv[a], "--threads") && a + 1 < argc) {
      threads.clear();
      std::string s = argv[++a];
      for (std::size_t p = 0; p < s.size();) {
        std::size_t q = s.find(',', p);
        threads.push_back(std::stoi(s.substr(p, q - p)));
        p = q == std::string::npos ? s.size() : q + 1;
      }
    } else {
      std::fprintf(stderr, "usage: bench_mechanics [--quick] [--threads 1,2] [--iterations N]\n");
      return 2;
    }
  }
  struct Case { double delta; double L, w; };
  std::vector<Case> cases = {{0.4e-3, 30e-3, 15e-3}, {0.2e-3, 30e-3, 15e-3}};
  if (quick) cases = {{0.4e-3, 10e-3, 5e-3}};
  Material mat;
  std::printf("| nodes | delta (mm) | bonds/eval | threads | force eval (ms) | bonds/s/core | NCG it/s | F evals/it |\n");
  std::printf("|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Case& c : cases) {
    const int m = 6;
    Grid g = Grid::rectangle(c.L, c.w, c.delta / m, 0.0, -c.w / 2);
    Stencil st = Stencil::build(c.delta, m);
    BondState bonds(g, st);
    const std::size_t N = g.size();
    // quench-like field: cold (135 K below the oven) left of the front at x = 10 mm,
    // a 1 mm transition; nodes more than 5 mm into the oven fixed.
    const double T_ref = 414.15, xf = 10e-3;
    std::vector<double> T(N);
    std::vector<std::uint8_t> fixed(N);
    for (std::size_t n = 0; n < N; ++n) {
      const double x = g.xn(n);
      T[n] = T_ref - 135.0 * 0.5 * (1 - std::tanh((x - xf) / 1e-3));
      fixed[n] = x > xf + 5e-3;
    }
    cut_bonds_crossing(g, st, bonds, 0.0, 0.0, 1e-3 / std::sqrt(2.0), 1e-3 / std::sqrt(2.0));  // 45 deg notch
    for (int nt : threads) {
      pmb::PmbModel model(g, st, mat, nt);
      model.prepare(T, bonds, fixed, T_ref);
      std::vector<double> u(2 * N), F(2 * N);
      model.thermal_expansion_guess(u);
      const double nb = double(model.active_bond_count());
      model.force(u, F);  // warm-up
      const int reps = quick ? 5 : (N > 200000 ? 10 : 20);
      auto t0 = clk::now();
      for (int r = 0; r < reps; ++r) model.force(u, F);
      const double tf = seconds_since(t0) / reps;
      // NCG iteration rate (paper settings) from the thermal-expansion guess
      omp_set_num_threads(nt);  // the solver's vector operations
      pmb::NcgOptions o;
      o.max_iterations = ncg_iters;
      pmb::NcgSolver ncg(o);
      auto rep = ncg.solve(model, u);
      std::printf("| %zu | %.2f | %.3g | %d | %.2f | %.3g | %.2f | %.2f |\n", N, c.delta * 1e3, nb, nt, tf * 1e3,
                  nb / tf / nt, rep.iterations / rep.seconds, double(rep.force_evaluations - 1) / rep.iterations);
      std::fflush(stdout);
    }
  }
  return 0;
}
