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
