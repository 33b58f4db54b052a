// bridging_bonds: the extra criterion of Eq. 16 (Sect. 4.1).
#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "failure_criteria.hpp"

namespace peritherm::failure {

Schema BridgingBonds::schema() {
  Schema s("bridging_bonds",
           "Eq. 16: break bond ij when D_i > d_min and D_j > d_min and "
           "cos(angle(v_i, v_j)) < cos(theta_min); v = u - u_prev");
  s.add_bool("enabled", true, "apply this criterion (false: the run of Fig. 3a, without Eq. 16)");
  s.add_real("d_min", 0.3, Dimension::None,
             "damage threshold D_min of Eq. 16a (paper: 0.3; it notes 0.25 is safer)")
      .range(0.0, 1.0, false, true);
  s.add_real("theta_min", 120.0, Dimension::Angle,
             "angle threshold theta_min of Eq. 16b (paper: 120 deg); the test is strict: "
             "exactly theta_min does not break")
      .range(0.0, 180.0, true, false);
  s.add_real("min_velocity", 1e-30, Dimension::Length,
             "a 'velocity' (displacement change per step) whose length is at or below this has "
             "no direction: its bonds never break by Eq. 16")
      .range(0.0, std::nullopt);
  s.add_real("relative_min_velocity", 1e-9, Dimension::None,
             "also treat a velocity no longer than this times the largest one on the grid as "
             "having no direction (solver noise)")
      .range(0.0, 1.0, false, true);
  return s;
}

BridgingBonds::BridgingBonds(const Params& p, const Setup&)
    : enabled_(p.boolean("enabled")),
      d_min_(p.real("d_min")),
      theta_min_(p.real("theta_min")),
      cos_min_(cos_degrees(p.real("theta_min"))),
      min_velocity_(p.real("min_velocity")),
      relative_min_velocity_(p.real("relative_min_velocity")) {}

std::size_t BridgingBonds::apply(const FailureView& st, BondBreaker& breaker) {
  if (!enabled_) return 0;
  const std::size_t N = st.grid.size();
  if (st.velocity.size() != 2 * N || st.damage.size() != N)
    throw RunError("bridging_bonds: fields velocity (" + std::to_string(st.velocity.size()) + ") and damage (" +
                   std::to_string(st.damage.size()) + ") do not match the grid (" + std::to_string(N) + " nodes)");
  const std::span<const double> v = st.velocity;
  const std::span<const double> D = st.damage;
  // Unit 'velocity' vectors, or (0, 0) where |v| is at or below the floor
  // (then the bond never breaks). The decisions: criteria_law.hpp.
  double vmax = 0;
  const long long NN = static_cast<long long>(N);
#pragma omp parallel for schedule(static) reduction(max : vmax)
  for (long long n = 0; n < NN; ++n) {
    const double a = law::bridging_speed(v[n], v[N + n]);
    if (std::isfinite(a)) vmax = std::max(vmax, a);
  }
  const double floor = law::bridging_floor(min_velocity_, relative_min_velocity_, vmax);
  std::vector<double> ex(N), ey(N);
  std::vector<std::uint8_t> has(N);
#pragma omp parallel for schedule(static)
  for (long long nn = 0; nn < NN; ++nn) {
    const std::size_t n = static_cast<std::size_t>(nn);
    has[n] = law::bridging_node(v[n], v[N + n], D[n], floor, d_min_, ex[n], ey[n]) ? 1 : 0;  // Eq. 16a
  }
  const double cmin = cos_min_;
  return decide_then_break(st.grid, st.stencil, breaker, [&](std::size_t n, std::size_t nb, int) {
    if (!has[n] || !has[nb]) return false;                      // Eq. 16a (and a direction at both ends)
    return law::bridging_pair(ex[n], ey[n], ex[nb], ey[nb], cmin);  // Eq. 16b, strict
  });
}

std::unique_ptr<DeviceFailure> BridgingBonds::device_failure(const Setup& setup) const {
#ifdef PERITHERM_HAVE_CUDA
  if (setup.backend == "cuda") return cuda::make_bridging_bonds(*this, setup);
#endif
  (void)setup;
  return nullptr;
}

}  // namespace peritherm::failure
