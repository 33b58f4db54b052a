#pragma once
// Built-in failure criteria (issue 5; docs/failure.md).
//
//   critical_stretch  Eq. 9 with s0 of Eq. 10: a bond breaks when
//                     s - alpha_T (T_avg - T_ref) >= s0(T_avg), G0 constant or
//                     G0(T) of Eq. A2 (material.fracture_energy).
//   bridging_bonds    Eq. 16: a bond ij breaks when D_i > d_min, D_j > d_min
//                     and cos(v_i, v_j) < cos(theta_min).
//   weak_nodes        not in the paper: a bond breaks when one of its nodes
//                     has (neighbours held) a smallest stiffness below
//                     min_stiffness_ratio of an intact node's (a near-mechanism).
//
// Both act on the force-carrying bonds (stencil offsets [0, force_count)) that
// are intact, decide for every bond first and break afterwards, so the result
// does not depend on the order of nodes or on the number of OpenMP threads.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "bond_law.hpp"
#include "core/schema.hpp"
#include "criteria_law.hpp"
#include "run/plugin.hpp"

namespace peritherm {
class Registry;
}

namespace peritherm::failure {

// The reference geometry of offset k as the bond law takes it (the
// coefficient is not needed by a stretch: 0).
inline pmb::bond::Geometry<double> stretch_geometry(const StencilOffset& o) {
  return {o.xi_x, o.xi_y, 1.0 / o.length, o.length, 0.0};
}

// True for the one offset of each opposite pair that this node "owns"
// (its neighbour has the larger node index): dj > 0, or dj == 0 and di > 0.
inline bool owns_bond(const StencilOffset& o) { return o.dj > 0 || (o.dj == 0 && o.di > 0); }

// Per word of the force-carrying offsets [0, force_count): the bits of the
// owned ones (decide_then_break here and on the device, cuda/criteria_cuda.cu).
inline std::vector<std::uint32_t> owned_masks(const Stencil& s) {
  const int K = s.force_count;
  std::vector<std::uint32_t> m((K + 31) / 32, 0u);
  for (int k = 0; k < K; ++k)
    if (owns_bond(s.offsets[k])) m[k >> 5] |= 1u << (k & 31);
  return m;
}

// Decide-then-break over the intact force-carrying bonds. `decide(n, nb, k)`
// is called once per intact bond (from the node that owns it) and must only
// read; afterwards every bond it returned true for is broken (both halves).
// Returns the number of bonds broken. Deterministic and OpenMP-parallel.
template <class Decide>
std::size_t decide_then_break(const Grid& g, const Stencil& s, BondBreaker& breaker, Decide&& decide) {
  const BondState& b = breaker.bonds();
  const std::size_t N = g.size();
  const int W = b.words_per_node();
  const int K = s.force_count;
  // Per offset: the node-index shift dj*nx + di (valid wherever the bit is
  // set: an existing bond has both ends on the grid), and the owned offsets.
  // owned_mask: per word, the bits of the owned force-carrying offsets.
  std::vector<long long> shift(K);
  const int KW = (K + 31) / 32;
  const std::vector<std::uint32_t> owned_mask = owned_masks(s);
  for (int k = 0; k < K; ++k) shift[k] = static_cast<long long>(s.offsets[k].dj) * g.nx + s.offsets[k].di;
  const std::uint32_t* bits = b.words().data();
  std::vector<std::uint32_t> mark(N * static_cast<std::size_t>(W), 0u);
  std::size_t count = 0;
  const long long NN = static_cast<long long>(N);
#pragma omp parallel for schedule(static) reduction(+ : count)
  for (long long nn = 0; nn < NN; ++nn) {
    const std::size_t n = static_cast<std::size_t>(nn);
    const std::uint32_t* w = bits + n * W;
    for (int q = 0; q < KW; ++q) {  // owned intact bonds in increasing k
      const std::uint32_t wq = w[q] & owned_mask[q];
      for_each_set_bond(&wq, 1, ~0u, [&](int b) {
        const int k = 32 * q + b;
        const std::size_t nb = static_cast<std::size_t>(nn + shift[k]);
        if (decide(n, nb, k)) {
          mark[n * W + q] |= (1u << b);
          ++count;
        }
      });
    }
  }
  if (count == 0) return 0;
  // Break what was decided: both halves of every marked bond (the owner's
  // offset k and the neighbour's opposite one). Serial over the marks, O(N W +
  // broken), where a pass over every intact bond would be O(N K); the set of
  // bits cleared, hence the bond state, is the same in any order.
  for (std::size_t n = 0; n < N; ++n)
    for (int q = 0; q < KW; ++q)  // marks stand only in the owned words [0, KW)
      for (std::uint32_t m = mark[n * W + q]; m; m &= m - 1) breaker.break_bond(n, 32 * q + __builtin_ctz(m));
  return count;
}

// cos(deg) that is exact where the exact value is representable (0, 60, 90,
// 120, 180 degrees), so that "exactly 120 degrees" compares as the paper means.
double cos_degrees(double deg);

// ---------------------------------------------------------------------------
class CriticalStretch final : public FailureCriterion {
 public:
  CriticalStretch(const Params& p, const Setup& s);
  using FailureCriterion::apply;
  std::size_t apply(const FailureView& view, BondBreaker& breaker) override;
  std::string name() const override { return "critical_stretch"; }
  static Schema schema();
  // cuda builds: the device implementation (cuda/criteria_cuda.cu); else null
  std::unique_ptr<DeviceFailure> device_failure(const Setup& setup) const override;

  bool enabled() const { return enabled_; }
  const std::optional<double>& s0_fixed() const { return s0_fixed_; }

 private:
  bool enabled_ = true;
  std::optional<double> s0_fixed_;  // overrides Eq. 10 when given
};

class BridgingBonds final : public FailureCriterion {
 public:
  BridgingBonds(const Params& p, const Setup& s);
  using FailureCriterion::apply;
  std::size_t apply(const FailureView& view, BondBreaker& breaker) override;
  std::string name() const override { return "bridging_bonds"; }
  static Schema schema();
  std::unique_ptr<DeviceFailure> device_failure(const Setup& setup) const override;

  double cos_min() const { return cos_min_; }
  bool enabled() const { return enabled_; }
  double d_min() const { return d_min_; }
  double min_velocity() const { return min_velocity_; }
  double relative_min_velocity() const { return relative_min_velocity_; }

 private:
  bool enabled_ = true;
  double d_min_ = 0.3;
  double theta_min_ = 120.0;
  double cos_min_ = -0.5;
  double min_velocity_ = 1e-30;       // m
  double relative_min_velocity_ = 1e-9;
};

// weak_nodes: not in the paper. A node whose intact bonds leave it nearly no
// stiffness in some direction (law::weak_node) loses its remaining bonds.
class WeakNodes final : public FailureCriterion {
 public:
  WeakNodes(const Params& p, const Setup& s);
  using FailureCriterion::apply;
  std::size_t apply(const FailureView& view, BondBreaker& breaker) override;
  std::string name() const override { return "weak_nodes"; }
  static Schema schema();
  std::unique_ptr<DeviceFailure> device_failure(const Setup& setup) const override;

  bool enabled() const { return enabled_; }
  double min_stiffness_ratio() const { return ratio_; }

 private:
  bool enabled_ = true;
  double ratio_ = 0.01;
};

}  // namespace peritherm::failure

namespace peritherm::failure::cuda {
// The device implementations (cuda/criteria_cuda.cu; cuda builds only).
std::unique_ptr<DeviceFailure> make_critical_stretch(const CriticalStretch& c, const Setup& s);
std::unique_ptr<DeviceFailure> make_bridging_bonds(const BridgingBonds& c, const Setup& s);
std::unique_ptr<DeviceFailure> make_weak_nodes(const WeakNodes& c, const Setup& s);
}  // namespace peritherm::failure::cuda

namespace peritherm::plugins {
void register_failure_criteria(Registry& reg);
}
