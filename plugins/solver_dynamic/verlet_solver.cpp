// `verlet`: explicit dynamics of the PD equation of motion (Eq. 1) with
// velocity Verlet, bonds breaking inside the time loop (docs/theory.md,
// "Dynamic solvers").
#include <chrono>
#include <cmath>
#include <sstream>

#include "core/clock.hpp"
#include "core/error.hpp"
#include "core/schema.hpp"
#include "dynamic_solvers.hpp"
#include "dynamics.hpp"
#include "io/h5.hpp"
#include "ncg_solver.hpp"
#include "pmb_model.hpp"  // det_dot

namespace peritherm::dynamic {

Schema verlet_schema() {
  Schema s("verlet",
           "explicit dynamics: velocity Verlet on rho u_tt = F(u) (Eq. 1, b = 0) with the model's bond law "
           "and bond state, rho = material.density (Table 1: 2440 kg/m^3); one load step (the cold front's "
           "increment) is integrated over its duration increment / (cold_front.speed * speedup), or over "
           "time_steps steps; the thermal field is held during the load step (it moves with the step "
           "cycle); the failure criteria break bonds inside the time loop; the velocity is carried "
           "between load steps and kept in the checkpoint. With execution.backend cuda the time loop runs "
           "on the device (time_loop auto): u, v and the force stay on the GPU for the whole load step, the "
           "failure checks run on the device where the failure rounds do, u and v come back to the host "
           "at the end of each load step (the initial adr equilibrium runs on the host through the GPU "
           "model's host-vector force)");
  s.add_real("safety_factor", 0.7, Dimension::None,
             "the time step is at most safety_factor * dt_crit, dt_crit = sqrt(2 rho / sum_j C_ij V_j) "
             "(Silling and Askari 2005) from the model's linearised bond stiffness (interior node)")
      .range(0.0, 1.0, true, false);
  s.add_real("damping", 0.0, Dimension::None,
             "viscous damping c_v in 1/s (a = F / rho - c_v v); 0: undamped, energy-conserving dynamics")
      .range(0.0, std::nullopt);
  s.add_int("time_steps", 0,
            "time steps per load step; 0: as many as the load step's physical duration "
            "increment / (cold_front.speed * speedup) needs at safety_factor * dt_crit (then "
            "cold_front.speed is required); > 0: exactly this many of safety_factor * dt_crit, "
            "whatever the speed (the load step then lasts time_steps * dt)")
      .range(0, std::nullopt);
  s.add_real("speedup", 1.0, Dimension::None,
             "time-scaled loading: the cold front moves speedup times faster than cold_front.speed "
             "(a load step lasts increment / (speed * speedup)); the paper's speeds (0.05-0.5 mm/s) "
             "make a load step 1e5-1e6 time steps long; with time_steps > 0 it is not used")
      .positive();
  s.add_int("max_time_steps", 1000000,
            "refuse a load step that would need more time steps than this (raise speedup or give time_steps)")
      .range(1, std::nullopt);
  s.add_int("failure_every", 1,
            "call the failure criteria every this many time steps inside the time loop (1: every step)")
      .range(1, std::nullopt);
  s.add_choice("initial_state", "equilibrium", {"equilibrium", "rest"},
               "the first solve: equilibrium (relax to F = 0 with adr, Eq. 13b at initial_eps_cg, then start "
               "at rest) or rest (start from the initial guess at rest and integrate)");
  s.add_real("initial_eps_cg", 5e-5, Dimension::None, "Eq. 13b tolerance of the initial adr relaxation")
      .positive();
  s.add_choice("time_loop", "auto", {"auto", "host"},
               "where the time loop runs: auto (on the device where the model has a device view, i.e. "
               "execution.backend cuda: u, v and F stay on the GPU for the load step; else on the host) or "
               "host (always on the host, through the model's host-vector force: on cuda each force "
               "evaluation copies u and F between host and GPU; the reference for the device loop)");
  return s;
}

VerletSolver::VerletSolver(const Params& p, const Setup& s) : adr_(AdrOptions{}) {
  o_.density = s.material.density;
  o_.safety_factor = p.real("safety_factor");
  o_.damping = p.real("damping");
  o_.time_steps = p.integer("time_steps");
  o_.speedup = p.real("speedup");
  o_.max_time_steps = p.integer("max_time_steps");
  o_.failure_every = static_cast<int>(p.integer("failure_every"));
  o_.initial_equilibrium = p.string("initial_state") == "equilibrium";
  o_.device_loop = p.string("time_loop") == "auto";
  cuda_backend_ = s.backend == "cuda";
  o_.adr.eps_cg = p.real("initial_eps_cg");
  o_.increment = s.front.increment;
  o_.speed = s.front.speed;
  adr_ = AdrSolver(o_.adr);
  if (o_.time_steps == 0 && !(o_.speed > 0))
    p.error("time_steps",
            "verlet integrates each load step over its duration increment / (cold_front.speed * speedup): give "
            "cold_front.speed, or solver.time_steps > 0 (time steps per load step)");
  // which time loop runs is logged at the first solve (it depends on the model: log_time_loop)
}

double VerletSolver::critical_time_step(const MechanicsModel& model) const {
  const LinearBondStiffness* ks = model.linear_bond_stiffness();
  if (!ks) throw RunError("solver verlet: the mechanics model has no linearised bond stiffness (the stable time step needs it)");
  return dynamic::critical_time_step(o_.density, full_stencil_stiffness(*ks));
}

void VerletSolver::choose_time_step(const MechanicsModel& model, Log* log) {
  dt_crit_ = critical_time_step(model);
  const double dt_max = o_.safety_factor * dt_crit_;
  if (o_.time_steps > 0) {
    n_ = o_.time_steps;
    dt_ = dt_max;
  } else {
    const double duration = o_.increment / (o_.speed * o_.speedup);
    const double steps = std::ceil(duration / dt_max);
    if (!(steps <= static_cast<double>(o_.max_time_steps))) {
      std::ostringstream os;
      os << "solver verlet: a load step lasts " << duration << " s (increment " << o_.increment << " m / (speed "
         << o_.speed << " m/s * speedup " << o_.speedup << ")), " << steps << " time steps of " << dt_max
         << " s, more than max_time_steps = " << o_.max_time_steps
         << "; raise solver.speedup (time-scaled loading) or give solver.time_steps";
      throw RunError(os.str());
    }
    n_ = static_cast<long>(std::max(1.0, steps));
    dt_ = duration / static_cast<double>(n_);
  }
  if (log) {
    std::ostringstream os;
    os << "solver.verlet: dt = " << dt_ << " s (dt_crit " << dt_crit_ << " s, rho " << o_.density << " kg/m^3), "
       << n_ << " time steps per load step (" << dt_ * n_ << " s)";
    log->info(os.str());
  }
}

DeviceVerletLoop* VerletSolver::device_loop(MechanicsModel& model) {
#ifdef PERITHERM_HAVE_CUDA
  DeviceMechanics* dev = o_.device_loop ? model.device_mechanics() : nullptr;
  if (!dev) return nullptr;
  if (!dev_loop_ || dev_loop_for_ != dev) {
    dev_loop_ = make_device_verlet_loop(*dev);
    dev_loop_for_ = dev;
  }
  return dev_loop_.get();
#else
  (void)model;
  return nullptr;
#endif
}

std::string VerletSolver::time_loop(MechanicsModel& model) const {
#ifdef PERITHERM_HAVE_CUDA
  return o_.device_loop && model.device_mechanics() ? "device" : "host";
#else
  (void)model;
  return "host";
#endif
}

void VerletSolver::log_time_loop(MechanicsModel& model, Log& log) {
  if (loop_logged_) return;
  loop_logged_ = true;
  if (time_loop(model) == "device") {
    log.info("solver.verlet: the time loop runs on the device (u, v and F on the GPU for each load step of " +
             std::to_string(n_) + " time steps; u and v to the host at its end)" +
             (o_.initial_equilibrium ? "; the initial adr equilibrium runs on the host through the model's "
                                       "host-vector force"
                                     : ""));
  } else if (cuda_backend_) {
    const std::string why = o_.device_loop ? "the mechanics model has no device view" : "time_loop: host";
    const std::string what = "solver.verlet: the time loop runs on the host (" + why +
                             "), through the model's host-vector force (each force evaluation copies u and F "
                             "between host and GPU)";
    if (o_.device_loop)
      log.warn(what);
    else
      log.info(what);
  }
}

SolveReport VerletSolver::integrate(MechanicsModel& model, std::span<double> u, std::span<double> v,
                                    std::span<const std::uint8_t> fixed, long steps, double dt, FailureHook* hook) {
  if (DeviceVerletLoop* loop = device_loop(model)) return integrate_device(model, *loop, u, v, fixed, steps, dt, hook);
  return integrate_host(model, u, v, fixed, steps, dt, hook);
}

// The end of a load step, either loop: the kinetic energy kept, the report.
SolveReport VerletSolver::end_load_step(const MechanicsModel& model, long steps_done, bool finite, double kinetic,
                                        double residual2, long ev0, double seconds) {
  kinetic_ = kinetic;
  max_kinetic_ = std::max(max_kinetic_, kinetic);
  SolveReport rep;
  rep.converged = finite;
  rep.status = finite ? "converged" : "non_finite";
  rep.iterations = steps_done;
  rep.force_evaluations = model.force_evaluations() - ev0;
  rep.residual2 = residual2;
  rep.tolerance2 = pmb::residual_tolerance2(model, static_cast<double>(model.free_dofs()), o_.adr.eps_cg);
  rep.seconds = seconds;
  return rep;
}

SolveReport VerletSolver::integrate_host(MechanicsModel& model, std::span<double> u, std::span<double> v,
                                         std::span<const std::uint8_t> fixed, long steps, double dt,
                                         FailureHook* hook) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const long ev0 = model.force_evaluations();
  const std::size_t n = model.dofs(), N = n / 2;
  PERITHERM_VERIFY(u.size() == n && v.size() == n, "verlet: u or v has the wrong size");
  std::vector<std::uint8_t> moves(n, 1);
  if (!fixed.empty())
    for (std::size_t i = 0; i < N; ++i)
      if (fixed[i]) moves[i] = moves[i + N] = 0, v[i] = v[i + N] = 0.0;
  const double inv_rho = 1.0 / o_.density, c = o_.damping;
  std::vector<double> F(n);
  model.force(u, F);
  bool finite = true;
  long s = 0;
  for (; s < steps && finite; ++s) {
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      if (!moves[i]) continue;
      v[i] = verlet_first_half(v[i], F[i], inv_rho, dt, c);
      u[i] = verlet_drift(u[i], v[i], dt);
    }
    time_ += dt;
    if (hook && (s + 1) % o_.failure_every == 0) {
      const long b = hook->break_bonds();  // breaks at u_{n+1}; F below sees the new bonds
      if (b) {
        bonds_broken_ += b;
        ++break_steps_;
        last_break_time_ = time_;
      }
    }
    model.force(u, F);
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i)
      if (moves[i]) v[i] = verlet_second_half(v[i], F[i], inv_rho, dt, c);
    if ((s & 255) == 255 || s + 1 == steps) {
      for (std::size_t i = 0; i < n && finite; ++i) finite = std::isfinite(u[i]) && std::isfinite(v[i]);
    }
  }
  total_steps_ += s;
  const double dV = model.node_volume();
  double ke = 0;
  for (std::size_t i = 0; i < n; ++i) ke += kinetic_energy(o_.density, v[i], dV);
  return end_load_step(model, s, finite, ke, pmb::det_dot(F, F), ev0, seconds_since(t0));
}

// The time loop on the device: integrate_host's steps in the same order on
// device vectors (the same dynamics.hpp functions, the same force pass), so
// that the same forces give the same bits. Host-device traffic per time step:
// none, but at a failure check (every failure_every steps, with a hook): on
// the device failure rounds a device-to-device copy of u (keep_u) and the
// criteria's counts; on the host ones (a criterion without a device
// implementation) u to the host (and, when bonds broke, the model's prepare
// copies the new bits to the device). Every 256 steps and at the end a flag
// for the non-finite check; at the end of the load step the kinetic energy
// and F.F (one reduction), u and v to the host.
SolveReport VerletSolver::integrate_device(MechanicsModel& model, DeviceVerletLoop& loop, std::span<double> u,
                                           std::span<double> v, std::span<const std::uint8_t> fixed, long steps,
                                           double dt, FailureHook* hook) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  const long ev0 = model.force_evaluations();
  const std::size_t n = model.dofs(), N = n / 2;
  PERITHERM_VERIFY(u.size() == n && v.size() == n, "verlet: u or v has the wrong size");
  PERITHERM_VERIFY(fixed.empty() || fixed.size() == N, "verlet: the fixed mask has the wrong size");
  if (!fixed.empty())
    for (std::size_t i = 0; i < N; ++i)
      if (fixed[i]) v[i] = v[i + N] = 0.0;
  const double inv_rho = 1.0 / o_.density, c = o_.damping;
  const bool on_device = hook && hook->on_device();
  if (hook && !on_device && !host_hook_logged_ && log_) {
    host_hook_logged_ = true;
    log_->info("solver.verlet: the failure criteria run on the host (not every criterion has a device "
               "implementation, or execution.failure_rounds: host): the device time loop copies u to the host "
               "at each failure check (every " + std::to_string(o_.failure_every) + " time steps)");
  }
  loop.begin(u, v, fixed);  // F = F(u_0)
  bool finite = true, kick_pending = false;
  long s = 0;
  for (; s < steps && finite; ++s) {
    loop.kick_drift(kick_pending, inv_rho, dt, c);  // (the last step's second half kick,) v_{n+1/2}, u_{n+1}
    time_ += dt;
    if (hook && (s + 1) % o_.failure_every == 0) {
      long b;
      if (on_device) {
        loop.keep_u(u.data());
        b = hook->break_bonds_on_device();  // the device bits change; the force below reads them
      } else {
        loop.u_to_host(u);
        b = hook->break_bonds();  // breaks at u_{n+1}; when bonds broke, the model's prepare copies the bits
        if (b) loop.model_prepared();
      }
      PERITHERM_VERIFY(b >= 0, "verlet: the failure hook refused the device round it offered");
      if (b) {
        bonds_broken_ += b;
        ++break_steps_;
        last_break_time_ = time_;
      }
    }
    loop.force();
    kick_pending = true;
    if ((s & 255) == 255 || s + 1 == steps) {
      loop.second_half(inv_rho, dt, c);
      kick_pending = false;
      finite = loop.finite();
    }
  }
  total_steps_ += s;
  const auto [ke, rr] = loop.kinetic_and_residual(o_.density, model.node_volume());
  loop.to_host(u, v);
  loop.keep_u(u.data());  // the round after the solve reads the final u where it is
  return end_load_step(model, s, finite, ke, rr, ev0, seconds_since(t0));
}

SolveReport VerletSolver::solve(MechanicsModel& model, std::span<double> u, const RunState& state) {
  if (n_ == 0) choose_time_step(model, &state.log);
  log_ = &state.log;
  log_time_loop(model, state.log);
  if (v_.size() != model.dofs()) v_.assign(model.dofs(), 0.0);
  if (!started_) {
    started_ = true;
    if (o_.initial_equilibrium) {
      // the plate starts at rest in equilibrium with the first load step's field
      std::fill(v_.begin(), v_.end(), 0.0);
      return adr_.solve(model, u, state);
    }
  }
  return integrate(model, u, v_, state.fields.fixed, n_, dt_, state.failure);
}

std::map<std::string, double> VerletSolver::statistics() const {
  auto st = adr_.statistics();
  st["time_step_seconds"] = dt_;
  st["critical_time_step_seconds"] = dt_crit_;
  st["time_steps_per_load_step"] = double(n_);
  st["time_steps"] = double(total_steps_);
  st["simulated_time_seconds"] = time_;
  st["kinetic_energy"] = kinetic_;
  st["max_kinetic_energy"] = max_kinetic_;
  st["bonds_broken_in_time_loop"] = double(bonds_broken_);
  st["last_break_time_seconds"] = last_break_time_;
  return st;
}

void VerletSolver::save(CheckpointWriter& w) const {
  w.write("v", std::span<const double>(v_));
  const std::vector<double> sc = {started_ ? 1.0 : 0.0, time_, max_kinetic_, last_break_time_};
  w.write("scalars", std::span<const double>(sc));
}

void VerletSolver::load(CheckpointReader& r) {
  if (!r.has("v") || !r.has("scalars"))
    throw RunError("--resume: the checkpoint holds no verlet velocity state; cannot go on from rest silently");
  v_ = r.doubles("v");
  const auto sc = r.doubles("scalars");
  PERITHERM_VERIFY(sc.size() == 4, "verlet checkpoint scalars");
  started_ = sc[0] != 0.0;
  time_ = sc[1];
  max_kinetic_ = sc[2];
  last_break_time_ = sc[3];
}

}  // namespace peritherm::dynamic
