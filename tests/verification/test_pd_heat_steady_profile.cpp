// `peritherm thermal-profile` (issue 21): the steady moving-plate profile of
// pd_heat's model (1D limit) for any speed, in the tabulated format.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>

#include "support/shell.hpp"
#include "thermal_fields.hpp"

using namespace peritherm_test;
namespace th = peritherm::plugins::thermal;

namespace {
const std::string kExe = PERITHERM_EXE;
const std::string kSrc = PERITHERM_SOURCE_DIR;
const std::string kDeck = kSrc + "/inputs/quick/quench_quick_pd_heat.yaml";
}  // namespace

TEST_CASE("thermal-profile reproduces the shipped profiles from the same physics", "[pd_heat][steady_profile]") {
  // quench_quick_pd_heat.yaml carries the physics of the shipped moving-fin files (docs/thermal.md):
  // at their speeds the computed profile must be the shipped one. The only differences: rho c =
  // 2440 x 819.67 = 1.999995e6 against 2e6 (D off by 2.5e-6 relative: < 135 K x 2.5e-6 x a few =
  // 1e-3 K) and the 1e-4 degC rounding of both files: bound 2e-3 K.
  const auto dir = fresh_dir("steady_profile");
  for (const char* v : {"0.05", "0.3", "0.5"}) {
    const std::string out = (dir / (std::string("v") + v + ".dat")).string();
    const auto r = shell(shq(kExe) + " thermal-profile " + shq(kDeck) + " --speed " + v + "mm/s -o " + shq(out));
    INFO(r.out);
    REQUIRE(r.rc == 0);
    const th::ProfileTable c = th::read_profile_file(out, out, "test");  // the tabulated reader accepts it
    const std::string shipped = kSrc + "/data/thermal/profile_v" + v + ".dat";
    const th::ProfileTable s = th::read_profile_file(shipped, shipped, "test");
    CHECK(c.kind == "computed");
    CHECK(c.speed == Approx(std::stod(v) * 1e-3).epsilon(1e-12));
    REQUIRE(c.x.size() == s.x.size());
    double worst = 0;
    for (std::size_t i = 0; i < c.x.size(); ++i) {
      REQUIRE(c.x[i] == Approx(s.x[i]).margin(1e-9));
      worst = std::max(worst, std::abs(c.T[i] - s.T[i]));
    }
    std::printf("thermal-profile v = %s mm/s: max |computed - shipped| = %.2g K over %zu samples\n", v, worst,
                c.x.size());
    CHECK(worst < 2e-3);
  }
}

TEST_CASE("thermal-profile honours pd_heat's region modes and refuses other fields", "[pd_heat][steady_profile]") {
  const auto dir = fresh_dir("steady_profile_modes");
  const std::string out = (dir / "p.dat").string();
  // pd_heat's defaults: bath convective, oven prescribed (T = T_oven from x = gap on).
  auto r = shell(shq(kExe) + " thermal-profile --speed 0.2mm/s -o " + shq(out));
  INFO(r.out);
  REQUIRE(r.rc == 0);
  th::ProfileTable d = th::read_profile_file(out, out, "test");
  CHECK(d.at(5e-3) == Approx(428.15).margin(1e-4));  // the prescribed oven end
  CHECK(d.at(-20e-3) == Approx(293.15).margin(1e-3));
  // a prescribed bath: T = T_bath at the water line, and the profile rises monotonically
  r = shell(shq(kExe) + " thermal-profile " + shq(kDeck) + " --set thermal.bath=prescribed --speed 0.2mm/s -o " +
            shq(out));
  REQUIRE(r.rc == 0);
  d = th::read_profile_file(out, out, "test");
  CHECK(d.at(0.0) == Approx(293.15).margin(1e-4));
  for (std::size_t i = 1; i < d.T.size(); ++i) CHECK(d.T[i] >= d.T[i - 1] - 1e-9);
  // not a pd_heat deck: exit 2 and the reason
  r = shell(shq(kExe) + " thermal-profile " + shq(kSrc + "/inputs/paper/fig5c_tgap181.yaml") + " --speed 0.2mm/s");
  CHECK(r.rc == 2);
  CHECK(r.out.find("needs a deck with 'thermal: {type: pd_heat, ...}', not 'analytical'") != std::string::npos);
  r = shell(shq(kExe) + " thermal-profile --speed fast");
  CHECK(r.rc == 2);
  r = shell(shq(kExe) + " thermal-profile");
  CHECK(r.rc == 2);
  CHECK(r.out.find("no speed") != std::string::npos);
}

#include "pd_heat_fixture.hpp"

TEST_CASE("the transient pd_heat plate settles on the 1D steady profile", "[pd_heat][steady_profile]") {
  // The claim behind thermal-profile: pd_heat's steady state in the front frame is the 1D
  // profile. A 26 x 2 mm plate at T_oven enters the water at v = 0.5 mm/s (bath, gap and oven
  // all convective: no volume-constraint layer), delta = 0.2 mm, m = 3; after 28 s (14 mm of
  // travel, 14 D/v^2) the centre row, in x - x_front, is compared with the 1D profile.
  using namespace pd_heat_test;
  const double v = 0.5e-3, t_end = 28.0;
  const std::string yaml = "{bath: convective, gap_mode: convective, oven: convective, h_oven: 50}";
  HeatCase c(26e-3, 2e-3, 0.0, 0.2e-3, 3, yaml, v, 0.0, v * 0.5);
  const auto f = peritherm::plugins::steady_profile_params(heat_params(yaml), c.mat, v, 5e-6);
  const th::MovingFinSolution sol = th::solve_moving_fin(f);
  std::vector<double> T(c.grid.size());
  double err_prev = 0, err = 0;
  for (int k = 0; k <= 56; ++k) {  // 0.5 s a step
    peritherm::StepInfo st;
    st.step = k, st.time = 0.5 * k, st.front = v * st.time;
    c.heat->evaluate(st, T);
    if (k != 48 && k != 56) continue;
    double e = 0;
    const int j = c.grid.ny / 2;
    for (int i = 0; i < c.grid.nx; ++i) {
      const double xl = c.grid.x(i) - st.front;
      if (xl < -4e-3 || xl > 10e-3) continue;
      e = std::max(e, std::abs(T[c.grid.index(i, j)] - th::local_cubic(sol.x, sol.T, xl)));
    }
    std::printf("transient vs 1D steady: t = %.0f s, max |T - T_1D| over -4 <= x - x_front <= 10 mm: %.4f K\n",
                st.time, e);
    (k == 48 ? err_prev : err) = e;
  }
  // What separates them: the PD consistency error ((3/80) k delta^2 T'''' in the bulk,
  // docs/heat.md), the PD free surface of the plate's ends, the integrator (rtol 1e-6) and
  // the approach to the steady state. Measured: 1.00 K at 24 s, 0.90 K at 28 s; at
  // delta = 0.4 mm 1.91 K and 1.82 K: the difference halves with delta, so it is the PD
  // discretisation (first order here), not the 1D reduction. Bound: 1 % of the 135 K span,
  // and a change of less than 0.5 K over the last 4 s (settled to that level).
  CHECK(err < 1.35);
  CHECK(std::abs(err - err_prev) < 0.5);
}
