#pragma once
// CUDA backend of the mechanics `pmb` and the solver `ncg` (issue 7).
// Host-only header: no CUDA types here, so register.cpp and the tests include
// it from plain C++. The device side is in pmb_cuda_impl.cuh / *.cu.
//
// Same physics as the CPU reference (pmb_model.cpp, ncg_solver.cpp):
//   F_i = sum_k c mu_k vf_k (s_ik - alpha (T_avg - T_ref)) (xi+eta)/|xi+eta| dV   (Eq. 12)
// evaluated as a stencil kernel (the bond law of bond_law.hpp; offsets and
// reference geometry per model instance, staged into shared memory; one bit
// per bond, no per-bond index lists), and Algorithm 1 (the steps of
// ncg_steps.hpp) with the
// same order of steps and the same stopping rules (Eqs. 13a, 13b, 14), with
// every vector and scalar on the GPU. See docs/performance.md, "CUDA backend".
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>

#include "../ncg_solver.hpp"
#include "../pmb_model.hpp"
#include "run/plugin.hpp"

namespace peritherm::pmb::cuda {

// True when the CUDA runtime sees at least one device; otherwise `why` says why.
bool device_available(std::string* why = nullptr);
// "NVIDIA H100 80GB HBM3, 132 SMs, sm_90" (empty when no device).
std::string device_name();
// The parity test's check of the changed-words copy to the host (pmb_cuda_impl.cuh, ChangedCopy) on an
// array of n random words: rounds that change 0, 1, 7, a sixteenth, a sixteenth + 1 and half of the words
// on the device, and a round whose host array is not current; the host must equal the device after each,
// with only the changed words sent up to a sixteenth, all of them above. Empty when every round holds,
// else what failed.
std::string changed_copy_check(std::size_t n, unsigned seed);

// Arithmetic of the force kernel.
//   Fp64     FP64, fused multiply-adds, 1/|xi+eta| from a refined hardware
//            reciprocal square root (error ~1 ulp; default, fastest FP64)
//   Fp64Ieee FP64, the CPU kernel's operations one by one (no contraction,
//            IEEE sqrt and division): bit-identical per bond to pmb_model.cpp
//   Fp32     FP32 with the stretch computed without cancellation,
//            q = eta.(2 xi + eta), |xi+eta| - |xi| = q / (|xi+eta| + |xi|);
//            eta itself is formed in FP64 (u stays FP64)
enum class Arithmetic { Fp64 = 0, Fp64Ieee = 1, Fp32 = 2 };
Arithmetic arithmetic_from(const std::string& precision, const std::string& fp64_variant);
const char* arithmetic_name(Arithmetic a);

class CudaPmbModel final : public MechanicsModel {
 public:
  CudaPmbModel(const Params& p, const Setup& s);
  CudaPmbModel(const Grid& g, const Stencil& st, const Material& mat, Arithmetic a = Arithmetic::Fp64);
  ~CudaPmbModel() override;

  void prepare(const RunState& state) override;
  void prepare(std::span<const double> T, const BondState& bonds, std::span<const std::uint8_t> fixed, double T_ref);

  std::size_t dofs() const override { return 2 * grid_.size(); }
  // Host-vector entry points (copy in, one kernel, copy out): for tests and
  // for solvers that are not CUDA-aware. The NCG below never uses them.
  void force(std::span<const double> u, std::span<double> F) override;
  double force_dot(std::span<const double> u, std::span<const double> d, std::span<double> F) override;
  // Energy and the initial guess are not on the hot path: the CPU model computes them.
  double energy(std::span<const double> u) override { return cpu_.energy(u); }
  void thermal_expansion_guess(std::span<double> u) override { cpu_.thermal_expansion_guess(u); }

  double spring_constant() const override { return cpu_.spring_constant(); }
  double grid_spacing() const override { return cpu_.grid_spacing(); }
  double critical_stretch_ref() const override { return cpu_.critical_stretch_ref(); }
  double node_volume() const override { return cpu_.node_volume(); }
  long force_evaluations() const override;

  std::size_t free_dofs() const override { return cpu_.free_dofs(); }
  const LinearBondStiffness* linear_bond_stiffness() const override { return cpu_.linear_bond_stiffness(); }
  DeviceMechanics* device_mechanics() override { return impl_.get(); }
  // The failure rounds on the device (CudaDeviceStep, step_cuda.cu), built on first call.
  DeviceStep* device_step() override;
  std::size_t active_bond_count() const { return cpu_.active_bond_count(); }
  Arithmetic arithmetic() const { return arith_; }
  // Threads per node of the force pass (1, 2, 4; mechanics.cuda_threads_per_node):
  // set (RunError for other values, or for 2 and 4 with Fp64Ieee), read, and
  // the auto choice for this grid on this device.
  void set_threads_per_node(int g);
  int threads_per_node() const;
  int auto_threads_per_node() const;
  const PmbModel& cpu() const { return cpu_; }
  DeviceMechanics& impl() { return *impl_; }

 private:
  const Grid& grid_;
  const Stencil& stencil_;
  PmbModel cpu_;  // energy, initial guess, counts; shares the CPU's Setup data
  Arithmetic arith_;
  std::unique_ptr<DeviceMechanics> impl_;
  std::unique_ptr<DeviceStep> step_;  // after impl_: destroyed first (it refers to it)
};

// Algorithm 1 on the GPU. Needs a model with a device view
// (MechanicsModel::device_mechanics; RunError otherwise).
class CudaNcgSolver final : public Solver {
 public:
  CudaNcgSolver(const Params& p, const Setup& s);
  explicit CudaNcgSolver(NcgOptions o) : o_(o) {}
  SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) override;
  SolveReport solve(MechanicsModel& model, std::span<double> u, int step = 0, Log* log = nullptr);
  bool stop_on_failure() const override { return o_.stop_on_failure; }
  const NcgOptions& options() const { return o_; }
  // Host synchronisations of the last solve (one per CG iteration, plus one
  // per line search that needed more secant steps than speculated).
  long host_syncs() const { return syncs_; }

 private:
  struct Run;  // one solve (ncg_cuda.cu)
  NcgOptions o_;
  long syncs_ = 0;
};

// The solver `linear_pcg` on the GPU (pcg_cuda.cu): the same method as the
// CPU's (plugins/solver_linear/linear_pcg.hpp): K = the PMB bond stiffness
// linearised about the reference configuration, applied matrix-free by a
// stencil kernel over the intact bonds; PCG with a (block-)Jacobi
// preconditioner; modified-Newton corrections u <- u + K^{-1} F(u) with the
// true force F until Eq. 13b holds; the GPU ncg finishes a solve whose
// correction fails. The options are linear_pcg's (the plugin parses them);
// here as a plain struct, so that this library does not depend on solver_linear.
struct CudaPcgOptions {
  enum Precond { None = 0, Jacobi = 1, BlockJacobi = 2, Gmg = 3 };
  double eps_cg = 5e-5;
  double linear_rtol = 0.5;
  int preconditioner = BlockJacobi;
  long max_linear_iterations = 2000;
  long max_corrections = 10;
  int backtrack = 3;  // halvings of a correction that does not reduce |F| before the fallback (as the CPU's)
  bool fallback_ncg = true;
  bool stop_on_failure = true;
  // gmg (the geometric multigrid, gmg_cuda.cuh): linear_pcg's gmg_* keys
  int gmg_aggregate = 3, gmg_smoothing = 1, gmg_cycle = 2, gmg_coarse = 100, gmg_lag = 0;
  double gmg_omega = 0.8, gmg_scale = 1.5;
  int gmg_tail = 128;  // GmgDeviceOptions::tail_nodes
  // what a resume rebuilds (the CPU linear_pcg's resume_rebuilds() for the same options)
  std::string resume_rebuilds;
};

class CudaLinearPcgSolver final : public Solver {
 public:
  explicit CudaLinearPcgSolver(CudaPcgOptions o);
  ~CudaLinearPcgSolver() override;
  SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) override;
  SolveReport solve(MechanicsModel& model, std::span<double> u, int step = 0, Log* log = nullptr);
  bool stop_on_failure() const override { return o_.stop_on_failure; }
  std::map<std::string, double> statistics() const override;
  // The counters of statistics() in a checkpoint (as the CPU linear_pcg's).
  void save(CheckpointWriter& w) const override;
  void load(CheckpointReader& r) override;
  std::string resume_rebuilds() const override { return o_.resume_rebuilds; }
  const CudaPcgOptions& options() const { return o_; }
  long host_syncs() const { return syncs_; }        // of the last solve

  struct Buffers;  // device vectors, kept between solves (pcg_cuda.cu)

 private:
  struct Run;  // one solve (pcg_cuda.cu)
  // f(name, counter) for the counters that add up over a run (save / load, pcg_cuda.cu)
  template <class Self, class F>
  static void each_counter(Self& s, F&& f);
  CudaPcgOptions o_;
  std::unique_ptr<Buffers> b_;
  long syncs_ = 0;
  long solves_ = 0, pcg_solves_ = 0, pcg_iterations_ = 0, corrections_ = 0, fallbacks_ = 0, backtracks_ = 0;
  double seconds_ = 0;
  // gmg: hierarchies built, setups that kept the coarse levels, their seconds, levels;
  // the lag rule's state (as linear_pcg's gmg_lag on the CPU)
  long gmg_builds_ = 0, gmg_lagged_ = 0, gmg_age_ = 0, gmg_fresh_iterations_ = -1;
  bool gmg_stale_ = false;
  int gmg_levels_ = 0;
  double precond_seconds_ = 0;
};

}  // namespace peritherm::pmb::cuda
