// CUDA backend of the solver `ncg`: Algorithm 1 with every vector and scalar
// on the GPU (issue 7). Same steps in the same order as ncg_solver.cpp:
//
//   per CG iteration (one CUDA graph launch):
//     ls_begin            alpha = -sigma0, i_LS = 0                    (lines 10, 12)
//     axpy_ut             u_t = u + sigma0 d                           (line 13)
//     force + F.d         eta_prev = F(u_t).d                          (line 14)
//     S x { force + F.d   eta = F(u).d, alpha, eta_prev, i_LS, test    (lines 16-17, 19-21)
//           axpy_u        u += alpha d }                               (line 18)
//     check_stall         the line search wants more than S steps: stop the pipeline
//     force + r.r + r.s   r = F(u), delta_new, delta_mid, beta, reset  (lines 22-29)
//     d_update + d.d,r.d  d = r or r + beta d; delta_d for line 11     (lines 30-33, 11)
//     copy NcgState to pinned host memory
//
// Every kernel first reads a device flag (active, stalled, ls_active) and
// returns at once when its step is not to run, so the host may enqueue the
// next iteration before it knows how this one ended: it waits for
// iteration k while iteration k+1 is already queued (one host
// synchronisation per CG iteration, overlapped with GPU work). When the
// line search needs more than S secant steps (S = 2 by default; the
// paper's problem takes 2), the pipeline stalls and the host runs the extra
// steps one by one, then resumes. Dot products are deterministic (fixed-order
// block sums), so a solve is reproducible run to run.
//
// The host loop checks every state it reads (reductions complete, one more
// iteration per graph, one more i_LS per host-run secant step) and bounds the
// device rounds per solve; at -v it logs progress every 10 s. A broken
// invariant is a RunError, never a silent spin (docs/performance.md,
// "Diagnosis").
//
// Every scalar decision is a step of ncg_steps.hpp (the CPU solver's), run
// by the device epilogues of pmb_cuda_impl.cuh; the model is reached only
// through MechanicsModel (its device view, free dofs and stopping scales).
#include <cuda_runtime.h>

#include <chrono>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/copy_threads.hpp"
#include "core/error.hpp"
#include "core/log.hpp"
#include "core/schema.hpp"
#include "pmb_cuda_impl.cuh"

namespace peritherm::pmb::cuda {

namespace {

__device__ __forceinline__ bool go(const NcgState* st) { return st->active && !st->stalled; }

__global__ void k_ls_begin(NcgState* st) {
  if (!go(st)) return;
  ncg::begin_line_search(st->ls, st->sigma0);  // lines 10, 12
  st->ls_active = 1;
  st->first = 1;
  st->do_axpy = 0;
}

// The reused first secant step: eta = r.d (computed by the last d update).
__global__ void k_ls_round_reuse(NcgState* st) { ls_round(st, st->rd); }

__global__ void k_check_stall(NcgState* st) {
  if (go(st) && st->ls_active) {
    st->stalled = 1;
    ++st->stalls;
  }
}
__global__ void k_clear_stall(NcgState* st) { st->stalled = 0; }

// u_t = u + sigma0 d (line 13), as the CPU rounds it.
__global__ void k_axpy_ut(double* __restrict__ ut, const double* __restrict__ u, const double* __restrict__ d,
                          double sigma0, int n, const NcgState* st) {
  if (!go(st)) return;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x)
    ut[i] = ncg::axpy(u[i], sigma0, d[i]);
}

// u += alpha d (line 18) when the preceding secant step produced alpha.
// do_axpy is set by the secant step just before and cleared by a skipped one
// (force_kernel's guard path, ls_round), so a stale flag of an earlier
// step never re-applies its alpha (e.g. after the line search or the solve ended).
__global__ void k_axpy_u(double* __restrict__ u, const double* __restrict__ d, int n, const NcgState* st) {
  if (!st->do_axpy || !st->active || st->stalled) return;
  const double a = st->ls.alpha;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x)
    u[i] = ncg::axpy(u[i], a, d[i]);
}

// d = r (reset) or d = r + beta d (lines 30/33); fused delta_d = d.d (line 11
// of the next iteration) and r.d (the reused first eta).
__global__ void __launch_bounds__(256) k_d_update(double* __restrict__ d, const double* __restrict__ r, int n,
                                                  NcgState* st, double* partials, unsigned int* ticket) {
  if (!go(st)) return;
  const bool reset = st->cg.reset;
  const double beta = st->cg.beta;
  double p0 = 0, p1 = 0;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x) {
    const double ri = r[i];
    const double di = ncg::direction(ri, beta, d[i], reset);
    d[i] = di;
    p0 += di * di;
    p1 += ri * di;
  }
  block_sum2_last(p0, p1, partials, ticket, [=](double x, double y) {
    st->dd = x;
    st->rd = y;
  });
}

constexpr int kSpeculated = 2;  // secant steps enqueued per iteration before the host looks

}  // namespace

// One solve of Algorithm 1 on the device: its buffers, the two captured
// iteration graphs, the host loop that follows them and its safeguards.
//
// Safeguards: the host loop can neither spin forever nor stop silently.
// (a) Every state the host reads must show the reductions complete
//     (ticket 0) and the solve advanced: a graph that ran and did not stall
//     counted exactly one more iteration; a host-run secant step one more
//     i_LS. Anything else is an internal error (RunError with the numbers).
// (b) A hard bound on device rounds (force passes and their epilogues) per
//     solve: a graph launch is S + 2 rounds, a host-run secant step or end of
//     iteration 1; a legal solve needs at most
//     max_iterations * (2 (S + 2) + (max_line_search - S) + 1) of them (a
//     stalled iteration wastes one queued graph), bounded here by
//     (max_iterations + 2) (max_line_search + 2 S + 6). Past it the solve ends
//     with max_iterations or line_search_diverged and a warning.
// (c) With a log at -v, a progress line every 10 s of the solve.
struct CudaNcgSolver::Run {
  using Clock = std::chrono::steady_clock;
  static constexpr int S = kSpeculated;
  const NcgOptions& o;
  MechanicsModel& model;
  DeviceMechanics& I;
  std::span<double> u_host;
  int step;
  Log* log;
  long& syncs;
  std::size_t n;
  int N, vb, vg;
  cudaStream_t sm;
  StoppingScales sc;
  long ev0;
  Clock::time_point t0, last_progress;
  PinnedBuffer<NcgState> hs;
  Buffer<double> u, ut, F, d, rA, rB;
  double* r[2];
  GraphPair gp;
  long long max_rounds, rounds = 0;
  bool bounded_out = false;
  NcgState last{};

  Run(const NcgOptions& opt, MechanicsModel& m, DeviceMechanics& dev, std::span<double> uh, int step_, Log* log_,
      long& syncs_)
      : o(opt), model(m), I(dev), u_host(uh), step(step_), log(log_), syncs(syncs_), n(m.dofs()),
        N(static_cast<int>(n)), vb(DeviceMechanics::kVecBlock), vg(dev.vec_blocks()), sm(dev.stream),
        sc(stopping_scales(m, static_cast<double>(m.free_dofs()), opt.eps_cg, opt.eps_ls)),  // Eqs. 13a, 13b, 14
        ev0(m.force_evaluations()), t0(Clock::now()), last_progress(t0), hs(2),
        max_rounds((static_cast<long long>(opt.max_iterations) + 2) *
                   (static_cast<long long>(opt.max_line_search) + 2 * S + 6)) {
    // The vector kernels run over the 2N dofs with vg blocks; k_d_update writes
    // 2 partials per block, so the buffer must hold vg blocks (it holds
    // max(blocks(), vec_blocks()): see DeviceMechanics::allocate_state).
    PERITHERM_VERIFY(vg <= I.partial_blocks, "ncg (cuda): vector kernels have more blocks than the reduction buffer");
  }

  SolveReport finish(const NcgState& s) {
    return ncg_report("ncg (cuda)", s.status, s.cg.iterations, s.cg.dnew, sc.tol2, model.force_evaluations() - ev0,
                      std::chrono::duration<double>(Clock::now() - t0).count(), step, log);
  }

  [[noreturn]] void fail(const std::string& what, const NcgState& s) {
    cudaStreamSynchronize(sm);  // nothing in flight when the graphs and buffers go
    cudaGetLastError();
    std::ostringstream os;
    os << "CUDA backend: internal error in ncg (step " << step << "): " << what << " (iteration "
       << s.cg.iterations << ", i_LS " << s.ls.i_ls << ", active " << s.active << ", ls_active " << s.ls_active
       << ", stalled " << s.stalled << ", ticket " << s.ticket << ", " << rounds << " device rounds)";
    throw RunError(os.str());
  }
  void check_ticket(const NcgState& s) {
    if (s.ticket != 0) fail("a reduction did not complete (its last block never ran)", s);
  }
  void progress(const NcgState& s) {
    if (!log || log->level() < Log::Verbose) return;
    const auto now = Clock::now();
    if (std::chrono::duration<double>(now - last_progress).count() < 10.0) return;
    last_progress = now;
    std::ostringstream os;
    os << "ncg (cuda): step " << step << ": iteration " << s.cg.iterations << ", |r| = " << std::sqrt(s.cg.dnew)
       << " (tolerance " << std::sqrt(sc.tol2) << "), " << s.ls_rounds_last << " secant steps last, " << s.stalls
       << " stalls, " << syncs << " host syncs, " << std::chrono::duration<double>(now - t0).count() << " s";
    log->debug(os.str());
  }
  // The state after the work queued so far, into pinned slot p (one host sync).
  const NcgState& read_state(int p) {
    PT_CUDA(cudaMemcpyAsync(&hs[p], I.st.get(), sizeof(NcgState), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    ++syncs;
    last = hs[p];
    check_ticket(last);
    return last;
  }

  // --- the device work of Algorithm 1 ---
  // One secant step (lines 16-21) and its axpy (line 18).
  void round(bool first) {
    if (first && o.reuse_first_eta)
      k_ls_round_reuse<<<1, 1, 0, sm>>>(I.st.get());
    else
      I.launch_force(u.get(), F.get(), d.get(), kDotD, kLsRound, kGoLs);  // lines 16-17, 19-21
    k_axpy_u<<<vg, vb, 0, sm>>>(u.get(), d.get(), N, I.st.get());           // line 18
  }
  // Lines 22-33 and 11; r[cur] is s (the previous r); the new r goes to r[1-cur].
  void end_iteration(int cur) {
    I.launch_force(u.get(), r[1 - cur], r[cur], kDotFF_FS, kEndIteration, kGo);                     // lines 22-29
    k_d_update<<<vg, vb, 0, sm>>>(d.get(), r[1 - cur], N, I.st.get(), I.partials.get(), I.ticket);  // lines 30-33, 11
  }
  void enqueue_iteration(int cur, NcgState* host_slot) {
    k_ls_begin<<<1, 1, 0, sm>>>(I.st.get());
    k_axpy_ut<<<vg, vb, 0, sm>>>(ut.get(), u.get(), d.get(), sc.sigma0, N, I.st.get());  // line 13
    I.launch_force(ut.get(), F.get(), d.get(), kDotD, kEtaPrev, kGo);                      // line 14
    for (int j = 0; j < S; ++j) round(j == 0);
    k_check_stall<<<1, 1, 0, sm>>>(I.st.get());
    end_iteration(cur);
    PT_CUDA(cudaMemcpyAsync(host_slot, I.st.get(), sizeof(NcgState), cudaMemcpyDeviceToHost, sm));
  }

  // Lines 4-8 on the device: the state, u, r = F(u), delta_new = r.r, d = s = r.
  void start() {
    u.allocate(n), ut.allocate(n), F.allocate(n), d.allocate(n), rA.allocate(n), rB.allocate(n);
    r[0] = rA.get(), r[1] = rB.get();
    NcgState init{};
    init.tol2 = sc.tol2, init.ls_tol2 = sc.ls_tol2, init.sigma0 = sc.sigma0, init.blowup_factor = o.divergence_factor;
    init.max_iterations = o.max_iterations, init.max_ls = o.max_line_search, init.n_reset = o.n_reset;
    init.reuse_first_eta = o.reuse_first_eta ? 1 : 0;
    PT_CUDA(cudaMemcpyAsync(I.st.get(), &init, sizeof(NcgState), cudaMemcpyHostToDevice, sm));
    I.staging.to_device(u.get(), u_host.data(), sizeof(double) * n, sm);
    I.launch_force(u.get(), r[0], nullptr, kDotFF, kInit, kAlways);
    k_d_update<<<vg, vb, 0, sm>>>(d.get(), r[0], N, I.st.get(), I.partials.get(), I.ticket);
    PT_CUDA(cudaGetLastError());
    // One graph per parity of the iteration (the r / s buffers alternate).
    gp.build(sm, [&](int p) { enqueue_iteration(p, &hs[p]); });
    read_state(1);  // is the solve running after the initial pass?
    if (!last.active && last.status == ncg::kRunning) fail("the initial force pass did not set up the solve", last);
  }

  // Iteration k wants more secant steps than were speculated (iteration k+1,
  // queued, did nothing): the host runs them one by one, then ends the
  // iteration. Returns false when the solve ended.
  bool finish_stalled_iteration(int p) {
    PT_CUDA(cudaStreamSynchronize(sm));
    k_clear_stall<<<1, 1, 0, sm>>>(I.st.get());
    const long long it0 = last.cg.iterations;
    // i_LS < max_line_search while the line search runs, and each step
    // adds one: at most max_line_search - S more steps.
    for (long extra = 0;; ++extra) {
      if (extra > o.max_line_search) fail("the line search did not stop after max_line_search steps", last);
      const NcgState before = last;
      round(false);
      ++rounds;
      read_state(p);
      if (last.active && last.ls.i_ls != before.ls.i_ls + 1) fail("the secant step did not advance", last);
      if (!last.ls_active || !last.active) break;
    }
    end_iteration(p);
    ++rounds;
    read_state(p);
    if (last.cg.iterations != it0 + 1) fail("the stalled CG iteration did not finish", last);
    progress(last);
    return last.active;
  }

  // The pipelined loop: graph k+1 is queued before the host waits for graph k.
  void pipeline() {
    if (!last.active) return;
    long k = 0;  // iteration index of the graph launched first and not yet checked
    gp.launch(0, sm);
    rounds += S + 2;
    for (;;) {
      const int p = static_cast<int>(k & 1);
      gp.launch(1 - p, sm);  // queue iteration k+1 before waiting for iteration k
      rounds += S + 2;
      gp.wait(p);
      ++syncs;
      const NcgState prev = last;  // iteration k-1 done: active, not stalled
      last = hs[p];
      check_ticket(last);
      if (last.stalled ? last.cg.iterations != prev.cg.iterations : last.cg.iterations != prev.cg.iterations + 1)
        fail("the CG iteration did not advance", last);
      progress(last);
      if (!last.active) return;
      if (last.stalled) {
        if (!finish_stalled_iteration(p)) return;
        if (rounds >= max_rounds) break;
        gp.launch(1 - p, sm);  // resume the pipeline with iteration k+1
        rounds += S + 2;
      }
      if (rounds >= max_rounds) break;
      ++k;
    }
    bounded_out = true;
  }

  // u and the final state back to the host; the status of a bounded-out solve.
  SolveReport conclude() {
    PT_CUDA(cudaStreamSynchronize(sm));
    PT_CUDA(cudaMemcpy(&last, I.st.get(), sizeof(NcgState), cudaMemcpyDeviceToHost));
    I.staging.to_host(u_host.data(), u.get(), sizeof(double) * n, sm);
    I.keep_solution(u.get(), u_host.data());  // for the failure rounds on the device (no copy of u back)
    check_ticket(last);
    if (!bounded_out && last.status == ncg::kRunning) fail("the solve ended without a status", last);
    if (bounded_out && last.status == ncg::kRunning) {
      last.status = last.cg.iterations >= o.max_iterations ? ncg::kMaxIterations : ncg::kLineSearchDiverged;
      if (log) {
        std::ostringstream os;
        os << "ncg (cuda): step " << step << ": stopped by the host after " << rounds << " device rounds (bound "
           << max_rounds << " for max_iterations " << o.max_iterations << ", max_line_search " << o.max_line_search
           << "), iteration " << last.cg.iterations;
        log->warn(os.str());
      }
    }
    return finish(last);
  }
};

CudaNcgSolver::CudaNcgSolver(const Params& p, const Setup& s) {
  NcgSolver cpu(p, s);  // the same parameters, parsed the same way
  o_ = cpu.options();
}

SolveReport CudaNcgSolver::solve(MechanicsModel& model, std::span<double> u, const RunState& state) {
  return solve(model, u, state.step.step, &state.log);
}

SolveReport CudaNcgSolver::solve(MechanicsModel& model, std::span<double> u_host, int step, Log* log) {
  DeviceMechanics* dev = model.device_mechanics();
  if (!dev) throw RunError("solver ncg (cuda backend) needs a mechanics model on the cuda backend (pmb)");
  PERITHERM_VERIFY(u_host.size() == model.dofs(), "ncg (cuda): u has the wrong size");
  syncs_ = 0;
  Run run(o_, model, *dev, u_host, step, log, syncs_);
  if (!finite_on_threads(u_host.data(), u_host.size())) {  // one pass on the threads
    NcgState S{};
    S.status = ncg::kNonFinite;
    S.cg.dnew = NAN;
    return run.finish(S);
  }
  run.start();      // lines 4-9
  run.pipeline();   // lines 9-33, one graph per iteration
  return run.conclude();
}

}  // namespace peritherm::pmb::cuda
