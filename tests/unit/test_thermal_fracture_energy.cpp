// G0(T) of Eq. A2 (Appendix A2) from the material section, and s0(T) by Eq. 10.
#include <catch2/catch.hpp>

#include <cmath>
#include <yaml-cpp/yaml.h>

#include "core/schema.hpp"
#include "run/material.hpp"

using namespace peritherm;

namespace {
Material material(const std::string& yaml) {
  Diagnostics diag;
  Params p = material_schema().validate(YAML::Load(yaml), "material", "deck.yaml", diag);
  diag.raise_if_any();
  return material_from(p);
}
}  // namespace

TEST_CASE("Eq. A2 limits: G0(T0) = G0_max, G0(T -> inf) -> G0_min", "[thermal][A2]") {
  Material m = material("{fracture_energy: {model: temperature_dependent}}");
  const FractureEnergy& fe = m.fracture_energy;
  // paper values (Appendix A2) are the defaults
  CHECK(fe.G0_max == 3.8);
  CHECK(fe.G0_min == 1.6);
  CHECK(fe.beta == Approx(1.0 / 14.0).epsilon(1e-15));
  CHECK(fe.T0 == Approx(303.15).epsilon(1e-15));
  CHECK(fe.at(fe.T0) == Approx(3.8).epsilon(1e-14));           // exp(0) = 1
  // exp(-beta 1000 K) = exp(-71) ~ 1e-31: equal to G0_min to double precision
  CHECK(fe.at(fe.T0 + 1000) == Approx(1.6).epsilon(1e-14));
  // one decay length above T0: G0_min + (G0_max - G0_min) / e
  CHECK(fe.at(fe.T0 + 14) == Approx(1.6 + 2.2 / std::exp(1.0)).epsilon(1e-14));
  // monotone decreasing between the limits
  double prev = fe.at(fe.T0);
  for (double T = fe.T0 + 1; T < fe.T0 + 200; T += 1) {
    const double g = fe.at(T);
    REQUIRE(g < prev);
    REQUIRE(g > fe.G0_min);
    prev = g;
  }
  CHECK(fe.reference() == 3.8);
}

TEST_CASE("Eq. A2 below T0: clamped at G0_max by default, the printed formula on request", "[thermal][A2]") {
  Material m = material("{fracture_energy: {model: temperature_dependent}}");
  const FractureEnergy& fe = m.fracture_energy;
  CHECK(fe.clamp_below_T0);
  // 20 degC bath, 10 K below T0: clamped to G0_max exactly
  CHECK(fe.at(293.15) == 3.8);
  CHECK(fe.at(fe.T0 - 100) == 3.8);
  // and continuous at T0 from above (exp(-beta 1e-9) = 1 - 7e-11)
  CHECK(fe.at(fe.T0 + 1e-9) == Approx(3.8).epsilon(1e-9));
  Material x = material("{fracture_energy: {model: temperature_dependent, below_T0: extrapolate}}");
  // the formula as printed: 1.6 + 2.2 exp(10/14) = 6.09 J/m^2 at 20 degC
  CHECK(x.fracture_energy.at(293.15) == Approx(1.6 + 2.2 * std::exp(10.0 / 14.0)).epsilon(1e-14));
  CHECK(x.fracture_energy.at(293.15) > 6.0);
  CHECK_THROWS_AS(material("{fracture_energy: {model: temperature_dependent, below_T0: cap}}"), InputError);
}

TEST_CASE("Eq. A2 with deck units, and the constant model", "[thermal][A2]") {
  Material m = material("{fracture_energy: {model: temperature_dependent, T0: 40 degC, G0_max: 4, G0_min: 2, beta: 0.1}}");
  CHECK(m.fracture_energy.at(313.15) == Approx(4.0).epsilon(1e-14));
  CHECK(m.fracture_energy.at(313.15 + 10) == Approx(2 + 2 / std::exp(1.0)).epsilon(1e-14));
  Material c = material("{fracture_energy: {G0: 3.0}}");
  CHECK(c.fracture_energy.at(300) == 3.0);
  CHECK(c.fracture_energy.at(500) == 3.0);
  CHECK_THROWS_AS(material("{fracture_energy: {model: temperature_dependent, G0_max: 1, G0_min: 2}}"), InputError);
}

TEST_CASE("s0(T) by Eq. 10 follows G0(T)", "[thermal][A2]") {
  Material m = material("{fracture_energy: {model: temperature_dependent}}");
  const double delta = 0.4e-3;
  const double s_cold = m.critical_stretch(m.fracture_energy.at(303.15), delta);
  const double s_hot = m.critical_stretch(m.fracture_energy.at(1303.15), delta);
  // s0 ~ sqrt(G0): the ratio of the limits is sqrt(3.8 / 1.6)
  CHECK(s_cold / s_hot == Approx(std::sqrt(3.8 / 1.6)).epsilon(1e-12));
  // Eq. 10 with the default k = E = 72 GPa (material.eq10_modulus: youngs, which
  // makes the fracture energy exactly G0 with Eq. 8; docs/theory.md)
  CHECK(s_cold == Approx(std::sqrt(5 * M_PI * 3.8 / (9 * 72e9 * 0.4e-3))).epsilon(1e-12));
  // and with k = 3E/4 = 54 GPa (eq10_modulus: bulk_2d, the paper's "bulk modulus")
  Material b = material("{eq10_modulus: bulk_2d, fracture_energy: {model: temperature_dependent}}");
  CHECK(b.critical_stretch(b.fracture_energy.at(303.15), delta) ==
        Approx(std::sqrt(5 * M_PI * 3.8 / (9 * 54e9 * 0.4e-3))).epsilon(1e-12));
}
