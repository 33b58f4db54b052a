// Eq. A1 (Appendix A1) and the analytical / uniform / ramp thermal fields.
#include <catch2/catch.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "thermal_fields.hpp"
#include "unit/thermal_test_util.hpp"

using namespace peritherm::plugins::thermal;
using thermal_test::Env;

namespace {
const AnalyticalParams A{293.15, 135.0, 10e-3, 1e-3};
// Largest slope of Eq. A1: at x = 0, T_gap / (2 L_D (1 - exp(-H/L_D))) ~ 67.5 K/mm.
const double slope_max = A.T_gap / (2 * A.L_D * (1 - std::exp(-A.H / A.L_D)));
}  // namespace

TEST_CASE("Eq. A1 is continuous at x = -H, 0, +H with the right limits", "[thermal][A1]") {
  const double eps = 1e-10;  // m; a one-sided limit differs from the value by <= slope_max * eps
  const double tol = 2 * slope_max * eps + 1e-12 * A.T0;  // + rounding of values ~ 400 K
  for (double x0 : {-A.H, 0.0, A.H}) {
    const double left = analytical_profile(A, x0 - eps), right = analytical_profile(A, x0 + eps);
    CHECK(std::abs(left - right) <= tol);
    CHECK(std::abs(analytical_profile(A, x0) - left) <= tol);
  }
  // the limits: bath T0 at -H, midpoint at 0, oven T0 + T_gap at +H (exact by construction;
  // 1e-9 K covers the rounding of exp and the division)
  CHECK(analytical_profile(A, -A.H) == Approx(A.T0).margin(1e-9));
  CHECK(analytical_profile(A, -A.H + eps) == Approx(A.T0).margin(1e-9));
  CHECK(analytical_profile(A, 0.0) == Approx(A.T0 + 0.5 * A.T_gap).margin(1e-9));
  CHECK(analytical_profile(A, A.H) == Approx(A.T0 + A.T_gap).margin(1e-9));
  CHECK(analytical_profile(A, A.H - eps) == Approx(A.T0 + A.T_gap).margin(1e-6));
  CHECK(analytical_profile(A, -1.0) == A.T0);
  CHECK(analytical_profile(A, 1.0) == A.T0 + A.T_gap);
}

TEST_CASE("Eq. A1 rises monotonically from bath to oven", "[thermal][A1]") {
  double prev = analytical_profile(A, -12e-3);
  for (int k = 1; k <= 2400; ++k) {
    const double x = -12e-3 + k * 1e-5;
    const double T = analytical_profile(A, x);
    CHECK(T >= prev);  // exact comparison: non-decreasing (flat on the plateaus)
    prev = T;
  }
}

TEST_CASE("analytical field through the registry moves with the front", "[thermal][A1][registry]") {
  Env env;
  auto f = env.make("{type: analytical, T0: 20 degC, T_gap: 135 K, H: 10 mm, L_D: 1 mm}");
  // default reference: the oven temperature T0 + T_gap
  CHECK(f->default_reference_temperature() == Approx(293.15 + 135.0).margin(1e-9));
  std::vector<double> T(env.grid.size());
  peritherm::StepInfo st;
  st.step = 7;
  st.front = 2.5e-3;
  f->evaluate(st, T);
  for (int j = 0; j < env.grid.ny; ++j)
    for (int i = 0; i < env.grid.nx; ++i) {
      const double expect = analytical_profile(A, env.grid.x(i) - st.front);
      // same formula, same arguments: equal to rounding (1e-12 relative)
      REQUIRE(T[env.grid.index(i, j)] == Approx(expect).epsilon(1e-12));
    }
}

TEST_CASE("analytical schema rejects non-positive lengths", "[thermal][A1][registry]") {
  Env env;
  CHECK_THROWS_AS(env.make("{type: analytical, L_D: 0}"), peritherm::InputError);
  CHECK_THROWS_AS(env.make("{type: analytical, H: -1 mm}"), peritherm::InputError);
}

TEST_CASE("uniform field", "[thermal][uniform]") {
  Env env;
  auto f = env.make("{type: uniform, T: 100 degC}");
  CHECK(f->default_reference_temperature() == Approx(373.15).margin(1e-9));
  std::vector<double> T(env.grid.size(), 0.0);
  f->evaluate({}, T);
  for (double t : T) REQUIRE(t == Approx(373.15).margin(1e-9));
  CHECK_THROWS_AS(env.make("{type: uniform}"), peritherm::InputError);  // T is required
}

TEST_CASE("ramp field in x, y and in the front frame", "[thermal][ramp]") {
  Env env;
  std::vector<double> T(env.grid.size());
  // 1e-9 K: linear formula evaluated at values ~ 300 K, rounding only
  {
    auto f = env.make("{type: ramp, T_a: 300, gradient: 1000, direction: x, origin: 1 mm}");
    CHECK(f->default_reference_temperature() == Approx(300).margin(1e-9));
    f->evaluate({}, T);
    for (int j = 0; j < env.grid.ny; ++j)
      for (int i = 0; i < env.grid.nx; ++i)
        REQUIRE(T[env.grid.index(i, j)] == Approx(300 + 1000 * (env.grid.x(i) - 1e-3)).margin(1e-9));
  }
  {
    auto f = env.make("{type: ramp, T_a: 300, gradient: -2000, direction: y, reference_temperature: 310}");
    CHECK(f->default_reference_temperature() == Approx(310).margin(1e-9));
    f->evaluate({}, T);
    for (int j = 0; j < env.grid.ny; ++j)
      for (int i = 0; i < env.grid.nx; ++i)
        REQUIRE(T[env.grid.index(i, j)] == Approx(300 - 2000 * env.grid.y(j)).margin(1e-9));
  }
  {
    auto f = env.make("{type: ramp, T_a: 300, gradient: 1000, frame: front}");
    peritherm::StepInfo st;
    st.front = 3e-3;
    f->evaluate(st, T);
    for (int i = 0; i < env.grid.nx; ++i)
      REQUIRE(T[env.grid.index(i, 0)] == Approx(300 + 1000 * (env.grid.x(i) - 3e-3)).margin(1e-9));
  }
  CHECK_THROWS_AS(env.make("{type: ramp, T_a: 300, direction: y, frame: front}"), peritherm::InputError);
}

TEST_CASE("evaluate cost at paper scale (w = 15 mm, dx = delta/6 = 0.033 mm)", "[thermal][timing]") {
  // 900 x 450 = 405k nodes. Timing is printed, not asserted (CI machines vary).
  Env env(30e-3, 15e-3, 0.2e-3 / 6, -10e-3);
  REQUIRE(env.grid.size() == 405000);
  env.front.speed = 0.2e-3;
  std::vector<double> T(env.grid.size());
  for (const char* deck : {"{type: analytical}", "{type: tabulated}", "{type: uniform, T: 300}"}) {
    auto f = env.make(deck);
    peritherm::StepInfo st;
    const int reps = 100;
    f->evaluate(st, T);  // warm-up (OpenMP thread start, first touch)
    auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k) {
      st.front = k * 1.5e-5;
      f->evaluate(st, T);
    }
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / reps;
    std::printf("thermal evaluate %-26s %zu nodes: %.3f ms per step\n", deck, T.size(), ms);
    CHECK(std::isfinite(T[T.size() / 2]));
  }
}
