#pragma once
// The interfaces a plugin implements, and the data it sees. Plugin authors
// include this header (and core/registry.hpp) only.
//
// Kinds:
//   ThermalField      nodal temperature for each step (analytical, tabulated, pd_heat, ...)
//   MechanicsModel    forces and energy of a displacement field (pmb)
//   Solver            finds F(u) = 0 for a MechanicsModel (ncg, ...)
//   FailureCriterion  breaks bonds between solves (critical_stretch, bridging_bonds, ...)
//   Analysis          looks at each step and writes to the summary (crack, ...)
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/log.hpp"
#include "grid/grid.hpp"
#include "run/material.hpp"

namespace YAML {
class Node;
}

namespace peritherm {

class Params;
class CheckpointWriter;
class CheckpointReader;
class H5File;
// The device side of a mechanics model on a GPU backend: its device arrays,
// stream, reduction buffers and the force pass the GPU solvers drive on
// device vectors. Opaque here; the CUDA backend defines it
// (plugins/mechanics_pmb/cuda/pmb_cuda_impl.cuh).
struct DeviceMechanics;
// The fields of a failure round resident on a GPU backend (u, u_prev, the
// velocity, T, the damage, the bond bits and the stencil data a criterion
// needs), handed to a criterion's device implementation. Opaque here; the
// CUDA backend defines it (plugins/mechanics_pmb/cuda/pmb_cuda_impl.cuh).
struct DeviceFields;
class DeviceStep;

// A bond force linearised about the reference configuration, per
// force-carrying stencil offset k: the 2x2 bond stiffness A_k e_k e_k^T as
// three arrays of force_count entries (what a linear solver assembles or
// applies over the intact bonds: K u = sum_k K_k (u_i - u_j)).
struct LinearBondStiffness {
  std::vector<double> xx, xy, yy;
};

// Where the run is. The cold front (water-gap interface, in plate
// coordinates) advances by a fixed increment per step; time = (front -
// front_start) / speed when a speed is given (else 0).
struct StepInfo {
  int step = 0;        // 0 = initial state, 1..steps
  int steps = 0;       // total steps of the run
  double front = 0;    // cold-front position x_front (m)
  double time = 0;     // s
};

struct ColdFront {
  double start = 0;      // x_front at step 0 (m)
  double increment = 0;  // per step (m)
  double speed = 0;      // immersion speed v (m/s); 0 if not given
  double at(int step) const { return start + increment * step; }
  double time_at(int step) const { return speed > 0 ? increment * step / speed : 0.0; }
};

// Node-wise fields of the run. Vectors of two components are stored as
// [x components of all nodes | y components of all nodes] (length 2N).
struct Fields {
  std::vector<double> u;         // displacement (m), 2N
  std::vector<double> u_prev;    // displacement of the previous step's solution, 2N
  std::vector<double> velocity;  // u - u_prev ("velocity" of Sect. 4.1), 2N
  std::vector<double> T;         // temperature (K), N
  std::vector<double> damage;    // Eq. 11, N
  std::vector<std::uint8_t> fixed;  // 1 = inactive node (held at u = 0), N
  void resize(std::size_t n);
};

// What a plugin's factory sees when it is built.
struct Setup {
  const Grid& grid;
  const Stencil& stencil;
  const Material& material;
  const ColdFront& front;
  std::string deck_dir;  // directory of the deck (for relative data paths)
  Log& log;
  int steps = 0;
  std::string backend = "cpu";  // execution.backend
  std::string precision = "fp64";
  int threads = 0;
  // Facts a plugin reports about where the run happens (e.g. "execution.device": the GPU's
  // name); the kernel writes them into the run summary. May be null.
  std::map<std::string, std::string>* run_info = nullptr;
  // The run's mechanical bond state, read-only (null where there is none, e.g. a tool that
  // builds a field alone). It lives as long as the run and is the one the failure criteria
  // break: a field that follows the cracks (pd_heat, coupling: two_way) reads it in
  // evaluate(). Step cycle (simulation.cpp): the thermal field of step k is evaluated first,
  // before the solve and the failure rounds of step k, so it sees the bonds as they were at
  // the end of step k-1 (at step 0: the pre-cracks only).
  const BondState* bonds = nullptr;
};

// Bonds breaking inside a solve (a dynamic solver breaks bonds as it goes):
// the kernel hands every solver this hook through RunState::failure. One call
// runs the deck's failure criteria, in deck order, on the run's current fields
// (RunState::fields.u is the u the solver was given and moves; the "velocity"
// u - u_prev and the damage are brought up to date first), counts what they
// broke (the step's bonds_broken, failure.NAME.bonds_broken) and, when
// something broke, calls the mechanics model's prepare again so that every
// backend sees the new bond state. Returns how many bonds broke. Quasi-static
// solvers never call it (their bonds break between solves).
class FailureHook {
 public:
  virtual ~FailureHook() = default;
  virtual long break_bonds() = 0;
  // The same call for a solver whose u lives on the GPU (a device time loop),
  // where the run's failure rounds are on the device (on_device(): the model
  // has a DeviceStep and every criterion a device implementation; the
  // kernel's execution.failure_rounds). The solver first makes its device u
  // the model's kept solution (DeviceMechanics::keep_solution(d_u,
  // fields.u.data()); fields.u itself need not be current meanwhile); the
  // criteria then run on the device fields and change the device bond bits,
  // which the device force pass reads as they are: the model is not prepared
  // again. The host's bits and damage are brought up to date once, when the
  // solve returns. Where on_device() is false, break_bonds_on_device()
  // returns -1 and does nothing: the solver copies u into fields.u and calls
  // break_bonds().
  virtual bool on_device() const { return false; }
  virtual long break_bonds_on_device() { return -1; }
};

// The state of the run handed to plugins during the step cycle.
struct RunState {
  const Grid& grid;
  const Stencil& stencil;
  const Material& material;
  BondState& bonds;
  Fields& fields;
  StepInfo step;
  double reference_temperature = 0;  // stress-free temperature (K)
  Log& log;
  FailureHook* failure = nullptr;  // set by the kernel during a run; null in tests that build a RunState
};

// ----------------------------------------------------------------------------
class ThermalField {
 public:
  virtual ~ThermalField() = default;
  // Absolute temperature (K) at every node for this step.
  virtual void evaluate(const StepInfo& step, std::span<double> T) = 0;
  // The stress-free reference temperature this field suggests (the oven
  // temperature for a quench field); used when material.reference_temperature
  // is not given.
  virtual double default_reference_temperature() const = 0;
  // Fields with internal state (a transient heat solve) save and restore it.
  virtual void save(CheckpointWriter&) const {}
  virtual void load(CheckpointReader&) {}
  // Statistics for the summary (e.g. CVODE counters), key -> value.
  virtual std::map<std::string, double> statistics() const { return {}; }
};

// ----------------------------------------------------------------------------
class MechanicsModel {
 public:
  virtual ~MechanicsModel() = default;
  // Called once per step before the solve, after temperatures/bonds/fixed are set.
  virtual void prepare(const RunState& state) = 0;
  virtual std::size_t dofs() const = 0;  // 2N
  // Force density F(u) (Eq. 12) at every node; zero on fixed dofs.
  virtual void force(std::span<const double> u, std::span<double> F) = 0;
  // F(u) and F(u) . d in one pass (the line search's dot product).
  virtual double force_dot(std::span<const double> u, std::span<const double> d, std::span<double> F);
  // Total strain energy W(u) per unit thickness (J/m). F is a force density,
  // so dW/du_i = -F_i dV (dV the node volume).
  virtual double energy(std::span<const double> u) = 0;
  // Unrestricted thermal expansion (the paper's initial guess).
  virtual void thermal_expansion_guess(std::span<double> u) = 0;
  // Scales for the stopping rules: c (Eq. 8), dx, s0 (Eq. 10 at the reference G0), dV.
  virtual double spring_constant() const = 0;
  virtual double grid_spacing() const = 0;
  virtual double critical_stretch_ref() const = 0;
  virtual double node_volume() const = 0;
  // Number of force-evaluation passes done so far (for statistics).
  virtual long force_evaluations() const = 0;

  // --- what solvers use besides F (none of them needs the concrete model) ---
  // N_DOF of Eq. 13b: the dofs the solve moves (2 x the non-fixed nodes);
  // valid after prepare.
  virtual std::size_t free_dofs() const { return dofs(); }
  // a . b summed in the order force_dot sums F . d, so that a solver reusing
  // F(u) for F(u) . d gets the bits force_dot would give.
  virtual double dot_like_force(std::span<const double> a, std::span<const double> b) {
    double s = 0;
    for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
    return s;
  }
  // The bond stiffness linearised about the reference configuration (the
  // tangent of F at u = 0 per bond), or null when the model has none (then
  // linear solvers refuse it).
  virtual const LinearBondStiffness* linear_bond_stiffness() const { return nullptr; }
  // The device view on a GPU backend (null on the CPU): the GPU solvers run
  // on it and refuse a model without one.
  virtual DeviceMechanics* device_mechanics() { return nullptr; }
  // The failure rounds on the device (DeviceStep below; null on the CPU and
  // for a model without one). Built on first call; valid as long as the model.
  virtual DeviceStep* device_step() { return nullptr; }
};

// The model's side of the failure rounds on a GPU backend, as the step
// driver uses it (framework/run/simulation.cpp): u, u_prev and T stay on the
// device; the velocity v = u - u_prev and the damage (Eq. 11) are computed
// there over the device bond bits, which the criteria's device
// implementations change; the host gets the bits and the damage only when
// bonds broke, the velocity only when it asks (output, checkpoint).
class DeviceStep {
 public:
  virtual ~DeviceStep() = default;
  // Start a round: u of the state on the device (the last solve's result
  // where a GPU solver left it there, else copied), u_prev (kept on the
  // device from end_step, else copied), the bond bits (copied only when the
  // host's are newer: BondState::version), then v = u - u_prev and the damage.
  virtual void begin_round(const RunState& state) = 0;
  // The damage again, after a criterion broke bonds on the device.
  virtual void update_damage() = 0;
  // The device bits into the host state (which is then current on both sides); only the words
  // that changed travel where the host's bits are still the version the device had at the last
  // exchange (BondState::version).
  virtual void bonds_to_host(BondState& bonds) = 0;
  // The device damage into `damage`. host_current: the caller knows that `damage` holds what the
  // last damage_to_host wrote there, unchanged since (then only the changed entries may travel).
  virtual void damage_to_host(std::span<double> damage, bool host_current) = 0;
  virtual void velocity_to_host(std::span<double> velocity) = 0;
  // The step is done: its u becomes the next step's u_prev on the device.
  virtual void end_step() = 0;
  // The host changed u or u_prev itself (not through a solve or the step's
  // end): the next round copies both from the host.
  virtual void host_fields_changed() = 0;
  virtual DeviceFields& fields() = 0;
};

struct SolveReport {
  bool converged = false;
  std::string status = "not run";  // converged | max_iterations | non_finite | line_search_diverged
  long iterations = 0;
  long force_evaluations = 0;
  double residual2 = 0;   // sum F_i^2 at exit
  double tolerance2 = 0;  // N_DOF eps_CG^2 F_bmax^2
  double seconds = 0;
};

class Solver {
 public:
  virtual ~Solver() = default;
  // Solve F(u) = 0 starting from u (in/out). Never changes bond state.
  virtual SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) = 0;
  // What to do on failure: "stop" or "continue" (deck option of the solver).
  virtual bool stop_on_failure() const { return true; }
  // Counters and timings for the summary ("solver." + key), since the process
  // started (a resumed run counts from the resume).
  virtual std::map<std::string, double> statistics() const { return {}; }
  // State a solver carries from one step to the next (a dynamic solver's
  // velocities), kept in the checkpoint so that --resume goes on from it.
  virtual void save(CheckpointWriter&) const {}
  virtual void load(CheckpointReader&) {}
  // What this solver rebuilds after a resume instead of taking it from the checkpoint, so that
  // the resumed run goes on on other iterates than an uninterrupted one (a lagged preconditioner
  // rebuilt from the current K); empty: nothing, the resumed run is bit-identical (for the same
  // execution settings). The run warns with it and records it (run.resumed_solver_rebuilds).
  virtual std::string resume_rebuilds() const { return {}; }
};

// ----------------------------------------------------------------------------
// What a failure criterion reads: the run's state, read-only (fields as
// const views; [x | y] layout as Fields).
struct FailureView {
  const Grid& grid;
  const Stencil& stencil;
  const Material& material;
  const BondState& bonds;
  std::span<const double> u, u_prev, velocity, T, damage;
  std::span<const std::uint8_t> fixed;
  StepInfo step;
  double reference_temperature = 0;
  Log& log;
  static FailureView of(const RunState& s) {
    const Fields& f = s.fields;
    return {s.grid, s.stencil, s.material, s.bonds, f.u, f.u_prev, f.velocity, f.T, f.damage, f.fixed,
            s.step, s.reference_temperature, s.log};
  }
};

// The one thing a failure criterion may change: it may break bonds, never
// make one, and nothing else. Breaking half-bonds of different nodes from
// different threads is safe (each node's bits are its own words).
class BondBreaker {
 public:
  // (words_mut() gives the state a new version here, before any bond breaks:
  // a breaker lives for one apply(), between two prepares of the model.)
  explicit BondBreaker(BondState& b) : b_(b), w_(b.words_mut().data()), W_(b.words_per_node()) {}
  const BondState& bonds() const { return b_; }
  // Both halves of bond (n, k); false when it was already broken.
  bool break_bond(std::size_t n, int k) { return b_.break_bond(n, k); }
  // One half: clears bit k of node n (its twin is the caller's business).
  void break_half(std::size_t n, int k) { w_[n * W_ + (k >> 5)] &= ~(1u << (k & 31)); }

 private:
  BondState& b_;
  std::uint32_t* w_;
  std::size_t W_;
};

// A failure criterion's implementation on a GPU backend: the same decisions
// as its apply() (the same host-device functions), made on the resident
// device fields with decide-then-break on the device bond bits.
class DeviceFailure {
 public:
  virtual ~DeviceFailure() = default;
  // Break the bonds that qualify; returns how many were broken (damage is
  // current when this is called, as for apply()).
  virtual std::size_t apply(DeviceFields& fields) = 0;
};

class FailureCriterion {
 public:
  virtual ~FailureCriterion() = default;
  // The device implementation of this criterion, or null (the default): a
  // run on a GPU backend whose criteria all have one keeps the failure
  // rounds on the device; otherwise they run on the host (apply()), with the
  // fields copied between host and device each round. `setup` is the run's.
  virtual std::unique_ptr<DeviceFailure> device_failure(const Setup& setup) const {
    (void)setup;
    return nullptr;
  }
  // Break the bonds that qualify, through `breaker`; return how many were
  // broken. Runs between solves only; sees the state read-only (damage is
  // current when this is called). The kernel counts the bonds broken per
  // criterion under its name() (summary: failure.NAME.bonds_broken).
  virtual std::size_t apply(const FailureView& view, BondBreaker& breaker) = 0;
  // The name the summary counts this criterion's bonds under.
  virtual std::string name() const = 0;
  // The same on a run state (the kernel, tests): its read-only view and a
  // breaker on its bonds.
  std::size_t apply(RunState& state) {
    BondBreaker breaker(state.bonds);
    return apply(FailureView::of(state), breaker);
  }
};

// ----------------------------------------------------------------------------
class Summary;
class Analysis {
 public:
  virtual ~Analysis() = default;
  virtual void on_step(const RunState& state) = 0;
  // Final results: write keys into the summary (e.g. crack.type).
  virtual void finish(const RunState& state, Summary& summary) = 0;
  // Extra datasets in the run's HDF5 file (e.g. /crack/tip_history).
  virtual void write_output(H5File& file) const { (void)file; }
  virtual void save(CheckpointWriter&) const {}
  virtual void load(CheckpointReader&) {}
};

// Key-value summary written as YAML beside the results; keys are dotted
// ("crack.type").
class Summary {
 public:
  void set(const std::string& key, double v);
  void set(const std::string& key, long long v);
  void set(const std::string& key, const std::string& v);
  void set(const std::string& key, const std::vector<double>& v);
  std::string yaml() const;
  bool has(const std::string& key) const;
  double number(const std::string& key) const;
  std::string text(const std::string& key) const;

 private:
  struct Item {
    std::string text;
    bool is_number = false;
    double number = 0;
  };
  std::vector<std::pair<std::string, Item>> items_;
  Item* find(const std::string& key);
};

}  // namespace peritherm
