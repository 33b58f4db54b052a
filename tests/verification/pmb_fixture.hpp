#pragma once
// Shared set-up for the tests/verification/test_pmb_*.cpp checks: a plate
// with its stencil, bond state, fields and a PMB model, plus an exact
// Newton solve with an Eigen sparse direct factorisation of the tangent
// (the reference the NCG solver and the classical solutions are compared to).
#include <Eigen/Sparse>
#include <Eigen/SparseLU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <vector>

#include "grid/grid.hpp"
#include "pmb_model.hpp"
#include "run/material.hpp"

namespace pmbtest {
using namespace peritherm;

struct Plate {
  Grid g;
  Stencil st;
  Material mat;
  BondState bonds;
  std::vector<double> T;
  std::vector<std::uint8_t> fixed;
  double T_ref = 400.0;
  std::unique_ptr<pmb::PmbModel> model;

  Plate(double length, double width, double delta, int m, double x0, double y0, int threads = 0)
      : g(Grid::rectangle(length, width, delta / m, x0, y0)), st(Stencil::build(delta, m)), bonds(g, st) {
    T.assign(g.size(), T_ref);
    fixed.assign(g.size(), 0);
    model = std::make_unique<pmb::PmbModel>(g, st, mat, threads);
  }
  Plate(const Plate&) = delete;
  Plate& operator=(const Plate&) = delete;
  std::size_t N() const { return g.size(); }
  void prepare() { model->prepare(T, bonds, fixed, T_ref); }
  double Fbmax() const { return model->spring_constant() * model->critical_stretch_ref() * g.node_volume(); }
};

// Largest |v_i|, and largest |a_i - b_i| (the solver comparisons' error measures).
inline double maxabs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}
inline double maxdiff(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
  return m;
}

// Tangent J = dF/du of the PMB force (Eq. 12) at u, restricted to free dofs
// (index map free[]); bond tangent c mu vf dV [e e^T/|xi| + e_s/|y| (I - e e^T)].
inline Eigen::SparseMatrix<double> tangent(const Plate& p, const std::vector<double>& u,
                                           const std::vector<long>& map, long nfree) {
  const std::size_t N = p.N();
  const double c = p.model->spring_constant(), a = p.mat.thermal_expansion, dV = p.g.node_volume();
  std::vector<Eigen::Triplet<double>> t;
  for (std::size_t n = 0; n < N; ++n) {
    if (p.fixed[n]) continue;
    for (int k = 0; k < p.st.force_count; ++k) {
      if (!p.bonds.intact(n, k)) continue;
      const auto& o = p.st.offsets[k];
      const std::size_t nb = p.bonds.neighbour(n, k);
      const double yx = o.xi_x + u[nb] - u[n], yy = o.xi_y + u[nb + N] - u[n + N];
      const double L = std::hypot(yx, yy), ex = yx / L, ey = yy / L;
      const double es = L / o.length - 1 - a * (0.5 * (p.T[n] + p.T[nb]) - p.T_ref);
      const double coef = c * o.micromodulus * o.volume_factor * dV;
      const double A = coef / o.length, B = coef * es / L;
      const double K[2][2] = {{A * ex * ex + B * (1 - ex * ex), (A - B) * ex * ey},
                              {(A - B) * ex * ey, A * ey * ey + B * (1 - ey * ey)}};
      for (int r = 0; r < 2; ++r)
        for (int q = 0; q < 2; ++q) {
          const long row = map[n + r * N];
          t.emplace_back(row, map[n + q * N], -K[r][q]);  // dF_n/du_n
          if (!p.fixed[nb]) t.emplace_back(row, map[nb + q * N], K[r][q]);  // dF_n/du_nb
        }
    }
  }
  Eigen::SparseMatrix<double> J(nfree, nfree);
  J.setFromTriplets(t.begin(), t.end());
  return J;
}

// Free-dof index map: map[dof] = row, or -1 for fixed dofs.
inline std::vector<long> free_map(const Plate& p, long& nfree) {
  const std::size_t N = p.N();
  std::vector<long> map(2 * N, -1);
  nfree = 0;
  for (int c = 0; c < 2; ++c)
    for (std::size_t n = 0; n < N; ++n)
      if (!p.fixed[n]) map[n + c * N] = nfree++;
  return map;
}

// Newton iterations with a sparse LU of the exact tangent until the update is
// at round-off level (relative 1e-8, then one more step). Returns the number of Newton steps (-1 on failure).
inline int newton_direct(Plate& p, std::vector<double>& u, int max_steps = 20) {
  long nfree = 0;
  auto map = free_map(p, nfree);
  std::vector<double> F(u.size());
  bool polished = false;
  for (int it = 0; it < max_steps; ++it) {
    p.model->force(u, F);
    Eigen::VectorXd rhs(nfree);
    for (std::size_t d = 0; d < u.size(); ++d)
      if (map[d] >= 0) rhs[map[d]] = -F[d];
    Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
    auto J = tangent(p, u, map, nfree);
    lu.compute(J);
    if (lu.info() != Eigen::Success) {
      std::fprintf(stderr, "newton_direct: SparseLU failed: %s\n", lu.lastErrorMessage().c_str());
      return -1;
    }
    Eigen::VectorXd du = lu.solve(rhs);
    double dn = 0, un = 0;
    for (std::size_t d = 0; d < u.size(); ++d)
      if (map[d] >= 0) {
        u[d] += du[map[d]];
        dn = std::max(dn, std::abs(du[map[d]]));
        un = std::max(un, std::abs(u[d]));
      }
    if (std::getenv("PMB_DEBUG")) std::fprintf(stderr, "newton %d: info %d |du| %.3e |u| %.3e\n", it, int(lu.info()), dn, un);
    // quadratic convergence reaches the round-off floor (~1e-11 relative for
    // these condition numbers) in 2-3 steps; take one more step after 1e-8.
    if (dn <= 1e-8 * un) {
      if (polished) return it + 1;
      polished = true;
    }
  }
  return -1;
}

// Solve J e = -r for the linearised error of an approximate solution u with
// residual r = F(u) (free dofs): u* ~ u + e.
inline std::vector<double> linearised_error(Plate& p, const std::vector<double>& u) {
  long nfree = 0;
  auto map = free_map(p, nfree);
  std::vector<double> F(u.size()), e(u.size(), 0.0);
  p.model->force(u, F);
  Eigen::VectorXd rhs(nfree);
  for (std::size_t d = 0; d < u.size(); ++d)
    if (map[d] >= 0) rhs[map[d]] = -F[d];
  Eigen::SparseLU<Eigen::SparseMatrix<double>> lu;
  lu.compute(tangent(p, u, map, nfree));
  Eigen::VectorXd x = lu.solve(rhs);
  for (std::size_t d = 0; d < u.size(); ++d)
    if (map[d] >= 0) e[d] = x[map[d]];
  return e;
}

}  // namespace pmbtest
