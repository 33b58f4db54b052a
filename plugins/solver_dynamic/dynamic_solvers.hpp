#pragma once
// The dynamic solvers (issue 22): `verlet`, explicit dynamics of the PD
// equation of motion (Eq. 1) with velocity Verlet, and `adr`, adaptive
// dynamic relaxation to the quasi-static equilibrium (Kilic and Madenci
// 2010). Both use the MechanicsModel interface only (force, free_dofs,
// linear_bond_stiffness, the stopping scales) and never touch bonds
// themselves; verlet breaks bonds inside its time loop through the kernel's
// FailureHook (RunState::failure). Equations: dynamics.hpp; docs/theory.md,
// "Dynamic solvers".
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "run/plugin.hpp"

namespace peritherm {
class Schema;
}

namespace peritherm::dynamic {

Schema adr_schema();
Schema verlet_schema();

// The bond stiffness sums of every node's row from the linearised bond
// stiffness K_k = A_k e_k e_k^T of the model (per offset k): for rows x and
// y the Gershgorin sums sum_j |K_ij| (the diagonal block and the
// neighbours': 2 sum_k (|K_xx| + |K_xy|), 2 sum_k (|K_xy| + |K_yy|)) over the
// intact force-carrying bonds (bonds null: all offsets), and the trace sum
// sum_k A_k of the stable time step.
struct RowSums {
  std::vector<double> x, y;  // N each
};
RowSums gershgorin_rows(const LinearBondStiffness& ks, const Stencil& st, const BondState* bonds, std::size_t N);
// sum_k A_k = sum_k (K_xx + K_yy) over all force-carrying offsets (an interior node).
double full_stencil_stiffness(const LinearBondStiffness& ks);

struct AdrOptions {
  double eps_cg = 5e-5;          // Eq. 13b, as ncg
  long max_iterations = 200000;
  double mass_factor = 1.0;      // lambda = factor 1/4 sum_j |K_ij|
  double c_max = 1.9;            // cap of the damping coefficient (< 2)
  bool stop_on_failure = true;
  double divergence_factor = 1e6;  // |F| > factor max(|F_0|, tol): diverged (as ncg)
};

class AdrSolver final : public Solver {
 public:
  AdrSolver(const Params& p, const Setup& s);
  explicit AdrSolver(AdrOptions o) : o_(o) {}
  SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) override;
  // Without a RunState (tests): bonds may be null (mass from all offsets),
  // fixed may be empty (nothing fixed); log may be null.
  SolveReport solve(MechanicsModel& model, std::span<double> u, const Stencil& st, const BondState* bonds,
                    std::span<const std::uint8_t> fixed, int step = 0, Log* log = nullptr);
  bool stop_on_failure() const override { return o_.stop_on_failure; }
  std::map<std::string, double> statistics() const override;
  const AdrOptions& options() const { return o_; }

 private:
  AdrOptions o_;
  long solves_ = 0, iterations_ = 0;
};

struct VerletOptions {
  double density = 2440;        // rho (kg/m^3), material.density
  double safety_factor = 0.5;   // dt = safety_factor dt_crit at most
  double damping = 0;           // viscous damping c_v (1/s)
  long time_steps = 0;          // per load step; 0: from the load step's duration
  double speedup = 1;           // time-scaled loading: the duration is increment / (speed speedup)
  double increment = 0, speed = 0;  // of the cold front (Setup)
  long max_time_steps = 1000000;    // per load step
  int failure_every = 1;        // call the failure criteria every this many time steps
  bool initial_equilibrium = true;  // the first solve relaxes with adr, then starts at rest
  AdrOptions adr;               // for the initial equilibrium
};

class VerletSolver final : public Solver {
 public:
  VerletSolver(const Params& p, const Setup& s);
  explicit VerletSolver(VerletOptions o) : o_(o), adr_(o.adr) {}
  // One load step: integrate the equation of motion over the step's
  // duration (or time_steps), breaking bonds through state.failure.
  SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) override;
  // The time loop itself (tests): `steps` steps of dt, the velocity v (2N,
  // in/out), fixed (N, may be empty) held at rest; hook may be null.
  SolveReport integrate(MechanicsModel& model, std::span<double> u, std::span<double> v,
                        std::span<const std::uint8_t> fixed, long steps, double dt, FailureHook* hook);
  std::map<std::string, double> statistics() const override;
  void save(CheckpointWriter& w) const override;
  void load(CheckpointReader& r) override;
  // The stable and the used time step for a model (valid after the first solve).
  double critical_time_step(const MechanicsModel& model) const;
  double time_step() const { return dt_; }
  long steps_per_load_step() const { return n_; }
  const std::vector<double>& velocity() const { return v_; }
  const VerletOptions& options() const { return o_; }

 private:
  void choose_time_step(const MechanicsModel& model, Log* log);
  VerletOptions o_;
  AdrSolver adr_;
  std::vector<double> v_;   // velocity (m/s), 2N, carried between load steps
  bool started_ = false;    // the first solve (initial equilibrium) is done
  double dt_ = 0, dt_crit_ = 0;
  long n_ = 0;
  double time_ = 0;         // simulated time (s)
  long total_steps_ = 0, bonds_broken_ = 0, break_steps_ = 0;
  double kinetic_ = 0, max_kinetic_ = 0;
  double last_break_time_ = -1;  // simulated time of the last time step that broke a bond
};

}  // namespace peritherm::dynamic
