// The dynamic solvers (plugins/solver_dynamic, issue 22): the wave speed of
// verlet in a bar against sqrt(E / rho), its energy conservation without
// breaking at second order in dt, adr against ncg and the direct (Newton,
// sparse LU) solve on an elastic plate, and verlet through the step driver:
// bonds breaking inside the time loop, kill-and-resume equal to one run.
#include <catch2/catch.hpp>
#include <yaml-cpp/yaml.h>

#include <omp.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "core/schema.hpp"
#include "dynamic_solvers.hpp"
#include "dynamics.hpp"
#include "input/deck.hpp"
#include "ncg_solver.hpp"
#include "pmb_fixture.hpp"
#include "run/builtin.hpp"
#include "run/simulation.hpp"
#include "support/small_quench.hpp"

using namespace pmbtest;
using peritherm::dynamic::AdrOptions;
using peritherm::dynamic::AdrSolver;
using peritherm::dynamic::VerletOptions;
using peritherm::dynamic::VerletSolver;

namespace {

// One OpenMP thread for the small plates of these tests: thousands of short parallel loops
// per solve cost more in barriers than they gain, and under ctest -j2 two tests' spinning
// threads share two cores (the adr test took 144 s there with the default, 3 s alone).
struct OneThread {
  int before = omp_get_max_threads();
  OneThread() { omp_set_num_threads(1); }
  ~OneThread() { omp_set_num_threads(before); }
};

// Kinetic plus strain energy per unit thickness (J/m): the Hamiltonian of rho u_tt = F.
double total_energy(Plate& p, const std::vector<double>& u, const std::vector<double>& v, double rho) {
  double ke = 0;
  for (double x : v) ke += 0.5 * rho * x * x * p.g.node_volume();
  return ke + p.model->energy(u);
}

// The x position of the largest width-averaged u_x right of x_min (parabolic peak).
double pulse_peak(const Plate& p, const std::vector<double>& u, double x_min) {
  const int nx = p.g.nx, ny = p.g.ny;
  std::vector<double> prof(nx, 0.0);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) prof[i] += u[p.g.index(i, j)] / ny;
  int best = -1;
  for (int i = 1; i + 1 < nx; ++i)
    if (p.g.x(i) > x_min && (best < 0 || prof[i] > prof[best])) best = i;
  const double a = prof[best - 1], b = prof[best], c = prof[best + 1];
  return p.g.x(best) + 0.5 * p.g.dx * (a - c) / (a - 2 * b + c);
}

}  // namespace

TEST_CASE("verlet: a pulse in a bar travels at sqrt(E / rho)", "[dynamic][verlet][verification]") {
  OneThread one;
  // A strip 60 x 2 mm (delta 0.5 mm, m 3: 360 x 12 nodes), free edges, no
  // thermal load. A smooth longitudinal pulse u_x = A exp(-((x - x_c)/w)^2)
  // released at rest splits into two halves moving at the bar speed
  // c_0 = sqrt(E / rho) (plane stress strip, free lateral contraction).
  const double w_pulse = 8e-3, A = 1e-8;  // strain ~ 3e-6: linear
  Plate p(60e-3, 2e-3, 0.5e-3, 3, 0.0, -1e-3);
  p.prepare();
  const std::size_t N = p.N();
  const double xc = 20e-3;
  std::vector<double> u(2 * N, 0.0), v(2 * N, 0.0);
  for (std::size_t n = 0; n < N; ++n) u[n] = A * std::exp(-std::pow((p.g.xn(n) - xc) / w_pulse, 2));
  VerletOptions o;
  o.density = p.mat.density;
  o.time_steps = 1;
  VerletSolver s{o};
  const double c0 = std::sqrt(p.mat.youngs_modulus / p.mat.density);
  const double dt = 0.7 * s.critical_time_step(*p.model);
  const double travel = 20e-3;  // the right half's peak moves 20 mm: from x = 20 to 40 mm
  const long steps = static_cast<long>(std::lround(travel / c0 / dt));
  REQUIRE(s.integrate(*p.model, u, v, p.fixed, steps / 2, dt, nullptr).converged);
  const double x1 = pulse_peak(p, u, xc + 2e-3);
  REQUIRE(s.integrate(*p.model, u, v, p.fixed, steps - steps / 2, dt, nullptr).converged);
  const double x2 = pulse_peak(p, u, xc + 5e-3);
  const double c = (x2 - x1) / ((steps - steps / 2) * dt);
  double C11 = 0, C12 = 0;
  for (int k = 0; k < p.st.force_count; ++k) {
    const auto& of = p.st.offsets[k];
    const double coef = p.model->spring_constant() * of.micromodulus * of.volume_factor * p.g.node_volume();
    C11 += 0.5 * coef * std::pow(of.xi_x, 4) / std::pow(of.length, 3);
    C12 += 0.5 * coef * of.xi_x * of.xi_x * of.xi_y * of.xi_y / std::pow(of.length, 3);
  }
  const double ch = std::sqrt((C11 - C12 * C12 / C11) / p.mat.density);
  std::printf("discrete: C11 %.4e C12/C11 %.4f, bar speed %.1f (%.2f %%), measured/discrete %.4f\n", C11, C12 / C11, ch, 100 * (ch / c0 - 1), c / ch);
  std::printf("verlet bar: dt %.3e s (dt_crit %.3e s), %ld steps, c = %.1f m/s, sqrt(E/rho) = %.1f m/s (%.2f %%)\n",
              dt, dt / 0.7, steps, c, c0, 100 * (c / c0 - 1));
  // Two parts, each with its own bound:
  // (1) the discrete model's long-wave bar speed c_h = sqrt((C11 - C12^2/C11) / rho),
  //     C11, C12 the stencil's moduli (sums over the bonds above), against c0:
  //     the m = 3 stencil's modulus error, computed exactly: -1.45 % here; bound 2 %.
  CHECK(std::abs(ch / c0 - 1) < 0.02);
  // (2) the measured speed (peak between travel 10 and 20 mm, so that the start-up
  //     transient of the released pulse cancels) against c_h: PD dispersion at
  //     delta/w = 1/16 and the strip's lateral inertia (Pochhammer-Love) slow the
  //     peak; measured -1.5 % (w = 4 mm: -2.7 %, a 4 mm strip: -3.9 %: both shrink as the
  //     pulse widens against delta and the strip width, as dispersion does); bound 2.5 %.
  CHECK(std::abs(c / ch - 1) < 0.025);
  // together: within 4 % of sqrt(E / rho), and slower than the 2D plane-wave speed
  // sqrt(E / (rho (1 - nu^2))) (6.1 % faster, nu = 1/3) by more than the bounds
  CHECK(std::abs(c / c0 - 1) < 0.04);
  CHECK(c < c0 / std::sqrt(1 - 1.0 / 9) * 0.96);
}

TEST_CASE("verlet: energy is conserved without breaking, error O(dt^2)", "[dynamic][verlet][verification]") {
  OneThread one;
  // A free 5 x 3 mm plate (delta 0.5 mm, m 3), no thermal load, an initial
  // smooth displacement (strain ~ 1e-3, where the PMB force is nonlinear)
  // released at rest. Velocity Verlet is symplectic and second order: the
  // energy error stays bounded and its largest excursion over a fixed time
  // scales as dt^2 (ratio 4 for dt / 2).
  Plate p(5e-3, 3e-3, 0.5e-3, 3, 0.0, -1.5e-3);
  p.prepare();
  const std::size_t N = p.N();
  std::vector<double> u0(2 * N);
  for (std::size_t n = 0; n < N; ++n) {
    const double x = p.g.xn(n) / 5e-3, y = p.g.yn(n) / 3e-3;
    u0[n] = 2e-6 * std::sin(M_PI * x) * std::cos(2 * M_PI * y);
    u0[n + N] = 1.5e-6 * std::cos(1.5 * M_PI * x) * (y + 0.3 * y * y);
  }
  VerletOptions o;
  o.density = p.mat.density;
  VerletSolver s{o};
  const double dt0 = 0.5 * s.critical_time_step(*p.model);
  const long steps0 = 200;  // 200 dt_crit / 2 = 2.8 us: ~ 2 longitudinal wave crossings of the 5 mm plate
  double err[2] = {0, 0};
  for (int level = 0; level < 2; ++level) {
    const long k = 1L << level;
    std::vector<double> u = u0, v(2 * N, 0.0);
    const double E0 = total_energy(p, u, v, o.density);
    for (long i = 0; i < steps0 * k; ++i) {
      REQUIRE(s.integrate(*p.model, u, v, p.fixed, 1, dt0 / k, nullptr).converged);
      err[level] = std::max(err[level], std::abs(total_energy(p, u, v, o.density) - E0) / E0);
    }
  }
  std::printf("verlet energy: max |E - E0|/E0 = %.3e (dt), %.3e (dt/2), ratio %.3f\n", err[0], err[1],
              err[0] / err[1]);
  CHECK(err[0] < 1e-2);  // bounded at half the stable step
  // second order: 4 within 15 % (higher-order terms at dt = dt_crit / 2)
  CHECK(err[0] / err[1] > 3.4);
  CHECK(err[0] / err[1] < 4.6);
}

TEST_CASE("verlet: viscous damping removes energy", "[dynamic][verlet]") {
  OneThread one;
  Plate p(5e-3, 3e-3, 0.5e-3, 3, 0.0, -1.5e-3);
  p.prepare();
  const std::size_t N = p.N();
  std::vector<double> u(2 * N, 0.0), v(2 * N, 0.0);
  for (std::size_t n = 0; n < N; ++n) u[n] = 2e-6 * std::sin(M_PI * p.g.xn(n) / 5e-3);
  VerletOptions o;
  o.density = p.mat.density;
  o.damping = 2e6;  // 1/s: e-folding of the velocity in 0.5 us, ~ 2 crossings of the plate
  VerletSolver s{o};
  const double dt = 0.5 * s.critical_time_step(*p.model);
  const double E0 = total_energy(p, u, v, o.density);
  REQUIRE(s.integrate(*p.model, u, v, p.fixed, 400, dt, nullptr).converged);
  const double E1 = total_energy(p, u, v, o.density);
  std::printf("verlet damped: E1/E0 = %.3e after %.3e s\n", E1 / E0, 400 * dt);
  // the energy of a mode decays at least as exp(-c_v t) (kinetic part at exp(-2 c_v t));
  // 400 steps of dt ~ 2.4e-8 s: c_v t ~ 19; allow 1e-3 (the released energy sits in
  // the slowest modes, which a viscous c_v damps as fast as any)
  CHECK(E1 / E0 < 1e-3);
}

namespace {
// The notched plate of the adr test: a cold stripe across the middle, the
// left 0.5 mm fixed, a notch from the bottom edge.
void elastic_scene(Plate& p) {
  for (std::size_t n = 0; n < p.N(); ++n) {
    const double x = p.g.xn(n), y = p.g.yn(n);
    p.T[n] = p.T_ref - 120.0 * std::exp(-std::pow((x - 3e-3) / 1e-3, 2)) * (1 + 0.2 * y / 1.5e-3);
    p.fixed[n] = x < 0.5e-3;
  }
  cut_bonds_crossing(p.g, p.st, p.bonds, 2.5e-3, -1.5e-3, 3.01e-3, -0.7e-3);
  p.prepare();
}
}  // namespace

TEST_CASE("adr agrees with ncg and the direct solve", "[dynamic][adr][verification]") {
  OneThread one;
  Plate p(6e-3, 3e-3, 0.5e-3, 4, 0.0, -1.5e-3);
  elastic_scene(p);
  const std::size_t N = p.N();
  std::vector<double> ud(2 * N, 0.0);
  p.model->thermal_expansion_guess(ud);
  REQUIRE(newton_direct(p, ud) > 0);
  const double uref = maxabs(ud);

  SECTION("tight tolerance") {
    std::vector<double> ua(2 * N), un(2 * N);
    p.model->thermal_expansion_guess(ua);
    un = ua;
    AdrOptions ao;
    ao.eps_cg = 1e-10;
    AdrSolver adr{ao};
    auto ra = adr.solve(*p.model, ua, p.st, &p.bonds, p.fixed);
    REQUIRE(ra.converged);
    CHECK(ra.residual2 <= ra.tolerance2);
    pmb::NcgOptions no;
    no.eps_cg = 1e-10;
    no.eps_ls = 1e-9;
    pmb::NcgSolver ncg{no};
    auto rn = ncg.solve(*p.model, un);
    REQUIRE(rn.converged);
    std::printf("adr eps 1e-10: %ld iterations (ncg %ld iterations, %ld F evals); max|u-u_direct|/max|u| adr %.2e, "
                "ncg %.2e; adr-ncg %.2e\n",
                ra.iterations, rn.iterations, rn.force_evaluations, maxdiff(ua, ud) / uref, maxdiff(un, ud) / uref,
                maxdiff(ua, un) / uref);
    // Both stop on Eq. 13b with the same force at eps 1e-10; the same bound
    // as linear_pcg's and ncg's test (1e-6: the residual bound times the
    // inverse stiffness of this plate, measured 1.5e-9 for ncg).
    CHECK(maxdiff(ua, ud) / uref < 1e-6);
    CHECK(maxdiff(ua, un) / uref < 1e-6);
  }
  SECTION("paper tolerance: error comparable with ncg's") {
    std::vector<double> ua(2 * N), un(2 * N);
    p.model->thermal_expansion_guess(ua);
    un = ua;
    AdrSolver adr{AdrOptions{}};
    auto ra = adr.solve(*p.model, ua, p.st, &p.bonds, p.fixed);
    REQUIRE(ra.converged);
    pmb::NcgSolver ncg{pmb::NcgOptions{}};
    auto rn = ncg.solve(*p.model, un);
    REQUIRE(rn.converged);
    const double ea = maxdiff(ua, ud) / uref, en = maxdiff(un, ud) / uref;
    std::printf("adr eps 5e-5: %ld F evals, error %.2e | ncg %ld F evals, error %.2e\n", ra.force_evaluations, ea,
                rn.force_evaluations, en);
    // ncg's bound at the paper tolerance (test_pmb_ncg_direct: 1e-2)
    CHECK(ea < 1e-2);
  }
}

namespace {
// The small quench of tests/support/small_quench.hpp with verlet: 150 time steps per load
// step (front 0.12 mm per 4.6 us: 26 m/s), 24 load steps, one thread.
const std::vector<std::string> kVerlet = {"solver={type: verlet, time_steps: 150, damping: 1e5}", "run.steps=24",
                                          "run.output_every=8", "execution.threads=1"};
Deck dyn_deck(Registry& reg, std::vector<std::string> sets = kVerlet) {
  return load_deck_string(peritherm_test::kSmallQuench, "q.yaml", ".", sets, reg);
}

std::filesystem::path dyn_dir(const std::string& name) {
  auto d = std::filesystem::path(PERITHERM_BINARY_DIR) / "tests" / "tmp" / ("test_dynamic_" + name);
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}
}  // namespace

TEST_CASE("verlet in the step driver: bonds break in the time loop, resume equals one run", "[dynamic][verlet][resume]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const auto a = dyn_dir("full"), b = dyn_dir("resumed");
  Simulation full(dyn_deck(reg), reg, quiet);
  RunOptions oa;
  oa.output_dir = a.string();
  REQUIRE(full.run(oa) == 0);
  const Summary& s = full.summary();
  const double in_loop = s.number("solver.bonds_broken_in_time_loop");
  std::printf("verlet quench: %g bonds broken in the time loop of %g total; %g time steps of %.3e s\n", in_loop,
              s.number("bonds.broken"), s.number("solver.time_steps"), s.number("solver.time_step_seconds"));
  CHECK(in_loop > 0);                                 // the crack grows inside the time loop
  CHECK(in_loop <= s.number("bonds.broken"));         // and is counted in the run's total
  CHECK(s.number("solver.time_steps") == 24 * 150);   // step 0 is the adr equilibrium
  CHECK(s.number("solver.adr_solves") == 1);

  {
    Simulation first(dyn_deck(reg), reg, quiet);
    RunOptions ob;
    ob.output_dir = b.string();
    ob.stop_after = 11;
    REQUIRE(first.run(ob) == 3);
  }
  Simulation second(dyn_deck(reg), reg, quiet);
  RunOptions oc;
  oc.output_dir = b.string();
  oc.resume = true;
  REQUIRE(second.run(oc) == 0);
  // bit for bit: the checkpoint carries the velocity (one thread, same order)
  CHECK(second.fields().u == full.fields().u);
  CHECK(std::equal(second.bonds().words().begin(), second.bonds().words().end(), full.bonds().words().begin()));
  CHECK(second.summary().number("solver.simulated_time_seconds") == s.number("solver.simulated_time_seconds"));
}

TEST_CASE("verlet refuses a deck without a duration for its load step", "[dynamic][verlet][errors]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  try {
    Simulation sim(dyn_deck(reg, {"solver={type: verlet, damping: 1e5}"}), reg, quiet);
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("cold_front.speed") != std::string::npos);
  }
}

TEST_CASE("verlet at the paper's speed: a load step too long is refused with what to change", "[dynamic][verlet][errors]") {
  // 0.12 mm at 0.3 mm/s is 0.4 s: ~1.3e7 time steps of ~3e-8 s, over max_time_steps (1e6)
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  Simulation sim(dyn_deck(reg, {"solver={type: verlet}", "cold_front.speed=0.3e-3"}), reg, quiet);
  RunOptions o;
  o.output_dir = dyn_dir("too_long").string();
  CHECK(sim.run(o) == 1);
  const std::string status = sim.summary().text("run.status");
  CHECK(status.find("max_time_steps") != std::string::npos);
  CHECK(status.find("speedup") != std::string::npos);
}

namespace {
// A host implementation of the device loop's primitives (the CUDA one: solver_dynamic/cuda/
// verlet_cuda.cu, the same per-dof operations), so that the device loop's control flow
// (VerletSolver::integrate_device: the fused kicks, the failure checks on both paths of the
// hook, the non-finite checks, the counters) is checked here against the host loop.
struct HostDeviceLoop final : peritherm::dynamic::DeviceVerletLoop {
  MechanicsModel& m;
  std::vector<double> u, v, F;
  std::vector<std::uint8_t> fixed;
  long keeps = 0, copies = 0, prepared = 0, begins = 0;
  const double* kept_for = nullptr;
  explicit HostDeviceLoop(MechanicsModel& model) : m(model) {}
  bool moves(std::size_t i) const {
    const std::size_t N = u.size() / 2;
    return !fixed[i < N ? i : i - N];
  }
  void begin(std::span<const double> u0, std::span<const double> v0, std::span<const std::uint8_t> fx) override {
    ++begins;
    u.assign(u0.begin(), u0.end());
    v.assign(v0.begin(), v0.end());
    fixed.assign(u.size() / 2, 0);
    if (!fx.empty()) fixed.assign(fx.begin(), fx.end());
    F.assign(u.size(), 0.0);
    m.force(u, F);
  }
  void kick_drift(bool second_first, double inv_rho, double dt, double c) override {
    for (std::size_t i = 0; i < u.size(); ++i) {
      if (!moves(i)) continue;
      if (second_first) v[i] = peritherm::dynamic::verlet_second_half(v[i], F[i], inv_rho, dt, c);
      v[i] = peritherm::dynamic::verlet_first_half(v[i], F[i], inv_rho, dt, c);
      u[i] = peritherm::dynamic::verlet_drift(u[i], v[i], dt);
    }
  }
  void force() override { m.force(u, F); }
  void second_half(double inv_rho, double dt, double c) override {
    for (std::size_t i = 0; i < u.size(); ++i)
      if (moves(i)) v[i] = peritherm::dynamic::verlet_second_half(v[i], F[i], inv_rho, dt, c);
  }
  bool finite() override {
    for (std::size_t i = 0; i < u.size(); ++i)
      if (!std::isfinite(u[i]) || !std::isfinite(v[i])) return false;
    return true;
  }
  std::pair<double, double> kinetic_and_residual(double rho, double dV) override {
    double ke = 0, ff = 0;  // the host loop's order (the CUDA loop: block sums)
    for (std::size_t i = 0; i < u.size(); ++i) ke += peritherm::dynamic::kinetic_energy(rho, v[i], dV), ff += F[i] * F[i];
    return {ke, ff};
  }
  void keep_u(const double* host_u) override { ++keeps, kept_for = host_u; }
  void u_to_host(std::span<double> h) override { ++copies, std::copy(u.begin(), u.end(), h.begin()); }
  void model_prepared() override { ++prepared; }
  void to_host(std::span<double> hu, std::span<double> hv) override {
    std::copy(u.begin(), u.end(), hu.begin());
    std::copy(v.begin(), v.end(), hv.begin());
  }
};

// The kernel's hook in small: critical_stretch (a fixed s0) on the plate's state, the model
// prepared again when bonds broke. With `dev` set it offers the device path: the round reads
// the loop's u as the device round reads the kept solution (the host u is not current).
struct StretchHook final : FailureHook {
  Plate& p;
  FailureCriterion& crit;
  Fields f;
  Log log{Log::Quiet};
  HostDeviceLoop* dev = nullptr;
  long calls = 0, break_events = 0;
  StretchHook(Plate& plate, FailureCriterion& c) : p(plate), crit(c) {
    f.resize(p.N());
    f.T = p.T;
    f.fixed = p.fixed;
  }
  RunState state() { return RunState{p.g, p.st, p.mat, p.bonds, f, StepInfo{}, p.T_ref, log}; }
  long round() {
    ++calls;
    RunState st = state();
    const long b = static_cast<long>(crit.apply(st));
    break_events += b ? 1 : 0;
    return b;
  }
  long break_bonds() override {
    const long b = round();
    if (b) p.prepare();
    return b;
  }
  bool on_device() const override { return dev != nullptr; }
  long break_bonds_on_device() override {
    if (!dev) return -1;
    REQUIRE(dev->kept_for == f.u.data());  // the solver kept its u for the host array it was given
    const std::vector<double> host_u = f.u;
    f.u = dev->u;  // the round reads the kept (device) u
    const long b = round();
    f.u = host_u;  // the host array stays as the solver left it
    return b;      // no prepare: the model reads the bits as they are
  }
};
}  // namespace

TEST_CASE("verlet: the device loop's control flow gives the host loop's bits", "[dynamic][verlet]") {
  OneThread one;
  // A 5 x 3 mm plate (delta 0.5 mm, m 3), its left 0.5 mm fixed, released at rest from u = 0
  // under a cold stripe (the thermal strain pulls it) with a notch; critical_stretch at a fixed
  // s0 low enough that bonds break during the run. Three runs of three calls of 300 time steps
  // (the non-finite check at step 255 falls inside a call), failure checks every 3rd step:
  // the host loop, the device loop's control flow with the host hook (u to the host at each
  // check) and with the device hook (the kept u).
  Registry reg;
  register_builtin_plugins(reg);
  const Registry::Entry* e = reg.find(PluginKind::Failure, "critical_stretch");
  REQUIRE(e != nullptr);
  struct Run {
    Plate p{5e-3, 3e-3, 0.5e-3, 3, 0.0, -1.5e-3};
    std::unique_ptr<FailureCriterion> crit;
    std::unique_ptr<StretchHook> hook;
    std::unique_ptr<HostDeviceLoop> loop;
    std::vector<double> v;
    VerletSolver s{VerletOptions{}};
    std::vector<SolveReport> reps;
  };
  Run runs[3];
  ColdFront front;
  Log quiet(Log::Quiet);
  for (Run& r : runs) {
    elastic_scene(r.p);
    Setup setup{r.p.g, r.p.st, r.p.mat, front, ".", quiet};
    Diagnostics diag;
    Params prm = e->schema.validate(YAML::Load("{s0: 2.0e-4}"), "failure[0]", "test", diag, {"type"});
    diag.raise_if_any();
    r.crit = e->failure(prm, setup);
    r.hook = std::make_unique<StretchHook>(r.p, *r.crit);
    r.loop = std::make_unique<HostDeviceLoop>(*r.p.model);
    r.v.assign(2 * r.p.N(), 0.0);
    VerletOptions o;
    o.density = r.p.mat.density;
    o.damping = 1e5;
    o.failure_every = 3;
    r.s = VerletSolver{o};
  }
  runs[2].hook->dev = runs[2].loop.get();
  const double dt = 0.7 * runs[0].s.critical_time_step(*runs[0].p.model);
  for (int call = 0; call < 3; ++call)
    for (int k = 0; k < 3; ++k) {
      Run& r = runs[k];
      std::vector<double>& u = r.hook->f.u;  // the solver's u is the state's, as in the step driver
      r.reps.push_back(k == 0 ? r.s.integrate(*r.p.model, u, r.v, r.p.fixed, 300, dt, r.hook.get())
                              : r.s.integrate_device(*r.p.model, *r.loop, u, r.v, r.p.fixed, 300, dt, r.hook.get()));
      REQUIRE(r.reps.back().converged);
    }
  const auto bits = [](const std::vector<double>& a, const std::vector<double>& b) {
    return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
  };
  const auto st0 = runs[0].s.statistics();
  std::printf("verlet device-loop control flow: %g bonds broken in %ld checks with breaks, kinetic energy %.6e\n",
              st0.at("bonds_broken_in_time_loop"), runs[0].hook->break_events, st0.at("kinetic_energy"));
  REQUIRE(st0.at("bonds_broken_in_time_loop") > 0);
  for (int k = 1; k < 3; ++k) {
    INFO("device-loop run " << k << (k == 1 ? " (host hook)" : " (device hook)"));
    const Run& r = runs[k];
    CHECK(bits(r.hook->f.u, runs[0].hook->f.u));
    CHECK(bits(r.v, runs[0].v));
    CHECK(std::equal(r.p.bonds.words().begin(), r.p.bonds.words().end(), runs[0].p.bonds.words().begin()));
    CHECK(r.s.statistics() == st0);  // every key, every value (the kinetic energy summed in the host's order here)
    for (std::size_t i = 0; i < r.reps.size(); ++i) {
      CHECK(r.reps[i].iterations == runs[0].reps[i].iterations);
      CHECK(r.reps[i].force_evaluations == runs[0].reps[i].force_evaluations);
    }
    CHECK(r.hook->calls == runs[0].hook->calls);  // 3 x 300 / 3 checks
    CHECK(r.loop->begins == 3);
  }
  CHECK(runs[0].hook->calls == 300);
  // the host hook: u to the host at each check, the model's copies waited for after each break
  CHECK(runs[1].loop->copies == runs[1].hook->calls);
  CHECK(runs[1].loop->prepared == runs[1].hook->break_events);
  CHECK(runs[1].loop->keeps == 3);  // the final u of each call
  // the device hook: u kept at each check and at the end of each call, never copied to the host meanwhile
  CHECK(runs[2].loop->copies == 0);
  CHECK(runs[2].loop->prepared == 0);
  CHECK(runs[2].loop->keeps == runs[2].hook->calls + 3);

  SECTION("a blow-up stops both loops at the same step with non_finite") {
    Run& h = runs[0];
    Run& d = runs[1];
    std::vector<double> uh = h.hook->f.u, vh = h.v, ud = d.hook->f.u, vd = d.v;
    const auto rh = h.s.integrate(*h.p.model, uh, vh, h.p.fixed, 5000, 5 * dt, nullptr);
    const auto rd = d.s.integrate_device(*d.p.model, *d.loop, ud, vd, d.p.fixed, 5000, 5 * dt, nullptr);
    CHECK(rh.status == "non_finite");
    CHECK(rd.status == "non_finite");
    CHECK(rd.iterations == rh.iterations);
    CHECK(rh.iterations % 256 == 0);  // found at a check (every 256 steps)
  }
}
