// pd_heat two-way coupling (issue 21): a heat bond conducts iff its mechanical
// bond is intact, so a prescribed crack (bonds cut at set-up, as a deck's
// pre-crack) is an insulating cut. (a) a strip cut through: the two halves
// evolve independently, the far half stays at its initial temperature and the
// near half follows the 1D solution with an insulated end; (b) a partial cut
// against a fine-grid reference; (c) conservation: the pairwise flux through
// intact bonds is antisymmetric, and the energy gained equals the heat put in.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <ctime>
#include <random>
#include <vector>

#include "pd_heat_fixture.hpp"

using namespace pd_heat_test;

namespace {

constexpr double kTb = 300, kTo = 400;  // bath (held at x < 0) and initial temperature (K)

// A strip [-layer dx, len] x [-w/2, w/2]: the bath x < 0 holds T_bath (layer
// of m + 1 columns, the stencil reach), the rest is adiabatic (the oven starts
// 1 m away, beyond the plate), edges insulated, T = T_oven at t = 0.
std::string strip_yaml(const std::string& coupling) {
  return "{bath: prescribed, gap_mode: adiabatic, oven: convective, h_oven: 0, gap: 1.0, T_bath: 300, "
         "T_oven: 400, rtol: 1.0e-6, atol: 1.0e-4, heat_bonds: force_carrying, coupling: " +
         coupling + "}";
}

std::unique_ptr<HeatCase> strip(double len, double width, double delta, int m, const std::string& coupling,
                                const std::function<void(HeatCase&)>& cut = {}) {
  const double dx = delta / m;
  const int layer = m + 1;
  return std::make_unique<HeatCase>(len + layer * dx, width, -layer * dx, delta, m, strip_yaml(coupling), 1e-3, 0.0,
                                    1e-5, cut);
}

// A cut along the vertical line x = xc from y = ya to y = yb (bonds crossing it break).
std::function<void(HeatCase&)> vertical_cut(double xc, double ya, double yb) {
  return [=](HeatCase& c) { REQUIRE(cut_bonds_crossing(c.grid, c.stencil, c.bonds, xc, ya, xc, yb) > 0); };
}

std::vector<double> run_to(HeatCase& c, double t) {
  std::vector<double> T(c.grid.size());
  StepInfo st;  // stationary regions: the front stays at x = 0
  c.heat->evaluate(st, T);
  st.step = 1, st.time = t;
  c.heat->evaluate(st, T);
  return T;
}

// 0 < x < L, T(0) = Tb, dT/dx(L) = 0 (insulated), T(x, 0) = To:
// T = Tb + (To - Tb) sum_n 4/((2n+1) pi) sin(l_n x) exp(-D l_n^2 t), l_n = (2n+1) pi / (2L).
double insulated_series(double x, double t, double L, double D, double* slope0 = nullptr) {
  double s = 0, g = 0;
  for (int n = 0; n < 20000; ++n) {
    const double l = (2 * n + 1) * M_PI / (2 * L);
    const double e = std::exp(-D * l * l * t);
    if (e < 1e-18) break;
    s += 4.0 / ((2 * n + 1) * M_PI) * std::sin(l * x) * e;
    g += 2.0 / L * e;  // d/dx of the term at x = 0
  }
  if (slope0) *slope0 = (kTo - kTb) * g;
  return kTb + (kTo - kTb) * s;
}

struct CutStrip {
  double far_dev = 0;    // max |T - T_o| beyond the cut
  double vs_short = 0;   // max |T - T_short plate| before the cut
  double vs_series = 0;  // max |T - series| before the cut
  double slope0 = 0;     // |dT/dx| of the series at x = 0
  double jump = 0;       // mean T just beyond minus just before the cut
  long cut_pairs = 0;
};

CutStrip cut_strip(double delta, int m, double t, const std::string& coupling) {
  const double L = 1e-3, len = 2e-3, w = 0.5e-3;
  auto c = strip(len, w, delta, m, coupling, vertical_cut(L, -w, w));
  auto s = strip(L, w, delta, m, "one_way");  // the plate that ends at the cut (same heat bonds)
  const auto T = run_to(*c, t), Ts = run_to(*s, t);
  const double D = c->diffusivity();
  CutStrip r;
  r.cut_pairs = c->heat->heat_bonds_cut();
  double before = 0, after = 0;
  int nb = 0, na = 0;
  for (int j = 0; j < c->grid.ny; ++j)
    for (int i = 0; i < c->grid.nx; ++i) {
      const double x = c->grid.x(i), v = T[c->grid.index(i, j)];
      if (x > L) {
        r.far_dev = std::max(r.far_dev, std::abs(v - kTo));
        if (x < L + delta) after += v, ++na;
      } else if (x > 0) {
        r.vs_short = std::max(r.vs_short, std::abs(v - Ts[s->grid.index(i, j)]));
        r.vs_series = std::max(r.vs_series, std::abs(v - insulated_series(x, t, L, D, &r.slope0)));
        if (x > L - delta) before += v, ++nb;
      }
    }
  r.jump = after / na - before / nb;
  return r;
}

}  // namespace

TEST_CASE("pd_heat two-way: a strip cut through evolves as two independent halves", "[pd_heat][two_way]") {
  const double t = 0.5;  // s; diffusion length sqrt(D t) = 0.5 mm, half the cut-off half
  std::vector<double> err;
  for (double delta : {0.2e-3, 0.1e-3}) {
    const CutStrip r = cut_strip(delta, 4, t, "two_way");
    std::printf("cut strip two_way: delta = %.2f mm, m = 4, t = %.2f s: far half max |T - T0| = %.3g K, "
                "near half vs short plate %.3g K, vs series %.4f K (delta |T_x(0)| = %.3f K), jump %.3f K, "
                "%ld heat bond pairs cut\n",
                delta * 1e3, t, r.far_dev, r.vs_short, r.vs_series, delta * r.slope0, r.jump, r.cut_pairs);
    // No bond conducts across the cut and the far half starts at T_oven with no
    // exchange: dT/dt = 0 there up to the round-off of the sums (~1e-13 K/s).
    CHECK(r.far_dev < 1e-9);
    // The near half is the plate that ends at the cut (the cut removes exactly
    // the bonds that plate lacks): the same equations, a different state
    // vector (CVODE's error norm averages over the far half too), so they agree
    // to the integrator's tolerance: rtol T + atol = 4e-4 K per step, a few
    // steps' worth -> 1e-2 K (measured 2.4e-4 K at delta = 0.2 mm, 1.4e-3 K at 0.1 mm).
    CHECK(r.vs_short < 1e-2);
    // Against the 1D solution with an insulated end: the prescribed bath layer
    // is a first-order volume constraint (test "1D strip against the Fourier
    // series": error 0.48 delta |dT/dx|), the free surface at the cut is first
    // order too; bound delta |T_x(0, t)|.
    CHECK(r.vs_series < delta * r.slope0);
    CHECK(r.cut_pairs > 0);
    err.push_back(r.vs_series);
  }
  // First order in delta (measured errors 9.55 K, 4.82 K: rate 0.99): halving delta must reduce the error by > 2^0.8.
  const double rate = std::log(err[0] / err[1]) / std::log(2.0);
  std::printf("cut strip: rate of the error against the series %.2f\n", rate);
  CHECK(rate > 0.8);

  // One-way control: the same cut conducts, so the far half cools (the test can fail).
  const CutStrip one = cut_strip(0.2e-3, 4, t, "one_way");
  std::printf("cut strip one_way: far half max |T - T0| = %.3f K\n", one.far_dev);
  CHECK(one.far_dev > 1.0);
}

namespace {
struct PartialCut {
  double behind = 0, open = 0, jump = 0;
};
// Plate [-layer dx, 2 mm] x [-1, 1] mm, bath held at x < 0, cut along x = 1 mm
// from the lower edge to y = 0; means over node sets whose rectangles have
// edges on cell boundaries of every grid (midpoint rule of the area means).
PartialCut partial_cut(double delta, int m, double t) {
  auto c = strip(2e-3, 2e-3, delta, m, "two_way", vertical_cut(1e-3, -2e-3, 0.0));
  const auto T = run_to(*c, t);
  double b = 0, o = 0, l = 0, r = 0;
  int nb = 0, no = 0, nl = 0, nr = 0;
  for (int j = 0; j < c->grid.ny; ++j)
    for (int i = 0; i < c->grid.nx; ++i) {
      const double x = c->grid.x(i), y = c->grid.y(j), v = T[c->grid.index(i, j)];
      if (x > 1e-3) (y < 0 ? (b += v, ++nb) : (o += v, ++no));
      if (y < 0 && x > 0.8e-3 && x < 1e-3) l += v, ++nl;
      if (y < 0 && x > 1e-3 && x < 1.2e-3) r += v, ++nr;
    }
  return {b / nb, o / no, r / nr - l / nl};
}
}  // namespace

TEST_CASE("pd_heat two-way: a partial cut converges to the fine-grid reference", "[pd_heat][two_way]") {
  const double t = 1.0;
  const PartialCut ref = partial_cut(0.05e-3, 4, t);
  std::vector<PartialCut> res;
  for (double delta : {0.2e-3, 0.1e-3}) res.push_back(partial_cut(delta, 4, t));
  std::printf("partial cut, t = 1 s, m = 4: reference delta = 0.05 mm: behind %.4f K, open %.4f K, jump %.4f K\n",
              ref.behind, ref.open, ref.jump);
  for (std::size_t q = 0; q < res.size(); ++q)
    std::printf("  delta = %.2f mm: behind %.4f (err %.4f), open %.4f (err %.4f), jump %.4f (err %.4f)\n",
                q == 0 ? 0.2 : 0.1, res[q].behind, res[q].behind - ref.behind, res[q].open, res[q].open - ref.open,
                res[q].jump, res[q].jump - ref.jump);
  // The cut shields the lower right quarter: it stays warmer than the upper one.
  CHECK(ref.behind - ref.open > 5.0);
  CHECK(ref.jump > 5.0);
  // Convergence towards the reference for each measure: the error at delta =
  // 0.1 mm is below the one at 0.2 mm by at least 2^0.7 (first order expected:
  // volume constraint and free surfaces), and below 2 K. Measured: behind 0.81 -> 0.30 K,
  // jump -1.91 -> -0.54 K (ratios 2.7, 3.6; the reference itself carries an error of
  // about half the delta = 0.1 mm one).
  auto conv = [](double e0, double e1) { return std::abs(e1) * std::pow(2.0, 0.7) < std::abs(e0); };
  CHECK(conv(res[0].behind - ref.behind, res[1].behind - ref.behind));
  CHECK(conv(res[0].jump - ref.jump, res[1].jump - ref.jump));
  CHECK(std::abs(res[1].behind - ref.behind) < 2.0);
  CHECK(std::abs(res[1].jump - ref.jump) < 2.0);
}

TEST_CASE("pd_heat two-way: heat is conserved through the intact bonds", "[pd_heat][two_way]") {
  // Adiabatic plate (front 1 m to the left, a 10 m gap: no bath, no oven), a partial cut,
  // a uniform source in x < 0.5 mm.
  const double delta = 0.2e-3;
  const int m = 4;
  std::vector<double> rel;
  for (double rtol : {1e-6, 1e-8}) {
    char tol[96];
    std::snprintf(tol, sizeof tol, "rtol: %.1e, atol: %.1e", rtol, rtol * 100);  // atol = rtol x 100 K
    HeatCase c(2e-3, 1e-3, 0.0, delta, m, std::string("{gap_mode: adiabatic, gap: 10.0, coupling: two_way, ") + tol + "}",
               1e-3, -1.0, 1e-5, vertical_cut(1e-3, -1e-3, 0.2e-3));
    REQUIRE(c.heat->heat_bonds_cut() > 0);
    const double rho_c = c.mat.density * c.mat.heat_capacity, dV = c.grid.node_volume();

    // (1) Instantaneous: the pairwise flux w (T_j - T_i) is antisymmetric and a cut bond is
    // cut from both ends, so the conduction term sums to zero over the plate for any T, to
    // the round-off of the sum (1e-13 of sum |terms|).
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> U(300, 400);
    std::vector<double> T(c.grid.size()), L(c.grid.size());
    for (auto& v : T) v = U(rng);
    c.heat->apply_conduction(T, L);
    double sum = 0, abs_sum = 0;
    for (double v : L) sum += v * dV, abs_sum += std::abs(v) * dV;
    std::printf("conservation: sum of the conduction term %.3g W/m, sum of |terms| %.3g W/m\n", sum, abs_sum);
    CHECK(std::abs(sum) < 1e-13 * abs_sum);

    // (2) Integrated: sum rho c dV (T(t) - T0) equals the heat put in, s A t.
    const double s = 1e8, t = 0.5;  // W/m^3, s -> 25 K rise in the heated strip
    c.heat->set_source([&](double x, double, double) { return x < 0.5e-3 ? s : 0.0; });
    StepInfo st;
    st.front = -1.0;
    std::fill(T.begin(), T.end(), 0.0);
    c.heat->evaluate(st, T);
    const double T0 = T[0];
    double area = 0;
    for (std::size_t n = 0; n < c.grid.size(); ++n)
      if (c.grid.xn(n) < 0.5e-3) area += dV;
    st.step = 1, st.time = t;
    c.heat->evaluate(st, T);
    double E = 0;
    for (double v : T) E += rho_c * dV * (v - T0);
    const double Q = s * area * t;
    rel.push_back(std::abs(E - Q) / Q);
    std::printf("conservation, rtol %.0e: energy gained %.9g J/m, heat put in %.9g J/m, relative difference %.3g\n",
                rtol, E, Q, (E - Q) / Q);
    // BDF preserves linear invariants up to the Newton/GMRES residuals, which CVODE
    // drives to a fraction of its local error test; summed over the steps that is the
    // integrator's tolerance: bound 10 rtol (measured 2.6 rtol at rtol = 1e-6).
    CHECK(rel.back() < 10 * rtol);
    // The cut shields the right part: the far lower corner has warmed less than the open upper one.
    const double lo = T[c.grid.index(c.grid.nx - 1, 0)], hi = T[c.grid.index(c.grid.nx - 1, c.grid.ny - 1)];
    CHECK(lo < hi);
  }
  // ... and it is the integrator's error, not a leak: it falls with the tolerance.
  CHECK(rel[1] < 0.1 * rel[0]);
}

TEST_CASE("pd_heat two-way: the heat bonds are the force-carrying mechanical bonds", "[pd_heat][two_way]") {
  // two_way shares the stencil and the bond bits: auto picks the force-carrying offsets
  // (|xi| < delta) and the discrete calibration still reproduces k exactly.
  HeatCase a(2e-3, 2e-3, 0.0, 0.2e-3, 6, "{coupling: two_way}");
  HeatCase b(2e-3, 2e-3, 0.0, 0.2e-3, 6, "{}");
  CHECK(static_cast<int>(a.heat->bonds_per_node()) == a.stencil.force_count);
  CHECK(static_cast<int>(b.heat->bonds_per_node()) == b.stencil.size());  // every offset has vf > 0 at m = 6
  CHECK(a.heat->discrete_conductivity() == Approx(a.mat.conductivity).epsilon(1e-12));
  CHECK(a.heat->heat_bonds_cut() == 0);
  // two_way with the partial ring is refused (no failure criterion breaks those bonds).
  CHECK_THROWS_WITH(HeatCase(2e-3, 2e-3, 0.0, 0.2e-3, 6, "{coupling: two_way, heat_bonds: all_offsets}"),
                    Catch::Contains("heat_bonds: force_carrying"));
}

// Cost of the coupling (hidden; docs/heat.md "Cost of the two-way coupling"): the docs
// plate (delta = 0.4 mm, m = 6, w = 10 mm, L = PD_HEAT_BENCH_LENGTH mm, 30 by default:
// 67,500 nodes), front from 5 mm advancing 0.015 mm a step at 0.1 mm/s, a crack along the
// centre line from x = 0 that grows by one grid spacing every step (so the two-way field
// re-reads the bonds every step), heat_bonds: force_carrying; one_way and two_way
// alternate in rounds (PD_HEAT_BENCH_ROUNDS, 2) of PD_HEAT_BENCH_STEPS steps (20) so that
// the load of a shared machine hits both alike.
TEST_CASE("pd_heat two-way cost", "[.bench]") {
  auto env = [](const char* k, double d) {
    const char* v = std::getenv(k);
    return v ? std::atof(v) : d;
  };
  const double L = env("PD_HEAT_BENCH_LENGTH", 30) * 1e-3;
  const int steps = static_cast<int>(env("PD_HEAT_BENCH_STEPS", 20));
  const int rounds = static_cast<int>(env("PD_HEAT_BENCH_ROUNDS", 2));
  for (int round = 0; round < rounds; ++round)
    for (const char* coupling : {"one_way", "two_way"}) {
      HeatCase c(L, 10e-3, 0.0, 0.4e-3, 6,
                 std::string("{bath: convective, gap_mode: convective, oven: prescribed, h_water: 1000, h_air: 20, "
                             "heat_bonds: force_carrying, coupling: ") +
                     coupling + "}",
                 0.1e-3, 5e-3, 0.015e-3);
      std::vector<double> T(c.grid.size());
      double tip = 1e-3;
      cut_bonds_crossing(c.grid, c.stencil, c.bonds, 0.0, 0.0, tip, 0.0);
      const auto t0 = std::chrono::steady_clock::now();
      const std::clock_t c0 = std::clock();
      for (int k = 0; k <= steps; ++k) {
        StepInfo st;
        st.step = k, st.front = c.front.at(k), st.time = c.front.time_at(k);
        c.heat->evaluate(st, T);
        cut_bonds_crossing(c.grid, c.stencil, c.bonds, tip, 0.0, tip + c.grid.dx, 0.0);  // the crack grows
        tip += c.grid.dx;
      }
      const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double cpu = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
      const auto s = c.heat->statistics();
      std::printf("two-way cost: %s, %zu nodes, %d steps: %.4f s/step wall, %.4f s/step CPU (heat solve); CVODE "
                  "steps %.0f, rhs %.0f, heat bond pairs cut %ld\n",
                  coupling, c.grid.size(), steps, sec / (steps + 1), cpu / (steps + 1), s.at("cvode.steps"),
                  s.at("cvode.rhs_evals"),
                  c.heat->heat_bonds_cut());
      std::fflush(stdout);
    }
}
