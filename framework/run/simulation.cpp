#include "run/simulation.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include "core/build_info.hpp"
#include "core/copy_threads.hpp"
#include "core/error.hpp"
#include "core/version.hpp"
#include "io/checkpoint.hpp"
#include "io/h5.hpp"
#include "io/output.hpp"
#include "io/atomic_file.hpp"
#include "grid/weak_nodes.hpp"

namespace peritherm {

namespace fs = std::filesystem;
std::atomic<bool> Simulation::interrupt_requested{false};

namespace {
double now_seconds() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}
std::string fmt(double v, int prec = 4) {
  std::ostringstream os;
  os.precision(prec);
  os << v;
  return os.str();
}
}  // namespace

Simulation::Simulation(Deck deck, Registry& reg, Log& log)
    : deck_(std::move(deck)), reg_(reg), log_(log), t_constructed_(now_seconds()) {
  const Params& d = deck_.domain;
  const double horizon = d.real("horizon");
  const int m = static_cast<int>(d.integer("m"));
  const double dx = horizon / m;
  grid_ = Grid::rectangle(d.real("length"), d.real("width"), dx, d.real("x0"), -0.5 * d.real("width"));
  stencil_ = Stencil::build(horizon, m);
  bonds_ = BondState(grid_, stencil_);
  material_ = material_from(deck_.material);
  front_.start = deck_.cold_front.real("start");
  front_.increment = deck_.cold_front.real("increment");
  front_.speed = deck_.cold_front.optional_real("speed").value_or(0.0);
  steps_ = static_cast<int>(deck_.run.integer("steps"));
  fields_.resize(grid_.size());

  const int threads = static_cast<int>(deck_.execution.integer("threads"));
  if (threads > 0) omp_set_num_threads(threads);

  for (const auto& pc : deck_.precracks) {
    const auto& s = pc.reals("start");
    const double a = pc.real("angle") * M_PI / 180.0, len = pc.real("length");
    const std::size_t cut =
        cut_bonds_crossing(grid_, stencil_, bonds_, s[0], s[1], s[0] + len * std::cos(a), s[1] + len * std::sin(a));
    if (cut == 0)
      pc.error("start", "this pre-crack crosses no bond (is it inside the plate?)");
  }

  Setup setup{grid_, stencil_, material_, front_, deck_.dir, log_, steps_,
              deck_.execution.string("backend"), deck_.execution.string("precision"), threads,
              &run_info_, &bonds_};
  // A plugin's constructor that reads a parameter its schema does not declare
  // (or reads one as the wrong type) is the plugin's error: report it naming
  // the plugin and its library, at the deck's section (exit 2).
  auto build = [&](const PluginSection& ps, auto&& make) {
    try {
      return make();
    } catch (const ParameterError& e) {
      std::string declared;
      for (const auto& sp : ps.entry->schema.params()) declared += (declared.empty() ? "" : ", ") + sp.name;
      throw InputError(ps.params.mark("type"), ps.params.path(),
                       std::string(kind_name(ps.kind)) + " plugin '" + ps.type + "' (" +
                           (ps.entry->origin == "builtin" ? std::string("built in") : "library " + ps.entry->origin) +
                           "): " + e.what() +
                           " -- the plugin reads a parameter its schema does not declare or of another type; "
                           "this is a bug in the plugin, not in the deck (declared: " +
                           (declared.empty() ? std::string("none") : declared) + ")");
    }
  };
  thermal_ = build(deck_.thermal, [&] { return deck_.thermal.entry->thermal(deck_.thermal.params, setup); });
  model_ = build(deck_.mechanics, [&] { return deck_.mechanics.entry->mechanics(deck_.mechanics.params, setup); });
  solver_ = build(deck_.solver, [&] { return deck_.solver.entry->solver(deck_.solver.params, setup); });
  for (const auto& f : deck_.failure) failure_.push_back(build(f, [&] { return f.entry->failure(f.params, setup); }));
  broken_by_criterion_.assign(failure_.size(), 0);
  // The failure rounds on the device where the model and every criterion
  // offer it; otherwise on the host (said once).
  if (deck_.execution.string("failure_rounds") == "auto" && setup.backend != "cpu") {
    if (DeviceStep* ds = model_->device_step()) {
      std::vector<std::unique_ptr<DeviceFailure>> dev;
      std::string missing;
      for (const auto& c : failure_) {
        auto d = c->device_failure(setup);
        if (!d) {
          missing = c->name();
          break;
        }
        dev.push_back(std::move(d));
      }
      if (missing.empty()) {
        device_step_ = ds;
        device_failure_ = std::move(dev);
        log_.info("failure rounds on the device (" + std::to_string(failure_.size()) +
                  " criteria; velocity and damage there; bond bits and damage to the host when bonds break)");
      } else {
        log_.info("failure criterion '" + missing +
                  "' has no device path: the failure rounds run on the host (u, T and the bond bits copied "
                  "between host and device each round)");
      }
    }
  }
  for (const auto& a : deck_.analysis)
    analysis_.push_back(build(a, [&] { return a.entry->analysis(a.params, setup); }));
  T_ref_ = material_.reference_temperature ? *material_.reference_temperature
                                           : thermal_->default_reference_temperature();
  check_temperatures();
}

// Temperatures below 0 K (a steep ramp, a profile file in degC) would run as
// if they were physical. A field whose evaluate depends on the step alone is
// evaluated at the first and the last step here, so `check` rejects the deck;
// every field is checked again at every step of the run (do_step).
void Simulation::check_temperatures() {
  if (!std::isfinite(T_ref_) || T_ref_ <= 0)
    throw InputError(deck_.material.mark("reference_temperature"), "material.reference_temperature",
                     "the reference (stress-free) temperature is " + fmt(T_ref_) +
                         " K; it must be above 0 K (the thermal field's default was used unless it is given)");
  if (!deck_.thermal.entry || !deck_.thermal.entry->thermal_step_only) return;
  std::vector<double> T(grid_.size());
  for (int k : {0, steps_}) {
    std::fill(T.begin(), T.end(), 0.0);
    thermal_->evaluate(step_info(k), T);
    std::size_t worst = 0;  // the first non-finite value, else the lowest
    for (std::size_t n = 0; n < T.size(); ++n) {
      if (!std::isfinite(T[n])) {
        worst = n;
        break;
      }
      if (T[n] < T[worst]) worst = n;
    }
    if (std::isfinite(T[worst]) && T[worst] > 0) continue;
    throw InputError(deck_.thermal.params.mark("type"), "thermal",
                     "the " + deck_.thermal.type + " field gives T = " + fmt(T[worst]) + " K at node x = " +
                         fmt(grid_.xn(worst)) + " m, y = " + fmt(grid_.yn(worst)) + " m at step " + std::to_string(k) +
                         " (front at " + fmt(front_.at(k)) + " m): a temperature must be above 0 K "
                         "(check the field's parameters and units, e.g. the gradient of a ramp)");
  }
}

Simulation::~Simulation() = default;

struct Simulation::SolveFailure final : FailureHook {
  Simulation& sim;
  RunState& state;
  SolveFailure(Simulation& s, RunState& st) : sim(s), state(st) {}
  long break_bonds() override { return sim.break_bonds_in_solve(state); }
  bool on_device() const override { return sim.device_step_ != nullptr; }
  long break_bonds_on_device() override { return sim.device_step_ ? sim.break_bonds_in_solve_device(state) : -1; }
};

// The host's failure criteria, in deck order, on the read-only view: the velocity u - u_prev, the
// damage of the bonds as they are (recomputed only when the bits changed since the last pass), and
// refreshed after each criterion that broke bonds. The rounds after a solve (do_step) and the
// criteria inside a solve (break_bonds_in_solve) run this one pass; it returns the bonds broken.
long Simulation::host_criteria(RunState& state) {
  const std::size_t N2 = fields_.u.size();
  for (std::size_t i = 0; i < N2; ++i) fields_.velocity[i] = fields_.u[i] - fields_.u_prev[i];
  if (!damage_valid_ || damage_version_ != bonds_.version()) damage_from_bonds();
  long broken = 0;
  for (std::size_t ci = 0; ci < failure_.size(); ++ci) {
    const std::size_t b = failure_[ci]->apply(state);  // a read-only view and a bond breaker (plugin.hpp)
    broken += static_cast<long>(b);
    broken_by_criterion_[ci] += static_cast<long long>(b);
    if (b)
      damage_from_bonds();
    else
      damage_version_ = bonds_.version();  // its breaker gave the bits a new version, none changed
  }
  return broken;
}

// Eq. 11 over every node from the bonds as they are now; remembers the bonds' version, so that a
// pass whose bonds did not change since reuses it (compute_damage's result depends on the bits only)
void Simulation::damage_from_bonds() {
  compute_damage(grid_, stencil_, bonds_, fields_.damage);
  damage_version_ = bonds_.version();
  damage_valid_ = true;
  damage_from_device_ = false;
}

// The failure criteria inside a solve (a dynamic solver's time loop): the
// same criteria, in the same order, on the same read-only view as the rounds
// after the solve (do_step); what they break is counted as theirs.
long Simulation::break_bonds_in_solve(RunState& state) {
  const long broken = host_criteria(state);
  if (broken) model_->prepare(state);  // inside the solve phase: not in detail_.model_prepare
  broken_in_solve_ += broken;
  return broken;
}

// One round of the device criteria on the device fields (the damage updated
// after each criterion that broke bonds): the bonds it broke.
long Simulation::device_criteria(DeviceStep& ds, RunState& state) {
  ds.begin_round(state);
  long broken = 0;
  for (std::size_t ci = 0; ci < device_failure_.size(); ++ci) {
    const std::size_t b = device_failure_[ci]->apply(ds.fields());
    broken += static_cast<long>(b);
    broken_by_criterion_[ci] += static_cast<long long>(b);
    if (b) ds.update_damage();
  }
  return broken;
}

// The same inside a solve whose u is on the device (a device time loop; the
// solver made it the model's kept solution): device_round's round, without
// its copies to the host. The criteria change the device bits, which the
// device force pass reads as they are (no prepare); the host's bits and
// damage come back once, when the solve returns (sync_host_bonds).
long Simulation::break_bonds_in_solve_device(RunState& state) {
  if (device_failure_.empty()) return 0;  // no criteria: nothing to compute (the round after the solve still runs)
  DeviceStep& ds = *device_step_;
  const long broken = device_criteria(ds, state);
  if (broken) host_bonds_stale_ = true, host_damage_current_ = false;
  host_velocity_stale_ = true;
  broken_in_solve_ += broken;
  return broken;
}

// After a solve that broke bonds on the device: the device bits and damage
// into the host's (a new host version, which the device bits then equal).
void Simulation::sync_host_bonds() {
  if (!device_step_ || !host_bonds_stale_) return;
  device_step_->bonds_to_host(bonds_);
  device_step_->damage_to_host(fields_.damage, damage_from_device_);
  damage_valid_ = false;  // the device's damage: the host rounds recompute their own
  host_damage_current_ = true;
  damage_from_device_ = true;
  host_bonds_stale_ = false;
}

void Simulation::timed_prepare(RunState& state) {
  const double t = now_seconds();
  model_->prepare(state);
  detail_.model_prepare += now_seconds() - t;
}

StepInfo Simulation::step_info(int k) const {
  StepInfo s;
  s.step = k;
  s.steps = steps_;
  s.front = front_.at(k);
  s.time = front_.time_at(k);
  return s;
}

void Simulation::temperature_at(int k, std::vector<double>& T) {
  T.assign(grid_.size(), 0.0);
  thermal_->evaluate(step_info(k), T);
}

std::string Simulation::output_path(const std::string& suffix) const {
  return (fs::path(out_dir_) / (deck_.name + suffix)).string();
}

void Simulation::set_active_region(const StepInfo& s) {
  // fixed = inactive (ahead, in the oven: held at u = 0, Fig. 1) or frozen
  // (far behind the front, in the bath: held at the displacement it had when
  // it froze; active_region.freeze_behind, 0 = off). Both depend on x only:
  // the inactive nodes are the columns i >= i_lim, the frozen ones i < i_frz
  // (region_columns, the deck checks' rule). The pass over the nodes runs only
  // when (i_lim, i_frz) changed since the last call (or after fixed was edited:
  // freeze_release verify); it was about 1 ms a step at 405,000 nodes, with a
  // modulo per node. Inactive nodes get u = 0 before each solve (do_step).
  const RegionColumns c = region_columns(deck_, grid_.nx, grid_.x0, grid_.dx, s.front);
  if (deck_.active_region.string("mode") == "front" && c.i_lim == grid_.nx)
    throw RunError("step " + std::to_string(s.step) +
                   ": the inactive region has vanished (front + inactive_beyond = " +
                   fmt(inactive_limit(deck_, s.front)) +
                   " m is past the plate end); the plate would have rigid-body modes");
  if (c.i_frz >= c.i_lim)
    throw RunError("step " + std::to_string(s.step) + ": no active node left (active_region.freeze_behind = " +
                   fmt(deck_.active_region.real("freeze_behind")) +
                   " m freezes everything the inactive region does not hold)");
  if (region_i_lim_ == c.i_lim && region_i_frz_ == c.i_frz) return;
  for (int j = 0; j < grid_.ny; ++j)
    for (int i = 0; i < grid_.nx; ++i) fields_.fixed[grid_.index(i, j)] = (i >= c.i_lim || i < c.i_frz) ? 1 : 0;
  region_i_lim_ = c.i_lim;
  region_i_frz_ = c.i_frz;
}

void Simulation::do_step(int k, RunState& state) {
  const double t0 = now_seconds();
  const std::size_t N = grid_.size();
  state.step = step_info(k);
  double tp = t0;
  auto lap = [&](double& acc) {  // adds the time since the last lap to acc
    const double t = now_seconds();
    acc += t - tp;
    tp = t;
  };
  thermal_->evaluate(state.step, fields_.T);
  detail_.thermal_evaluate += now_seconds() - t0;
  // T > 0 and finite, in one pass on the threads (NaN fails both comparisons);
  // the node-by-node search below runs only to name the node that failed.
  bool T_ok = true;
  const long Nt = static_cast<long>(N);
#pragma omp parallel for schedule(static) reduction(&& : T_ok) if (Nt > 50000)
  for (long n = 0; n < Nt; ++n) T_ok = T_ok && (fields_.T[n] > 0.0) & (fields_.T[n] < HUGE_VAL);
  for (std::size_t n = 0; !T_ok && n < N; ++n) {
    if (!std::isfinite(fields_.T[n]))
      throw RunError("step " + std::to_string(k) + ": the thermal field gave a non-finite temperature at node " +
                     std::to_string(n) + " (x = " + fmt(grid_.xn(n)) + " m, y = " + fmt(grid_.yn(n)) + " m)");
    if (!(fields_.T[n] > 0))
      throw RunError("step " + std::to_string(k) + ": the thermal field gave T = " + fmt(fields_.T[n]) +
                     " K (not above 0 K) at node " + std::to_string(n) + " (x = " + fmt(grid_.xn(n)) +
                     " m, y = " + fmt(grid_.yn(n)) + " m)");
  }
  set_active_region(state.step);
  lap(times_.thermal);
  timed_prepare(state);

  // Initial guess: unrestricted thermal expansion at step 0; then the previous
  // solution (optionally plus the step's change of the expansion guess, or
  // plus the solution's last change: extrapolate, guess_prev_ = u_(n-1)).
  const std::string& warm = deck_.run.string("warm_start");
  const bool plus_thermal = warm == "previous_plus_thermal";
  const bool extrapolate = warm == "extrapolate";
  if (k == 0 || plus_thermal) {
    guess_cur_.assign(2 * N, 0.0);
    model_->thermal_expansion_guess(guess_cur_);
  }
  // Both warm starts add the change from guess_prev_ to `ahead` at the free nodes: the expansion
  // guess's (plus_thermal), or the solution's own (extrapolate, from step 2 on).
  const std::vector<double>* ahead = plus_thermal ? &guess_cur_ : (extrapolate && k >= 2) ? &fields_.u : nullptr;
  if (k == 0) {
    fields_.u = guess_cur_;
  } else if (ahead && guess_prev_.size() == 2 * N) {
    const std::vector<double>& a = *ahead;
    // node by node (each node's own two values): threads change nothing but the time
    const long Nl = static_cast<long>(N);
#pragma omp parallel for schedule(static) if (Nl > 50000)
    for (long n = 0; n < Nl; ++n)
      if (!fields_.fixed[n]) {
        fields_.u[n] += a[n] - guess_prev_[n];
        fields_.u[n + N] += a[n + N] - guess_prev_[n + N];
      }
  }
  // inactive nodes (columns i >= i_lim) are held at u = 0; frozen ones keep theirs (rows on the threads)
  const int ny = grid_.ny, nx = grid_.nx, i_lim = region_i_lim_;
#pragma omp parallel for schedule(static) if (static_cast<long>(N) > 50000)
  for (int j = 0; j < ny; ++j)
    for (int i = i_lim; i < nx; ++i) {
      const std::size_t n = grid_.index(i, j);
      fields_.u[n] = fields_.u[n + N] = 0.0;
    }
  if (plus_thermal || (k == 0 && !extrapolate)) guess_prev_ = guess_cur_;

  StepRecord rec;
  rec.step = k;
  rec.front = state.step.front;
  const bool stop_on_fail = solver_->stop_on_failure();  // the solver's on_failure option
  auto solve = [&]() {
    lap(times_.prepare);  // the model's prepare and the guess before each solve
    broken_in_solve_ = 0;
    SolveReport r = solver_->solve(*model_, fields_.u, state);
    sync_host_bonds();  // bonds a device time loop broke (FailureHook::break_bonds_on_device)
    lap(times_.solve);  // includes the failure criteria a dynamic solver calls (FailureHook)
    rec.bonds_broken += broken_in_solve_;
    rec.iterations += r.iterations;
    rec.force_evaluations += r.force_evaluations;
    rec.residual2 = r.residual2;
    if (!r.converged) {
      rec.converged = 0;
      std::string msg = "step " + std::to_string(k) + ": solver " + deck_.solver.type + " did not converge (" +
                        r.status + ") after " + std::to_string(r.iterations) + " iterations, residual^2 " +
                        fmt(r.residual2) + " vs tolerance^2 " + fmt(r.tolerance2);
      if (r.status == "non_finite" || stop_on_fail) throw RunError(msg);
      log_.warn(msg + "; continuing (solver.on_failure: continue)");
    }
  };
  solve();
  if (deck_.active_region.real("freeze_behind") > 0 && deck_.active_region.string("freeze_release") == "verify") {
    // Release the frozen nodes and let the same solver finish on the whole
    // active plate: one force evaluation when it is already in equilibrium.
    bool any_frozen = false;
    for (int j = 0; j < grid_.ny; ++j)  // the frozen nodes: fixed left of the inactive columns
      for (int i = 0; i < region_i_lim_; ++i) {
        const std::size_t n = grid_.index(i, j);
        if (fields_.fixed[n]) fields_.fixed[n] = 0, any_frozen = true;
      }
    if (any_frozen) {
      region_i_frz_ = -1;  // fixed was edited: the next step's set_active_region redoes its pass
      timed_prepare(state);
      solve();
    }
  }
  if (!finite_on_threads(fields_.u.data(), fields_.u.size()))  // one pass on the threads
    throw RunError("step " + std::to_string(k) + ": non-finite displacement after the solve");

  const bool resolve = deck_.run.boolean("resolve");
  const int max_rounds = static_cast<int>(deck_.run.integer("max_rounds"));
  for (int round = 0;; ++round) {
    long broken = 0;
    const double tf = now_seconds();
    if (device_step_) {
      broken = device_round(state);
    } else {
      broken = host_criteria(state);
      detail_.failure_criteria += now_seconds() - tf;
    }
    rec.bonds_broken += broken;
    rec.rounds = round + 1;
    lap(times_.failure);
    if (!resolve || broken == 0) break;
    if (round + 1 >= max_rounds) {
      log_.warn("step " + std::to_string(k) + ": bonds still breaking after run.max_rounds = " +
                std::to_string(max_rounds) + " re-solve rounds; moving on");
      break;
    }
    timed_prepare(state);
    solve();
  }
  const double ta = now_seconds();
  for (auto& a : analysis_) a->on_step(state);
  const double tu = now_seconds();
  detail_.analysis_plugins += tu - ta;
  // u_(n-1) of the next step's guess: u_prev's buffer changes hands (no copy), then u_prev = u
  if (extrapolate) std::swap(guess_prev_, fields_.u_prev);
  fields_.u_prev.resize(fields_.u.size());
  copy_on_threads(fields_.u_prev.data(), fields_.u.data(), sizeof(double) * fields_.u.size());
  if (device_step_) device_step_->end_step();  // the same on the device
  detail_.u_prev_copy += now_seconds() - tu;
  lap(times_.analysis);
  rec.seconds = now_seconds() - t0;
  records_.push_back(rec);
  warn_if_crawling(k);
}

// Nodes whose intact bonds leave them lambda_min below 0.01 of an intact
// node's (the weak_nodes test at its default): a diagnostic, whatever the deck.
long Simulation::count_weak_nodes() const { return weak_node_flags(stencil_, bonds_, grid_.size(), 0.01); }

// Once a run: a step whose solve took at least 500 iterations and 20 times the
// median of the 50 steps before it, on a plate with weak nodes and a deck
// without the weak_nodes criterion, says so (docs/failure.md, weak_nodes).
void Simulation::warn_if_crawling(int k) {
  if (crawl_warned_ || records_.size() < 21) return;
  const long it = records_.back().iterations;
  if (it < 500) return;
  for (const auto& f : failure_)
    if (f->name() == "weak_nodes") return;
  std::vector<long> prev;
  for (std::size_t i = records_.size() > 51 ? records_.size() - 51 : 0; i + 1 < records_.size(); ++i)
    prev.push_back(records_[i].iterations);
  std::nth_element(prev.begin(), prev.begin() + prev.size() / 2, prev.end());
  const long median = prev[prev.size() / 2];
  if (it < 20 * std::max(median, 1L)) return;
  const long weak = count_weak_nodes();
  if (weak == 0) return;
  crawl_warned_ = true;
  log_.clear_progress_line();
  log_.warn("step " + std::to_string(k) + ": the solve took " + std::to_string(it) + " iterations (median of the " +
            std::to_string(prev.size()) + " steps before: " + std::to_string(median) + "); " + std::to_string(weak) +
            " nodes hang on nearly collinear bonds (lambda_min below 0.01 of an intact node's), a near-mechanism on "
            "which the solvers crawl. The failure criterion weak_nodes detaches such nodes; it is not in the paper "
            "and can change a crack near a branch (docs/failure.md). Said once.");
}

// The failure round on the device: the same steps as the host's (velocity,
// damage, the criteria in deck order with the damage refreshed after each that
// broke bonds), on the resident fields. The host keeps the bond bits current
// (the model's prepare, checkpoints, output and the CPU model's energy read
// them) and needs the damage for the per-step crack analysis: both come back
// only in a round where bonds broke (the damage also once at the start, when
// the host's is not the device's yet), and then only the words that changed
// (session 23; the whole arrays when the host's are not the last copy's:
// damage_from_device_, BondState::version). The velocity comes back only when the
// host asks for it (sync_host_velocity: output, checkpoint, end of the run).
// Remaining (issue 15, item 2): the crack analysis's per-step tip and counts
// on the device (the host's crack analysis takes about 0.8 ms a step at 405,000
// nodes on the GPU machine's host, session 23).
long Simulation::device_round(RunState& state) {
  DeviceStep& ds = *device_step_;
  const double t0 = now_seconds();
  const long broken = device_criteria(ds, state);
  const double t1 = now_seconds();
  detail_.failure_criteria += t1 - t0;  // the kernels' launches, and their counts' synchronisations
  if (broken) ds.bonds_to_host(bonds_);
  if (broken || !host_damage_current_) {
    ds.damage_to_host(fields_.damage, damage_from_device_);
    damage_valid_ = false;
    host_damage_current_ = true;
    damage_from_device_ = true;
  }
  detail_.failure_to_host += now_seconds() - t1;
  host_velocity_stale_ = true;
  return broken;
}

void Simulation::sync_host_velocity() {
  if (!device_step_ || !host_velocity_stale_) return;
  device_step_->velocity_to_host(fields_.velocity);
  host_velocity_stale_ = false;
}

void Simulation::save_checkpoint(int k, double wall_so_far, bool background) {
  sync_host_velocity();
  const std::string path = output_path(".checkpoint.h5");
  checkpoints_.save(path, k, background, [&](CheckpointWriter& w) {
    std::vector<std::int64_t> meta = {k, static_cast<std::int64_t>(grid_.size()), steps_};
    w.write("meta", std::span<const std::int64_t>(meta));
    w.write_string("deck", deck_.resolved_yaml());
    w.write("u", std::span<const double>(fields_.u));
    w.write("u_prev", std::span<const double>(fields_.u_prev));
    w.write("velocity", std::span<const double>(fields_.velocity));
    w.write("bonds", bonds_.words());
    w.write("guess_prev", std::span<const double>(guess_prev_));
    std::vector<double> wall = {wall_so_far};
    w.write("wall", std::span<const double>(wall));
    std::vector<double> rec;
    for (const auto& r : records_) {
      rec.insert(rec.end(), {double(r.step), r.front, double(r.iterations), double(r.force_evaluations),
                             r.residual2, double(r.bonds_broken), double(r.rounds), r.seconds, double(r.converged)});
    }
    w.write("records", std::span<const double>(rec));
    // bonds broken by each failure criterion (deck order), for the summary
    const std::vector<double> by_criterion(broken_by_criterion_.begin(), broken_by_criterion_.end());
    w.write("failure_broken", std::span<const double>(by_criterion));
    // the phase times so far, so that a resumed run's time.* cover the whole run (as run.wall_seconds)
    std::vector<double> phase;
    PhaseTimes::each(times_, [&](const char*, double s) { phase.push_back(s); });
    w.write("phase_seconds", std::span<const double>(phase));
    std::vector<double> detail;  // their parts (time.detail.*), likewise
    PhaseDetail::each(detail_, [&](const char*, double s) { detail.push_back(s); });
    w.write("phase_detail_seconds", std::span<const double>(detail));
    if (!execution_changes_.empty()) w.write_string("execution_changes", execution_changes_);
    if (!solver_rebuilds_.empty()) w.write_string("solver_rebuilds", solver_rebuilds_);
    CheckpointWriter tw = w.sub("thermal");
    thermal_->save(tw);
    CheckpointWriter sw = w.sub("solver");
    solver_->save(sw);
    for (std::size_t i = 0; i < analysis_.size(); ++i) {
      CheckpointWriter aw = w.sub("analysis" + std::to_string(i));
      analysis_[i]->save(aw);
    }
  });
}

void Simulation::checkpoint_written() {
  if (checkpoints_.written_step() >= 0) last_checkpoint_ = checkpoints_.written_step();
}

int Simulation::load_checkpoint() {
  const std::string path = output_path(".checkpoint.h5");
  if (!fs::exists(path)) throw InputError(SourceMark{path, -1, -1}, "", "--resume: no checkpoint file");
  H5File f = open_checkpoint(path);
  CheckpointReader r(f, "");
  const std::string stored = r.string("deck");
  std::string resume_changes;  // this resume's execution changes, if any
  if (stored != deck_.resolved_yaml()) {
    // A checkpoint of an older build lacks the keys added since (each with its
    // default). Its deck resolved by this build must then be this run's deck:
    // the same values everywhere, the new keys at their defaults.
    std::string again;
    try {
      again = load_deck_string(stored, deck_.name, deck_.dir, {}, reg_).resolved_yaml();
    } catch (const std::exception& e) {
      // Not a deck this build reads (an unknown key or plugin, a library that
      // no longer loads): say why, instead of calling it another deck.
      throw InputError(SourceMark{path, -1, -1}, "",
                       std::string("--resume: this build cannot read the deck stored in the checkpoint (") + e.what() +
                           "); resume with the build that wrote it, or start again");
    }
    if (again != deck_.resolved_yaml()) {
      // Only the execution block may differ (backend, threads, precision, failure rounds: where
      // and how the same model runs, e.g. a GPU run cut by its limit finished on a CPU): the run
      // goes on, said once and recorded in the summary; it is then not bit-identical to an
      // uninterrupted run. Any other difference is another deck.
      const auto diffs = resolved_deck_differences(again, deck_.resolved_yaml());
      const bool execution_only =
          !diffs.empty() && std::all_of(diffs.begin(), diffs.end(),
                                        [](const std::string& d) { return d.rfind("execution.", 0) == 0; });
      std::string listed;
      for (std::size_t i = 0; i < diffs.size() && i < 5; ++i) listed += (i ? "; " : "") + diffs[i];
      if (diffs.size() > 5) listed += "; and " + std::to_string(diffs.size() - 5) + " more";
      if (!execution_only)
        throw InputError(SourceMark{path, -1, -1}, "",
                         "--resume: the checkpoint was written for a different deck (checkpoint -> this run: " +
                             listed + "); resume with the same deck and --set options (only execution.* may differ)");
      log_.warn("--resume with other execution settings (checkpoint -> this run: " + listed +
                "): the same model goes on; the run is not bit-identical to an uninterrupted one");
      resume_changes = listed;
    }
    if (stored != again)
      log_.warn("--resume: the checkpoint's deck was written by an older build; it lacks keys added since, which "
                "take their defaults (the deck resolved by this build is this run's)");
  }
  auto meta = r.i64("meta");
  if (meta.size() != 3 || meta[1] != static_cast<std::int64_t>(grid_.size()))
    throw RunError("checkpoint " + path + " does not match this grid");
  const int k = static_cast<int>(meta[0]);
  fields_.u = r.doubles("u");
  fields_.u_prev = r.doubles("u_prev");
  fields_.velocity = r.doubles("velocity");
  auto words = r.u32("bonds");
  PERITHERM_VERIFY(words.size() == bonds_.words().size(), "checkpoint bond words");
  std::copy(words.begin(), words.end(), bonds_.words_mut().begin());
  guess_prev_ = r.doubles("guess_prev");
  wall_before_ = r.doubles("wall").at(0);
  // the execution changes of earlier resumes, then this one's: the summary names them all
  execution_changes_ = r.has("execution_changes") ? r.string("execution_changes") : "";
  if (!resume_changes.empty())
    execution_changes_ += (execution_changes_.empty() ? "" : "; ") + ("at step " + std::to_string(k) + ": " + resume_changes);
  if (!execution_changes_.empty()) summary_.set("run.resumed_execution_changes", execution_changes_);
  if (r.has("phase_seconds")) {  // older checkpoints: the phases count from the resume
    const auto ph = r.doubles("phase_seconds");
    std::vector<double*> slots;
    PhaseTimes::each(times_, [&](const char*, double& s) { slots.push_back(&s); });
    PERITHERM_VERIFY(ph.size() == slots.size(), "checkpoint phase_seconds");
    for (std::size_t i = 0; i < slots.size(); ++i) *slots[i] = ph[i];
  }
  if (r.has("phase_detail_seconds")) {  // checkpoints before session 22: the parts count from the resume
    const auto ph = r.doubles("phase_detail_seconds");
    std::vector<double*> slots;
    PhaseDetail::each(detail_, [&](const char*, double& s) { slots.push_back(&s); });
    PERITHERM_VERIFY(ph.size() == slots.size(), "checkpoint phase_detail_seconds");
    for (std::size_t i = 0; i < slots.size(); ++i) *slots[i] = ph[i];
  } else {
    detail_from_resume_ = true;
  }
  auto rec = r.doubles("records");
  records_.clear();
  for (std::size_t i = 0; i + 9 <= rec.size(); i += 9) {
    StepRecord s;
    s.step = int(rec[i]), s.front = rec[i + 1], s.iterations = long(rec[i + 2]);
    s.force_evaluations = long(rec[i + 3]), s.residual2 = rec[i + 4], s.bonds_broken = long(rec[i + 5]);
    s.rounds = int(rec[i + 6]), s.seconds = rec[i + 7], s.converged = int(rec[i + 8]);
    records_.push_back(s);
  }
  broken_by_criterion_.assign(failure_.size(), 0);
  if (r.has("failure_broken")) {
    const auto by = r.doubles("failure_broken");
    for (std::size_t i = 0; i < by.size() && i < broken_by_criterion_.size(); ++i)
      broken_by_criterion_[i] = static_cast<long long>(by[i]);
  }
  CheckpointReader tr = r.sub("thermal");
  thermal_->load(tr);
  CheckpointReader sr = r.sub("solver");
  solver_->load(sr);
  // a solver that rebuilds state at a resume (a lagged preconditioner): said and recorded, as the
  // execution changes above, over every resume of the run
  solver_rebuilds_ = r.has("solver_rebuilds") ? r.string("solver_rebuilds") : "";
  if (const std::string why = solver_->resume_rebuilds(); !why.empty()) {
    log_.warn("--resume: " + why + "; the run goes on on other iterates than an uninterrupted one (not bit-identical)");
    solver_rebuilds_ += (solver_rebuilds_.empty() ? "" : "; ") + ("at step " + std::to_string(k) + ": " + why);
  }
  if (!solver_rebuilds_.empty()) summary_.set("run.resumed_solver_rebuilds", solver_rebuilds_);
  for (std::size_t i = 0; i < analysis_.size(); ++i) {
    CheckpointReader ar = r.sub("analysis" + std::to_string(i));
    analysis_[i]->load(ar);
  }
  // Fields derived from the state.
  fields_.T.assign(grid_.size(), 0.0);
  thermal_->evaluate(step_info(k), fields_.T);
  damage_from_bonds();
  host_damage_current_ = true;  // the bits are the checkpoint's on both sides (prepare copies them)
  set_active_region(step_info(k));
  return k;
}

void Simulation::write_summary(const std::string& status, double wall) {
  long iters = 0, fevals = 0, broken = 0, failed = 0;
  for (const auto& r : records_) {
    iters += r.iterations;
    fevals += r.force_evaluations;
    broken += r.bonds_broken;
    failed += r.converged ? 0 : 1;
  }
  summary_.set("run.status", status);
  summary_.set("run.steps", static_cast<long long>(records_.empty() ? 0 : records_.back().step));
  summary_.set("run.wall_seconds", wall);
  summary_.set("solver.ncg_iterations", static_cast<long long>(iters));
  summary_.set("solver.force_evaluations", static_cast<long long>(fevals));
  summary_.set("solver.unconverged_steps", static_cast<long long>(failed));
  summary_.set("bonds.broken", static_cast<long long>(broken));
  summary_.set("bonds.weak_nodes", static_cast<long long>(count_weak_nodes()));  // at the end (docs/failure.md)
  // Bonds broken by each failure criterion, under its name (over the whole
  // run: the checkpoint keeps the counts). Two entries of one type add up
  // under the same name.
  std::map<std::string, long long> by_name;
  for (std::size_t ci = 0; ci < failure_.size(); ++ci) by_name[failure_[ci]->name()] += broken_by_criterion_[ci];
  for (const auto& [name, count] : by_name) summary_.set("failure." + name + ".bonds_broken", count);
  summary_.set("grid.nodes", static_cast<long long>(grid_.size()));
  summary_.set("grid.dx", grid_.dx);
  for (const auto& [k, v] : solver_->statistics()) summary_.set("solver." + k, v);
  PhaseTimes::each(times_, [&](const char* name, double sec) {
    summary_.set(std::string("time.") + name + "_seconds", sec);
  });
  PhaseDetail::each(detail_, [&](const char* name, double sec) {
    summary_.set(std::string("time.detail.") + name + "_seconds", sec);
  });
  // outside the steps (this segment's): from the set-up's start to the first step, and the analysis at the end
  summary_.set("time.setup_seconds", setup_seconds_);
  summary_.set("time.final_analysis_seconds", final_analysis_seconds_);
  if (detail_from_resume_)  // a checkpoint of an older build: say what the parts cover
    summary_.set("time.detail_scope", "since the resume (the checkpoint kept no time.detail.*)");
  for (const auto& [k, v] : thermal_->statistics())
    summary_.set(k.rfind("thermal.", 0) == 0 ? k : "thermal." + k, v);
  describe_run();
}

// What a kept summary alone must say about what it measured: the deck, the solver, where it
// ran, the build, and the scene's horizon, width and speed.
void Simulation::describe_run() {
  // the non-throwing overload: this also runs on the failure and interrupt paths, whose
  // summary must still be written (a vanished working folder keeps the path as given)
  std::error_code ec;
  const fs::path deck_file = fs::absolute(deck_.file, ec);
  summary_.set("deck.file", (ec ? fs::path(deck_.file) : deck_file).lexically_normal().string());
  summary_.set("deck.name", deck_.name);
  summary_.set("solver.type", deck_.solver.type);
  if (deck_.solver.params.has("preconditioner"))
    summary_.set("solver.preconditioner", deck_.solver.params.string("preconditioner"));
  summary_.set("run.warm_start", deck_.run.string("warm_start"));  // changes the iterates, so the result
  summary_.set("mechanics.type", deck_.mechanics.type);
  summary_.set("thermal.type", deck_.thermal.type);
  summary_.set("execution.backend", deck_.execution.string("backend"));
  summary_.set("execution.precision", deck_.execution.string("precision"));
  summary_.set("execution.failure_rounds", device_step_ ? "device" : "host");
  summary_.set("execution.threads", static_cast<long long>(omp_get_max_threads()));
  summary_.set("execution.device", run_info_.count("execution.device") ? run_info_.at("execution.device")
                                                                        : std::string("cpu"));
  for (const auto& [k, v] : run_info_)
    if (k != "execution.device") summary_.set(k, v);
  summary_.set("build.version", PERITHERM_VERSION_STRING);
  summary_.set("build.commit", build_commit());
  summary_.set("domain.horizon", deck_.domain.real("horizon"));
  summary_.set("domain.m", static_cast<long long>(deck_.domain.integer("m")));
  summary_.set("domain.width", deck_.domain.real("width"));
  summary_.set("domain.length", deck_.domain.real("length"));
  summary_.set("cold_front.speed", front_.speed);
  summary_.set("cold_front.increment", front_.increment);
  summary_.set("material.thermal_expansion", material_.thermal_expansion);
  summary_.set("material.eq10_modulus", material_.eq10_bulk_2d ? "bulk_2d" : "youngs");
  if (deck_.thermal.params.has("T_gap")) summary_.set("thermal.T_gap", deck_.thermal.params.real("T_gap"));
}

int Simulation::run(const RunOptions& opt) {
  out_dir_ = opt.output_dir;
  if (out_dir_.empty()) out_dir_ = deck_.output.string("directory");
  if (out_dir_.empty()) out_dir_ = (fs::path("out") / deck_.name).string();
  std::error_code ec;
  fs::create_directories(out_dir_, ec);
  if (ec) throw RunError("cannot create output directory " + out_dir_ + ": " + ec.message());
  // One run per output directory: the lock comes before anything in it is
  // read or written (a second run exits 2 and leaves the first one's files alone).
  lock_ = DirLock::acquire(out_dir_);
  struct Unlock {  // on every way out: the results file closed first, then the lock
    Simulation& s;
    ~Unlock() {
      try {
        s.checkpoints_.wait();  // a write in flight ends before the folder's lock goes
      } catch (...) {
        // the run already failed on its way out (InputError); the old checkpoint stays
      }
      s.output_.reset();
      s.lock_.release();
    }
  } unlock{*this};
  for (const auto& w : deck_.warnings) log_.warn(w);

  const double t_start = now_seconds();
  setup_seconds_ = t_start - t_constructed_;
  int first = 0;
  RunState state{grid_, stencil_, material_, bonds_, fields_, step_info(0), T_ref_, log_};
  SolveFailure in_solve(*this, state);
  state.failure = &in_solve;
  const std::string h5 = output_path(".h5");
  if (opt.resume) {
    last_done_ = load_checkpoint();
    last_checkpoint_ = last_done_;
    first = last_done_ + 1;
    log_.info("resuming " + deck_.name + " after step " + std::to_string(last_done_));
    if (opt.write_output) output_ = std::make_unique<OutputWriter>(OutputWriter::resume(h5, last_done_));
  } else {
    write_text_atomic(output_path(".resolved.yaml"), deck_.resolved_yaml());
    if (opt.write_output)
      output_ = std::make_unique<OutputWriter>(h5, grid_, deck_.resolved_yaml(), PERITHERM_VERSION_STRING);
  }
  log_.info("peritherm " PERITHERM_VERSION_STRING ": " + deck_.name + ", " + std::to_string(grid_.nx) + " x " +
            std::to_string(grid_.ny) + " = " + std::to_string(grid_.size()) + " nodes, " +
            std::to_string(stencil_.force_count) + " bonds/node, " + std::to_string(steps_) + " steps, " +
            std::to_string(omp_get_max_threads()) + " threads; output " + out_dir_);

  const int out_every = static_cast<int>(deck_.run.integer("output_every"));
  const int ck_every = static_cast<int>(deck_.run.integer("checkpoint_every"));
  const double ck_minutes = deck_.run.real("checkpoint_minutes");
  const std::vector<std::string> out_fields = deck_.output.strings("fields");
  const bool out_bonds = deck_.output.boolean("bonds");
  Progress progress(log_, steps_, deck_.run.real("progress_seconds"));
  double last_ck = now_seconds();
  std::string status = "completed";
  int rc = 0;
  bool stopped = false;  // --stop-after or SIGINT/SIGTERM: checkpointed, .partial kept, exit 3
  auto failed = [&](const std::string& what) {
    log_.clear_progress_line();
    log_.warn((rc == 1 ? "then also failed: " : "run failed: ") + what);
    if (rc == 0 || rc == 3) {
      status = "failed: " + what;
      rc = 1;
    }
  };
  try {
    for (int k = first; k <= steps_; ++k) {
      do_step(k, state);
      last_done_ = k;
      const StepRecord& r = records_.back();
      const double t_out = now_seconds();
      if (output_) {
        output_->add_step_statistics(k, {{"front", r.front},
                                         {"ncg_iterations", double(r.iterations)},
                                         {"force_evaluations", double(r.force_evaluations)},
                                         {"residual2", r.residual2},
                                         {"bonds_broken", double(r.bonds_broken)},
                                         {"rounds", double(r.rounds)},
                                         {"converged", double(r.converged)},
                                         {"seconds", r.seconds}});
        if ((out_every > 0 && k % out_every == 0) || k == steps_) {
          sync_host_velocity();
          output_->write_step(state, out_fields, out_bonds);
        }
      }
      const double t_ck = now_seconds();
      times_.output += t_ck - t_out;
      const bool interrupted = interrupt_requested.load();
      const bool stop_here = (opt.stop_after && k == *opt.stop_after) || interrupted;
      if ((ck_every > 0 && k % ck_every == 0) || (ck_minutes > 0 && now_seconds() - last_ck > 60 * ck_minutes) ||
          stop_here) {
        // The first checkpoint of a run (or of a resumed segment) is written before the run goes on,
        // so that a folder that cannot take one stops the run at its start, naming why; the later
        // ones on a thread. The results are flushed before a checkpoint written in the background,
        // whose write would hold HDF5's lock (one around the library) while the flush waited for it,
        // and after the first one. Either order keeps what --resume needs: it drops results after
        // the checkpoint's step.
        const bool background = checkpoints_.written_step() >= 0;
        if (background && output_) output_->flush();
        save_checkpoint(k, wall_before_ + (now_seconds() - t_start), background);
        if (stop_here) checkpoints_.wait();  // on disk before the run says so
        if (!background && output_) output_->flush();
        checkpoint_written();
        last_ck = now_seconds();
        times_.checkpoint += last_ck - t_ck;
      } else if (!checkpoints_.poll()) {  // a finished write: its error now, not at the next one
        checkpoint_written();
      }
      progress.update(k, "iters " + std::to_string(r.iterations) + " broken " + std::to_string(r.bonds_broken));
      if (stop_here && k < steps_) {
        log_.clear_progress_line();
        log_.info(std::string(interrupted ? "interrupted (signal)" : "stopped (--stop-after)") + " after step " +
                  std::to_string(k) + "; checkpoint written; continue with --resume");
        status = interrupted ? "interrupted" : "stopped";
        stopped = true;
        rc = 3;
        break;
      }
    }
  } catch (const RunError& e) {
    failed(e.what());
  } catch (const InputError& e) {
    log_.clear_progress_line();
    status = std::string("failed: ") + e.what();
    rc = 2;
    if (output_) {
      try {
        output_->finalize(status);
      } catch (const RunError& f) {
        log_.warn(std::string("while finishing the results file: ") + f.what());
      }
    }
    throw;
  }
  try {
    checkpoints_.wait();
    checkpoint_written();
  } catch (const RunError& e) {
    failed(e.what());
  }
  const double wall = wall_before_ + (now_seconds() - t_start);
  try {
    sync_host_velocity();  // the final state whole on the host
  } catch (const RunError& e) {
    failed(e.what());
  }
  const double t_fin = now_seconds();
  try {
    for (auto& a : analysis_) a->finish(state, summary_);
  } catch (const RunError& e) {
    failed(e.what());
  }
  final_analysis_seconds_ = now_seconds() - t_fin;
  write_summary(status, wall);
  if (output_) {
    try {
      if (stopped) {
        output_->flush();
        output_.reset();  // the .partial file stays for --resume
      } else {
        if (!output_->broken())
          for (auto& a : analysis_) a->write_output(output_->file());
        output_->finalize(status);
      }
    } catch (const RunError& e) {
      failed(e.what());
      write_summary(status, wall);
    }
    if (output_ && output_->broken()) {
      // A write into the results file failed (full disk): nothing more went
      // into it; say what is left and where to restart from.
      output_->finalize(status);  // closes it without writing (it stays .partial)
      std::string where = "results so far: " + output_->describe_partial();
      if (last_checkpoint_ >= 0)
        where += "; restart point: " + output_path(".checkpoint.h5") + " (step " + std::to_string(last_checkpoint_) +
                 ", --resume after freeing space)";
      else
        where += ck_every > 0 || ck_minutes > 0 ? "; no checkpoint was written" : "; no checkpoint (run.checkpoint_every: 0)";
      log_.warn(where);
      summary_.set("run.output", where);
    }
  }
  // Where to go on from, for a run that did not complete (a completed run's
  // summary stays the same whether it was resumed or not).
  if (rc != 0 && last_checkpoint_ >= 0)
    summary_.set("run.checkpoint_step", static_cast<long long>(last_checkpoint_));
  try {
    write_text_atomic(output_path(".summary.yaml"), summary_.yaml());
  } catch (const RunError& e) {
    failed(std::string("cannot write the summary: ") + e.what());
  }
  if (stopped && rc == 3) {
    log_.info("summary (" + status + "): " + output_path(".summary.yaml") + "; results so far: " + h5 + ".partial");
    return rc;
  }
  progress.finish(rc == 0 ? "" : "(failed)");
  if (!output_ || output_->finalized()) log_.info("results: " + h5 + ", " + output_path(".summary.yaml"));
  return rc;
}

}  // namespace peritherm
