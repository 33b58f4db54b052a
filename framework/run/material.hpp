#pragma once
// Material data of the `material` deck section and the fracture-energy model.
#include <cmath>
#include <optional>

#include "core/hd.hpp"

namespace peritherm {

class Params;
class Schema;

// G0 constant, or G0(T) of Eq. A2: G0 = G0_min + (G0_max - G0_min) exp(-beta (T - T0)).
struct FractureEnergy {
  bool temperature_dependent = false;
  double G0 = 3.8;          // J/m^2 (constant model)
  double G0_max = 3.8, G0_min = 1.6;  // J/m^2
  double beta = 1.0 / 14.0; // 1/K
  double T0 = 303.15;       // K (30 degC)
  // Below T0 Eq. A2 exceeds G0_max (6.1 J/m^2 at a 20 degC bath); the fit holds above T0,
  // so by default G0 is held at G0_max there (docs/validation.md, "Pre-registered").
  bool clamp_below_T0 = true;

  // Host-device (core/hd.hpp): the CPU criterion and the CUDA kernels take
  // the same bits (hd::exp, IEEE operations one by one).
  PERITHERM_HD double at(double T) const {
    if (!temperature_dependent) return G0;
    const double dT = clamp_below_T0 && T < T0 ? 0.0 : hd::sub_rn(T, T0);
    return hd::add_rn(G0_min, hd::mul_rn(hd::sub_rn(G0_max, G0_min), hd::exp(hd::mul_rn(-beta, dT))));  // Eq. A2
  }
  // Largest G0 over temperature (used for the solver scales of Eq. 13/14).
  double reference() const { return temperature_dependent ? G0_max : G0; }
};

// Eq. 10: s0 = sqrt(5 pi G0 / (9 k delta)), host-device (the CPU criterion
// and the CUDA kernels: the same bits).
PERITHERM_HD inline double eq10_critical_stretch(double G0, double k, double horizon) {
  return hd::sqrt_rn(hd::div_rn(hd::mul_rn(5.0 * M_PI, G0), hd::mul_rn(hd::mul_rn(9.0, k), horizon)));
}

struct Material {
  double youngs_modulus = 72e9;    // E (Pa)
  double density = 2440;           // rho (kg/m^3)
  double thermal_expansion = 9e-6; // alpha_T (1/K)
  std::optional<double> reference_temperature;  // stress-free T (K); default: the thermal field's
  FractureEnergy fracture_energy;
  // Thermal data (used by the heat-conduction plugin).
  double conductivity = 1.0;       // W/(m K)
  double heat_capacity = 840;      // J/(kg K)

  double bulk_modulus() const { return 0.75 * youngs_modulus; }  // k = 3E/4 (2D, nu = 1/3)
  // Eq. 8: c = 36 E / (pi delta^3), conical micromodulus, 2D plane stress
  double micromodulus_c(double horizon) const {
    return 36.0 * youngs_modulus / (M_PI * horizon * horizon * horizon);
  }
  // Eq. 10: s0 = sqrt(5 pi G0 / (9 k delta)). With the conical c of Eq. 8 the
  // energy to break every bond across a line is G0 only for k = E (derivation
  // in docs/theory.md: G = c s0^2 delta^4 / 20 = 9 E s0^2 delta / (5 pi)); the
  // paper calls k "the bulk modulus" (2D plane stress: 3E/4, which gives
  // 4/3 G0). eq10_modulus chooses; the default keeps G0 exact.
  bool eq10_bulk_2d = false;
  double eq10_modulus() const { return eq10_bulk_2d ? bulk_modulus() : youngs_modulus; }
  double critical_stretch(double G0, double horizon) const {
    return eq10_critical_stretch(G0, eq10_modulus(), horizon);
  }
};

Schema material_schema();
Material material_from(const Params& p);

}  // namespace peritherm
