// linear_pcg with preconditioner gmg (the geometric multigrid the GPU runs,
// plugins/solver_linear/gmg.cpp; the formulas in mechanics_pmb/gmg_law.hpp):
// the coarse operator is P^T K P of the assembled K, iterations stay flat over
// three plate sizes on a precracked elastic plate, the answer is the direct
// solve's and amg's, the cycle is symmetric positive definite (PCG converges
// on cracked plates, x^T M x > 0, M symmetric), lagging keeps the answer.
#include <catch2/catch.hpp>

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <chrono>
#include <cstdio>
#include <random>

#include "gmg.hpp"
#include "linear_pcg.hpp"
#include "linear_fixture.hpp"
#include "pmb_fixture.hpp"
#include "support/rigid_turn.hpp"

using namespace pmbtest;
using namespace peritherm::linear;

namespace {

struct Result {
  long iterations = 0;
  int levels = 0;
  double setup_s = 0, pcg_s = 0;
  std::vector<double> u;
};

Result linear_solve(Plate& p, Precond pc, double eps = 1e-9, int cycle = 2, Operator op = Operator::Assembled) {
  LinearPcgOptions o;
  o.preconditioner = pc;
  o.op = op;
  o.polish = false;
  o.eps_cg = eps;
  o.linear_rtol = 0.5;
  o.max_linear_iterations = 5000;
  o.stop_on_failure = false;
  o.gmg_cycle = cycle;
  if (cycle == 1) o.gmg_scale = 2.0, o.gmg_smoothing = 2;  // the V variant of the job file
  LinearPcgSolver s{o};
  Result r;
  r.u.assign(2 * p.N(), 0.0);
  s.solve(*p.model, r.u, problem(p));
  r.iterations = s.stats().last_pcg_iterations;
  r.levels = pc == Precond::Gmg ? s.stats().gmg_levels : s.stats().amg_levels;
  r.setup_s = s.stats().precond_seconds;
  r.pcg_s = s.stats().pcg_seconds;
  return r;
}

// The fine operator of a plate as linear_pcg hands it to the multigrid.
GmgFine fine_of(const Plate& p, LinearPcgSolver& s) {
  const std::size_t N = p.N();
  GmgFine f;
  f.nx = p.g.nx, f.ny = p.g.ny, f.K = p.st.force_count, f.W = p.bonds.words_per_node();
  f.nw = (f.K + 31) / 32;
  const int rem = f.K - 32 * (f.nw - 1);
  f.lastmask = rem >= 32 ? 0xffffffffu : ((1u << rem) - 1u);
  f.words = p.bonds.words().data();
  const auto shifts = peritherm::pmb::bond_shifts(p.st, p.g.nx);
  const auto ks = peritherm::pmb::linear_bond_stiffness(p.st, p.mat.micromodulus_c(p.st.horizon), p.g.node_volume());
  for (int k = 0; k < f.K; ++k) {
    f.shift.push_back(static_cast<int>(shifts[k]));
    f.di.push_back(p.st.offsets[k].di), f.dj.push_back(p.st.offsets[k].dj);
  }
  f.lin = ks.xx;
  f.lin.insert(f.lin.end(), ks.xy.begin(), ks.xy.end());
  f.lin.insert(f.lin.end(), ks.yy.begin(), ks.yy.end());
  f.dg.assign(3 * N, 0.0);
  f.mask.assign(2 * N, 0);
  const auto& rows = s.dof_row();
  const auto& K = s.matrix();
  for (std::size_t n = 0; n < N; ++n) {
    for (int c = 0; c < 2; ++c) {
      const long r = rows[n + c * N];
      if (r < 0) continue;
      f.mask[n + c * N] = K.coeff(r, r) != 1.0 || K.row(r).nonZeros() > 1;
    }
    double xx = 0, xy = 0, yy = 0;
    for (int k = 0; k < f.K; ++k)
      if (p.bonds.intact(n, k)) xx += ks.xx[k], xy += ks.xy[k], yy += ks.yy[k];
    if (rows[n] >= 0 || rows[n + N] >= 0) f.dg[3 * n] = xx, f.dg[3 * n + 1] = xy, f.dg[3 * n + 2] = yy;
  }
  return f;
}

}  // namespace

TEST_CASE("linear_pcg gmg: iterations flat over three plate sizes, setup times printed", "[linear_pcg][gmg]") {
  // delta 0.4 mm, m = 4 (the AMG tests' plate), 12 x 6, 24 x 12 and 48 x 24
  // mm: 16x the unknowns from the first to the last, 3 to 5 levels. The
  // W-cycle's rate does not depend on the number of levels (the V-cycle of
  // unsmoothed aggregation degrades with each level: printed), so the count
  // may grow only by rounding of the convergence history; asserted: the
  // largest plate needs at most 1.3x (+2) the smallest's (amg's bound for 4x
  // in test_linear_pcg, here for 16x), and block-Jacobi's count (which grows
  // like the plate size in grid spacings) exceeds it 3x.
  long first = 0, prev = 0;
  for (double L : {12e-3, 24e-3, 48e-3}) {
    Plate p(L, L / 2, 0.4e-3, 4, 0.0, -L / 4);
    quench_like(p, L);
    for (int cycle : {2, 1}) {
      const Result g = linear_solve(p, Precond::Gmg, 1e-9, cycle);
      std::printf("gmg %s: plate %2.0f mm, %6zu nodes, %d levels: %3ld PCG iterations, setup %.3f s, PCG %.3f s\n",
                  cycle == 1 ? "V (2 sweeps, scale 2)" : "W (defaults)", L * 1e3, p.N(), g.levels, g.iterations,
                  g.setup_s, g.pcg_s);
      if (cycle != 2) continue;
      if (first == 0) first = g.iterations;
      prev = g.iterations;
      CHECK(g.iterations > 0);
    }
  }
  CHECK(prev <= 1.3 * first + 2);
  Plate p(48e-3, 24e-3, 0.4e-3, 4, 0.0, -12e-3);
  quench_like(p, 48e-3);
  const Result bj = linear_solve(p, Precond::BlockJacobi);
  std::printf("block_jacobi: plate 48 mm: %ld PCG iterations\n", bj.iterations);
  CHECK(bj.iterations > 3 * prev);
}

TEST_CASE("linear_pcg gmg: level 1 is P^T K P of the assembled K; the cycle is symmetric positive definite",
          "[linear_pcg][gmg]") {
  Plate p(8e-3, 4e-3, 0.4e-3, 4, 0.0, -2e-3);
  quench_like(p, 8e-3);
  // a second crack, so that partial aggregates and nodes with lost bonds exist
  cut_bonds_crossing(p.g, p.st, p.bonds, 2.0e-3, -1.0e-3, 4.0e-3, 0.5e-3);
  p.prepare();
  LinearPcgOptions o;
  o.preconditioner = Precond::Jacobi;
  LinearPcgSolver s{o};
  s.setup(problem(p));
  const std::size_t N = p.N();
  GmgOptions go;
  Gmg mg(go);
  mg.setup(fine_of(p, s));
  REQUIRE(mg.levels() >= 3);
  // P0 as a dense matrix (rows: [x | y] dofs), from the prolongation of unit coarse vectors
  const auto& sh = mg.shape();
  const int a = go.aggregate;
  const long long nc = static_cast<long long>(sh[1].nx) * sh[1].ny;
  // K on [x | y] dofs (masked: rows of the unknowns with stiffness)
  const auto& rows = s.dof_row();
  const auto& K = s.matrix();
  const GmgFine f = fine_of(p, s);
  Eigen::MatrixXd Kd = Eigen::MatrixXd::Zero(2 * N, 2 * N);
  for (std::size_t i = 0; i < 2 * N; ++i) {
    if (rows[i] < 0 || !f.mask[i]) continue;
    for (std::size_t j = 0; j < 2 * N; ++j)
      if (rows[j] >= 0 && f.mask[j]) Kd(i, j) = K.coeff(rows[i], rows[j]);
  }
  // P0 from gmg_law's basis directly (the same call the setup makes)
  std::vector<double> R(9 * nc), P0(6 * N);
  for (long long J = 0; J < nc; ++J)
    peritherm::pmb::gmg::basis_fine(int(J % sh[1].nx), int(J / sh[1].nx), a, p.g.nx, p.g.ny, f.mask.data(), &R[9 * J],
                                   P0.data());
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(2 * N, 3 * nc);
  for (std::size_t n = 0; n < N; ++n) {
    const int i = int(n % p.g.nx), j = int(n / p.g.nx);
    const long long J = (j / a) * sh[1].nx + i / a;
    for (int c = 0; c < 3; ++c) P(n, 3 * J + c) = P0[6 * n + c], P(n + N, 3 * J + c) = P0[6 * n + 3 + c];
  }
  const Eigen::MatrixXd A1 = P.transpose() * Kd * P;
  const int r1 = sh[1].r, w = 2 * r1 + 1, nb = w * w;
  const auto& A = mg.op(1);
  double err = 0, scale = A1.cwiseAbs().maxCoeff();
  for (long long J = 0; J < nc; ++J)
    for (int b = 0; b < nb; ++b) {
      const int bi = b % w - r1, bj = b / w - r1;
      const int Ti = int(J % sh[1].nx) + bi, Tj = int(J / sh[1].nx) + bj;
      if (Ti < 0 || Ti >= sh[1].nx || Tj < 0 || Tj >= sh[1].ny) continue;
      const long long T = static_cast<long long>(Tj) * sh[1].nx + Ti;
      for (int c = 0; c < 3; ++c)
        for (int d = 0; d < 3; ++d) {
          double ref = A1(3 * J + c, 3 * T + d);
          if (T == J && c == d && R[9 * J + 4 * c] == 0) ref = 1.0;  // a dropped mode's unit diagonal
          err = std::max(err, std::abs(A[9 * (J * nb + b) + 3 * c + d] - ref));
        }
    }
  // and nothing of P^T K P lies beyond the block stencil's radius
  double outside = 0;
  for (long long J = 0; J < nc; ++J)
    for (long long T = 0; T < nc; ++T) {
      const long long di = T % sh[1].nx - J % sh[1].nx, dj = T / sh[1].nx - J / sh[1].nx;
      if (std::max(std::abs(di), std::abs(dj)) <= r1) continue;
      outside = std::max(outside, A1.block(3 * J, 3 * T, 3, 3).cwiseAbs().maxCoeff());
    }
  CHECK(outside == 0.0);
  std::printf("gmg: max |A1 - P^T K P| / max |P^T K P| = %.2e (%lld aggregates, radius %d)\n", err / scale, nc, r1);
  CHECK(err <= 1e-12 * scale);
  // M symmetric and positive definite on the masked space: z_i^T r_j = z_j^T r_i, r^T M r > 0
  std::mt19937 gen(7);
  std::normal_distribution<double> nd;
  std::vector<std::vector<double>> r(4, std::vector<double>(2 * N)), z(4, std::vector<double>(2 * N));
  for (int t = 0; t < 4; ++t) {
    for (std::size_t i = 0; i < 2 * N; ++i) r[t][i] = f.mask[i] ? nd(gen) : 0.0;
    mg.apply(r[t].data(), z[t].data());
    for (std::size_t i = 0; i < 2 * N; ++i)
      if (!f.mask[i]) CHECK(z[t][i] == 0.0);
  }
  for (int t = 0; t < 4; ++t) {
    double rz = 0, rr = 0;
    for (std::size_t i = 0; i < 2 * N; ++i) rz += r[t][i] * z[t][i], rr += r[t][i] * r[t][i];
    CHECK(rz > 0);
    for (int u = t + 1; u < 4; ++u) {
      double a1 = 0, a2 = 0;
      for (std::size_t i = 0; i < 2 * N; ++i) a1 += r[t][i] * z[u][i], a2 += r[u][i] * z[t][i];
      CHECK(std::abs(a1 - a2) <= 1e-10 * std::sqrt(rz * rr));
    }
  }
}

TEST_CASE("linear_pcg gmg: the answer of the direct solve and of amg; matrix_free operator alike",
          "[linear_pcg][gmg]") {
  const double L = 16e-3;
  Plate p(L, L / 2, 0.4e-3, 4, 0.0, -L / 4);
  quench_like(p, L);
  const double eps = 1e-10;
  const Result g = linear_solve(p, Precond::Gmg, eps);
  const Result gm = linear_solve(p, Precond::Gmg, eps, 1, Operator::MatrixFree);
  const Result am = linear_solve(p, Precond::Amg, eps);
  // direct: K u = b on the unknowns (u = 0 start, polish false: one linear solve)
  LinearPcgOptions o;
  o.preconditioner = Precond::Jacobi;
  LinearPcgSolver s{o};
  s.setup(problem(p));
  const std::size_t N = p.N();
  std::vector<double> b(2 * N);
  LinearPcgSolver::thermal_load(problem(p), p.model->spring_constant(), b);
  const auto& rows = s.dof_row();
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(s.matrix().rows());
  for (std::size_t i = 0; i < 2 * N; ++i)
    if (rows[i] >= 0 && s.matrix().coeff(rows[i], rows[i]) != 1.0) rhs[rows[i]] = b[i];
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
  ldlt.compute(Eigen::SparseMatrix<double>(s.matrix()));
  REQUIRE(ldlt.info() == Eigen::Success);
  const Eigen::VectorXd x = ldlt.solve(rhs);
  std::vector<double> ud(2 * N, 0.0);
  for (std::size_t i = 0; i < 2 * N; ++i)
    if (rows[i] >= 0) ud[i] = x[rows[i]];
  const double m = maxabs(ud);
  std::printf("gmg %ld, gmg matrix_free %ld, amg %ld PCG iterations; max|u_gmg - u_direct| / max|u| = %.2e, "
              "|u_gmg - u_amg| %.2e, |u_gmg - u_gmg,mf| %.2e\n",
              g.iterations, gm.iterations, am.iterations, maxdiff(g.u, ud) / m, maxdiff(g.u, am.u) / m,
              maxdiff(g.u, gm.u) / m);
  // the linear tolerance 0.5 sqrt(N_DOF) eps F_bmax against the stiffness scale: the error bound of
  // test_linear_pcg's tight-tolerance comparisons, 1e-6 of max|u| at eps 1e-10
  CHECK(maxdiff(g.u, ud) <= 1e-6 * m);
  CHECK(maxdiff(g.u, am.u) <= 1e-6 * m);
  CHECK(maxdiff(g.u, gm.u) <= 1e-6 * m);
  // same operator and preconditioner: the products differ in summation order only, which moves
  // the last iterations' residuals by rounding (measured: 28 and 30); the bound of the GPU parity
  // cases, 10 % (+5), would hide nothing here, so 10 % (+1)
  CHECK(std::abs(g.iterations - gm.iterations) <= 1 + g.iterations / 10);
}

TEST_CASE("linear_pcg gmg: converges on a cracked plate with polish, lagged hierarchy to the same answer",
          "[linear_pcg][gmg]") {
  auto run = [](int lag, peritherm::linear::LinearPcgStats& st) {
    LinearPcgOptions o;
    o.preconditioner = Precond::Gmg;
    o.gmg_lag = lag;
    o.fallback_ncg = false;
    // a 4 mm crack (K changes, nodes keep their bonds), then a long one across the cold part
    const auto u = solve_through_cuts(o, {kLagCrack, {5.0e-3, 1.21e-3, 9.0e-3, -2.0e-3}}, st);
    std::printf("gmg_lag %d: builds %ld, lagged %ld, PCG iterations %ld (last solve %ld), corrections %ld\n", lag,
                st.gmg_builds, st.gmg_lagged, st.pcg_iterations, st.last_pcg_iterations, st.corrections);
    return u;
  };
  peritherm::linear::LinearPcgStats s0, s1;
  const auto u0 = run(0, s0);
  const auto u1 = run(5, s1);
  CHECK(s0.gmg_builds == 3);
  CHECK(s1.gmg_builds == 1);
  CHECK(s1.gmg_lagged == 2);
  CHECK(s0.fallbacks == 0);
  CHECK(s1.fallbacks == 0);
  CHECK(maxdiff(u0, u1) <= 1e-6 * maxabs(u0));
}

TEST_CASE("linear_pcg gmg: parameter scan (benchmark)", "[.bench][gmg]") {
  // GMG_M (4), GMG_SIZES ("12,24"), GMG_OMEGA, GMG_NU, GMG_A, GMG_CYCLE: one linear solve each (eps 1e-9)
  auto env = [](const char* k, double d) { const char* v = std::getenv(k); return v ? std::atof(v) : d; };
  const int m = static_cast<int>(env("GMG_M", 4));
  std::vector<double> sizes;
  const char* sz = std::getenv("GMG_SIZES");
  for (std::string t : {std::string(sz ? sz : "12,24")}) {
    std::size_t p0 = 0;
    while (p0 < t.size()) {
      std::size_t q = t.find(',', p0);
      if (q == std::string::npos) q = t.size();
      sizes.push_back(std::atof(t.substr(p0, q - p0).c_str()) * 1e-3);
      p0 = q + 1;
    }
  }
  for (double L : sizes) {
    Plate p(L, L / 2, 0.4e-3, m, 0.0, -L / 4);
    quench_like(p, L);
    LinearPcgOptions o;
    o.preconditioner = Precond::Gmg;
    o.op = Operator::MatrixFree;
    o.polish = false;
    o.eps_cg = 1e-9;
    o.max_linear_iterations = 3000;
    o.stop_on_failure = false;
    o.gmg_omega = env("GMG_OMEGA", 0.8);
    o.gmg_smoothing = static_cast<int>(env("GMG_NU", 1));
    o.gmg_aggregate = static_cast<int>(env("GMG_A", 3));
    o.gmg_cycle = static_cast<int>(env("GMG_CYCLE", 2));
    o.gmg_scale = env("GMG_SCALE", 1.5);
    LinearPcgSolver s{o};
    std::vector<double> u(2 * p.N(), 0.0);
    s.solve(*p.model, u, problem(p));
    std::printf("m %d plate %3.0f mm %7zu nodes omega %.2f nu %d a %d cycle %d scale %.2f: %d levels, %4ld PCG it, setup %.3f s, "
                "PCG %.3f s\n",
                m, L * 1e3, p.N(), o.gmg_omega, o.gmg_smoothing, o.gmg_aggregate, o.gmg_cycle, o.gmg_scale, s.stats().gmg_levels,
                s.stats().last_pcg_iterations, s.stats().precond_seconds, s.stats().pcg_seconds);
  }
}

TEST_CASE("linear_pcg gmg: isolated nodes, collinear and diagonal-only bonds (mechanisms) do not stall the PCG",
          "[linear_pcg][gmg]") {
  // Node A loses every bond, B keeps only its horizontal bonds (no y stiffness: a pinned row), C
  // only its bonds along the diagonal (1, 1) (a singular 2 x 2 block with both dofs unknowns: a
  // mechanism of K, as at a grown crack). gmg must converge without the ncg fallback wherever
  // block-Jacobi does (the quick deck stalled before the smoother's near-singular blocks were
  // bounded: 74 fallbacks in 400 steps).
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  quench_like(p, 6e-3);
  const std::size_t A = p.g.index(10, 6), B = p.g.index(24, 16), C = p.g.index(14, 9);
  for (int k = 0; k < p.st.size(); ++k) {
    const auto& o = p.st.offsets[k];
    if (p.bonds.intact(A, k)) p.bonds.break_bond(A, k);
    if (p.bonds.intact(B, k) && o.dj != 0) p.bonds.break_bond(B, k);
    if (p.bonds.intact(C, k) && o.di != o.dj) p.bonds.break_bond(C, k);
  }
  p.prepare();
  long fallbacks[2] = {0, 0};
  int i = 0;
  for (Precond pc : {Precond::BlockJacobi, Precond::Gmg}) {
    LinearPcgOptions o;
    o.preconditioner = pc;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * p.N());
    p.model->thermal_expansion_guess(u);
    const double uA = u[A];
    const auto rep = s.solve(*p.model, u, problem(p));
    std::printf("%s: %s, %ld PCG iterations, %ld corrections, %ld fallbacks\n", pc == Precond::Gmg ? "gmg" : "block_jacobi",
                rep.status.c_str(), rep.iterations, s.stats().corrections, s.stats().fallbacks);
    CHECK(rep.converged);
    CHECK(u[A] == uA);
    for (double v : u) REQUIRE(std::isfinite(v));
    fallbacks[i++] = s.stats().fallbacks;
  }
  CHECK(fallbacks[1] <= fallbacks[0]);
}

// The cracked quench-like plate with nothing fixed (what active_region.mode: all gives), solved
// once by linear_pcg with preconditioner pc from the thermal-expansion guess turned rigidly by
// theta about the plate's centre (PMB forces turn with the body: the solution is the turned one),
// with fallback_ncg off: a correction that does not reduce |F| ends the solve unconverged.
static bool floating_plate_converges(Precond pc, double eps, double theta) {
  const double L = 18e-3;
  Plate p(L, L / 2, 0.4e-3, 4, 0.0, -L / 4);
  quench_like(p, L);
  std::fill(p.fixed.begin(), p.fixed.end(), 0);
  p.prepare();
  LinearPcgOptions o;
  o.preconditioner = pc;
  o.eps_cg = eps;
  o.fallback_ncg = false;
  LinearPcgSolver s{o};
  std::vector<double> u(2 * p.N());
  p.model->thermal_expansion_guess(u);
  if (theta != 0) peritherm_test::turn_rigidly(p.g, u, theta);
  const auto rep = s.solve(*p.model, u, problem(p));
  std::printf("floating plate turned by %.2f rad, %s, eps_cg %.0e: converged %d, PCG iterations %ld, corrections %ld, "
              "backtracks %ld, fallbacks %ld\n",
              theta, pc == Precond::Gmg ? "gmg" : pc == Precond::Amg ? "amg" : "block_jacobi", eps, int(rep.converged),
              s.stats().pcg_iterations, s.stats().corrections, s.stats().backtracks, s.stats().fallbacks);
  return rep.converged && s.stats().fallbacks == 0;
}

TEST_CASE("linear_pcg gmg and amg: a plate with no fixed node (rigid-body modes) converges without the ncg fallback",
          "[linear_pcg][gmg][amg]") {
  // Session 7: with active_region.mode all every gmg solve of the quick deck fell back to ncg
  // (81 of 81) until the rigid-body modes were projected out of the right-hand side and the
  // corrections. Session 18: amg (rigid-body modes in its coarse space too) did the same late in
  // Fig. 6 runs (v 0.3 w 8 from step 1438), and projects them now. Block-Jacobi converges here
  // without the projection too (measured), and with it.
  const Precond pc = GENERATE(Precond::Gmg, Precond::Amg, Precond::BlockJacobi);
  CHECK(floating_plate_converges(pc, 1e-8, 0.0));
}

TEST_CASE("linear_pcg on a floating plate turned by a finite rotation: every preconditioner converges without the "
          "ncg fallback",
          "[linear_pcg][gmg][amg]") {
  // Late in a Fig. 6 run (no fixed node) the displacements are large and the nonlinear force F(u)
  // has a growing share along the reference configuration's rotation mode; block-Jacobi fell back
  // to ncg at every step from step 1467 on the GPU (session 14), amg from step 1413-1438 on the CPU
  // (session 17). Here the start turned by 0.02 rad: without the projection all three fail
  // (measured: no correction is accepted), with it each converges in 5 corrections.
  const Precond pc = GENERATE(Precond::Gmg, Precond::Amg, Precond::BlockJacobi);
  CHECK(floating_plate_converges(pc, 1e-6, 0.02));
}
