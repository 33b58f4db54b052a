#pragma once
// Shared set-up of the linear_pcg tests (test_linear_pcg.cpp, test_linear_gmg.cpp):
// the LinearProblem of a pmb_fixture Plate, and the quench-like notched plate of
// the multigrid tests and benchmarks.
#include <cmath>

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

}  // namespace pmbtest
