#pragma once
// The step driver: the simulation cycle of the paper's Fig. 2.
//
//   for each step k = 0..steps:
//     thermal plugin:   T_i for the cold front at start + k * increment
//     active region:    nodes beyond front + inactive_beyond are fixed (u = 0)
//     mechanics/solver: solve F(u; T) = 0 (warm start from the previous step); a
//                       dynamic solver (verlet) integrates the load step in time
//                       instead and breaks bonds as it goes (RunState::failure)
//     velocity:         v = u - u_prev (Sect. 4.1)
//     failure plugins:  break qualified bonds, in deck order (damage, Eq. 11, kept current)
//     (run.resolve)     re-solve and re-check until no bond breaks (capped)
//     analysis, output every N steps, checkpoints every N steps / minutes
#include <atomic>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/log.hpp"
#include "core/registry.hpp"
#include "input/deck.hpp"
#include "run/plugin.hpp"
#include "io/checkpoint.hpp"
#include "io/dir_lock.hpp"

namespace peritherm {

class OutputWriter;

struct RunOptions {
  std::string output_dir;        // "" = deck's output.directory or out/<deck name>
  bool resume = false;           // continue from the checkpoint
  std::optional<int> stop_after; // stop (as if killed) after this step's checkpoint
  bool write_output = true;
};

struct StepRecord {
  int step = 0;
  double front = 0;
  long iterations = 0;
  long force_evaluations = 0;
  double residual2 = 0;
  long bonds_broken = 0;
  int rounds = 0;
  double seconds = 0;
  int converged = 1;
};

class Simulation {
 public:
  Simulation(Deck deck, Registry& reg, Log& log);
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  // Runs the whole cycle; returns 0 on success, 1 on a run failure (the
  // message is logged; output and the last checkpoint stay valid).
  int run(const RunOptions& opt);

  // Temperatures at step k (for `peritherm field`); does not advance the run.
  void temperature_at(int step, std::vector<double>& T);

  const Deck& deck() const { return deck_; }
  const Grid& grid() const { return grid_; }
  const Stencil& stencil() const { return stencil_; }
  const BondState& bonds() const { return bonds_; }
  const Fields& fields() const { return fields_; }
  const Summary& summary() const { return summary_; }
  const Solver& solver() const { return *solver_; }
  const std::vector<StepRecord>& records() const { return records_; }
  double reference_temperature() const { return T_ref_; }
  std::string output_path(const std::string& suffix) const;

  // Set by SIGINT/SIGTERM handlers: the run checkpoints after the current step and stops.
  static std::atomic<bool> interrupt_requested;

 private:
  StepInfo step_info(int k) const;
  void set_active_region(const StepInfo& s);
  void check_temperatures();
  void do_step(int k, RunState& state);
  // The FailureHook of RunState (plugin.hpp): the failure criteria inside a solve.
  struct SolveFailure;
  long host_criteria(RunState& state);  // the host's failure criteria, one pass (velocity, damage, criteria)
  long break_bonds_in_solve(RunState& state);
  long break_bonds_in_solve_device(RunState& state);  // the failure rounds on the device, u the solver's there
  void damage_from_bonds();  // Eq. 11 from bonds_, its version remembered
  void sync_host_bonds();  // the host's bits and damage from the device after such a solve
  void save_checkpoint(int k, double wall_so_far, bool background);  // background: CheckpointSaver::save
  int load_checkpoint();
  void write_summary(const std::string& status, double wall);
  long count_weak_nodes() const;  // lambda_min below 0.01 of an intact node's (grid/weak_nodes.hpp)
  void warn_if_crawling(int k);    // once: a crawling solve on a plate with weak nodes
  void describe_run();
  // One failure round on the device (device_step_ and device_failure_ set): returns the bonds broken.
  long device_round(RunState& state);
  long device_criteria(DeviceStep& ds, RunState& state);  // one round of the device criteria
  // The host's velocity from the device (the failure rounds on the device keep it there).
  void sync_host_velocity();

  Deck deck_;
  Registry& reg_;
  Log& log_;
  Grid grid_;
  Stencil stencil_;
  BondState bonds_;
  Material material_;
  ColdFront front_;
  Fields fields_;
  std::vector<double> guess_prev_, guess_cur_;
  std::map<std::string, std::string> run_info_;  // filled by plugins through Setup::run_info
  // The columns of the last set_active_region (-1: none yet): inactive i >= i_lim (held at u = 0,
  // a subset of fields_.fixed), frozen i < i_frz.
  int region_i_lim_ = -1, region_i_frz_ = -1;
  double T_ref_ = 0;
  std::unique_ptr<ThermalField> thermal_;
  std::unique_ptr<MechanicsModel> model_;
  std::unique_ptr<Solver> solver_;
  std::vector<std::unique_ptr<FailureCriterion>> failure_;
  std::vector<long long> broken_by_criterion_;  // per entry of failure_, over the run (checkpointed)
  // The failure rounds on the device (execution.failure_rounds: auto on a
  // backend whose model has a DeviceStep and whose criteria all have a
  // device implementation): the model's step (not owned) and each
  // criterion's device implementation (deck order). Null / empty: on the host.
  DeviceStep* device_step_ = nullptr;
  std::vector<std::unique_ptr<DeviceFailure>> device_failure_;
  bool host_damage_current_ = false;  // fields_.damage is the device's (device rounds)
  // fields_.damage is what the last DeviceStep::damage_to_host wrote, unchanged since (the next
  // one may send the changed entries alone); damage_from_bonds writes it on the host
  bool damage_from_device_ = false;
  bool host_velocity_stale_ = false;  // fields_.velocity lags the device's (device rounds)
  bool host_bonds_stale_ = false;     // a solve broke bonds on the device: the host's bits lag (sync_host_bonds)
  long broken_in_solve_ = 0;   // bonds the FailureHook broke during the current solve
  // the bonds' version of the last damage_from_bonds (host_criteria skips an unchanged pass)
  std::uint64_t damage_version_ = 0;
  bool damage_valid_ = false;
  std::vector<std::unique_ptr<Analysis>> analysis_;
  std::vector<StepRecord> records_;
  bool crawl_warned_ = false;
  // Wall seconds per phase of the step cycle over the whole run, resumed segments
  // included (the summary's time.* keys): where a run's time goes beside the solver.
  struct PhaseTimes {
    double thermal = 0, prepare = 0, solve = 0, failure = 0, analysis = 0, output = 0, checkpoint = 0;
    // f(name, seconds) for each phase in a fixed order: the summary's keys, the checkpoint's layout
    template <class Self, class F>
    static void each(Self& t, F&& f) {
      f("thermal", t.thermal), f("prepare", t.prepare), f("solve", t.solve), f("failure", t.failure);
      f("analysis", t.analysis), f("output", t.output), f("checkpoint", t.checkpoint);
    }
  } times_;
  // Parts of the phases above, for the host's share of a GPU run's step cycle (issue 15): the
  // thermal plugin's evaluate (thermal), the model's prepare calls before the solves (prepare; the
  // re-solve rounds' too, not those inside a dynamic solver's time loop), the failure criteria and
  // the copies of bonds and damage to the host (failure), the analysis plugins and the u_prev
  // copy (analysis). Kept in the checkpoint as the phases are, so that a resumed run's
  // time.detail.* count the whole run (a checkpoint without them: from the resume, and the summary's
  // time.detail_scope says so); summary keys time.detail.NAME_seconds.
  struct PhaseDetail {
    double thermal_evaluate = 0, model_prepare = 0, failure_criteria = 0, failure_to_host = 0;
    double analysis_plugins = 0, u_prev_copy = 0;
    template <class Self, class F>
    static void each(Self& t, F&& f) {
      f("thermal_evaluate", t.thermal_evaluate), f("model_prepare", t.model_prepare);
      f("failure_criteria", t.failure_criteria), f("failure_to_host", t.failure_to_host);
      f("analysis_plugins", t.analysis_plugins), f("u_prev_copy", t.u_prev_copy);
    }
  } detail_;
  bool detail_from_resume_ = false;  // resumed from a checkpoint without the detail times
  void timed_prepare(RunState& state);  // model_->prepare, its time in detail_.model_prepare
  Summary summary_;
  std::string out_dir_;
  DirLock lock_;  // held for the whole run(); declared before output_ so it outlives it
  std::unique_ptr<OutputWriter> output_;
  CheckpointSaver checkpoints_;  // writes while the run goes on; waited for before the lock goes
  double t_constructed_ = 0;           // when the constructor began (the set-up's start)
  double setup_seconds_ = 0;           // set-up to the first step (this segment): time.setup_seconds
  double final_analysis_seconds_ = 0;  // the analysis plugins' finish: time.final_analysis_seconds
  double wall_before_ = 0;  // wall seconds of earlier (resumed) segments
  std::string execution_changes_;  // execution settings changed at resumes, all segments ("a: x -> y; ...")
  std::string solver_rebuilds_;    // what the solver rebuilt at resumes (Solver::resume_rebuilds), all segments
  int steps_ = 0;
  int last_done_ = -1;
  int last_checkpoint_ = -1;  // step of the newest checkpoint on disk of this run (or the one resumed from)
  void checkpoint_written();  // last_checkpoint_ from checkpoints_ (after a poll or wait)
};

}  // namespace peritherm
