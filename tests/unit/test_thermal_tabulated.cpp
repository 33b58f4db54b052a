// Tabulated ("measured") profiles: the local cubic (Sect. 3), Eq. 15 between
// speeds, file lookup, speed checks, and the shipped data/thermal profiles.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <random>

#include "thermal_fields.hpp"
#include "unit/thermal_test_util.hpp"

using namespace peritherm::plugins::thermal;
using thermal_test::Env;

namespace {
std::string profile_text(double speed_mm, double scale, int n = 41) {
  // T(x) = 20 + scale * tanh(x / 2 mm) + 60 degC on x in [-10, 10] mm
  std::string s = "# source: unit test\n# kind: measured\n# speed: " + std::to_string(speed_mm) +
                  " mm/s\n# x_unit: mm\n# T_unit: degC\n";
  for (int k = 0; k < n; ++k) {
    const double x = -10 + 20.0 * k / (n - 1);
    s += std::to_string(x) + " " + std::to_string(80 + scale * std::tanh(x / 2)) + "\n";
  }
  return s;
}
}  // namespace

TEST_CASE("local cubic reproduces every sample", "[thermal][cubic]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0.1, 1.0), V(250, 450);
  std::vector<double> xs{-3.0}, Ts{V(rng)};
  for (int k = 1; k < 30; ++k) {
    xs.push_back(xs.back() + U(rng));  // uneven spacing
    Ts.push_back(V(rng));
  }
  for (std::size_t k = 0; k < xs.size(); ++k)
    CHECK(local_cubic(xs, Ts, xs[k]) == Ts[k]);  // Lagrange basis is exactly 1/0 at a node
}

TEST_CASE("local cubic is exact for any cubic polynomial", "[thermal][cubic]") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0.2, 1.5), C(-2, 2);
  for (int trial = 0; trial < 20; ++trial) {
    const double c0 = C(rng), c1 = C(rng), c2 = C(rng), c3 = C(rng);
    auto p = [&](double x) { return c0 + x * (c1 + x * (c2 + x * c3)); };
    std::vector<double> xs{-5.0}, Ts;
    for (int k = 1; k < 12; ++k) xs.push_back(xs.back() + U(rng));
    for (double x : xs) Ts.push_back(p(x));
    for (int k = 0; k <= 1000; ++k) {
      const double x = xs.front() + (xs.back() - xs.front()) * k / 1000.0;
      // |p| <= ~2 * 10^3 on [-5, 10]; Lagrange weights on uneven spacing amplify rounding by
      // at most ~1e2, so 1e-9 absolute is a loose bound on the round-off
      REQUIRE(local_cubic(xs, Ts, x) == Approx(p(x)).margin(1e-9));
    }
  }
}

TEST_CASE("local cubic uses the two samples on each side; end values outside", "[thermal][cubic]") {
  // a kink far away must not affect an interval two samples away from it
  std::vector<double> xs{0, 1, 2, 3, 4, 5, 6, 7}, Ts{0, 1, 2, 3, 4, 50, 6, 7};
  // interval [1, 2] uses samples 0..3 only (linear data there): exact linear value
  CHECK(local_cubic(xs, Ts, 1.5) == Approx(1.5).margin(1e-12));
  CHECK(local_cubic(xs, Ts, 2.5) == Approx(2.5).margin(1e-12));  // [2,3] uses 1..4: still linear
  CHECK(local_cubic(xs, Ts, 3.5) != Approx(3.5).margin(1e-3));   // [3,4] uses 2..5: sees the kink
  CHECK(local_cubic(xs, Ts, -1) == 0);
  CHECK(local_cubic(xs, Ts, 99) == 7);
}

TEST_CASE("Eq. 15 weights in ln v", "[thermal][eq15]") {
  CHECK(eq15_blend(300, 0.05, 400, 0.3, 0.05) == Approx(300).margin(1e-12));
  CHECK(eq15_blend(300, 0.05, 400, 0.3, 0.3) == Approx(400).margin(1e-12));
  // geometric mean speed -> arithmetic mean temperature
  CHECK(eq15_blend(300, 0.05, 400, 0.3, std::sqrt(0.05 * 0.3)) == Approx(350).margin(1e-9));
}

TEST_CASE("tabulated field: Eq. 15 returns v1 and v2 profiles at v1, v2 and lies between", "[thermal][eq15][registry]") {
  thermal_test::TempDir tmp;
  const std::string f1 = tmp.write("p1.dat", profile_text(0.1, 40));
  const std::string f2 = tmp.write("p2.dat", profile_text(0.4, 70));
  Env env;
  const std::string deck = "{type: tabulated, files: [" + f1 + ", " + f2 + "]}";
  std::vector<double> T1(env.grid.size()), T2(T1), Tv(T1);
  peritherm::StepInfo st;
  st.front = 1.234e-3;
  env.front.speed = 0.1e-3;
  env.make(deck)->evaluate(st, T1);
  env.front.speed = 0.4e-3;
  env.make(deck)->evaluate(st, T2);
  // T1, T2 against the file samples via the cubic of each table directly
  auto t1 = read_profile_file(f1, f1, "t"), t2 = read_profile_file(f2, f2, "t");
  for (int i = 0; i < env.grid.nx; ++i) {
    const double xl = env.grid.x(i) - st.front;
    REQUIRE(T1[i] == Approx(t1.at(xl)).epsilon(1e-12));  // same computation
    REQUIRE(T2[i] == Approx(t2.at(xl)).epsilon(1e-12));
  }
  for (double v : {0.12e-3, 0.2e-3, 0.35e-3}) {
    env.front.speed = v;
    auto f = env.make(deck);
    f->evaluate(st, Tv);
    for (std::size_t n = 0; n < Tv.size(); ++n) {
      const double lo = std::min(T1[n], T2[n]), hi = std::max(T1[n], T2[n]);
      REQUIRE(Tv[n] >= lo - 1e-9);  // convex combination; 1e-9 K for rounding
      REQUIRE(Tv[n] <= hi + 1e-9);
      REQUIRE(Tv[n] == Approx(eq15_blend(T1[n], 0.1e-3, T2[n], 0.4e-3, v)).epsilon(1e-12));
    }
    // hot-end reference: blend of the last samples (80 + scale tanh(5))
    const double hot = eq15_blend(t1.T.back(), t1.speed, t2.T.back(), t2.speed, v);
    CHECK(f->default_reference_temperature() == Approx(hot).epsilon(1e-12));
  }
}

TEST_CASE("tabulated field: speed missing, outside the data, clamped, duplicate", "[thermal][registry]") {
  thermal_test::TempDir tmp;
  const std::string f1 = tmp.write("q1.dat", profile_text(0.1, 40));
  const std::string f2 = tmp.write("q2.dat", profile_text(0.4, 70));
  const std::string f3 = tmp.write("q3.dat", profile_text(0.4, 50));
  Env env;
  const std::string deck = "{type: tabulated, files: [" + f1 + ", " + f2 + "]}";
  env.front.speed = 0;
  CHECK_THROWS_WITH(env.make(deck), Catch::Contains("set cold_front.speed"));
  env.front.speed = 0.5e-3;
  CHECK_THROWS_WITH(env.make(deck), Catch::Contains("outside the speeds") && Catch::Contains("clamp_speed"));
  auto f = env.make("{type: tabulated, clamp_speed: true, files: [" + f1 + ", " + f2 + "]}");
  env.front.speed = 0.4e-3;
  auto g = env.make(deck);
  std::vector<double> Ta(env.grid.size()), Tb(Ta);
  f->evaluate({}, Ta);
  g->evaluate({}, Tb);
  CHECK(Ta == Tb);  // clamped to the 0.4 mm/s profile: identical computation
  CHECK_THROWS_WITH(env.make("{type: tabulated, files: [" + f2 + ", " + f3 + "]}"),
                    Catch::Contains("same speed"));
  CHECK_THROWS_WITH(env.make("{type: tabulated, files: [no_such_profile.dat]}"),
                    Catch::Contains("no_such_profile.dat") && Catch::Contains("not found"));
}

TEST_CASE("profile files are found beside the deck and in PERITHERM_DATA_DIR", "[thermal][files]") {
  thermal_test::TempDir tmp;
  const std::string f1 = tmp.write("r1.dat", profile_text(0.2, 40));
  Env env;
  env.front.speed = 0.2e-3;
  env.deck_dir = tmp.path.string();
  CHECK_NOTHROW(env.make("{type: tabulated, files: [r1.dat]}"));
  env.deck_dir = "/nonexistent";
  ::setenv("PERITHERM_DATA_DIR", tmp.path.c_str(), 1);
  CHECK_NOTHROW(env.make("{type: tabulated, files: [r1.dat]}"));
  ::unsetenv("PERITHERM_DATA_DIR");
  CHECK_THROWS_AS(env.make("{type: tabulated, files: [r1.dat]}"), peritherm::InputError);
}

TEST_CASE("shipped profiles load by default and are labelled computed", "[thermal][data]") {
  Env env;
  for (auto [v, vs] : {std::pair{0.05, "0.05"}, std::pair{0.3, "0.3"}, std::pair{0.5, "0.5"}}) {
    const std::string name = std::string("thermal/profile_v") + vs + ".dat";
    std::vector<std::string> tried;
    const std::string path = resolve_data_file(name, "/nonexistent", &tried);
    REQUIRE(!path.empty());
    auto t = read_profile_file(path, path, "t");
    CHECK(t.kind == "computed");
    CHECK(t.speed == Approx(v * 1e-3).epsilon(1e-12));
    CHECK(t.T.front() == Approx(293.15).margin(0.01));   // bath end (file rounds to 1e-4 K)
    CHECK(t.T.back() == Approx(428.15).margin(0.01));    // oven end
    for (std::size_t k = 1; k < t.T.size(); ++k) REQUIRE(t.T[k] >= t.T[k - 1] - 1e-3);  // monotone up to rounding
  }
  // the default files with a speed between them (Eq. 15), reference = hot end
  env.front.speed = 0.2e-3;
  auto f = env.make("{type: tabulated}");
  CHECK(f->default_reference_temperature() == Approx(428.15).margin(0.01));
}

TEST_CASE("moving-fin solver matches the two-region exact solution", "[thermal][fin]") {
  // gap = 0: bath (beta_w, T_bath) for x < 0, oven (beta_o, T_oven) for x >= 0.
  // Exact: T = T_b + A e^{r1 x} (x < 0), T = T_o + B e^{r2 x} (x > 0), with T, T' continuous.
  MovingFinParams p;
  p.gap = 0;
  p.speed = 0.3e-3;
  p.h_air = p.h_oven;
  p.x_min = -10e-3;
  p.x_max = 20e-3;
  const double D = p.diffusivity, v = p.speed, bw = p.beta(-1), bo = p.beta(1);
  const double r1 = (-v + std::sqrt(v * v + 4 * D * bw)) / (2 * D);
  const double r2 = (-v - std::sqrt(v * v + 4 * D * bo)) / (2 * D);
  const double dT = p.T_oven - p.T_bath, A = dT * r2 / (r2 - r1), B = A * r1 / r2;
  auto exact = [&](double x) { return x < 0 ? p.T_bath + A * std::exp(r1 * x) : p.T_oven + B * std::exp(r2 * x); };
  double err_prev = 0;
  for (double dx : {20e-6, 10e-6}) {
    p.dx = dx;
    auto s = solve_moving_fin(p);
    double err = 0;
    for (std::size_t i = 0; i < s.x.size(); ++i) err = std::max(err, std::abs(s.T[i] - exact(s.x[i])));
    // central differences, but beta jumps at x = 0 (cell value at the node): first order there
    CHECK(err < 0.05 * dT * dx / 20e-6);
    if (err_prev > 0) CHECK(err < 0.75 * err_prev);  // converges on refinement
    err_prev = err;
  }
}
