#pragma once
// Bond-based prototype microelastic brittle (PMB) model in 2D plane stress with
// thermal strain (paper Sect. 2, Eqs. 4-8 and 12), conical micromodulus and HHB
// partial volumes. Forces are evaluated as a stencil kernel: for each node,
// loop over the force-carrying offsets [0, force_count) whose bond bit is set;
// no per-bond index lists.
//
// The bond law itself (Eqs. 4, 6, 7, 12) is bond_law.hpp, shared with the
// CUDA kernel, the critical-stretch criterion and linear_pcg.
//
// Conventions (see docs/theory.md, "Mechanics"):
//   F_i = sum_k c mu_k vf_k (s_ik - alpha (T_avg - T_ref)) (xi+eta)/|xi+eta| dV   (Eq. 12)
//   W   = sum_i sum_k 1/4 c mu_k vf_k |xi_k| (s_ik - alpha dT_ik)^2 dV^2          (J/m)
// W is the physical strain energy per unit thickness; its gradient is
//   dW/du_i = -F_i dV  (F is a force density, W an energy).
// Fixed nodes (fields.fixed[n] = 1) get F = 0 and keep the u they are given.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "bond_law.hpp"
#include "run/plugin.hpp"

namespace peritherm {
class Schema;
}

namespace peritherm::pmb {

Schema pmb_schema();

class PmbModel final : public MechanicsModel {
 public:
  PmbModel(const Params& p, const Setup& s);
  // Direct construction (tests, benchmarks). threads <= 0: OpenMP default.
  PmbModel(const Grid& g, const Stencil& st, const Material& mat, int threads = 0);

  void prepare(const RunState& state) override;
  // The same without a RunState: T (N values, K), bonds, fixed (N, may be empty
  // = nothing fixed), stress-free reference temperature.
  void prepare(std::span<const double> T, const BondState& bonds, std::span<const std::uint8_t> fixed,
               double T_ref);

  std::size_t dofs() const override { return 2 * grid_.size(); }
  void force(std::span<const double> u, std::span<double> F) override;
  double force_dot(std::span<const double> u, std::span<const double> d, std::span<double> F) override;
  double energy(std::span<const double> u) override;
  void thermal_expansion_guess(std::span<double> u) override;

  double spring_constant() const override { return c_; }
  double grid_spacing() const override { return grid_.dx; }
  double critical_stretch_ref() const override { return s0_; }
  double node_volume() const override { return grid_.node_volume(); }
  long force_evaluations() const override { return evaluations_; }

  // Strain energy density W_i = sum_k 1/4 c mu vf |xi| (s - alpha dT)^2 dV at one node (J/m^2).
  double energy_density(std::span<const double> u, std::size_t n) const;
  // Intact force-carrying bonds (node, offset) of the last prepare (for throughput counts).
  std::size_t active_bond_count() const;
  std::size_t free_dofs() const override;  // 2 * (number of non-fixed nodes)
  const std::vector<std::uint8_t>& fixed_mask() const { return fixed_; }
  // a . b summed exactly as force_dot sums F . d (per node x then y, per row,
  // rows in order), so a solver reusing F(u) for F(u) . d gets identical bits.
  double dot_like_force(std::span<const double> a, std::span<const double> b) override;
  const LinearBondStiffness* linear_bond_stiffness() const override { return &stiffness_; }
  const bond::Thermal& thermal() const { return thermal_; }

 private:
  struct Off {
    long long shift;         // dj*nx + di
    bond::Geometry<double> g;  // xi, 1/|xi|, |xi|, c mu vf dV
  };
  void init();
  void check_prepared() const;
  // mode 0: force; 1: force and F.d; returns the dot (0 for mode 0).
  double kernel(std::span<const double> u, std::span<const double> d, std::span<double> F, bool dot);

  const Grid& grid_;
  const Stencil& stencil_;
  Material mat_;
  int threads_ = 0;
  double c_ = 0, s0_ = 0, alpha_ = 0;
  std::vector<Off> off_;
  LinearBondStiffness stiffness_;
  std::uint32_t last_mask_ = 0;  // bits of the last word that carry force
  int force_words_ = 0;
  // prepared state
  const double* T_ = nullptr;
  const BondState* bonds_ = nullptr;
  std::vector<std::uint8_t> fixed_;
  double T_ref_ = 0;
  bond::Thermal thermal_;
  long evaluations_ = 0;
  std::vector<double> row_partial_;
};

// The reference geometry and coefficient of every force-carrying offset
// [0, force_count) (Eq. 7 factor c mu vf dV; bond_law.hpp), and its node
// shift dj*nx + di on a grid of nx columns: the one set-up of the bond
// coefficients, for the CPU model, the CUDA model and linear_pcg.
bond::Geometry<double> bond_geometry(const StencilOffset& o, double c, double dV);
std::vector<bond::Geometry<double>> bond_geometries(const Stencil& st, double c, double dV);
std::vector<long long> bond_shifts(const Stencil& st, int nx);

// The PMB bond force linearised about the reference configuration: per
// force-carrying offset k, the bond stiffness A_k e_k e_k^T with
// A_k = c mu_k vf_k dV / |xi_k| and e_k = xi_k / |xi_k| (bond::linear_stiffness),
// the K of linear_pcg on the CPU and on the GPU.
LinearBondStiffness linear_bond_stiffness(const Stencil& st, double c, double dV);

// Deterministic dot product (fixed blocks summed in order; the result does
// not depend on the thread count).
double det_dot(std::span<const double> a, std::span<const double> b);

}  // namespace peritherm::pmb
