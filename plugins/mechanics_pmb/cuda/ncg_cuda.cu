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
#include <cuda_runtime.h>

#include <chrono>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/error.hpp"
#include "core/log.hpp"
#include "core/schema.hpp"
#include "pmb_cuda_impl.cuh"

namespace peritherm::pmb::cuda {


namespace {

__device__ __forceinline__ bool go(const NcgState* st) { return st->active && !st->stalled; }

__global__ void k_ls_begin(NcgState* st) {
  if (!go(st)) {
    return;
  }
  st->alpha = -st->sigma0;  // line 12
  st->i_ls = 0;             // line 10
  st->ls_active = 1;
  st->first = 1;
  st->do_axpy = 0;
}

// The reused first secant step: eta = r.d (computed by the last d update).
__global__ void k_ls_round_reuse(NcgState* st) {
  st->do_axpy = 0;
  if (!(go(st) && st->ls_active)) return;
  const double eta = st->rd;
  st->first = 0;
  const double alpha = st->alpha * eta / (st->eta_prev - eta);
  if (!isfinite(alpha)) {
    ++st->iterations;
    st->status = isfinite(eta) ? 4 : 3;
    st->active = 0;
    st->ls_active = 0;
    return;
  }
  st->alpha = alpha;
  st->do_axpy = 1;
  st->eta_prev = eta;
  ++st->i_ls;
  st->ls_active = (st->i_ls < st->max_ls && alpha * alpha * st->dd > st->ls_tol2);
}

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
    ut[i] = __dadd_rn(u[i], __dmul_rn(sigma0, d[i]));
}

// u += alpha d (line 18) when the preceding secant step produced alpha.
// do_axpy is set by the secant step just before and cleared by a skipped one
// (force_kernel's guard path, k_ls_round_reuse), so a stale flag of an earlier
// step never re-applies its alpha (e.g. after the line search or the solve ended).
__global__ void k_axpy_u(double* __restrict__ u, const double* __restrict__ d, int n, const NcgState* st) {
  if (!st->do_axpy || !st->active || st->stalled) return;
  const double a = st->alpha;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x)
    u[i] = __dadd_rn(u[i], __dmul_rn(a, d[i]));
}

// d = r (reset) or d = r + beta d (lines 30/33); fused delta_d = d.d (line 11
// of the next iteration) and r.d (the reused first eta).
__global__ void __launch_bounds__(256) k_d_update(double* __restrict__ d, const double* __restrict__ r, int n,
                                                  NcgState* st, double* partials, unsigned int* ticket) {
  if (!go(st)) return;
  const bool reset = st->reset;
  const double beta = st->beta;
  double p0 = 0, p1 = 0;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x) {
    const double ri = r[i];
    const double di = reset ? ri : __dadd_rn(ri, __dmul_rn(beta, d[i]));
    d[i] = di;
    p0 += di * di;
    p1 += ri * di;
  }
  block_sum2_last(p0, p1, partials, ticket, [=](double x, double y) {
    st->dd = x;
    st->rd = y;
  });
}

struct DevVec {
  double* p = nullptr;
  explicit DevVec(std::size_t n) { PT_CUDA(cudaMalloc(&p, sizeof(double) * n)); }
  ~DevVec() {
    if (p) cudaFree(p);
  }
  DevVec(const DevVec&) = delete;
  DevVec& operator=(const DevVec&) = delete;
};

struct PinnedState {
  NcgState* h = nullptr;
  PinnedState() { PT_CUDA(cudaMallocHost(&h, 2 * sizeof(NcgState))); }
  ~PinnedState() {
    if (h) cudaFreeHost(h);
  }
};

const char* status_name(int s) {
  switch (s) {
    case 1: return "converged";
    case 2: return "max_iterations";
    case 3: return "non_finite";
    case 4: return "line_search_diverged";
  }
  return "running";
}

}  // namespace

CudaNcgSolver::CudaNcgSolver(const Params& p, const Setup& s) {
  NcgSolver cpu(p, s);  // the same parameters, parsed the same way
  o_ = cpu.options();
}

SolveReport CudaNcgSolver::solve(MechanicsModel& model, std::span<double> u, const RunState& state) {
  return solve(model, u, state.step.step, &state.log);
}

SolveReport CudaNcgSolver::solve(MechanicsModel& model, std::span<double> u_host, int step, Log* log) {
  auto* cm = dynamic_cast<CudaPmbModel*>(&model);
  if (!cm)
    throw RunError("solver ncg (cuda backend) needs the mechanics model pmb on the cuda backend");
  const auto t0 = std::chrono::steady_clock::now();
  auto& I = cm->impl();
  const std::size_t n = model.dofs();
  PERITHERM_VERIFY(u_host.size() == n, "ncg (cuda): u has the wrong size");
  SolveReport rep;
  syncs_ = 0;

  const StoppingScales sc =
      stopping_scales(model, static_cast<double>(cm->free_dofs()), o_.eps_cg, o_.eps_ls);  // Eqs. 13a, 13b, 14
  const double tol2 = sc.tol2, ls_tol2 = sc.ls_tol2, sigma0 = sc.sigma0;
  rep.tolerance2 = tol2;

  const long ev0 = model.force_evaluations();
  PinnedState hs;
  auto finish = [&](const NcgState& S) {
    rep.status = status_name(S.status);
    rep.converged = S.status == 1;
    rep.iterations = S.iterations;
    rep.residual2 = S.dnew;
    rep.force_evaluations = model.force_evaluations() - ev0;
    rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!rep.converged && log) {
      std::ostringstream os;
      os << "ncg (cuda): step " << step << ": " << rep.status << " after " << rep.iterations << " iterations, "
         << rep.force_evaluations << " force evaluations, residual |F|^2 = " << rep.residual2 << " (tolerance "
         << tol2 << ")";
      log->warn(os.str());
    }
    return rep;
  };

  for (double v : u_host)
    if (!std::isfinite(v)) {
      NcgState S{};
      S.status = 3;
      S.dnew = NAN;
      return finish(S);
    }

  DevVec u(n), ut(n), F(n), d(n), rA(n), rB(n);
  double* r[2] = {rA.p, rB.p};
  const int N = static_cast<int>(n);
  // The vector kernels run over the 2N dofs with vg blocks; k_d_update writes
  // 2 partials per block, so the buffer must hold vg blocks (it holds
  // max(blocks(), vec_blocks()): see CudaPmbImpl's constructor).
  const int vb = CudaPmbImpl::kVecBlock, vg = I.vec_blocks();
  PERITHERM_VERIFY(vg <= I.partial_blocks, "ncg (cuda): vector kernels have more blocks than the reduction buffer");
  cudaStream_t sm = I.stream;
  I.upload_constants();  // before any capture (it synchronises)

  NcgState init{};
  init.tol2 = tol2, init.ls_tol2 = ls_tol2, init.sigma0 = sigma0, init.blowup_factor = o_.divergence_factor;
  init.max_iterations = o_.max_iterations, init.max_ls = o_.max_line_search, init.n_reset = o_.n_reset;
  init.reuse_first_eta = o_.reuse_first_eta ? 1 : 0;
  PT_CUDA(cudaMemcpyAsync(I.st, &init, sizeof(NcgState), cudaMemcpyHostToDevice, sm));
  PT_CUDA(cudaMemcpyAsync(u.p, u_host.data(), sizeof(double) * n, cudaMemcpyHostToDevice, sm));

  // lines 4-8: r = F(u), delta_new = r.r, d = s = r (d.d and r.d fused)
  I.launch_force(u.p, r[0], nullptr, kDotFF, kInit, kAlways);
  k_d_update<<<vg, vb, 0, sm>>>(d.p, r[0], N, I.st, I.partials, I.ticket);
  PT_CUDA(cudaGetLastError());

  constexpr int S = 2;  // secant steps enqueued per iteration before the host looks
  auto round = [&](bool first) {
    if (first && o_.reuse_first_eta)
      k_ls_round_reuse<<<1, 1, 0, sm>>>(I.st);
    else
      I.launch_force(u.p, F.p, d.p, kDotD, kLsRound, kGoLs);  // lines 16-17, 19-21
    k_axpy_u<<<vg, vb, 0, sm>>>(u.p, d.p, N, I.st);              // line 18
  };
  auto end_iteration = [&](int cur) {  // r[cur] is s (the previous r); the new r goes to r[1-cur]
    I.launch_force(u.p, r[1 - cur], r[cur], kDotFF_FS, kEndIteration, kGo);  // lines 22-29
    k_d_update<<<vg, vb, 0, sm>>>(d.p, r[1 - cur], N, I.st, I.partials, I.ticket);  // lines 30-33, 11
  };
  auto enqueue_iteration = [&](int cur, NcgState* host_slot) {
    k_ls_begin<<<1, 1, 0, sm>>>(I.st);
    k_axpy_ut<<<vg, vb, 0, sm>>>(ut.p, u.p, d.p, sigma0, N, I.st);   // line 13
    I.launch_force(ut.p, F.p, d.p, kDotD, kEtaPrev, kGo);             // line 14
    for (int j = 0; j < S; ++j) round(j == 0);
    k_check_stall<<<1, 1, 0, sm>>>(I.st);
    end_iteration(cur);
    PT_CUDA(cudaMemcpyAsync(host_slot, I.st, sizeof(NcgState), cudaMemcpyDeviceToHost, sm));
  };

  // One graph per parity of the iteration (the r / s buffers alternate).
  GraphPair gp;
  gp.build(sm, [&](int p) { enqueue_iteration(p, &hs.h[p]); });

  // ---- Safeguards: the host loop below can neither spin forever nor stop silently.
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
  const long long max_rounds = (static_cast<long long>(o_.max_iterations) + 2) *
                               (static_cast<long long>(o_.max_line_search) + 2 * S + 6);
  long long rounds = 0;
  bool bounded_out = false;
  auto last_progress = t0;
  auto fail = [&](const std::string& what, const NcgState& s) {
    cudaStreamSynchronize(sm);  // nothing in flight when the graphs and buffers go
    cudaGetLastError();
    std::ostringstream os;
    os << "CUDA backend: internal error in ncg (step " << step << "): " << what << " (iteration " << s.iterations
       << ", i_LS " << s.i_ls << ", active " << s.active << ", ls_active " << s.ls_active << ", stalled "
       << s.stalled << ", ticket " << s.ticket << ", " << rounds << " device rounds)";
    throw RunError(os.str());
  };
  auto check_ticket = [&](const NcgState& s) {
    if (s.ticket != 0) fail("a reduction did not complete (its last block never ran)", s);
  };
  auto progress = [&](const NcgState& s) {
    if (!log || log->level() < Log::Verbose) return;
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - last_progress).count() < 10.0) return;
    last_progress = now;
    std::ostringstream os;
    os << "ncg (cuda): step " << step << ": iteration " << s.iterations << ", |r| = " << std::sqrt(s.dnew)
       << " (tolerance " << std::sqrt(tol2) << "), " << s.ls_rounds_last << " secant steps last, " << s.stalls
       << " stalls, " << syncs_ << " host syncs, "
       << std::chrono::duration<double>(now - t0).count() << " s";
    log->debug(os.str());
  };

  // Is the solve running after the initial pass?
  PT_CUDA(cudaMemcpyAsync(&hs.h[1], I.st, sizeof(NcgState), cudaMemcpyDeviceToHost, sm));
  PT_CUDA(cudaStreamSynchronize(sm));
  ++syncs_;
  NcgState last = hs.h[1];
  check_ticket(last);
  if (!last.active && last.status == 0) fail("the initial force pass did not set up the solve", last);
  if (last.active) {
    long k = 0;  // iteration index of the graph launched first and not yet checked
    gp.launch(0, sm);
    rounds += S + 2;
    for (;;) {
      const int p = static_cast<int>(k & 1);
      // queue iteration k+1 before waiting for iteration k
      gp.launch(1 - p, sm);
      rounds += S + 2;
      gp.wait(p);
      ++syncs_;
      const NcgState prev = last;  // iteration k-1 done: active, not stalled
      last = hs.h[p];
      check_ticket(last);
      if (last.stalled ? last.iterations != prev.iterations : last.iterations != prev.iterations + 1)
        fail("the CG iteration did not advance", last);
      progress(last);
      if (!last.active) break;
      if (last.stalled) {
        // Iteration k wants more secant steps; iteration k+1 (queued) did nothing.
        PT_CUDA(cudaStreamSynchronize(sm));
        k_clear_stall<<<1, 1, 0, sm>>>(I.st);
        const long long it0 = last.iterations;
        // i_LS < max_line_search while the line search runs, and each step
        // adds one: at most max_line_search - S more steps.
        for (long extra = 0;; ++extra) {
          if (extra > o_.max_line_search) fail("the line search did not stop after max_line_search steps", last);
          const NcgState before = last;
          round(false);
          PT_CUDA(cudaMemcpyAsync(&hs.h[p], I.st, sizeof(NcgState), cudaMemcpyDeviceToHost, sm));
          PT_CUDA(cudaStreamSynchronize(sm));
          ++syncs_;
          ++rounds;
          last = hs.h[p];
          check_ticket(last);
          if (last.active && last.i_ls != before.i_ls + 1) fail("the secant step did not advance", last);
          if (!last.ls_active || !last.active) break;
        }
        end_iteration(p);
        PT_CUDA(cudaMemcpyAsync(&hs.h[p], I.st, sizeof(NcgState), cudaMemcpyDeviceToHost, sm));
        PT_CUDA(cudaStreamSynchronize(sm));
        ++syncs_;
        ++rounds;
        last = hs.h[p];
        check_ticket(last);
        if (last.iterations != it0 + 1) fail("the stalled CG iteration did not finish", last);
        progress(last);
        if (!last.active) break;
        if (rounds >= max_rounds) {
          bounded_out = true;
          break;
        }
        // resume the pipeline with iteration k+1
        gp.launch(1 - p, sm);
        rounds += S + 2;
      }
      if (rounds >= max_rounds) {
        bounded_out = true;
        break;
      }
      ++k;
    }
  }
  PT_CUDA(cudaStreamSynchronize(sm));
  PT_CUDA(cudaMemcpy(&last, I.st, sizeof(NcgState), cudaMemcpyDeviceToHost));
  PT_CUDA(cudaMemcpy(u_host.data(), u.p, sizeof(double) * n, cudaMemcpyDeviceToHost));
  check_ticket(last);
  if (!bounded_out && last.status == 0) fail("the solve ended without a status", last);
  if (bounded_out && last.status == 0) {
    last.status = last.iterations >= o_.max_iterations ? 2 : 4;
    if (log) {
      std::ostringstream os;
      os << "ncg (cuda): step " << step << ": stopped by the host after " << rounds
         << " device rounds (bound " << max_rounds << " for max_iterations " << o_.max_iterations
         << ", max_line_search " << o_.max_line_search << "), iteration " << last.iterations;
      log->warn(os.str());
    }
  }
  return finish(last);
}

}  // namespace peritherm::pmb::cuda
