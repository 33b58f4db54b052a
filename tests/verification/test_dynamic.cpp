// The dynamic solvers (plugins/solver_dynamic, issue 22): the wave speed of
// verlet in a bar against sqrt(E / rho), its energy conservation without
// breaking at second order in dt, adr against ncg and the direct (Newton,
// sparse LU) solve on an elastic plate, and verlet through the step driver:
// bonds breaking inside the time loop, kill-and-resume equal to one run.
#include <catch2/catch.hpp>

#include <omp.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "dynamic_solvers.hpp"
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
