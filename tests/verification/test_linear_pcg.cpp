// linear_pcg (plugins/solver_linear) against ncg (Algorithm 1) and an Eigen
// direct Newton solve on the small notched plate of test_pmb_ncg_direct
// (non-uniform T: a cold spot entering from the left, the right part fixed,
// a 45-degree notch); the linearisation K against the PMB force; reuse of
// the preconditioner.
#include <catch2/catch.hpp>
#include <omp.h>
#include <cstdio>
#include <cstring>
#include <random>

#include "block_csr.hpp"
#include "linear_pcg.hpp"
#include "ncg_solver.hpp"
#include "linear_fixture.hpp"
#include "pmb_fixture.hpp"

using namespace pmbtest;
using peritherm::linear::LinearPcgOptions;
using peritherm::linear::LinearPcgStats;
using peritherm::linear::LinearPcgSolver;
using peritherm::linear::LinearProblem;
using peritherm::linear::Operator;
using peritherm::linear::Precond;

static void setup(Plate& p, double amplitude = 100.0) {
  for (std::size_t n = 0; n < p.N(); ++n) {
    const double x = p.g.xn(n), y = p.g.yn(n);
    p.T[n] = p.T_ref - amplitude * std::exp(-std::pow((x - 1.0e-3) / 1.2e-3, 2)) * (1 + 0.3 * y / 1.5e-3);
    p.fixed[n] = x > 5e-3;
  }
  // notch shifted off the node lattice (see test_pmb_ncg_direct)
  cut_bonds_crossing(p.g, p.st, p.bonds, 0.0, 0.01e-3, 0.8e-3, 0.81e-3);
  p.prepare();
}

TEST_CASE("linear_pcg agrees with ncg and the direct solve", "[linear_pcg][verification]") {
  // Catch runs this body once per SECTION: the references are computed once.
  static Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  static std::vector<double> ud, un;
  const std::size_t N = p.N();
  if (ud.empty()) {
    setup(p);
    ud.assign(2 * N, 0.0);
    p.model->thermal_expansion_guess(ud);
    REQUIRE(newton_direct(p, ud) > 0);
    // ncg at a tight tolerance: the faithful reference of the same problem
    un.assign(2 * N, 0.0);
    p.model->thermal_expansion_guess(un);
    pmb::NcgOptions no;
    no.eps_cg = 1e-10;
    no.eps_ls = 1e-9;
    pmb::NcgSolver ncg{no};
    auto rn = ncg.solve(*p.model, un);
    REQUIRE(rn.converged);
  }
  const double uref = maxabs(ud);

  struct Case {
    const char* name;
    Precond pc;
    Operator op;
  };
  const Case cases[] = {{"ic", Precond::IncompleteCholesky, Operator::Assembled},
                        {"amg", Precond::Amg, Operator::Assembled},
                        {"block_jacobi", Precond::BlockJacobi, Operator::Assembled},
                        {"jacobi", Precond::Jacobi, Operator::Assembled},
                        {"none", Precond::None, Operator::Assembled},
                        {"block_jacobi matrix_free", Precond::BlockJacobi, Operator::MatrixFree}};
  for (const auto& cs : cases) {
    SECTION(std::string("tight tolerance, preconditioner ") + cs.name) {
      LinearPcgOptions o;
      o.eps_cg = 1e-10;
      o.preconditioner = cs.pc;
      o.op = cs.op;
      LinearPcgSolver s{o};
      std::vector<double> u(2 * N);
      p.model->thermal_expansion_guess(u);
      auto rep = s.solve(*p.model, u, problem(p));
      REQUIRE(rep.converged);
      CHECK(rep.residual2 <= rep.tolerance2);
      std::printf("linear_pcg %-26s eps 1e-10: %5ld PCG iterations, %ld corrections, %ld F evals; "
                  "max|u-u_ncg|/max|u| = %.2e, max|u-u_direct|/max|u| = %.2e\n",
                  cs.name, rep.iterations, s.stats().last_corrections, rep.force_evaluations,
                  maxdiff(u, un) / uref, maxdiff(u, ud) / uref);
      // Both solvers stop on Eq. 13b with the same nonlinear force at
      // eps = 1e-10; ncg's error there measured 1.5e-9 (test_pmb_ncg_direct);
      // allow 1e-6 as that test does.
      CHECK(maxdiff(u, un) / uref < 1e-6);
      CHECK(maxdiff(u, ud) / uref < 1e-6);
      // The solve needs a few modified-Newton corrections (nonlinearity ~ strain
      // ~ 1e-3 per step: 1e-3^k reaches 1e-10 x F_bmax in a handful).
      CHECK(s.stats().last_corrections <= 6);
    }
  }

  SECTION("paper tolerance: error comparable with ncg's") {
    std::vector<double> u(2 * N), u2(2 * N);
    p.model->thermal_expansion_guess(u);
    u2 = u;
    LinearPcgSolver s{LinearPcgOptions{}};
    auto rep = s.solve(*p.model, u, problem(p));
    REQUIRE(rep.converged);
    pmb::NcgSolver n2{pmb::NcgOptions{}};
    auto r2 = n2.solve(*p.model, u2);
    REQUIRE(r2.converged);
    const double el = maxdiff(u, ud) / uref, en = maxdiff(u2, ud) / uref;
    std::printf("eps 5e-5: linear_pcg %ld PCG it, %ld F evals, error %.2e | ncg %ld it, %ld F evals, error %.2e\n",
                rep.iterations, rep.force_evaluations, el, r2.iterations, r2.force_evaluations, en);
    // ncg's error at the paper tolerance measured 7.8e-4 with bound 1e-2 in
    // test_pmb_ncg_direct; the same residual bound allows linear_pcg the same.
    CHECK(el < 1e-2);
    CHECK(rep.force_evaluations < r2.force_evaluations);  // the point of the plugin
  }

  SECTION("polish false: the linearised solution, residual reported with the true force") {
    LinearPcgOptions o;
    o.polish = false;
    o.eps_cg = 1e-10;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * N);
    p.model->thermal_expansion_guess(u);
    auto rep = s.solve(*p.model, u, problem(p));
    CHECK(rep.force_evaluations == 1);
    CHECK_FALSE(rep.converged);  // 1e-10 is beyond the linearisation error
    CHECK(rep.status == "linearisation_error");
    // K u = b to the linear tolerance
    std::vector<double> b(2 * N), Ku(2 * N);
    LinearPcgSolver::thermal_load(problem(p), p.model->spring_constant(), b);
    s.apply(u, Ku);
    double r2 = 0;
    for (std::size_t d = 0; d < 2 * N; ++d) r2 += (b[d] - Ku[d]) * (b[d] - Ku[d]);
    CHECK(r2 <= 0.25 * rep.tolerance2 * (1 + 1e-12));  // linear_rtol 0.5
    // Linearisation error of u: of the order of the strains (alpha dT ~ 1e-3):
    // measured below; bound 2e-2.
    const double e = maxdiff(u, ud) / uref;
    std::printf("polish false: max|u_lin-u_direct|/max|u| = %.2e, |F|^2/tol^2 = %.2e\n", e,
                rep.residual2 / rep.tolerance2);
    CHECK(e < 2e-2);
    CHECK(e > 1e-8);  // it is not the nonlinear solution
  }

  SECTION("non-finite input is reported") {
    std::vector<double> u(2 * N, 0.0);
    u[5] = NAN;
    LinearPcgSolver s{LinearPcgOptions{}};
    auto rep = s.solve(*p.model, u, problem(p));
    CHECK_FALSE(rep.converged);
    CHECK(rep.status == "non_finite");
  }
}

TEST_CASE("linear_pcg amg: iterations nearly independent of the grid size, ic's grow", "[linear_pcg][amg]") {
  // The quench-like plate of the benchmark below (delta 0.4 mm, m = 4), 12 x 6
  // mm and 24 x 12 mm: 4x the unknowns. Linear solve only (polish false) to a
  // tight linear tolerance. Multigrid theory gives a convergence rate
  // independent of h (here: of the plate size in grid spacings, the same
  // thing for the long-wavelength error), so the AMG iteration count may grow
  // only slowly: bound 1.3x for 4x the unknowns (measured below). IC(0)'s count
  // grows like the square root of the condition number, ~2x when the plate
  // doubles; it is printed, and asserted to exceed AMG's on the larger plate.
  auto iterations = [](double L, Precond pc, int& levels) {
    const double W = L / 2;
    Plate p(L, W, 0.4e-3, 4, 0.0, -W / 2);
    quench_like(p, L);
    LinearPcgOptions o;
    o.preconditioner = pc;
    o.polish = false;
    o.eps_cg = 1e-9;
    o.linear_rtol = 0.5;
    o.max_linear_iterations = 5000;
    o.stop_on_failure = false;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * p.N(), 0.0);
    s.solve(*p.model, u, problem(p));
    levels = s.stats().amg_levels;
    std::printf("plate %2.0f mm, %zu nodes, %-3s: %4ld PCG iterations (amg levels %d, operator complexity %.2f)\n",
                L * 1e3, p.N(), pc == Precond::Amg ? "amg" : "ic", s.stats().last_pcg_iterations, s.stats().amg_levels,
                s.stats().amg_complexity);
    return s.stats().last_pcg_iterations;
  };
  int lv = 0, lv2 = 0;
  const long a1 = iterations(12e-3, Precond::Amg, lv), a2 = iterations(24e-3, Precond::Amg, lv2);
  const long i1 = iterations(12e-3, Precond::IncompleteCholesky, lv), i2 = iterations(24e-3, Precond::IncompleteCholesky, lv);
  CHECK(lv2 >= 3);  // the larger plate really is multilevel (fine, >= 2 coarse levels)
  CHECK(a1 > 0);
  CHECK(a2 <= 1.3 * a1);
  CHECK(a2 < i2);
  CHECK(i2 > i1);
}

TEST_CASE("linear_pcg amg: the setup does not depend on the thread count", "[linear_pcg][amg]") {
  // The hierarchy's sparse products run in row blocks on the OpenMP threads;
  // each row of a product depends on its own row only, so 1 and 2 threads
  // must give the same preconditioner and hence the same iterates, bit for bit.
  const double L = 16e-3, W = L / 2;
  Plate p(L, W, 0.4e-3, 4, 0.0, -W / 2);
  quench_like(p, L);
  auto run = [&](int threads) {
    const int before = omp_get_max_threads();
    omp_set_num_threads(threads);
    LinearPcgOptions o;
    o.preconditioner = Precond::Amg;
    o.polish = false;
    o.eps_cg = 1e-9;
    o.linear_rtol = 0.5;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * p.N(), 0.0);
    s.solve(*p.model, u, problem(p));
    omp_set_num_threads(before);
    return std::make_pair(u, s.stats().last_pcg_iterations);
  };
  const auto [u1, it1] = run(1);
  const auto [u2, it2] = run(2);
  std::printf("amg, 1 and 2 threads: %ld and %ld PCG iterations\n", it1, it2);
  CHECK(it1 == it2);
  CHECK(u1 == u2);
}

TEST_CASE("linear_pcg amg_lag: the previous hierarchy preconditions the cracked K to the same answer",
          "[linear_pcg][amg]") {
  // 18 x 9 mm (3 levels). Solve, cut a 4 mm crack (K changes, same
  // unknowns), solve again: with amg_lag the second solve keeps the first
  // hierarchy (a fixed SPD operator: PCG stays valid) and must end at the same
  // Eq. 13b-converged solution as a fresh hierarchy, to the tight-tolerance
  // bound of the cases above (1e-6 of max|u|).
  auto run = [](int lag, LinearPcgStats& st) {
    LinearPcgOptions o;
    o.preconditioner = Precond::Amg;
    o.amg_lag = lag;
    const auto u = solve_through_cuts(o, {kLagCrack}, st);
    std::printf("amg_lag %d: builds %ld, lagged %ld, PCG iterations %ld (second solve %ld)\n", lag, st.amg_builds,
                st.amg_lagged, st.pcg_iterations, st.last_pcg_iterations);
    return u;
  };
  LinearPcgStats s0, s1;
  const auto u0 = run(0, s0);
  const auto u1 = run(5, s1);
  CHECK(s0.amg_builds == 2);
  CHECK(s1.amg_builds == 1);
  CHECK(s1.amg_lagged == 1);
  CHECK(s0.amg_levels >= 3);
  CHECK(maxdiff(u0, u1) <= 1e-6 * maxabs(u0));
}

TEST_CASE("linear_pcg amg_fine_precision fp32: the same converged answer, iterations within 10 %",
          "[linear_pcg][amg]") {
  // The cracked plate of the amg_lag case (18 x 9 mm, 3 levels), solved with the V-cycle's
  // finest products in fp64 and with K rounded to float there (amg_fine_precision fp32): the
  // preconditioner is then a fixed symmetric operator within 6e-8 of the fp64 one, so PCG stays
  // valid and stops by the same rule (Eq. 13b). Bounds: the tight-tolerance bound of the cases
  // above (1e-6 of max|u|) between the two answers; the iterations may differ by rounding only,
  // at most 10 % (the preconditioner's relative change is 1e-7, not a weaker cycle).
  auto run = [](bool fp32, LinearPcgStats& st) {
    LinearPcgOptions o;
    o.amg_lag = 5;
    o.preconditioner = Precond::Amg;
    o.amg_fine_fp32 = fp32;
    const auto u = solve_through_cuts(o, {kLagCrack}, st);
    std::printf("amg fine level %s: PCG iterations %ld\n", fp32 ? "fp32" : "fp64", st.pcg_iterations);
    return u;
  };
  LinearPcgStats s64, s32;
  const auto u64 = run(false, s64);
  const auto u32 = run(true, s32);
  CHECK(s32.amg_levels >= 3);
  CHECK(maxdiff(u64, u32) <= 1e-6 * maxabs(u64));
  CHECK(maxdiff(u64, u32) > 0);  // the rounded cycle did run (other iterates)
  CHECK(std::abs(s32.pcg_iterations - s64.pcg_iterations) <= 0.1 * s64.pcg_iterations);
}

TEST_CASE("linear_pcg incremental: K updated in place after random bond breaks is the fresh assembly",
          "[linear_pcg]") {
  // Three rounds of random bond breaks (rows, not nodes, lose bonds: every
  // node keeps some, so the unknowns and pinned rows stay and the update runs
  // in place). After each round the updated K without its zeroed entries must
  // be the matrix a fresh solver assembles, entry for entry and bit for bit
  // (the touched diagonal blocks are re-summed in diagonal_blocks' order, the
  // other entries are untouched copies); the zeroed entries add exactly 0 to a
  // product, so K u and the solves must be bit-identical too.
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  for (Precond pc : {Precond::BlockJacobi, Precond::Amg}) {
    LinearPcgOptions o;
    o.preconditioner = pc;
    o.eps_cg = 1e-9;
    LinearPcgSolver inc{o};
    std::vector<double> ui(2 * N);
    p.model->thermal_expansion_guess(ui);
    REQUIRE(inc.solve(*p.model, ui, problem(p)).converged);
    std::mt19937 rng(11);
    std::uniform_int_distribution<std::size_t> node(0, N - 1);
    std::uniform_int_distribution<int> off(0, p.st.force_count - 1);
    std::uniform_real_distribution<double> U(-1, 1);
    // a kept matrix that compact_matrix(into) refills each round: first too small (it grows), then
    // larger than needed (bonds broke): the same entries as a fresh copy, bit for bit
    Eigen::SparseMatrix<double, Eigen::RowMajor> kept(2, 2);
    kept.insert(0, 0) = 1.0;
    kept.makeCompressed();
    inc.compact_matrix(kept);  // no bond broke yet: a copy of K
    REQUIRE(kept.nonZeros() == inc.matrix().nonZeros());
    CHECK(std::equal(kept.valuePtr(), kept.valuePtr() + kept.nonZeros(), inc.matrix().valuePtr()));
    CHECK(std::equal(kept.innerIndexPtr(), kept.innerIndexPtr() + kept.nonZeros(), inc.matrix().innerIndexPtr()));
    for (int round = 0; round < 3; ++round) {
      int broke = 0;
      while (broke < 40) {
        const std::size_t n = node(rng);
        if (p.fixed[n]) continue;
        const int k = off(rng);
        // keep at least 4 bonds on both ends (no node loses its last bond)
        auto count = [&](std::size_t m) {
          int c = 0;
          for (int q = 0; q < p.st.force_count; ++q) c += p.bonds.intact(m, q);
          return c;
        };
        if (!p.bonds.intact(n, k) || count(n) < 5) continue;
        const long long j = static_cast<long long>(n) + peritherm::pmb::bond_shifts(p.st, p.g.nx)[k];
        if (count(static_cast<std::size_t>(j)) < 5) continue;
        broke += p.bonds.break_bond(n, k);
      }
      p.prepare();
      LinearPcgOptions of = o;
      of.incremental = false;
      LinearPcgSolver fresh{of};
      inc.setup(problem(p));
      fresh.setup(problem(p));
      CHECK(inc.stats().incremental_updates == round + 1);
      const auto Ki = inc.compact_matrix();
      const auto& Kf = fresh.matrix();
      REQUIRE(Ki.rows() == Kf.rows());
      REQUIRE(Ki.nonZeros() == Kf.nonZeros());
      CHECK(inc.matrix().nonZeros() > Kf.nonZeros());  // the zeroed entries are still in the pattern
      CHECK(std::equal(Ki.outerIndexPtr(), Ki.outerIndexPtr() + Ki.rows() + 1, Kf.outerIndexPtr()));
      CHECK(std::equal(Ki.innerIndexPtr(), Ki.innerIndexPtr() + Ki.nonZeros(), Kf.innerIndexPtr()));
      CHECK(std::equal(Ki.valuePtr(), Ki.valuePtr() + Ki.nonZeros(), Kf.valuePtr()));  // bitwise
      inc.compact_matrix(kept);
      REQUIRE(kept.rows() == Kf.rows());
      REQUIRE(kept.nonZeros() == Kf.nonZeros());
      CHECK(std::equal(kept.outerIndexPtr(), kept.outerIndexPtr() + kept.rows() + 1, Kf.outerIndexPtr()));
      CHECK(std::equal(kept.innerIndexPtr(), kept.innerIndexPtr() + kept.nonZeros(), Kf.innerIndexPtr()));
      CHECK(std::equal(kept.valuePtr(), kept.valuePtr() + kept.nonZeros(), Kf.valuePtr()));
      std::vector<double> d(2 * N), Kdi(2 * N), Kdf(2 * N);
      for (auto& v : d) v = U(rng);
      inc.apply(d, Kdi);
      fresh.apply(d, Kdf);
      CHECK(Kdi == Kdf);
      // a solve from the same start: the same iterates
      std::vector<double> u1 = ui, u2 = ui;
      LinearPcgSolver fresh2{of};
      const auto a = inc.solve(*p.model, u1, problem(p));
      const auto b = fresh2.solve(*p.model, u2, problem(p));
      REQUIRE(a.converged);
      CHECK(a.iterations == b.iterations);
      CHECK(u1 == u2);
      ui = u1;
    }
    std::printf("incremental (%s): %ld incremental updates of %ld setups\n", pc == Precond::Amg ? "amg" : "block_jacobi",
                inc.stats().incremental_updates, inc.stats().setups);
  }
}

TEST_CASE("linear_pcg amg_remap: a hierarchy of other unknowns preconditions to the same answer",
          "[linear_pcg][amg]") {
  // 18 x 9 mm (3 levels). Solve; then the front frees two grid columns (the
  // fixed mask shrinks: new unknowns) and a crack is cut (K changes); solve
  // again. With amg_lag + amg_remap the second solve keeps the first
  // hierarchy on the shared unknowns (Jacobi on the new ones: an SPD
  // preconditioner) and must end at the Eq. 13b-converged solution of a
  // fresh hierarchy, to the bound of the amg_lag test (1e-6 of max|u|).
  auto run = [](bool remap, LinearPcgStats& st) {
    const double L = 18e-3, W = L / 2;
    Plate p(L, W, 0.4e-3, 4, 0.0, -W / 2);
    quench_like(p, L);
    LinearPcgOptions o;
    o.preconditioner = Precond::Amg;
    o.amg_lag = 5;
    o.amg_remap = remap;
    o.eps_cg = 1e-10;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * p.N());
    p.model->thermal_expansion_guess(u);
    REQUIRE(s.solve(*p.model, u, problem(p)).converged);
    const double dx = p.g.dx;
    for (std::size_t n = 0; n < p.N(); ++n) p.fixed[n] = p.g.xn(n) > L * 5 / 6 + 2 * dx;
    cut_bonds_crossing(p.g, p.st, p.bonds, 1.0e-3, 1.01e-3, 5.0e-3, 1.21e-3);
    p.prepare();
    const auto rep = s.solve(*p.model, u, problem(p));
    REQUIRE(rep.converged);
    st = s.stats();
    std::printf("amg_remap %d: builds %ld, lagged %ld, remapped %ld, PCG iterations %ld (second solve %ld)\n",
                int(remap), st.amg_builds, st.amg_lagged, st.amg_remapped, st.pcg_iterations,
                st.last_pcg_iterations);
    return u;
  };
  LinearPcgStats s0, s1;
  const auto u0 = run(false, s0);
  const auto u1 = run(true, s1);
  CHECK(s0.amg_builds == 2);  // the unknowns changed: amg_lag alone rebuilds
  CHECK(s1.amg_builds == 1);
  CHECK(s1.amg_remapped == 1);
  CHECK(maxdiff(u0, u1) <= 1e-6 * maxabs(u0));
}

namespace {
// A test matrix of R nodes in 2x2 blocks: every 97th node pinned (identity rows), every 101st
// empty, the others coupled to 40 random nodes; block(rng, r, s, k, t) adds the triplets of
// the k-th block of node r (column node s).
template <class Block>
peritherm::linear::BlockCsr2::SpMat block_test_matrix(long R, std::mt19937& rng, Block&& block) {
  std::uniform_int_distribution<long> node(0, R - 1);
  std::vector<Eigen::Triplet<double>> t;
  for (long r = 0; r < R; ++r) {
    if (r % 97 == 5) {  // pinned: identity rows
      t.emplace_back(2 * r, 2 * r, 1.0), t.emplace_back(2 * r + 1, 2 * r + 1, 1.0);
      continue;
    }
    if (r % 101 == 7) continue;  // empty rows
    for (int k = 0; k < 40; ++k) {
      const long s = node(rng);
      block(rng, r, s, k, t);
    }
  }
  peritherm::linear::BlockCsr2::SpMat A(2 * R, 2 * R);
  A.setFromTriplets(t.begin(), t.end());  // duplicates summed in the order of t
  A.makeCompressed();
  return A;
}
// Entries of B x that differ from Eigen's A * x, on 1 and then 2 threads (the larger count).
template <class Blocks>
long block_product_differences(const peritherm::linear::BlockCsr2::SpMat& A, const Blocks& B,
                               const Eigen::VectorXd& x) {
  const int before = omp_get_max_threads();
  long worst = 0;
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    Eigen::VectorXd ye = A * x, yb;
    B.multiply(x, yb);
    long differ = 0;
    for (Eigen::Index k = 0; k < ye.size(); ++k) differ += ye[k] != yb[k];
    std::printf("block_csr, %d thread(s): %ld of %ld entries differ\n", threads, differ, static_cast<long>(ye.size()));
    worst = std::max(worst, differ);
  }
  omp_set_num_threads(before);
  return worst;
}
}  // namespace

TEST_CASE("block_csr: the 2x2-block product is Eigen's row-major product, bit for bit", "[linear_pcg][block_csr]") {
  // 3000 nodes, random couplings in random order; rows 2r and 2r+1 of a node
  // with different patterns (an entry only in one of them, a pinned identity
  // row, an empty row, explicit zeros as incremental updates leave them). The
  // block form adds the same products in the same order, a stored 0 for a
  // missing entry: the results must be equal exactly (operator==), on 1 and 2
  // threads.
  using peritherm::linear::BlockCsr2;
  const long R = 3000;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-1, 1);
  BlockCsr2::SpMat A = block_test_matrix(R, rng, [&](std::mt19937& g, long r, long s, int k, auto& t) {
    const int mask = 1 + static_cast<int>(g() % 15);  // which of the block's four entries exist
    for (int e = 0; e < 4; ++e)
      if (mask >> e & 1) t.emplace_back(2 * r + e / 2, 2 * s + e % 2, k % 9 == 0 ? 0.0 : U(g) * 1e3);
  });
  BlockCsr2 B;
  B.assign(A);
  REQUIRE(B.rows() == R);
  CHECK_FALSE(B.symmetric_blocks());  // random blocks: a01 != a10, four values a block
  Eigen::VectorXd x(2 * R);
  for (Eigen::Index k = 0; k < x.size(); ++k) x[k] = U(rng);
  CHECK(block_product_differences(A, B, x) == 0);
  // refresh: entries of 200 block rows set to zero in place (linear_pcg's incremental update),
  // those rows refreshed: the product is again Eigen's, bit for bit
  std::vector<long> rows;
  for (long r = 3; r < R; r += 15) rows.push_back(r);
  for (long r : rows)
    for (Eigen::Index row = 2 * r; row < 2 * r + 2; ++row)
      for (auto q = A.outerIndexPtr()[row]; q < A.outerIndexPtr()[row + 1]; ++q)
        if (q % 3 == 0) A.valuePtr()[q] = 0.0;
  B.refresh(A, rows);
  {
    Eigen::VectorXd ye = A * x, yb;
    B.multiply(x, yb);
    CHECK(ye == yb);
  }
  // a matrix that is not 2 rows per node is refused with a message
  BlockCsr2::SpMat odd(3, 3);
  odd.makeCompressed();
  CHECK_THROWS(B.assign(odd));
}

TEST_CASE("block_csr: symmetric blocks (K's c e e^T) in three values a block, Eigen's product bit for bit",
          "[linear_pcg][block_csr]") {
  // The PD operator's blocks have a01 == a10; stored as three values they must give Eigen's
  // product exactly, on 1 and 2 threads, also with pinned identity rows, empty rows and
  // explicit zeros. A refresh that makes one block unsymmetric turns the storage back to four
  // values a block, the product still exact; a refresh that keeps every block symmetric keeps
  // three.
  using peritherm::linear::BlockCsr2;
  const long R = 3000;
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> U(-1, 1);
  // duplicates are summed in the same order for a01 and a10: still symmetric
  BlockCsr2::SpMat A = block_test_matrix(R, rng, [&](std::mt19937& g, long r, long s, int k, auto& t) {
    const double a = U(g) * 1e3, b = k % 9 == 0 ? 0.0 : U(g) * 1e3, d = U(g) * 1e3;
    t.emplace_back(2 * r, 2 * s, a), t.emplace_back(2 * r + 1, 2 * s + 1, d);
    if (k % 7 != 3) t.emplace_back(2 * r, 2 * s + 1, b), t.emplace_back(2 * r + 1, 2 * s, b);  // else both missing
  });
  BlockCsr2 B;
  B.assign(A);
  REQUIRE(B.symmetric_blocks());
  Eigen::VectorXd x(2 * R);
  for (Eigen::Index k = 0; k < x.size(); ++k) x[k] = U(rng);
  CHECK(block_product_differences(A, B, x) == 0);
  {  // float blocks (sa_amg's fine_fp32): exactly Eigen's double product of the rounded matrix
    peritherm::linear::BlockCsr2f F;
    F.assign(A);
    CHECK(F.symmetric_blocks());
    const BlockCsr2::SpMat Af = A.cast<float>().cast<double>();
    CHECK(block_product_differences(Af, F, x) == 0);
    CHECK(block_product_differences(A, F, x) > 0);  // and not A's: the rounding is there
  }
  auto entry = [&](Eigen::Index row, Eigen::Index col) -> double* {
    for (auto q = A.outerIndexPtr()[row]; q < A.outerIndexPtr()[row + 1]; ++q)
      if (A.innerIndexPtr()[q] == col) return A.valuePtr() + q;
    return nullptr;
  };
  // a symmetric refresh (a whole bond's block zeroed, as linear_pcg's incremental update does)
  std::vector<long> rows;
  for (long r = 3; r < R; r += 15) rows.push_back(r);
  for (long r : rows)
    for (auto q = A.outerIndexPtr()[2 * r]; q < A.outerIndexPtr()[2 * r + 1]; ++q) {
      const Eigen::Index c = A.innerIndexPtr()[q];
      if ((c / 2) % 3 != 0) continue;
      for (Eigen::Index e = 0; e < 4; ++e)
        if (double* v = entry(2 * r + e / 2, 2 * (c / 2) + e % 2)) *v = 0.0;
    }
  B.refresh(A, rows);
  CHECK(B.symmetric_blocks());
  {
    Eigen::VectorXd ye = A * x, yb;
    B.multiply(x, yb);
    CHECK(ye == yb);
  }
  // one block made unsymmetric: four values a block again, still exact
  const long r0 = rows[1];
  auto q0 = A.outerIndexPtr()[2 * r0 + 1];  // row 2 r0 + 1's first entry in an even column: an a10
  while (A.innerIndexPtr()[q0] % 2 != 0) ++q0;
  REQUIRE(q0 < A.outerIndexPtr()[2 * r0 + 2]);
  A.valuePtr()[q0] += 1.0;
  INFO("changed entry (" << 2 * r0 + 1 << ", " << A.innerIndexPtr()[q0] << ")");
  B.refresh(A, {r0});
  CHECK_FALSE(B.symmetric_blocks());
  {
    Eigen::VectorXd ye = A * x, yb;
    B.multiply(x, yb);
    CHECK(ye == yb);
  }
}

TEST_CASE("linear_pcg: K is the PMB linearisation", "[linear_pcg][verification]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p, 0.0);  // T = T_ref: the reference configuration is stress free, tangent at 0 is K
  const std::size_t N = p.N();
  LinearPcgSolver s{LinearPcgOptions{}};
  s.setup(problem(p));
  const auto& K = s.matrix();
  {  // built directly as CSR: compressed, every row's columns strictly increasing
    REQUIRE(K.isCompressed());
    bool sorted = true;
    for (Eigen::Index r = 0; r < K.outerSize(); ++r)
      for (auto q = K.outerIndexPtr()[r] + 1; q < K.outerIndexPtr()[r + 1]; ++q)
        sorted = sorted && K.innerIndexPtr()[q - 1] < K.innerIndexPtr()[q];
    CHECK(sorted);
  }
  {  // symmetric (each bond entered from both ends with the same coefficient)
    Eigen::SparseMatrix<double> Kc = K, Kt = Kc.transpose();
    CHECK((Kc - Kt).norm() <= 1e-14 * Kc.norm());
  }
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<double> d(2 * N), u(2 * N), F0(2 * N), F(2 * N), Kd(2 * N);
  for (std::size_t n = 0; n < N; ++n)
    if (!p.fixed[n]) d[n] = p.g.dx * U(rng), d[n + N] = p.g.dx * U(rng);
  s.apply(d, Kd);
  std::vector<double> zero(2 * N, 0.0);
  p.model->force(zero, F0);
  // stress free up to the rounding of s = |y|/|xi| - 1 (1e-16 of a bond force c mu vf dV |xi|)
  CHECK(maxabs(F0) <= 1e-12 * p.model->spring_constant() * p.g.node_volume() * p.st.horizon);
  double err[2], lin = 0;
  const double eps[2] = {1e-3, 0.5e-3};  // strains ~ 1e-3: the size of the quench's
  for (int q = 0; q < 2; ++q) {
    for (std::size_t i = 0; i < 2 * N; ++i) u[i] = eps[q] * d[i];
    p.model->force(u, F);
    double e2 = 0, l2 = 0;
    for (std::size_t i = 0; i < 2 * N; ++i) {
      const double r = F[i] - F0[i] + eps[q] * Kd[i];
      e2 += r * r, l2 += eps[q] * eps[q] * Kd[i] * Kd[i];
    }
    err[q] = std::sqrt(e2);
    lin = std::sqrt(l2);
    std::printf("linearisation: eps %.1e: |F(eps d) - F(0) + K eps d| / |K eps d| = %.3e\n", eps[q], err[q] / lin);
  }
  // O(eps^2): halving eps quarters the error (3.6..4.4 leaves room for the
  // O(eps^3) term, relative size ~eps = 1e-3)
  CHECK(err[0] / err[1] == Approx(4.0).margin(0.4));
  CHECK(err[1] / lin < 1e-2);  // relative error ~ strain: measured ~1e-3
}

TEST_CASE("linear_pcg: the thermal load is F(0)", "[linear_pcg][verification]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  std::vector<double> b(2 * N), F(2 * N), zero(2 * N, 0.0);
  LinearPcgSolver::thermal_load(problem(p), p.model->spring_constant(), b);
  p.model->force(zero, F);
  // same terms, summed in the same order; rounding of the two formulae (xi/|xi|
  // vs y/|y| with y = xi) differs by a few ulp: 1e-12 relative
  CHECK(maxdiff(b, F) <= 1e-12 * maxabs(F));
  CHECK(maxabs(F) > 0);
}

TEST_CASE("linear_pcg: preconditioner reuse gives identical results", "[linear_pcg]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  for (Precond pc : {Precond::IncompleteCholesky, Precond::BlockJacobi}) {
    LinearPcgOptions o;
    o.preconditioner = pc;
    LinearPcgSolver reused{o};
    o.reuse = false;
    LinearPcgSolver fresh{o};
    std::vector<double> u1(2 * N), u2(2 * N);
    p.model->thermal_expansion_guess(u1);
    u2 = u1;
    // step 1
    auto a1 = reused.solve(*p.model, u1, problem(p));
    auto b1 = fresh.solve(*p.model, u2, problem(p));
    REQUIRE(a1.converged);
    CHECK(u1 == u2);
    // step 2: colder (only the thermal load changes), warm start
    for (auto& t : p.T) t -= 20.0;
    p.prepare();
    auto a2 = reused.solve(*p.model, u1, problem(p));
    auto b2 = fresh.solve(*p.model, u2, problem(p));
    REQUIRE(a2.converged);
    CHECK(reused.stats().reuses == 1);
    CHECK(reused.stats().setups == 1);
    CHECK(fresh.stats().setups == 2);
    CHECK(a2.iterations == b2.iterations);
    CHECK(u1 == u2);  // bit-identical
    // step 3: a bond breaks: the reusing solver must rebuild
    REQUIRE(p.bonds.break_bond(p.g.index(20, 12), pc == Precond::BlockJacobi ? 1 : 0));
    auto a3 = reused.solve(*p.model, u1, problem(p));
    auto b3 = fresh.solve(*p.model, u2, problem(p));
    REQUIRE(a3.converged);
    CHECK(reused.stats().setups == 2);
    CHECK(u1 == u2);
    (void)b1, (void)b3;
    for (auto& t : p.T) t += 20.0;
    p.prepare();
  }
}

TEST_CASE("linear_pcg: isolated nodes and collinear bonds do not break the solve", "[linear_pcg]") {
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  setup(p);
  const std::size_t N = p.N();
  // node A loses every bond; node B keeps only its horizontal bonds (no y stiffness)
  const std::size_t A = p.g.index(10, 6), B = p.g.index(24, 16);
  for (int k = 0; k < p.st.size(); ++k) {
    if (p.bonds.intact(A, k)) p.bonds.break_bond(A, k);
    if (p.bonds.intact(B, k) && p.st.offsets[k].dj != 0) p.bonds.break_bond(B, k);
  }
  p.prepare();
  for (Precond pc : {Precond::IncompleteCholesky, Precond::BlockJacobi, Precond::Jacobi}) {
    LinearPcgOptions o;
    o.preconditioner = pc;
    LinearPcgSolver s{o};
    std::vector<double> u(2 * N);
    p.model->thermal_expansion_guess(u);
    const double uA = u[A];
    auto rep = s.solve(*p.model, u, problem(p));
    CHECK(rep.converged);
    CHECK(u[A] == uA);  // no bonds: F = 0 for every u, left where it was
    for (double v : u) REQUIRE(std::isfinite(v));
  }
}

// Not run by ctest (hidden tag): the preconditioner / operator comparison of
// docs/performance.md ("Fast solver: linear_pcg"). Run with
//   OMP_NUM_THREADS=2 build-pcg/tests/test_linear_pcg "[.bench]"
// Env LINEAR_PCG_BENCH_M (default 6), LINEAR_PCG_BENCH_L (plate length, mm, default 12),
// LINEAR_PCG_BENCH_ONLY (run only the cases whose name contains it, e.g. "amg").
TEST_CASE("linear_pcg: preconditioner benchmark", "[.bench]") {
  const int m = std::getenv("LINEAR_PCG_BENCH_M") ? std::atoi(std::getenv("LINEAR_PCG_BENCH_M")) : 6;
  const double L = (std::getenv("LINEAR_PCG_BENCH_L") ? std::atof(std::getenv("LINEAR_PCG_BENCH_L")) : 12.0) * 1e-3;
  const double W = L / 2, delta = 0.4e-3;
  Plate p(L, W, delta, m, 0.0, -W / 2);
  quench_like(p, L);
  const std::size_t N = p.N();
  std::printf("bench plate %.0f x %.0f mm, delta 0.4 mm, m %d: %zu nodes, %d force offsets\n", L * 1e3, W * 1e3, m, N,
              p.st.force_count);
  std::vector<double> u0(2 * N);
  p.model->thermal_expansion_guess(u0);
  struct Case {
    const char* name;
    Precond pc;
    Operator op;
    int amg_filter = 1;
  };
  const Case cases[] = {{"ic assembled", Precond::IncompleteCholesky, Operator::Assembled},
                        {"amg assembled", Precond::Amg, Operator::Assembled},
                        {"amg_filter0 assembled", Precond::Amg, Operator::Assembled, 0},
                        {"block_jacobi assembled", Precond::BlockJacobi, Operator::Assembled},
                        {"block_jacobi matrix_free", Precond::BlockJacobi, Operator::MatrixFree},
                        {"jacobi assembled", Precond::Jacobi, Operator::Assembled},
                        {"jacobi matrix_free", Precond::Jacobi, Operator::MatrixFree},
                        {"none matrix_free", Precond::None, Operator::MatrixFree}};
  const char* only = std::getenv("LINEAR_PCG_BENCH_ONLY");  // e.g. "amg": the cases whose name contains it
  for (const auto& cs : cases) {
    if (only && !std::strstr(cs.name, only)) continue;
    LinearPcgOptions o;
    o.preconditioner = cs.pc;
    o.op = cs.op;
    o.amg_filter = cs.amg_filter;
    LinearPcgSolver s{o};
    std::vector<double> u = u0;
    auto r1 = s.solve(*p.model, u, problem(p));
    const double setup1 = s.stats().setup_seconds, pcg1 = s.stats().pcg_seconds, asm1 = s.stats().assembly_seconds;
    // the next step: front moved a little (T shifted by 0.06 mm), same bonds: reuse
    for (std::size_t n = 0; n < N; ++n) {
      const double x = p.g.xn(n) - 0.06e-3;
      p.T[n] = p.T_ref - 160.0 / (1 + std::exp((x - L / 3) / 0.5e-3));
    }
    p.prepare();
    auto r2 = s.solve(*p.model, u, problem(p));
    std::printf("%-26s solve 1: %5ld PCG it, %ld F, setup %.3f s (assembly %.3f s), PCG %.3f s, total %.3f s | step 2 "
                "(reuse): %5ld PCG it, %ld F, %.3f s | %s %s\n",
                cs.name, r1.iterations, r1.force_evaluations, setup1, asm1, pcg1, r1.seconds, r2.iterations,
                r2.force_evaluations, r2.seconds, r1.status.c_str(), r2.status.c_str());
    for (std::size_t n = 0; n < N; ++n) {
      const double x = p.g.xn(n);
      p.T[n] = p.T_ref - 160.0 / (1 + std::exp((x - L / 3) / 0.5e-3));
    }
    p.prepare();
  }
  {
    pmb::NcgSolver ncg{pmb::NcgOptions{}};
    std::vector<double> u = u0;
    auto r = ncg.solve(*p.model, u);
    std::printf("%-26s solve 1: %5ld it, %ld F, %.3f s, %s\n", "ncg (Algorithm 1)", r.iterations, r.force_evaluations,
                r.seconds, r.status.c_str());
  }
}

// Not run by ctest (hidden tag): compares two result files of the same deck
// (docs/performance.md, "Fast solver: linear_pcg"):
//   LINEAR_PCG_A=a.h5 LINEAR_PCG_B=b.h5 build-pcg/tests/test_linear_pcg "[.compare]"
// Prints, at the last output step common to both: the fraction of nodes whose
// damage differs by more than 0.1 (of all nodes, and of the nodes damaged
// > 0.1 in either run), max |u_a - u_b| / max |u_a|, and the mean and largest
// distance between the two /crack/path/main polylines (symmetric: each point
// of one path to the other polyline, both ways).
#include "io/h5.hpp"
static double point_polyline(double px, double py, const std::vector<double>& P) {
  const std::size_t n = P.size() / 2;
  double best = 1e300;
  for (std::size_t i = 0; i + 1 < n || (n == 1 && i == 0); ++i) {
    const double ax = P[2 * i], ay = P[2 * i + 1];
    const double bx = n == 1 ? ax : P[2 * i + 2], by = n == 1 ? ay : P[2 * i + 3];
    const double vx = bx - ax, vy = by - ay, l2 = vx * vx + vy * vy;
    double t = l2 > 0 ? ((px - ax) * vx + (py - ay) * vy) / l2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    best = std::min(best, std::hypot(px - ax - t * vx, py - ay - t * vy));
    if (n == 1) break;
  }
  return best;
}
TEST_CASE("linear_pcg: compare two result files", "[.compare]") {
  const char* pa = std::getenv("LINEAR_PCG_A");
  const char* pb = std::getenv("LINEAR_PCG_B");
  REQUIRE(pa);
  REQUIRE(pb);
  auto A = peritherm::H5File::open_read(pa), B = peritherm::H5File::open_read(pb);
  const auto sa = A.children("/steps"), sb = B.children("/steps");
  std::string last;
  for (const auto& s : sa)
    if (std::find(sb.begin(), sb.end(), s) != sb.end()) last = s;
  REQUIRE(!last.empty());
  const auto Da = A.read_doubles("/steps/" + last + "/damage"), Db = B.read_doubles("/steps/" + last + "/damage");
  REQUIRE(Da.size() == Db.size());
  std::size_t diff = 0, damaged = 0;
  for (std::size_t n = 0; n < Da.size(); ++n) {
    diff += std::abs(Da[n] - Db[n]) > 0.1;
    damaged += (Da[n] > 0.1 || Db[n] > 0.1);
  }
  const auto ua = A.read_doubles("/steps/" + last + "/displacement"), ub = B.read_doubles("/steps/" + last + "/displacement");
  std::printf("step %s: damage |D_a - D_b| > 0.1 at %zu of %zu nodes (%.4f of all, %.4f of the %zu damaged > 0.1); "
              "max|u_a-u_b|/max|u_a| = %.3e\n",
              last.c_str(), diff, Da.size(), double(diff) / Da.size(), damaged ? double(diff) / damaged : 0.0, damaged,
              maxdiff(ua, ub) / maxabs(ua));
  if (A.exists("/crack/path/main") && B.exists("/crack/path/main")) {
    const auto Pa = A.read_doubles("/crack/path/main"), Pb = B.read_doubles("/crack/path/main");
    double sum = 0, mx = 0;
    std::size_t cnt = 0;
    for (std::size_t i = 0; i < Pa.size() / 2; ++i, ++cnt) {
      const double d = point_polyline(Pa[2 * i], Pa[2 * i + 1], Pb);
      sum += d, mx = std::max(mx, d);
    }
    for (std::size_t i = 0; i < Pb.size() / 2; ++i, ++cnt) {
      const double d = point_polyline(Pb[2 * i], Pb[2 * i + 1], Pa);
      sum += d, mx = std::max(mx, d);
    }
    std::printf("main crack path: %zu / %zu points; mean distance %.4e m, max %.4e m; end a (%.4e, %.4e) b (%.4e, %.4e)\n",
                Pa.size() / 2, Pb.size() / 2, sum / cnt, mx, Pa[Pa.size() - 2], Pa.back(), Pb[Pb.size() - 2], Pb.back());
  } else {
    std::printf("no /crack/path/main in %s\n", A.exists("/crack/path/main") ? pb : pa);
  }
}
