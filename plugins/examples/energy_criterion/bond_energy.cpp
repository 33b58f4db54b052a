// bond_energy: an energy-based failure criterion, as an out-of-tree plugin.
//
// A PMB bond of reference length xi stores the pairwise micropotential
//   w = 1/2 c mu(xi) e^2 xi,   e = s - alpha_T (T_avg - T_ref)      (Eqs. 6-8)
// (energy per unit volume squared, per unit thickness; mu = 1 - xi/delta is
// the conical factor of Eq. 7). The critical-stretch rule (Eq. 9) breaks a
// bond at a fixed stretch s0, whatever its length. This criterion instead
// gives every bond the same critical energy w_c: a bond breaks when
//   w >= scale * w_c(T_avg),   w_c = 3 G0(T_avg) / (2 delta^3).
// Derivation (2D, per unit thickness): the work to separate a body along a
// straight crack is the energy of all bonds that cross a unit length of it,
//   G0 = 2 int_0^delta dz int_z^delta dxi xi int_0^{arccos(z/xi)} dtheta w_c
//      = 2 w_c int_0^delta xi (int_0^xi arccos(z/xi) dz) dxi        (inner = xi)
//      = 2 w_c delta^3 / 3,
// so w_c = 3 G0 / (2 delta^3). The equivalent critical stretch depends on the
// bond length, s_c(xi)^2 = 2 w_c / (c mu(xi) xi): bonds of length delta/2 are
// the weakest, very short and very long ones the strongest. By default only
// bonds in tension (e > 0) break; tension_only: false lets compressed bonds
// fail too (the energy is even in e).
//
// It sees what every criterion sees (FailureView: grid, stencil geometry,
// bonds, fields u/u_prev/velocity/T/damage, material, read-only) and can
// change nothing but break bonds (BondBreaker).
#include <cmath>
#include <memory>
#include <vector>

#include "core/registry.hpp"
#include "core/schema.hpp"
#include "core/version.hpp"
#include "run/plugin.hpp"

namespace {

using namespace peritherm;

class BondEnergy final : public FailureCriterion {
 public:
  BondEnergy(const Params& p, const Setup&)
      : enabled_(p.boolean("enabled")), scale_(p.real("scale")), tension_only_(p.boolean("tension_only")) {}

  std::string name() const override { return "bond_energy"; }

  using FailureCriterion::apply;
  std::size_t apply(const FailureView& st, BondBreaker& breaker) override {
    if (!enabled_) return 0;
    const Grid& g = st.grid;
    const Stencil& S = st.stencil;
    const std::size_t N = g.size();
    if (st.u.size() != 2 * N || st.T.size() != N)
      throw RunError("bond_energy: fields u/T do not match the grid");
    const Material& mat = st.material;
    const double delta = S.horizon;
    const double c = mat.micromodulus_c(delta);  // Eq. 8
    const double alpha = mat.thermal_expansion;
    const double* u = st.u.data();
    const double* T = st.T.data();

    // 1. Decide for every intact force-carrying bond, each once (from the
    //    node whose neighbour has the larger index), without changing anything.
    std::vector<std::pair<std::size_t, int>> doomed;
    for (std::size_t n = 0; n < N; ++n) {
      for (int k = 0; k < S.force_count; ++k) {
        const StencilOffset& o = S.offsets[k];
        if (!(o.dj > 0 || (o.dj == 0 && o.di > 0))) continue;  // the twin handles it
        if (!st.bonds.intact(n, k)) continue;
        const std::size_t j = st.bonds.neighbour(n, k);
        const double yx = o.xi_x + (u[j] - u[n]), yy = o.xi_y + (u[N + j] - u[N + n]);
        const double s = std::sqrt(yx * yx + yy * yy) / o.length - 1.0;  // Eq. 6
        const double Tavg = 0.5 * (T[n] + T[j]);
        const double e = s - alpha * (Tavg - st.reference_temperature);  // Eq. 7
        if (tension_only_ && !(e > 0)) continue;
        const double w = 0.5 * c * o.micromodulus * e * e * o.length;
        const double wc = 1.5 * mat.fracture_energy.at(Tavg) / (delta * delta * delta);
        if (w >= scale_ * wc) doomed.emplace_back(n, k);
      }
    }
    // 2. Break them (both halves), so the order of nodes cannot matter.
    std::size_t broken = 0;
    for (auto [n, k] : doomed) broken += breaker.break_bond(n, k) ? 1 : 0;
    return broken;
  }

 private:
  bool enabled_;
  double scale_;
  bool tension_only_;
};

Schema bond_energy_schema() {
  Schema s("bond_energy",
           "out-of-tree example: break a bond when its micropotential 1/2 c mu (s - alpha dT)^2 |xi| "
           "reaches 3 G0(T_avg) / (2 delta^3), the uniform critical energy that gives G0");
  s.add_bool("enabled", true, "apply this criterion");
  s.add_real("scale", 1.0, Dimension::None, "multiplier on the critical energy w_c (1: consistent with G0)")
      .positive();
  s.add_bool("tension_only", true, "only bonds in tension (s - alpha dT > 0) can break");
  return s;
}

}  // namespace

PERITHERM_PLUGIN_ENTRY(reg) {
  reg.add_failure(bond_energy_schema(), [](const peritherm::Params& p, const peritherm::Setup& s) {
    return std::make_unique<BondEnergy>(p, s);
  });
}
