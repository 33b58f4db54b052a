#pragma once
// Shared set-up of the linear_pcg tests (test_linear_pcg.cpp, test_linear_gmg.cpp):
// the LinearProblem of a pmb_fixture Plate, and the quench-like notched plate of
// the multigrid tests and benchmarks.
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "linear_pcg.hpp"
#include "pmb_fixture.hpp"

namespace pmbtest {

inline peritherm::linear::LinearProblem problem(const Plate& p) {
  return peritherm::linear::LinearProblem{p.g, p.st, p.mat, p.bonds, p.T, p.fixed, p.T_ref};
}

// The quench-like plate of the AMG tests and the benchmark: cold left third
// (front at L/3, 160 K), fixed right sixth, 45-degree 1 mm notch.
inline void quench_like(Plate& p, double L) {
  for (std::size_t n = 0; n < p.N(); ++n) {
    const double x = p.g.xn(n);
    p.T[n] = p.T_ref - 160.0 / (1 + std::exp((x - L / 3) / 0.5e-3));
    p.fixed[n] = x > L * 5 / 6;
  }
  cut_bonds_crossing(p.g, p.st, p.bonds, 0.0, 0.01e-3, 1.0e-3, 1.01e-3);
  p.prepare();
}

// The 18 x 9 mm quench-like plate (3 multigrid levels): solve with options o (eps_cg 1e-10), then
// for each crack of `cuts` (x0, y0, x1, y1: the bonds crossing the segment cut, K changes) solve
// again; the answer and the solver's counters. The lag tests' scene (amg_lag, gmg_lag, amg fp32).
struct CrackCut {
  double x0, y0, x1, y1;
};
inline std::vector<double> solve_through_cuts(peritherm::linear::LinearPcgOptions o, const std::vector<CrackCut>& cuts,
                                              peritherm::linear::LinearPcgStats& st) {
  const double L = 18e-3;
  Plate p(L, L / 2, 0.4e-3, 4, 0.0, -L / 4);
  quench_like(p, L);
  o.eps_cg = 1e-10;
  peritherm::linear::LinearPcgSolver s{o};
  std::vector<double> u(2 * p.N());
  p.model->thermal_expansion_guess(u);
  REQUIRE(s.solve(*p.model, u, problem(p)).converged);
  for (const CrackCut& c : cuts) {
    cut_bonds_crossing(p.g, p.st, p.bonds, c.x0, c.y0, c.x1, c.y1);
    p.prepare();
    REQUIRE(s.solve(*p.model, u, problem(p)).converged);
  }
  st = s.stats();
  return u;
}

// the 4 mm crack of the lag tests (nodes keep their bonds: the same unknowns)
inline const CrackCut kLagCrack{1.0e-3, 1.01e-3, 5.0e-3, 1.21e-3};

}  // namespace pmbtest
