// CPU / CUDA parity of the mechanics `pmb` and the solver `ncg` (issue 7) on a
// small quench-like problem: a cold spot entering a hot plate at a 45-degree
// notch, the right part inactive (fixed), m = 6 (108 force-carrying offsets,
// the paper's stencil). Runs where a CUDA device exists; elsewhere (CI: no GPU,
// or a build without nvcc) each test case exits with the skip code, which CTest
// reports as skipped (tests/support/skip.hpp).
#include <catch2/catch.hpp>

#include "support/skip.hpp"
#include "support/rigid_turn.hpp"
#include "support/small_quench.hpp"

#ifdef PERITHERM_CUDA_BUILD
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include <unistd.h>

#include "core/error.hpp"
#include "core/registry.hpp"
#include "core/schema.hpp"
#include "cuda/pmb_cuda.hpp"
#include "dynamic_solvers.hpp"
#include "input/deck.hpp"
#include "run/simulation.hpp"
#include "linear_pcg.hpp"
#include "ncg_solver.hpp"
#include "pmb_model.hpp"
#include "run/builtin.hpp"

using namespace peritherm;

namespace {

bool have_device() {
  std::string why;
  if (pmb::cuda::device_available(&why)) return true;
  peritherm_test::skip("no CUDA device (" + why + ")");
}

struct Quench {
  Grid g;
  Stencil st;
  Material mat;
  ColdFront front;
  Log log{Log::Quiet};
  BondState bonds;
  Fields fields;
  double T_ref = 573.15;  // oven
  Quench() : g(Grid::rectangle(6e-3, 3e-3, 0.4e-3 / 6, 0.0, -1.5e-3)), st(Stencil::build(0.4e-3, 6)), bonds(g, st) {
    fields.resize(g.size());
    for (std::size_t n = 0; n < g.size(); ++n) fields.fixed[n] = g.xn(n) > 4.5e-3;
    cut_bonds_crossing(g, st, bonds, 0.0, 0.0, 1.0e-3, 0.0);  // notch along the centre line
    temperature(0);
  }
  // A cold front at x_f = 0.6 mm + 0.05 mm * step: T drops by dT over ~1 mm behind it.
  void temperature(int step, double dT = 250.0) {
    const double xf = 0.6e-3 + 0.05e-3 * step;
    for (std::size_t n = 0; n < g.size(); ++n) {
      const double x = g.xn(n), y = g.yn(n);
      const double cold = 0.5 * (1 - std::tanh((x - xf) / 0.4e-3));
      fields.T[n] = T_ref - dT * cold * (1 + 0.2 * y / 1.5e-3);
    }
  }
  std::size_t N() const { return g.size(); }
  Setup setup(const std::string& backend, const std::string& precision = "fp64") {
    Setup s{g, st, mat, front, ".", log};
    s.backend = backend;
    s.precision = precision;
    return s;
  }
  RunState state(int step) { return RunState{g, st, mat, bonds, fields, StepInfo{step, 3, 0.0, 0.0}, T_ref, log}; }
};

Registry& registry() {
  static Registry reg = [] {
    Registry r;
    register_builtin_plugins(r);
    return r;
  }();
  return reg;
}
Params params(PluginKind kind, const std::string& type, const std::string& yaml) {
  const Registry::Entry* e = registry().find(kind, type);
  REQUIRE(e != nullptr);
  Diagnostics diag;
  Params p = e->schema.validate(YAML::Load(yaml), "test", "test", diag, {"type"});
  diag.raise_if_any();
  return p;
}

double maxabs(const std::vector<double>& v) {
  double m = 0;
  for (double x : v) m = std::max(m, std::abs(x));
  return m;
}

// A displacement away from equilibrium: the thermal-expansion guess plus a
// smooth perturbation of 1e-3 of its size.
std::vector<double> test_displacement(pmb::PmbModel& cpu, const Quench& q) {
  std::vector<double> u(2 * q.N());
  cpu.thermal_expansion_guess(u);
  const double s = 1e-3 * maxabs(u);
  for (std::size_t n = 0; n < q.N(); ++n) {
    if (q.fields.fixed[n]) continue;
    u[n] += s * std::sin(3.1e3 * q.g.xn(n) + 1.7e3 * q.g.yn(n));
    u[n + q.N()] += s * std::cos(2.3e3 * q.g.xn(n) - 2.9e3 * q.g.yn(n));
  }
  return u;
}

// Per node: sum over intact force bonds of coef_k and of coef_k (|eta_k|/|xi_k| + |theta_k|)
// (the scale of the rounding error of F_i; coef = c mu vf dV as in Eq. 12).
void error_scales(const Quench& q, const std::vector<double>& u, std::vector<double>& sum_coef,
                  std::vector<double>& sum_coef_e) {
  const std::size_t N = q.N();
  const double c = q.mat.micromodulus_c(q.st.horizon), dV = q.g.node_volume(), a = q.mat.thermal_expansion;
  sum_coef.assign(N, 0.0), sum_coef_e.assign(N, 0.0);
  for (std::size_t n = 0; n < N; ++n)
    for (int k = 0; k < q.st.force_count; ++k) {
      if (!q.bonds.intact(n, k)) continue;
      const auto& o = q.st.offsets[k];
      const std::size_t nb = q.bonds.neighbour(n, k);
      const double coef = c * o.micromodulus * o.volume_factor * dV;
      const double yx = o.xi_x + u[nb] - u[n], yy = o.xi_y + u[nb + N] - u[n + N];
      // |eta|/|xi| bounds |s| and is the scale of FP32 rounding in q = eta.(2 xi + eta)
      const double eta = std::hypot(yx - o.xi_x, yy - o.xi_y) / o.length;
      const double th = a * (0.5 * (q.fields.T[n] + q.fields.T[nb]) - q.T_ref);
      sum_coef[n] += coef;
      sum_coef_e[n] += coef * (eta + std::abs(th));
    }
}

// Both solves converged under the same Eq. 13b tolerance; returns
// max|u_gpu - u_cpu| / max|u_cpu|.
double converged_alike(const SolveReport& rc, const SolveReport& rg, const std::vector<double>& uc,
                       const std::vector<double>& ug) {
  REQUIRE(rc.converged);
  REQUIRE(rg.converged);
  CHECK(rg.residual2 <= rg.tolerance2);
  CHECK(rg.tolerance2 == Approx(rc.tolerance2).epsilon(1e-15));
  REQUIRE(uc.size() == ug.size());
  std::vector<double> du(uc.size());
  for (std::size_t i = 0; i < uc.size(); ++i) du[i] = ug[i] - uc[i];
  return maxabs(du) / maxabs(uc);
}

// Four steps of the quench with bond breaking (critical_stretch; each step
// re-solved until no bond breaks, at most 3 passes): the CPU model and solver
// on qc, the CUDA ones on qg. Counts the bonds each broke and the bond halves
// whose bits differ at the end.
struct BreakCounts {
  std::size_t cpu = 0, gpu = 0, differ = 0;
  std::vector<long> it_cpu, it_gpu;  // the iterations of each solve, in order (the CPU and GPU solve in step)
};
BreakCounts break_four_steps(Quench& qc, Quench& qg, pmb::PmbModel& cpu, MechanicsModel& gm, Solver& cs,
                             Solver& gs) {
  auto cpu_setup = qc.setup("cpu"), gpu_setup = qg.setup("cuda");
  const auto* ef = registry().find(PluginKind::Failure, "critical_stretch");
  auto fc = ef->failure(params(PluginKind::Failure, "critical_stretch", "{}"), cpu_setup);
  auto fg = ef->failure(params(PluginKind::Failure, "critical_stretch", "{}"), gpu_setup);
  const std::size_t N = qc.N();
  std::vector<double> uc(2 * N), ug(2 * N);
  BreakCounts b;
  for (int step = 0; step < 4; ++step) {
    qc.temperature(step), qg.temperature(step);
    auto stc = qc.state(step), stg = qg.state(step);
    cpu.prepare(stc);
    gm.prepare(stg);
    if (step == 0) cpu.thermal_expansion_guess(uc), gm.thermal_expansion_guess(ug);
    for (int pass = 0; pass < 3; ++pass) {
      auto rc = cs.solve(cpu, uc, stc);
      auto rg = gs.solve(gm, ug, stg);
      REQUIRE(rc.converged);
      REQUIRE(rg.converged);
      b.it_cpu.push_back(rc.iterations), b.it_gpu.push_back(rg.iterations);
      qc.fields.u = uc;
      qg.fields.u = ug;
      compute_damage(qc.g, qc.st, qc.bonds, qc.fields.damage);
      compute_damage(qg.g, qg.st, qg.bonds, qg.fields.damage);
      const std::size_t bc = fc->apply(stc), bg = fg->apply(stg);
      b.cpu += bc, b.gpu += bg;
      if (bc == 0 && bg == 0) break;
      cpu.prepare(stc);
      gm.prepare(stg);
    }
  }
  const auto wc = qc.bonds.words(), wg = qg.bonds.words();
  for (std::size_t i = 0; i < wc.size(); ++i) b.differ += std::size_t(__builtin_popcount(wc[i] ^ wg[i]));
  return b;
}

}  // namespace

TEST_CASE("cuda pmb force matches the CPU kernel", "[cuda][parity]") {
  if (!have_device()) return;
  std::printf("device: %s\n", pmb::cuda::device_name().c_str());
  Quench q;
  const std::size_t N = q.N();
  pmb::PmbModel cpu(q.g, q.st, q.mat);
  cpu.prepare(q.fields.T, q.bonds, q.fields.fixed, q.T_ref);
  const auto u = test_displacement(cpu, q);
  std::vector<double> Fc(2 * N), Fg(2 * N), d(2 * N);
  for (std::size_t i = 0; i < 2 * N; ++i) d[i] = std::sin(0.37 * double(i));
  const double dot_c = cpu.force_dot(u, d, Fc);
  const double Fmax = maxabs(Fc);
  std::vector<double> sc, sce;
  error_scales(q, u, sc, sce);
  constexpr double eps64 = std::numeric_limits<double>::epsilon();
  constexpr double eps32 = std::numeric_limits<float>::epsilon();

  using pmb::cuda::Arithmetic;
  for (Arithmetic a : {Arithmetic::Fp64Ieee, Arithmetic::Fp64, Arithmetic::Fp32})
  for (int G : {1, 2, 4}) {
    pmb::cuda::CudaPmbModel gpu(q.g, q.st, q.mat, a);
    gpu.prepare(q.fields.T, q.bonds, q.fields.fixed, q.T_ref);
    if (a == Arithmetic::Fp64Ieee && G > 1) {
      // the bit-identical variant keeps one thread per node (the CPU's order)
      CHECK_THROWS_AS(gpu.set_threads_per_node(G), RunError);
      continue;
    }
    gpu.set_threads_per_node(G);  // G threads per node split the bonds (fixed-order shuffle sum)
    const double dot_g = gpu.force_dot(u, d, Fg);
    double diff = 0, worst = 0;  // max |dF| / max |F|, and max |dF_i| / (its rounding scale)
    for (std::size_t i = 0; i < 2 * N; ++i) {
      const double e = std::abs(Fg[i] - Fc[i]);
      diff = std::max(diff, e);
      const std::size_t n = i % N;
      const double scale = a == Arithmetic::Fp32 ? eps32 * sce[n] : eps64 * sc[n];
      if (scale > 0) worst = std::max(worst, e / scale);
      else CHECK(e == 0.0);  // fixed nodes and isolated nodes: exactly zero on both
    }
    std::printf("force %-9s G=%d: max|F_gpu - F_cpu| / max|F_cpu| = %.3e, worst |dF_i| / (eps sum_k coef_k%s) = %.2f, "
                "dot rel diff %.2e\n",
                pmb::cuda::arithmetic_name(a), G, diff / Fmax, a == Arithmetic::Fp32 ? " (|eta|/|xi|+|theta|)" : "", worst,
                std::abs(dot_g - dot_c) / std::abs(dot_c));
    if (a == Arithmetic::Fp64Ieee) {
      // Same operations, same rounding (IEEE, no contraction, the CPU build has
      // no FMA), same order of the per-node sum (offsets in increasing k):
      // identical up to nothing; 1e-12 is the bound.
      CHECK(diff / Fmax < 1e-12);
    } else if (a == Arithmetic::Fp64) {
      // FMA contraction and the refined rsqrt change each bond's e = s - alpha dT by
      // a few ulp of |y|/|xi| ~ 1: |dF_i| <= (few) eps sum_k coef_k. Allow 16.
      CHECK(worst < 16.0);
      CHECK(diff / Fmax < 1e-10);
    } else {
      // FP32: eta is formed in FP64 and rounded once; q = eta.(2 xi + eta) has no
      // cancellation against |xi| (only between its own terms, of size |eta||xi|),
      // so each e_k is off by a few eps32 (|eta_k|/|xi_k| + |theta_k|); the FP32
      // sum over 108 bonds adds up to ~sqrt(108) roundings of that size:
      // componentwise |dF_i| <= 64 eps32 sum_k coef_k (|eta_k|/|xi_k| + |theta_k|).
      CHECK(worst < 64.0);
      CHECK(diff / Fmax < 1e-3);  // measured value printed above (docs/performance.md)
    }
    // the fused F.d: same vectors, summation order differs only
    CHECK(std::abs(dot_g - dot_c) <= 1e-10 * std::abs(dot_c) + (a == Arithmetic::Fp32 ? 1e-4 * Fmax * maxabs(d) * 2 * N : 0.0));
  }
}

TEST_CASE("cuda ncg matches the CPU ncg", "[cuda][parity]") {
  if (!have_device()) return;
  Quench q;
  const std::size_t N = q.N();
  pmb::PmbModel cpu(q.g, q.st, q.mat);
  cpu.prepare(q.fields.T, q.bonds, q.fields.fixed, q.T_ref);
  // the cuda model and solver built as a deck builds them (execution.backend: cuda)
  auto setup = q.setup("cuda");
  const auto* em = registry().find(PluginKind::Mechanics, "pmb");
  // auto threads per node (2), one and four per node
  for (const char* deck : {"{}", "{cuda_threads_per_node: '1'}", "{cuda_threads_per_node: '4'}"}) {
  auto gm = em->mechanics(params(PluginKind::Mechanics, "pmb", deck), setup);
  auto* cg = dynamic_cast<pmb::cuda::CudaPmbModel*>(gm.get());
  REQUIRE(cg != nullptr);
  std::printf("ncg, mechanics %s: %d thread(s) per node\n", deck, cg->threads_per_node());
  if (std::string(deck) == "{}") CHECK(cg->threads_per_node() == cg->auto_threads_per_node());
  else CHECK(cg->threads_per_node() == (std::string(deck).find('4') != std::string::npos ? 4 : 1));
  gm->prepare(q.state(0));

  for (double eps : {5e-5, 1e-8}) {
    pmb::NcgOptions o;
    o.eps_cg = eps;
    o.eps_ls = std::min(1e-5, eps);
    std::vector<double> uc(2 * N), ug(2 * N);
    cpu.thermal_expansion_guess(uc);
    gm->thermal_expansion_guess(ug);
    REQUIRE(uc == ug);
    pmb::NcgSolver sc(o);
    pmb::cuda::CudaNcgSolver sg(o);
    auto rc = sc.solve(cpu, uc);
    auto rg = sg.solve(*gm, ug);
    const double rel = converged_alike(rc, rg, uc, ug);
    std::printf("ncg eps_cg %.0e: cpu %ld it / %ld F, gpu %ld it / %ld F, %ld host syncs, max|du|/max|u| = %.3e, "
                "gpu solve %.3f s\n",
                eps, rc.iterations, rc.force_evaluations, rg.iterations, rg.force_evaluations, sg.host_syncs(), rel,
                rg.seconds);
    // Both stop inside the Eq. 13b ball of the same solution; their
    // trajectories differ from the first dot product on (summation order), so
    // iterates agree to the accuracy the stopping rule guarantees: the
    // CPU-vs-direct test measures max|u - u*|/max|u| ~ 1e-4 at eps_cg = 5e-5 and
    // ~1e-9 at 1e-8 (error ~ eps_cg * condition scale). Bounds: 20 eps_cg.
    CHECK(rel < 20 * eps);
    // Iteration counts: same algorithm, same stopping rule; the residual
    // history is the same until rounding differences grow: within 10 % (+5).
    CHECK(std::abs(rg.iterations - rc.iterations) <= 5 + rc.iterations / 10);
    // Force evaluations per iteration: 4 (2 secant steps) on both.
    CHECK(std::abs(double(rg.force_evaluations) / rg.iterations - double(rc.force_evaluations) / rc.iterations) < 0.2);
  }
  }
}

TEST_CASE("cuda and cpu break the same bonds over a few steps", "[cuda][parity]") {
  if (!have_device()) return;
  Quench qc, qg;  // independent states: CPU run and CUDA run
  pmb::PmbModel cpu(qc.g, qc.st, qc.mat);
  auto setup = qg.setup("cuda");
  auto gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
  auto gs = registry().find(PluginKind::Solver, "ncg")->solver(params(PluginKind::Solver, "ncg", "{}"), setup);
  REQUIRE(dynamic_cast<pmb::cuda::CudaNcgSolver*>(gs.get()) != nullptr);
  pmb::NcgSolver cs{pmb::NcgOptions{}};
  const BreakCounts b = break_four_steps(qc, qg, cpu, *gm, cs, *gs);
  std::printf("bonds broken over 4 steps: cpu %zu, gpu %zu, bond halves differing %zu\n", b.cpu, b.gpu, b.differ);
  REQUIRE(b.cpu > 0);  // the deck must exercise failure
  // A bond breaks where s - alpha dT >= s0; the two solutions differ by ~1e-4
  // of u (eps_cg = 5e-5), which moves a stretch by ~1e-4 of itself: only a bond
  // within that band of s0 can differ. Allow 1 % of the broken bonds (halves: x2).
  CHECK(b.differ <= 2 * (b.cpu / 100));
}

// Regression test for the hang of 2026 (docs/performance.md, "Diagnosis"): the
// d update runs over the 2N dofs with twice the blocks of the force pass and
// wrote its block partials past the buffer sized for the force pass. On the
// 90 x 45 grid above the overrun (256 bytes) fell into the allocation's
// padding; here (240 x 120 nodes: 113 force blocks, 225 d-update blocks) it
// would overwrite the reduction ticket and the NCG state. The solve must
// converge, and the CPU kernel must confirm the residual at the GPU's answer.
TEST_CASE("cuda ncg converges on a grid where the vector kernels have more blocks than the force pass",
          "[cuda][parity]") {
  if (!have_device()) return;
  const double delta = 0.4e-3, dx = delta / 6;
  Grid g = Grid::rectangle(240 * dx, 120 * dx, dx, 0.0, -60 * dx);
  Stencil st = Stencil::build(delta, 6);
  Material mat;
  BondState bonds(g, st);
  cut_bonds_crossing(g, st, bonds, 0.0, 0.0, 2.0e-3, 0.0);
  const std::size_t N = g.size();
  REQUIRE(N == 240u * 120u);
  const double T_ref = 573.15;
  std::vector<double> T(N);
  std::vector<std::uint8_t> fixed(N);
  for (std::size_t n = 0; n < N; ++n) {
    fixed[n] = g.xn(n) > 12e-3;
    T[n] = T_ref - 250.0 * 0.5 * (1 - std::tanh((g.xn(n) - 2e-3) / 0.5e-3));
  }
  pmb::PmbModel cpu(g, st, mat);
  cpu.prepare(T, bonds, fixed, T_ref);
  pmb::cuda::CudaPmbModel gm(g, st, mat, pmb::cuda::Arithmetic::Fp64);
  gm.prepare(T, bonds, fixed, T_ref);
  std::vector<double> u(2 * N), F(2 * N);
  cpu.thermal_expansion_guess(u);
  pmb::NcgOptions o;  // paper tolerances
  pmb::cuda::CudaNcgSolver sg(o);
  Log log{Log::Quiet};
  const auto rg = sg.solve(gm, u, 0, &log);
  std::printf("ncg %zu nodes: %s, %ld it / %ld F, %ld host syncs, %.3f s\n", N, rg.status.c_str(), rg.iterations,
              rg.force_evaluations, sg.host_syncs(), rg.seconds);
  REQUIRE(rg.converged);
  CHECK(rg.residual2 <= rg.tolerance2);
  // Each iteration costs 1 (line 14) + i_LS (<= max_line_search) + 1 (line 22) force passes.
  CHECK(rg.force_evaluations <= 1 + rg.iterations * (o.max_line_search + 2));
  // The CPU residual at the GPU's solution: the fast FP64 kernel differs from
  // the CPU's per node by a few ulp of sum_k coef_k (test case 1), ~1e-7 of the
  // per-dof tolerance eps_cg c s0 dV, so |F_cpu|^2 exceeds |F_gpu|^2 <= tol^2 by
  // far less than 0.1 %.
  cpu.force(u, F);
  const double r2 = pmb::det_dot(F, F);
  CHECK(r2 <= 1.001 * rg.tolerance2);
}

// One solve from the thermal-expansion guess with the CPU and the GPU
// linear_pcg built from the same deck (`deck` without its closing brace;
// eps_cg added) as a run builds them, checked against each other. Both stop
// inside the Eq. 13b ball of the same solution (the bound and reasoning of ncg
// above: 20 eps_cg; PCG's linear tolerance is half of it). Same K,
// preconditioner and start; the products differ in summation order (and the
// device's contraction) only: iterations within 10 % (+5), the same
// corrections and force evaluations. Returns both solvers' statistics.
static std::pair<std::map<std::string, double>, std::map<std::string, double>> linear_pcg_pair(
    const std::string& deck, double eps, Quench& qc, Quench& qg, pmb::PmbModel& cpu, MechanicsModel& gm) {
  const std::size_t N = qc.N();
  const auto* es = registry().find(PluginKind::Solver, "linear_pcg");
  char e[32];
  std::snprintf(e, sizeof e, "%.17g", eps);
  const std::string d = deck + ", eps_cg: " + e + "}";
  auto cs = es->solver(params(PluginKind::Solver, "linear_pcg", d), qc.setup("cpu"));
  auto gs = es->solver(params(PluginKind::Solver, "linear_pcg", d), qg.setup("cuda"));
  auto* gp = dynamic_cast<pmb::cuda::CudaLinearPcgSolver*>(gs.get());
  REQUIRE(gp != nullptr);  // gmg / jacobi / block_jacobi on cuda: the GPU solver
  cpu.prepare(qc.state(0));
  gm.prepare(qg.state(0));
  std::vector<double> uc(2 * N), ug(2 * N);
  cpu.thermal_expansion_guess(uc);
  gm.thermal_expansion_guess(ug);
  auto rc = cs->solve(cpu, uc, qc.state(0));
  auto rg = gs->solve(gm, ug, qg.state(0));
  const double rel = converged_alike(rc, rg, uc, ug);
  const auto stc = cs->statistics(), stg = gs->statistics();
  std::printf("linear_pcg %s: cpu %ld PCG it / %ld F, gpu %ld PCG it / %ld F, %ld host syncs, max|du|/max|u| = %.3e, "
              "gpu solve %.3f s\n",
              d.c_str(), rc.iterations, rc.force_evaluations, rg.iterations, rg.force_evaluations, gp->host_syncs(),
              rel, rg.seconds);
  CHECK(rel < 20 * eps);
  CHECK(std::abs(rg.iterations - rc.iterations) <= 5 + rc.iterations / 10);
  CHECK(stg.at("linear_corrections") == stc.at("linear_corrections"));
  CHECK(stg.at("linear_backtracks") == stc.at("linear_backtracks"));  // the GPU halves as the CPU (session 18)
  CHECK(rg.force_evaluations == rc.force_evaluations);
  return {stc, stg};
}

// The GPU linear_pcg (pcg_cuda.cu) against the CPU's (linear_pcg.cpp, the same
// matrix-free K and block-Jacobi preconditioner), both built from a deck as a
// run builds them: same stopping rule (Eq. 13b), the same PCG iterations and
// corrections to rounding, the same solution to what the rule allows; then
// four steps of bond breaking with both.
TEST_CASE("cuda linear_pcg matches the CPU linear_pcg", "[cuda][parity]") {
  if (!have_device()) return;
  Quench qc, qg;
  pmb::PmbModel cpu(qc.g, qc.st, qc.mat);
  auto setup = qg.setup("cuda");
  auto cpu_setup = qc.setup("cpu");
  auto gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
  const auto* es = registry().find(PluginKind::Solver, "linear_pcg");
  for (const char* pre : {"block_jacobi", "jacobi"})
    for (double eps : {5e-5, 1e-8})
      linear_pcg_pair(std::string("{preconditioner: ") + pre + ", operator: matrix_free", eps, qc, qg, cpu, *gm);
  // Bond breaking over 4 steps (the ncg case above, with linear_pcg).
  const std::string d = "{preconditioner: block_jacobi, operator: matrix_free}";
  // (the solves above changed neither bonds nor fields: the same quench states)
  auto cs = es->solver(params(PluginKind::Solver, "linear_pcg", d), cpu_setup);
  auto gs = es->solver(params(PluginKind::Solver, "linear_pcg", d), setup);
  const BreakCounts b = break_four_steps(qc, qg, cpu, *gm, *cs, *gs);
  std::printf("linear_pcg: bonds broken over 4 steps: cpu %zu, gpu %zu, bond halves differing %zu\n", b.cpu, b.gpu,
              b.differ);
  REQUIRE(b.cpu > 0);
  CHECK(b.differ <= 2 * (b.cpu / 100));  // as for ncg: 1 % of the broken bonds
}


// The GPU multigrid (preconditioner gmg: cuda/gmg_cuda.cu) against its CPU
// twin (plugins/solver_linear/gmg.cpp): the same aggregates, coarse operators
// and cycle from the same gmg_law.hpp functions, so the same PCG to rounding.
TEST_CASE("cuda linear_pcg gmg matches the CPU twin", "[cuda][parity][gmg]") {
  if (!have_device()) return;
  Quench qc, qg;
  pmb::PmbModel cpu(qc.g, qc.st, qc.mat);
  auto setup = qg.setup("cuda");
  auto gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
  const auto* es = registry().find(PluginKind::Solver, "linear_pcg");
  // the default (W-cycle) with the matrix-free and the assembled CPU operator, and the V variant
  for (const char* deck : {"{preconditioner: gmg, operator: matrix_free", "{preconditioner: gmg",
                           "{preconditioner: gmg, gmg_cycle: 1, gmg_scale: 2, gmg_smoothing: 2"})
    for (double eps : {5e-5, 1e-8}) {
      const auto [stc, stg] = linear_pcg_pair(deck, eps, qc, qg, cpu, *gm);
      std::printf("  gmg levels cpu %.0f gpu %.0f, gpu setup %.2f ms\n", stc.at("gmg_levels"), stg.at("gmg_levels"),
                  1e3 * stg.at("linear_precond_seconds"));
      CHECK(stg.at("gmg_levels") == stc.at("gmg_levels"));
      CHECK(stg.at("gmg_builds") == 1);
      CHECK(stg.at("linear_fallbacks") == 0);
    }
  // Bond breaking over 4 steps, without and with the lag (the hierarchy kept over bond breaks).
  for (const char* d : {"{preconditioner: gmg, operator: matrix_free}", "{preconditioner: gmg, gmg_lag: 3}"}) {
    Quench qc2, qg2;
    pmb::PmbModel cpu2(qc2.g, qc2.st, qc2.mat);
    auto setup2 = qg2.setup("cuda");
    auto gm2 = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup2);
    auto cs = es->solver(params(PluginKind::Solver, "linear_pcg", d), qc2.setup("cpu"));
    auto gs = es->solver(params(PluginKind::Solver, "linear_pcg", d), setup2);
    const BreakCounts b = break_four_steps(qc2, qg2, cpu2, *gm2, *cs, *gs);
    const auto stc = cs->statistics(), stg = gs->statistics();
    std::printf("linear_pcg %s: bonds broken over 4 steps: cpu %zu, gpu %zu, bond halves differing %zu; PCG "
                "iterations cpu %.0f gpu %.0f; builds cpu %.0f gpu %.0f, lagged cpu %.0f gpu %.0f\n",
                d, b.cpu, b.gpu, b.differ,
                double(dynamic_cast<linear::LinearPcgSolver&>(*cs).stats().pcg_iterations),
                stg.at("linear_pcg_iterations"), stc.at("gmg_builds"), stg.at("gmg_builds"),
                stc.at("gmg_lagged"), stg.at("gmg_lagged"));
    REQUIRE(b.cpu > 0);
    CHECK(b.differ <= 2 * (b.cpu / 100));  // as for ncg and block_jacobi: 1 % of the broken bonds
    CHECK(stg.at("linear_fallbacks") == 0);
  }
}

// The one-block tail of the GPU multigrid (session 24, gmg_tail: the smallest levels' part of the cycle
// in one kernel, k_tail in gmg_cuda.cu) runs the same steps in the same order with the same node
// functions as the kernel-per-step cycle: the same PCG, bit for bit. The quench plate with
// gmg_coarse: 10 has levels of 4050, 450, 50 and 8 nodes: gmg_tail 60 puts the last two in the tail
// (the dense solve and one level above it), 1024 the last three (then the W-cycle's second coarse
// correction runs inside the tail too); 0 is the cycle without it.
TEST_CASE("cuda gmg's one-block tail gives the kernel-per-step cycle's numbers bit for bit", "[cuda][parity][gmg]") {
  if (!have_device()) return;
  const auto* es = registry().find(PluginKind::Solver, "linear_pcg");
  for (int cycle : {1, 2}) {
    std::vector<double> u0;
    long it0 = -1;
    for (int tail : {0, 60, 1024}) {
      Quench qg;
      auto setup = qg.setup("cuda");
      auto gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
      const std::string d = "{preconditioner: gmg, gmg_coarse: 10, gmg_cycle: " + std::to_string(cycle) +
                            ", gmg_tail: " + std::to_string(tail) + ", eps_cg: 1e-8}";
      auto gs = es->solver(params(PluginKind::Solver, "linear_pcg", d), setup);
      REQUIRE(dynamic_cast<pmb::cuda::CudaLinearPcgSolver*>(gs.get()) != nullptr);
      gm->prepare(qg.state(0));
      std::vector<double> u(2 * qg.N());
      gm->thermal_expansion_guess(u);
      const auto r = gs->solve(*gm, u, qg.state(0));
      const auto st = gs->statistics();
      std::printf("gmg cycle %d, gmg_tail %d: %.0f levels, %.0f in the tail, %ld PCG iterations, %s\n", cycle, tail,
                  st.at("gmg_levels"), st.at("gmg_tail_levels"), r.iterations, r.status.c_str());
      REQUIRE(r.converged);
      CHECK(st.at("gmg_levels") == 4);
      CHECK(st.at("gmg_tail_levels") == (tail == 0 ? 0 : tail == 60 ? 2 : 3));
      if (tail == 0) {
        u0 = u, it0 = r.iterations;
        continue;
      }
      CHECK(r.iterations == it0);
      std::size_t differ = 0;
      for (std::size_t i = 0; i < u.size(); ++i) differ += std::memcmp(&u[i], &u0[i], sizeof(double)) != 0;
      CHECK(differ == 0);
    }
  }
}

// The quench plate with no fixed node (what active_region.mode: all gives) on both backends:
// the CPU model, the GPU model and the linear_pcg solver of deck d on each.
struct FloatingPair {
  Quench qc, qg;
  pmb::PmbModel cpu;
  Setup setup;
  std::unique_ptr<MechanicsModel> gm;
  std::unique_ptr<Solver> cs, gs;
  explicit FloatingPair(const char* d) : cpu(qc.g, qc.st, qc.mat), setup(qg.setup("cuda")) {
    for (Quench* q : {&qc, &qg}) std::fill(q->fields.fixed.begin(), q->fields.fixed.end(), 0);
    gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
    const auto* es = registry().find(PluginKind::Solver, "linear_pcg");
    cs = es->solver(params(PluginKind::Solver, "linear_pcg", d), qc.setup("cpu"));
    gs = es->solver(params(PluginKind::Solver, "linear_pcg", d), setup);
    REQUIRE(dynamic_cast<pmb::cuda::CudaLinearPcgSolver*>(gs.get()) != nullptr);
  }
};

// Backtracking (session 18: the GPU halves a correction that does not reduce |F| up to
// solver.backtrack times, as the CPU has since session 9; before, it fell back at once). The
// floating quench plate started from the thermal-expansion guess turned rigidly by 0.2 and
// 0.4 rad about the plate's centre: the reference K cannot follow the rotation, corrections
// overshoot and are halved (the CPU's floating plate of tests/verification/test_linear_gmg.cpp:
// 5 and 14 halvings in 10 corrections). fallback: none, so both end where the corrections end:
// the same corrections, halvings and force evaluations, |F|^2 within 1e-6 relative (the
// matrix-free products differ by rounding only). The CPU must halve at least once over the two
// angles, else the case would not test the halving.
TEST_CASE("cuda linear_pcg halves failed corrections as the CPU does (backtracking, floating plate turned)",
          "[cuda][parity][gmg]") {
  if (!have_device()) return;
  double halvings_cpu = 0;
  for (const char* d : {"{preconditioner: gmg, operator: matrix_free, fallback: none}",
                        "{preconditioner: block_jacobi, operator: matrix_free, fallback: none}"})
    for (double th : {0.2, 0.4}) {
      INFO(d << ", turned by " << th << " rad");
      FloatingPair f(d);
      auto &qc = f.qc, &qg = f.qg;
      auto& cpu = f.cpu;
      auto& gm = f.gm;
      auto &cs = f.cs, &gs = f.gs;
      cpu.prepare(qc.state(0));
      gm->prepare(qg.state(0));
      const std::size_t N = qc.N();
      std::vector<double> uc(2 * N), ug(2 * N);
      cpu.thermal_expansion_guess(uc);
      gm->thermal_expansion_guess(ug);
      peritherm_test::turn_rigidly(qc.g, uc, th);
      peritherm_test::turn_rigidly(qg.g, ug, th);
      const auto rc = cs->solve(cpu, uc, qc.state(0));
      const auto rg = gs->solve(*gm, ug, qg.state(0));
      const auto stc = cs->statistics(), stg = gs->statistics();
      std::printf("linear_pcg %s turned by %.1f rad: cpu %s, %.0f corrections, %.0f halvings, %ld F; gpu %s, %.0f "
                  "corrections, %.0f halvings, %ld F; |F|^2 cpu %.6e gpu %.6e\n",
                  d, th, rc.status.c_str(), stc.at("linear_corrections"), stc.at("linear_backtracks"),
                  rc.force_evaluations, rg.status.c_str(), stg.at("linear_corrections"), stg.at("linear_backtracks"),
                  rg.force_evaluations, rc.residual2, rg.residual2);
      halvings_cpu += stc.at("linear_backtracks");
      CHECK(rg.status == rc.status);
      CHECK(stg.at("linear_corrections") == stc.at("linear_corrections"));
      CHECK(stg.at("linear_backtracks") == stc.at("linear_backtracks"));
      // after a correction that failed even halved ("diverged" with fallback none) the CPU evaluates F
      // once more at the restored iterate (linear_pcg.cpp); the GPU restores u and keeps its |F|
      CHECK(rg.force_evaluations == rc.force_evaluations - (rc.status == "diverged" ? 1 : 0));
      CHECK(std::abs(rg.residual2 - rc.residual2) <= 1e-6 * rc.residual2);
    }
  CHECK(halvings_cpu > 0);
}

// gmg on a plate with no fixed node (what active_region.mode: all gives): K is
// singular along the three rigid-body modes, and without their projection
// most GPU solves fell back to ncg (session 7: fig13_delta0.2). The CPU
// (linear_pcg.cpp, deflate: Gram-Schmidt of rigid_body_modes in centred,
// scaled coordinates) and the GPU (pcg_cuda.cu, RigidModes: orthogonal by
// construction in grid indices) project the same span out of mask F and out
// of du; the projectors agree to rounding (4e-14 of the vector, checked on the
// host). One solve from the thermal-expansion guess (linear_pcg_pair's
// checks), then four steps of the quench with bond breaking (12 solves, 301
// bonds on the CPU): both converge every solve without the ncg fallback (the
// counter linear_fallbacks, the summary's solver.linear_fallbacks; the CPU
// with its projection switched off falls back in 3 of these 12 solves,
// measured, so the check sees a missing or a wrong projection); per solve the
// PCG iterations agree within 10 % + 2 (the gmg cases above, with a fixed
// region, gave identical counts: the band is for a stop one or two iterations
// earlier or later where rounding puts |r| at the target); the broken bonds by
// the other cases' 1 % rule.
TEST_CASE("cuda linear_pcg gmg and block_jacobi on a plate with no fixed node match the CPU twin (rigid-body projection)",
          "[cuda][parity][gmg]") {
  if (!have_device()) return;
  auto floating = [](Quench& q) { std::fill(q.fields.fixed.begin(), q.fields.fixed.end(), 0); };
  {
    Quench qc, qg;
    floating(qc), floating(qg);
    pmb::PmbModel cpu(qc.g, qc.st, qc.mat);
    auto setup = qg.setup("cuda");
    auto gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
    for (const char* pre : {"{preconditioner: gmg, operator: matrix_free", "{preconditioner: block_jacobi, operator: matrix_free"})
      for (double eps : {5e-5, 1e-8}) {
        // block-Jacobi at 1e-8 could meet max_linear_iterations on this plate (its PCG needs ~10x gmg's)
        if (std::string(pre).find("block_jacobi") != std::string::npos && eps < 1e-6) continue;
        INFO(pre << ", eps " << eps);
        const auto [stc, stg] = linear_pcg_pair(pre, eps, qc, qg, cpu, *gm);
        CHECK(stc.at("linear_fallbacks") == 0);
        CHECK(stg.at("linear_fallbacks") == 0);
      }
  }
  // block_jacobi (session 18): the projection for every preconditioner, on the CPU and the GPU
  for (const char* d : {"{preconditioner: gmg, operator: matrix_free}", "{preconditioner: gmg, gmg_lag: 3}",
                        "{preconditioner: block_jacobi, operator: matrix_free}"}) {
    INFO(d);
    FloatingPair f(d);
    auto &qc = f.qc, &qg = f.qg;
    auto& cpu = f.cpu;
    auto &cs = f.cs, &gs = f.gs;
    const BreakCounts b = break_four_steps(qc, qg, cpu, *f.gm, *cs, *gs);
    const auto stc = cs->statistics(), stg = gs->statistics();
    std::printf("linear_pcg %s, no fixed node: bonds broken over 4 steps: cpu %zu, gpu %zu, bond halves differing "
                "%zu; PCG iterations cpu %.0f gpu %.0f in %zu solves; fallbacks cpu %.0f gpu %.0f\n",
                d, b.cpu, b.gpu, b.differ,
                double(dynamic_cast<linear::LinearPcgSolver&>(*cs).stats().pcg_iterations),  // the CPU's map has no
                stg.at("linear_pcg_iterations"),  // linear_pcg_iterations (session 12: map::at on the H100)
                b.it_cpu.size(), stc.at("linear_fallbacks"), stg.at("linear_fallbacks"));
    CHECK(stc.at("linear_fallbacks") == 0);
    CHECK(stg.at("linear_fallbacks") == 0);
    REQUIRE(b.it_cpu.size() == b.it_gpu.size());
    for (std::size_t k = 0; k < b.it_cpu.size(); ++k) {
      INFO("solve " << k << ": PCG iterations cpu " << b.it_cpu[k] << ", gpu " << b.it_gpu[k]);
      CHECK(std::abs(b.it_gpu[k] - b.it_cpu[k]) <= 2 + b.it_cpu[k] / 10);
    }
    REQUIRE(b.cpu > 0);
    CHECK(b.differ <= 2 * (b.cpu / 100));
  }
}

// ---------------------------------------------------------------------------
// The failure rounds on the device (issue 15, item 2): critical_stretch with
// G0(T) (Eq. A2), bridging_bonds (Eq. 16), the velocity and the damage
// (Eq. 11) computed on the GPU over the device bond bits, against the CPU
// criteria on the same u, u_prev and T.

namespace {

// The host's round on a copy of the state: v, damage, each criterion then the damage again.
struct HostRound {
  BondState bonds;
  Fields fields;
  std::size_t broken[2] = {0, 0};
};
HostRound host_round(const Quench& q, std::vector<std::unique_ptr<FailureCriterion>>& crit) {
  HostRound h{q.bonds, q.fields};
  const std::size_t N = q.N();
  for (std::size_t i = 0; i < 2 * N; ++i) h.fields.velocity[i] = h.fields.u[i] - h.fields.u_prev[i];
  compute_damage(q.g, q.st, h.bonds, h.fields.damage);
  Log log{Log::Quiet};
  for (std::size_t c = 0; c < crit.size(); ++c) {
    RunState st{q.g, q.st, q.mat, h.bonds, h.fields, StepInfo{0, 3, 0.0, 0.0}, q.T_ref, log};
    h.broken[c] = crit[c]->apply(st);
    if (h.broken[c]) compute_damage(q.g, q.st, h.bonds, h.fields.damage);
  }
  return h;
}

bool same_bits(const std::vector<double>& a, const std::vector<double>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}
// Bond words compared as one boolean: Catch2 would print both vectors (tens of
// thousands of words) for every assertion under -s, which took the device
// step past its time limit in session 6 (data/device/session6/README.md).
bool same_words(const std::vector<std::uint32_t>& a, const std::vector<std::uint32_t>& b) { return a == b; }

}  // namespace

TEST_CASE("cuda failure rounds on the device break exactly the CPU criteria's bonds", "[cuda][parity][failure]") {
  if (!have_device()) return;
  Quench q;
  q.mat.fracture_energy.temperature_dependent = true;  // s0(T) by Eqs. 10, A2
  const std::size_t N = q.N();
  auto setup = q.setup("cuda");
  auto gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
  auto gs = registry().find(PluginKind::Solver, "ncg")->solver(params(PluginKind::Solver, "ncg", "{}"), setup);
  DeviceStep* ds = gm->device_step();
  REQUIRE(ds != nullptr);
  // bridging_bonds with d_min 0.05 (the notch's neighbours are damaged up to 0.5)
  const char* decks[2] = {"{}", "{d_min: 0.05}"};
  const char* types[2] = {"critical_stretch", "bridging_bonds"};
  std::vector<std::unique_ptr<FailureCriterion>> host;
  std::vector<std::unique_ptr<DeviceFailure>> dev;
  for (int c = 0; c < 2; ++c) {
    host.push_back(registry().find(PluginKind::Failure, types[c])->failure(params(PluginKind::Failure, types[c], decks[c]),
                                                                          setup));
    dev.push_back(host.back()->device_failure(setup));
    REQUIRE(dev.back() != nullptr);
  }
  std::size_t total[2] = {0, 0}, rounds = 0;
  std::vector<double> vel(2 * N);
  // Six steps of the quench, each re-solved until no bond breaks (at most 3
  // rounds); at every round the host's criteria run on a copy of the state
  // with the same u, u_prev, T and bits, and the device's must give the same
  // bits. Exact: the decisions are the same host-device functions
  // (criteria_law.hpp, node_damage, hd::exp, hd::hypot: IEEE operations one
  // by one), decide-then-break makes them independent of the order of nodes,
  // and v = u - u_prev is one subtraction. Steps 2 and 4 also get a swirling
  // u_prev (v = a vortex about the notch tip) so that Eq. 16 breaks bonds.
  for (int step = 0; step < 6; ++step) {
    q.temperature(step);
    auto st = q.state(step);
    gm->prepare(st);
    if (step == 0) gm->thermal_expansion_guess(q.fields.u);
    for (int round = 0; round < 3; ++round) {
      auto r = gs->solve(*gm, q.fields.u, st);
      REQUIRE(r.converged);
      if (round == 0 && (step == 2 || step == 4)) {
        const double a = 1e-3 * maxabs(q.fields.u);
        for (std::size_t n = 0; n < N; ++n) {
          const double x = q.g.xn(n) - 1.0e-3, y = q.g.yn(n);  // about the notch tip (1 mm, 0)
          q.fields.u_prev[n] = q.fields.u[n] + a * y / 1e-3;
          q.fields.u_prev[n + N] = q.fields.u[n + N] - a * x / 1e-3;
        }
        ds->host_fields_changed();  // u_prev changed on the host: copied at the next round
      }
      const HostRound h = host_round(q, host);
      ds->begin_round(st);
      std::size_t b[2];
      for (int c = 0; c < 2; ++c) {
        b[c] = dev[c]->apply(ds->fields());
        if (b[c]) ds->update_damage();
      }
      ds->bonds_to_host(q.bonds);
      ds->damage_to_host(q.fields.damage, true);  // after the first round only the changed words travel
      ds->velocity_to_host(vel);
      INFO("step " << step << " round " << round);
      CHECK(b[0] == h.broken[0]);
      CHECK(b[1] == h.broken[1]);
      CHECK(std::equal(q.bonds.words().begin(), q.bonds.words().end(), h.bonds.words().begin()));
      CHECK(same_bits(q.fields.damage, h.fields.damage));
      CHECK(same_bits(vel, h.fields.velocity));
      total[0] += b[0], total[1] += b[1], ++rounds;
      if (b[0] + b[1] == 0) break;
      gm->prepare(st);  // the device bits are the host's version: not copied again
    }
    q.fields.u_prev = q.fields.u;
    ds->end_step();
  }
  std::printf("device failure rounds: %zu rounds, critical_stretch %zu, bridging_bonds %zu bonds, bit-identical "
              "to the CPU criteria\n", rounds, total[0], total[1]);
  REQUIRE(total[0] > 0);  // both criteria exercised
  REQUIRE(total[1] > 0);
}

// The failure rounds' copies back to the host send only the words that changed (bond bits, damage:
// ChangedCopy): exact, each round's host array must equal the device's, with the changed words alone
// sent up to a sixteenth of the array and the whole array above it or when the host's is not current.
// A small array (direct copies) and one over 1 MiB (the pinned staging), of no power-of-two length.
TEST_CASE("cuda changed-words copy to the host is exact", "[cuda][parity]") {
  if (!have_device()) return;
  for (const std::size_t n : {std::size_t(1000), (std::size_t(1) << 19) + 3}) {
    INFO("n = " << n);
    CHECK(pmb::cuda::changed_copy_check(n, 7) == "");
  }
}

// weak_nodes (not in the paper): the device's per-node decision (law::weak_node
// over the device bond bits, the host's coefficients) against the CPU's on the
// same bits. Every 23rd node is stripped to a fan of bonds about +x whose
// half-angle grows with the node index (0 to 45 degrees), so that some are
// weak at 0.01 and some are not; exact: the same additions in the same order.
TEST_CASE("cuda weak_nodes on the device breaks exactly the CPU's bonds", "[cuda][parity][failure]") {
  if (!have_device()) return;
  Quench q;
  const std::size_t N = q.N();
  for (std::size_t n = 0; n < N; n += 23) {
    const double a = std::tan(0.25 * M_PI * static_cast<double>(n % 97) / 96.0);
    for (int k = 0; k < q.st.size(); ++k) {
      const StencilOffset& o = q.st.offsets[k];
      if (!(o.di > 0 && std::abs(o.dj) <= a * o.di)) q.bonds.break_bond(n, k);
    }
  }
  auto setup = q.setup("cuda");
  auto gm = registry().find(PluginKind::Mechanics, "pmb")->mechanics(params(PluginKind::Mechanics, "pmb", "{}"), setup);
  DeviceStep* ds = gm->device_step();
  REQUIRE(ds != nullptr);
  std::vector<std::unique_ptr<FailureCriterion>> host;
  host.push_back(registry().find(PluginKind::Failure, "weak_nodes")
                     ->failure(params(PluginKind::Failure, "weak_nodes", "{}"), setup));
  auto dev = host.back()->device_failure(setup);
  REQUIRE(dev != nullptr);
  auto st = q.state(0);
  gm->prepare(st);
  std::size_t total = 0;
  for (int round = 0; round < 3; ++round) {  // a second round: the neighbours that became weak
    const HostRound h = host_round(q, host);
    ds->begin_round(st);
    const std::size_t b = dev->apply(ds->fields());
    if (b) ds->update_damage();
    ds->bonds_to_host(q.bonds);
    INFO("round " << round);
    CHECK(b == h.broken[0]);
    CHECK(same_words(std::vector<std::uint32_t>(q.bonds.words().begin(), q.bonds.words().end()),
                     std::vector<std::uint32_t>(h.bonds.words().begin(), h.bonds.words().end())));
    total += b;
    if (b == 0) break;
    gm->prepare(st);
  }
  std::printf("device weak_nodes: %zu bonds broken, bit-identical to the CPU criterion\n", total);
  REQUIRE(total > 0);
}

namespace {
// The tests' small quench deck (support/small_quench.hpp) at delta 0.4 mm, m 6 (180 x 60
// nodes), with G0(T), on the cuda backend, 40 steps: the front passes the notch (x = 0) at
// step 25 and ends 1.8 mm past it, so bonds break (REQUIRE below). A case's own sets follow.
const std::vector<std::string> kDeviceQuenchSets{
    "domain.horizon=0.4mm", "domain.m=6", "material.fracture_energy.model=temperature_dependent",
    "execution.backend=cuda", "run.steps=40", "run.output_every=10"};

std::filesystem::path fresh_dir(const std::string& name) {
  // under the temporary folder (the carried binary runs where its build folder does not exist)
  auto d = std::filesystem::temp_directory_path() /
           ("peritherm_cuda_parity_" + std::to_string(::getpid()) + "_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

struct RunResult {
  std::vector<StepRecord> records;
  std::vector<std::uint32_t> bonds;
  Fields fields;
  std::string rounds;
  std::map<std::string, double> counters;  // the summary's solver counters that the run has
};
// The solver counters a resumed run must count over the whole run (docs/output.md, "Resume";
// session 13: the CUDA linear_pcg's go into the checkpoint by name).
const char* const kRunCounters[] = {"solver.linear_pcg_iterations", "solver.linear_pcg_solves",
                                    "solver.linear_corrections", "solver.linear_solves", "solver.linear_fallbacks",
                                    "solver.ncg_iterations", "solver.force_evaluations"};
RunResult run_deck(const std::vector<std::string>& sets, const std::string& dir, std::optional<int> stop_after = {},
                   bool resume = false) {
  Log quiet(Log::Quiet);
  std::vector<std::string> all = kDeviceQuenchSets;
  all.insert(all.end(), sets.begin(), sets.end());
  Simulation s(load_deck_string(peritherm_test::kSmallQuench, "q.yaml", ".", all, registry()), registry(), quiet);
  RunOptions o;
  o.output_dir = dir;
  o.stop_after = stop_after;
  o.resume = resume;
  const int rc = s.run(o);
  REQUIRE(rc == (stop_after ? 3 : 0));
  RunResult r{s.records(), {s.bonds().words().begin(), s.bonds().words().end()}, s.fields(),
              s.summary().text("execution.failure_rounds"), {}};
  for (const char* key : kRunCounters)
    if (s.summary().has(key)) r.counters[key] = s.summary().number(key);
  return r;
}
}  // namespace

TEST_CASE("cuda run: failure rounds on the device give the host path's run step by step", "[cuda][parity][failure]") {
  if (!have_device()) return;
  for (const char* solver : {"solver.type=linear_pcg", "solver.type=ncg"}) {
    INFO(solver);
    const RunResult d = run_deck({solver}, fresh_dir("device").string());
    const RunResult h = run_deck({solver, "execution.failure_rounds=host"}, fresh_dir("host").string());
    CHECK(d.rounds == "\"device\"");
    CHECK(h.rounds == "\"host\"");
    // The same GPU solver on both (deterministic: fixed-order reductions), the
    // same decisions in the failure rounds (previous test case): the two runs
    // are the same run, bit for bit, step by step.
    REQUIRE(d.records.size() == h.records.size());
    long broken = 0;
    for (std::size_t i = 0; i < d.records.size(); ++i) {
      INFO("step " << d.records[i].step);
      CHECK(d.records[i].bonds_broken == h.records[i].bonds_broken);
      CHECK(d.records[i].rounds == h.records[i].rounds);
      CHECK(d.records[i].iterations == h.records[i].iterations);
      broken += d.records[i].bonds_broken;
    }
    CHECK(same_words(d.bonds, h.bonds));
    CHECK(same_bits(d.fields.u, h.fields.u));
    CHECK(same_bits(d.fields.damage, h.fields.damage));
    CHECK(same_bits(d.fields.velocity, h.fields.velocity));
    std::printf("cuda run (%s): %zu steps, %ld bonds broken, device rounds == host rounds bit for bit\n", solver,
                d.records.size(), broken);
    REQUIRE(broken > 0);
    // Stopped after step 28 (bonds break from step 25 on: 2918 by step 40 in a CPU
    // linear_pcg run of this deck) and resumed (a fresh device: u_prev and the
    // bits come from the checkpoint): the same run again.
    const std::string dir = fresh_dir("resume").string();
    run_deck({solver}, dir, 28);
    const RunResult r = run_deck({solver}, dir, {}, true);
    CHECK(same_words(r.bonds, d.bonds));
    CHECK(same_bits(r.fields.u, d.fields.u));
    CHECK(same_bits(r.fields.damage, d.fields.damage));
    // and the resumed summary counts the whole run: the same solver counters as the uninterrupted
    // run (block-Jacobi and ncg keep no state between steps, so the counts are exact)
    CHECK(!d.counters.empty());
    for (const auto& [key, value] : d.counters) {
      INFO(key);
      REQUIRE(r.counters.count(key));
      CHECK(r.counters.at(key) == value);
    }
  }
}

// ---------------------------------------------------------------------------
// verlet's device time loop (issue 22, item 1: plugins/solver_dynamic/cuda/verlet_cuda.cu):
// u, v and F on the GPU for the whole load step, the failure checks on the
// device failure rounds (or on the host ones, u copied at each check), against
// the CPU loop on the tests' small quench deck (support/small_quench.hpp: 45 x
// 15 nodes, m 3) run through the step driver.

namespace {
struct VerletRun {
  std::vector<StepRecord> records;
  std::vector<std::uint32_t> bonds;
  std::vector<double> u, v;  // displacement and verlet's velocity after the last load step
  std::map<std::string, double> stats;  // the solver's statistics (summary solver.*)
  std::string rounds, log;              // execution.failure_rounds, the run's log
};
VerletRun run_verlet(const std::vector<std::string>& sets, const std::string& name) {
  // the log at its normal level into a file: it says which time loop ran
  std::FILE* f = std::tmpfile();
  REQUIRE(f != nullptr);
  VerletRun r;
  {
    Log log(Log::Normal, f);
    std::vector<std::string> all = {"run.output_every=100", "execution.threads=1"};
    all.insert(all.end(), sets.begin(), sets.end());
    Simulation s(load_deck_string(peritherm_test::kSmallQuench, "q.yaml", ".", all, registry()), registry(), log);
    RunOptions o;
    o.output_dir = fresh_dir(name).string();
    REQUIRE(s.run(o) == 0);
    const auto* vs = dynamic_cast<const dynamic::VerletSolver*>(&s.solver());
    REQUIRE(vs != nullptr);
    r.records = s.records();
    r.bonds.assign(s.bonds().words().begin(), s.bonds().words().end());
    r.u = s.fields().u;
    r.v = vs->velocity();
    r.stats = vs->statistics();
    r.rounds = s.summary().text("execution.failure_rounds");
  }
  std::fflush(f);
  std::rewind(f);
  char buf[4096];
  std::size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) r.log.append(buf, got);
  std::fclose(f);
  return r;
}
bool ran_on_device(const VerletRun& r) { return r.log.find("the time loop runs on the device") != std::string::npos; }
// max |a - b| / max |b|
double rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  REQUIRE(a.size() == b.size());
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(a[i] - b[i]));
  const double m = maxabs(b);
  return m > 0 ? d / m : d;
}
std::vector<std::string> keys_of(const std::map<std::string, double>& m) {
  std::vector<std::string> k;
  for (const auto& [key, value] : m) k.push_back(key);
  return k;
}
}  // namespace

TEST_CASE("cuda verlet: the device time loop gives the CPU loop's u and v", "[cuda][parity][verlet]") {
  if (!have_device()) return;
  // No failure criteria; 7 load steps (0..6) of 100 time steps from the thermal-expansion guess
  // at rest (initial_state rest: no adr, whose host reductions would follow the fast forces'
  // rounding into a different iterate: here the two runs differ by the forces' rounding only).
  const long steps = 7 * 100;
  const std::vector<std::string> base = {"failure=[]", "run.steps=6"};
  auto with = [&](std::vector<std::string> extra, const char* solver) {
    std::vector<std::string> v = base;
    v.push_back(solver);
    v.insert(v.end(), extra.begin(), extra.end());
    return v;
  };
  const char* kAuto = "solver={type: verlet, time_steps: 100, damping: 1e5, initial_state: rest}";
  const char* kHost = "solver={type: verlet, time_steps: 100, damping: 1e5, initial_state: rest, time_loop: host}";
  const VerletRun cpu = run_verlet(with({}, kAuto), "verlet_cpu");
  const VerletRun ieee = run_verlet(with({"execution.backend=cuda", "mechanics.cuda_fp64=ieee"}, kAuto), "verlet_ieee");
  const VerletRun fast = run_verlet(with({"execution.backend=cuda"}, kAuto), "verlet_fast");
  const VerletRun fast_host = run_verlet(with({"execution.backend=cuda"}, kHost), "verlet_fast_host");
  CHECK(!ran_on_device(cpu));
  CHECK(ran_on_device(ieee));
  CHECK(ran_on_device(fast));
  CHECK(!ran_on_device(fast_host));
  CHECK(fast_host.log.find("time_loop: host") != std::string::npos);
  REQUIRE(cpu.stats.at("time_steps") == steps);
  for (const VerletRun* r : {&ieee, &fast, &fast_host}) {
    CHECK(keys_of(r->stats) == keys_of(cpu.stats));  // the same statistics keys as the host loop
    CHECK(r->stats.at("time_steps") == steps);
    CHECK(r->stats.at("simulated_time_seconds") == cpu.stats.at("simulated_time_seconds"));
    CHECK(r->stats.at("time_step_seconds") == cpu.stats.at("time_step_seconds"));
    REQUIRE(r->records.size() == cpu.records.size());
    for (std::size_t i = 0; i < cpu.records.size(); ++i)  // 1 + 100 force evaluations per load step
      CHECK(r->records[i].force_evaluations == cpu.records[i].force_evaluations);
  }
  const double ieee_u = rel_diff(ieee.u, cpu.u), ieee_v = rel_diff(ieee.v, cpu.v);
  const double fast_u = rel_diff(fast.u, cpu.u), fast_v = rel_diff(fast.v, cpu.v);
  const double ke_ieee = std::abs(ieee.stats.at("kinetic_energy") / cpu.stats.at("kinetic_energy") - 1);
  std::printf("verlet device loop, %ld time steps: ieee vs cpu max|du|/max|u| %.3e, max|dv|/max|v| %.3e (%s); "
              "fast vs cpu %.3e, %.3e; fast device vs fast host loop %s; kinetic energy ieee/cpu - 1 = %.2e\n",
              steps, ieee_u, ieee_v, same_bits(ieee.u, cpu.u) && same_bits(ieee.v, cpu.v) ? "bit-identical" : "differ",
              fast_u, fast_v, same_bits(fast.u, fast_host.u) && same_bits(fast.v, fast_host.v) ? "bit-identical" : "differ",
              ke_ieee);
  // (1) ieee: the force pass is the CPU kernel's operations one by one (bit-identical bond
  // forces, the per-node sum in the CPU's order of offsets), the kicks and the drift are the
  // same dynamics.hpp functions of IEEE operations rounded one by one (no contraction on the
  // device, none in the host build): the two loops are the same computation. Expected
  // bit-identical; the bound is the brief's 1e-13 of the largest value.
  CHECK(ieee_u <= 1e-13);
  CHECK(ieee_v <= 1e-13);
  // (2) the device loop against the host loop on the same GPU model (fast): the same force
  // pass on the same u, the same operations per dof: identical, bit for bit.
  CHECK(same_bits(fast.u, fast_host.u));
  CHECK(same_bits(fast.v, fast_host.v));
  // (3) fast against the CPU: each force evaluation differs by rounding, a relative eps_F of
  // max|F| (the force test's fp64 bound is 1e-10, its measured value ~1e-13; eps_F = 1e-12
  // here). The difference e of the two trajectories obeys the linearised, stable equation
  // rho e'' = -K e + delta: per mode of frequency w the response to a forcing delta over a
  // time t is at most t delta / (rho w), against the mode's own amplitude ~ F / (rho w^2):
  // a relative error <= eps_F w t, and w dt <= 2 dt / dt_crit = 1.4 (safety factor 0.7), so
  // <= 1.4 n eps_F after n steps, the same for v; a factor 2 for the max norm over the modes
  // and the PMB's mild nonlinearity: 2.8 n eps_F (2e-9 at n = 700).
  const double bound = 2.8 * double(steps) * 1e-12;
  CHECK(fast_u <= bound);
  CHECK(fast_v <= bound);
  // the kinetic energy: the same v summed in another order (block sums): to rounding
  CHECK(ke_ieee <= 1e-12);
}

TEST_CASE("cuda verlet: bonds break in the device time loop as in the CPU loop", "[cuda][parity][verlet]") {
  if (!have_device()) return;
  // test_dynamic's verlet deck: 24 load steps of 150 time steps, the adr equilibrium first,
  // critical_stretch and bridging_bonds after every drift (failure_every 1) or every 4th;
  // cuda_fp64 ieee. The CPU loop, the device loop with the failure rounds on the device, and
  // (failure_every 1) the device loop with the failure rounds on the host (u copied at each
  // check). Exact: bit-identical forces (ieee) and kicks (dynamics.hpp, IEEE operations one
  // by one), the adr's reductions on the host of the same forces, and the criteria the same
  // host-device functions on the same u (the failure-round tests above): the same run, so the
  // same bonds break in the same load step, and u and v are the same bits.
  for (const char* every : {"1", "4"}) {
    INFO("failure_every " << every);
    const std::string solver =
        std::string("solver={type: verlet, time_steps: 150, damping: 1e5, failure_every: ") + every + "}";
    const std::vector<std::string> base = {solver, "run.steps=24"};
    auto with = [&](std::vector<std::string> extra) {
      std::vector<std::string> v = base;
      v.insert(v.end(), extra.begin(), extra.end());
      return v;
    };
    const VerletRun cpu = run_verlet(base, std::string("verlet_break_cpu_") + every);
    std::vector<VerletRun> gpu;
    gpu.push_back(run_verlet(with({"execution.backend=cuda", "mechanics.cuda_fp64=ieee"}),
                             std::string("verlet_break_dev_") + every));
    if (std::string(every) == "1")
      gpu.push_back(run_verlet(with({"execution.backend=cuda", "mechanics.cuda_fp64=ieee", "execution.failure_rounds=host"}),
                               "verlet_break_host_rounds"));
    const double in_loop = cpu.stats.at("bonds_broken_in_time_loop");
    REQUIRE(in_loop > 0);  // the deck must break bonds inside the time loop
    for (std::size_t g = 0; g < gpu.size(); ++g) {
      const VerletRun& r = gpu[g];
      INFO("failure rounds " << r.rounds);
      CHECK(r.rounds == (g == 0 ? "\"device\"" : "\"host\""));
      CHECK(ran_on_device(r));
      if (g == 1) CHECK(r.log.find("copies u to the host at each failure check") != std::string::npos);
      REQUIRE(r.records.size() == cpu.records.size());
      long differ_steps = 0;
      for (std::size_t i = 0; i < cpu.records.size(); ++i) {
        INFO("load step " << cpu.records[i].step);
        CHECK(r.records[i].bonds_broken == cpu.records[i].bonds_broken);
        CHECK(r.records[i].iterations == cpu.records[i].iterations);
        differ_steps += r.records[i].bonds_broken != cpu.records[i].bonds_broken;
      }
      CHECK(r.stats.at("bonds_broken_in_time_loop") == in_loop);
      CHECK(r.stats.at("last_break_time_seconds") == cpu.stats.at("last_break_time_seconds"));
      CHECK(keys_of(r.stats) == keys_of(cpu.stats));
      CHECK(same_words(r.bonds, cpu.bonds));
      CHECK(same_bits(r.u, cpu.u));
      CHECK(same_bits(r.v, cpu.v));
      std::printf("verlet failure_every %s, rounds %s: %g bonds broken in the time loop (cpu %g), %ld load steps "
                  "with another count, u %s, v %s\n",
                  every, r.rounds.c_str(), r.stats.at("bonds_broken_in_time_loop"), in_loop, differ_steps,
                  same_bits(r.u, cpu.u) ? "bit-identical" : "differs", same_bits(r.v, cpu.v) ? "bit-identical" : "differs");
    }
  }
}
#else
TEST_CASE("cuda parity (no CUDA in this build)", "[cuda][parity]") {
  peritherm_test::skip("this build has no CUDA backend (configure with PERITHERM_ENABLE_CUDA=ON and nvcc)");
}
#endif
