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
#include <memory>
#include <span>
#include <string>
#include <utility>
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
  bool device_loop = true;      // time_loop auto: on the device where the model has a device view
  AdrOptions adr;               // for the initial equilibrium
};

// The device side of verlet's time loop on a GPU backend (verlet_cuda.cu,
// built with the CUDA backend): u, v and F of one load step on the device of
// the model's device view, in its stream, the force the model's device force
// pass, the half kicks and the drift one small kernel calling dynamics.hpp.
// The control flow (steps, failure checks, non-finite checks, counters) is
// VerletSolver::integrate's, next to the host loop's.
class DeviceVerletLoop {
 public:
  virtual ~DeviceVerletLoop() = default;
  // u, v (2N) and the fixed mask (N; empty: none fixed) to the device, then F = F(u).
  virtual void begin(std::span<const double> u, std::span<const double> v, std::span<const std::uint8_t> fixed) = 0;
  // On the moving dofs: the second half kick of the previous step with the
  // current F (when second_half_first), then the first half kick and the drift.
  virtual void kick_drift(bool second_half_first, double inv_rho, double dt, double damping) = 0;
  virtual void force() = 0;  // F = F(u)
  virtual void second_half(double inv_rho, double dt, double damping) = 0;
  virtual bool finite() = 0;  // every u and v finite (one synchronisation)
  // sum_i kinetic_energy(rho, v_i, dV) and sum_i F_i^2, fixed-order block sums (deterministic; one synchronisation).
  virtual std::pair<double, double> kinetic_and_residual(double rho, double dV) = 0;
  // The device u as the model's kept solution for host_u (DeviceMechanics::
  // u_solved, u_solved_for, as keep_solution sets them): a device failure round reads it.
  virtual void keep_u(const double* host_u) = 0;
  virtual void u_to_host(std::span<double> u) = 0;                  // (a failure check on the host)
  // The model's prepare ran (a failure check on the host broke bonds): its
  // copies to the device (bond bits) are complete before the next force pass.
  virtual void model_prepared() = 0;
  virtual void to_host(std::span<double> u, std::span<double> v) = 0;  // u and v (end of the load step)
};
// The device loop for a model's device view (CUDA builds only: verlet_cuda.cu).
std::unique_ptr<DeviceVerletLoop> make_device_verlet_loop(DeviceMechanics& dev);

class VerletSolver final : public Solver {
 public:
  VerletSolver(const Params& p, const Setup& s);
  explicit VerletSolver(VerletOptions o) : o_(o), adr_(o.adr) {}
  // One load step: integrate the equation of motion over the step's
  // duration (or time_steps), breaking bonds through state.failure.
  SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) override;
  // The time loop itself (tests): `steps` steps of dt, the velocity v (2N,
  // in/out), fixed (N, may be empty) held at rest; hook may be null. On the
  // device where the model has a device view (and options().device_loop),
  // else on the host; u and v come back to the host either way.
  SolveReport integrate(MechanicsModel& model, std::span<double> u, std::span<double> v,
                        std::span<const std::uint8_t> fixed, long steps, double dt, FailureHook* hook);
  // Which loop integrate runs for this model: "device" or "host".
  std::string time_loop(MechanicsModel& model) const;
  // The device loop's control flow on the given primitives (what integrate
  // runs with the CUDA loop; tests give it a host implementation of the
  // primitives and compare it with the host loop bit for bit).
  SolveReport integrate_device(MechanicsModel& model, DeviceVerletLoop& loop, std::span<double> u,
                               std::span<double> v, std::span<const std::uint8_t> fixed, long steps, double dt,
                               FailureHook* hook);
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
  SolveReport integrate_host(MechanicsModel& model, std::span<double> u, std::span<double> v,
                             std::span<const std::uint8_t> fixed, long steps, double dt, FailureHook* hook);
  DeviceVerletLoop* device_loop(MechanicsModel& model);  // null: the host loop
  void log_time_loop(MechanicsModel& model, Log& log);
  SolveReport end_load_step(const MechanicsModel& model, long steps_done, bool finite, double kinetic,
                            double residual2, long ev0, double seconds);
  VerletOptions o_;
  bool cuda_backend_ = false;  // execution.backend cuda (the log says which loop runs)
  bool loop_logged_ = false, host_hook_logged_ = false;
  Log* log_ = nullptr;  // the run's (solve), for a note from the time loop
  std::unique_ptr<DeviceVerletLoop> dev_loop_;
  DeviceMechanics* dev_loop_for_ = nullptr;  // the device view dev_loop_ was made for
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
