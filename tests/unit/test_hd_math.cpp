// The host-device functions of core/hd.hpp that the failure criteria use
// (issue 15): hd::exp (Eq. A2) and hd::hypot (Eq. 16) give the same bits on
// the host and the device by construction (IEEE operations one by one); here,
// on the host, their accuracy against the C library, their special values,
// and the BondState version the CUDA backend's bit copies rely on.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>

#include "core/hd.hpp"
#include "grid/grid.hpp"
#include "run/material.hpp"

using namespace peritherm;

namespace {
// Distance in units in the last place between two finite doubles of one sign.
std::int64_t ulps(double a, double b) {
  std::int64_t ia, ib;
  std::memcpy(&ia, &a, 8);
  std::memcpy(&ib, &b, 8);
  return ia > ib ? ia - ib : ib - ia;
}
}  // namespace

TEST_CASE("hd::exp is within 1 ulp of std::exp", "[hd]") {
  // Both are within about 0.5-1 ulp of the exact value (hd::exp: Taylor
  // degree 13 after Cody-Waite reduction, truncation < 5e-18 relative; a
  // Python check against 40-digit decimals gave at most 1 ulp for both), so
  // they may differ by one ulp, never by two.
  std::mt19937_64 rng(15);
  std::uniform_real_distribution<double> wide(-700.0, 700.0), a2(-40.0, 5.0);
  std::int64_t worst = 0;
  long differ = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = i % 2 ? wide(rng) : a2(rng);  // a2: -beta (T - T0) of Eq. A2 and a little above 0
    const std::int64_t d = ulps(hd::exp(x), std::exp(x));
    worst = std::max(worst, d);
    differ += d != 0;
  }
  INFO("differing in " << differ << " of " << n);
  CHECK(worst <= 1);
  CHECK(differ < n / 4);  // measured about 10 %
  // exact and special values
  CHECK(hd::exp(0.0) == 1.0);
  CHECK(hd::exp(-0.0) == 1.0);
  CHECK(hd::exp(1000.0) == std::numeric_limits<double>::infinity());
  CHECK(hd::exp(-1000.0) == 0.0);
  CHECK(std::isnan(hd::exp(std::numeric_limits<double>::quiet_NaN())));
  CHECK(ulps(hd::exp(709.7), std::exp(709.7)) <= 1);    // near overflow
  CHECK(ulps(hd::exp(-708.0), std::exp(-708.0)) <= 1);  // near the subnormals
}

TEST_CASE("hd::hypot is within 1 ulp of std::hypot, without overflow or underflow", "[hd]") {
  std::mt19937_64 rng(16);
  std::uniform_real_distribution<double> m(-1.0, 1.0), e(-14.0, -3.0);
  std::int64_t worst = 0;
  for (int i = 0; i < 200000; ++i) {
    // displacement changes per step: 1e-14 .. 1e-3 m, each component its own scale
    const double x = m(rng) * std::pow(10.0, e(rng)), y = m(rng) * std::pow(10.0, e(rng));
    worst = std::max(worst, ulps(hd::hypot(x, y), std::hypot(x, y)));
  }
  CHECK(worst <= 1);  // both about correctly rounded (Borges' correction; glibc's)
  // The exactly-120-degree case of Eq. 16b (test_failure_bridging_bonds.cpp):
  // |(-1/2, fl(sqrt(3)/2))| must round to exactly 1, at any power-of-two scale.
  const double h = std::sqrt(3.0) / 2;
  for (double s : {1.0, 0x1p-30, 0x1p+20}) CHECK(hd::hypot(-0.5 * s, h * s) == s);
  CHECK(hd::hypot(3.0, 4.0) == 5.0);
  CHECK(hd::hypot(0.0, 0.0) == 0.0);
  CHECK(hd::hypot(-0.0, 2.5) == 2.5);
  CHECK(hd::hypot(1e300, 1e300) == std::hypot(1e300, 1e300));    // no overflow
  CHECK(hd::hypot(1e-310, 1e-310) == std::hypot(1e-310, 1e-310));  // subnormal: exact scaling
  CHECK(hd::hypot(std::numeric_limits<double>::infinity(), std::nan("")) == std::numeric_limits<double>::infinity());
  CHECK(std::isnan(hd::hypot(std::nan(""), 1.0)));
}

TEST_CASE("Eq. A2 and Eq. 10 through the host-device functions", "[hd]") {
  FractureEnergy fe;
  fe.temperature_dependent = true;
  for (double T : {303.15, 320.0, 400.0, 573.15})
    CHECK(fe.at(T) == Approx(fe.G0_min + (fe.G0_max - fe.G0_min) * std::exp(-fe.beta * (T - fe.T0))).epsilon(1e-15));
  CHECK(fe.at(280.0) == fe.G0_max);  // clamp below T0
  fe.clamp_below_T0 = false;
  CHECK(fe.at(280.0) > fe.G0_max);
  Material m;
  CHECK(m.critical_stretch(3.8, 0.4e-3) == std::sqrt(5.0 * M_PI * 3.8 / (9.0 * m.youngs_modulus * 0.4e-3)));
}

TEST_CASE("BondState version: changes with the bits, unique across states, carried by a copy", "[hd][grid]") {
  const Grid g = Grid::rectangle(1e-3, 1e-3, 1e-4, 0, 0);
  const Stencil s = Stencil::build(3e-4, 3);
  BondState a(g, s), b(g, s);
  CHECK(a.version() != 0);
  CHECK(a.version() != b.version());
  const auto v0 = a.version();
  int k = 0;
  while (!a.intact(55, k)) ++k;
  CHECK(a.break_bond(55, k));
  const auto v1 = a.version();
  CHECK(v1 != v0);
  CHECK_FALSE(a.break_bond(55, k));  // already broken: nothing changed
  CHECK(a.version() == v1);
  BondState c = a;
  CHECK(c.version() == v1);
  (void)c.words_mut();  // write access: a new version
  CHECK(c.version() != v1);
  CHECK(a.version() == v1);
}
