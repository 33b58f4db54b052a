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
  const law::CriticalStretch c = law::CriticalStretch::of(st.material, S.horizon, s0_fixed_, st.reference_temperature);
  const std::span<const double> u = st.u;
  const std::span<const double> T = st.T;
  return decide_then_break(st.grid, S, breaker, [&](std::size_t n, std::size_t nb, int k) {
    return c.breaks(stretch_geometry(S.offsets[k]), hd::sub_rn(u[nb], u[n]), hd::sub_rn(u[N + nb], u[N + n]), T[n],
                    T[nb]);  // Eqs. 6, 7, 9, 10, A2 (criteria_law.hpp)
  });
}

std::unique_ptr<DeviceFailure> CriticalStretch::device_failure(const Setup& setup) const {
#ifdef PERITHERM_HAVE_CUDA
  if (setup.backend == "cuda") return cuda::make_critical_stretch(*this, setup);
#endif
  (void)setup;
  return nullptr;
}

}  // namespace peritherm::failure
