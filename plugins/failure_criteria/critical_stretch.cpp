// critical_stretch: Eq. 9 with s0 of Eq. 10 (G0 constant, or G0(T) of Eq. A2).
#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "failure_criteria.hpp"

namespace peritherm::failure {

double cos_degrees(double deg) {
  // Exact values where they are representable; std::cos(2 pi / 3) is
  // -0.49999999999999978, which would make a pair at exactly 120 degrees
  // (cosine -0.5) count as "below cos(120)".
  if (deg == 0.0) return 1.0;
  if (deg == 60.0) return 0.5;
  if (deg == 90.0) return 0.0;
  if (deg == 120.0) return -0.5;
  if (deg == 180.0) return -1.0;
  return std::cos(deg * M_PI / 180.0);
}

Schema CriticalStretch::schema() {
  Schema s("critical_stretch",
           "Eqs. 9-10: break a bond when s - alpha_T (T_avg - T_ref) >= s0(T_avg), "
           "s0 = sqrt(5 pi G0(T_avg) / (9 k delta))");
  s.add_bool("enabled", true, "apply this criterion (false: keep it in the deck but switched off)");
  s.add_optional_real("s0", Dimension::None,
                      "fixed critical stretch overriding Eq. 10 (for verification); default: Eq. 10 "
                      "with material.fracture_energy at the bond's average temperature")
      .range(0.0, 1.0, true, false);
  return s;
}

CriticalStretch::CriticalStretch(const Params& p, const Setup&)
    : enabled_(p.boolean("enabled")), s0_fixed_(p.optional_real("s0")) {}

static void check_sizes(const FailureView& st) {
  const std::size_t N = st.grid.size();
  if (st.u.size() != 2 * N || st.T.size() != N)
    throw RunError("failure criterion: fields u (" + std::to_string(st.u.size()) + ") and T (" +
                   std::to_string(st.T.size()) + ") do not match the grid (" + std::to_string(N) + " nodes)");
}

std::size_t CriticalStretch::apply(const FailureView& st, BondBreaker& breaker) {
  if (!enabled_) return 0;
  check_sizes(st);
  const std::size_t N = st.grid.size();
  const Stencil& S = st.stencil;
  const Material& mat = st.material;
  const pmb::bond::Thermal th = pmb::bond::Thermal::of(mat.thermal_expansion, st.reference_temperature);
  const double delta = S.horizon;
  const std::span<const double> u = st.u;
  const std::span<const double> T = st.T;
  const FractureEnergy& fe = mat.fracture_energy;
  const bool variable = !s0_fixed_ && fe.temperature_dependent;
  // A lower bound of s0 over all temperatures: G0(T) >= G0_min in Eq. A2
  // (G0_max >= G0_min is checked when the material is read), and Eq. 10 is
  // monotone in G0. Bonds below it are rejected without the exp() of Eq. A2.
  const double s0_const =
      s0_fixed_ ? *s0_fixed_ : mat.critical_stretch(variable ? std::min(fe.G0_min, fe.G0_max) : fe.G0, delta);
  return decide_then_break(st.grid, S, breaker, [&](std::size_t n, std::size_t nb, int k) {
    // Eqs. 6, 7, 9: the mechanical part of the stretch, by the pmb bond law.
    const double seff = bond_mechanical_stretch(S, N, u, T, th, n, nb, k);
    const double Tavg = 0.5 * (T[n] + T[nb]);
    if (!(seff >= s0_const)) return false;          // also rejects NaN
    if (!variable) return true;
    return seff >= mat.critical_stretch(fe.at(Tavg), delta);  // Eq. 10 with G0(T_avg), Eq. A2
  });
}

}  // namespace peritherm::failure
