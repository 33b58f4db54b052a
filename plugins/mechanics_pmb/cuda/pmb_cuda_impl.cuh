#pragma once
// Device side of the CUDA pmb model and ncg solver (CUDA sources only).
#include <cuda_runtime.h>

#include <cstdint>
#include <string>

#include "pmb_cuda.hpp"

namespace peritherm::pmb::cuda {

void check(cudaError_t e, const char* what);  // throws RunError with the CUDA message
#define PT_CUDA(call) ::peritherm::pmb::cuda::check((call), #call)

// Everything Algorithm 1 keeps between kernels lives here, on the device, so
// that the line search runs without the host (tiny epilogues update it).
struct NcgState {
  // constants of the solve
  double tol2, ls_tol2, sigma0, blowup_factor, blowup;
  long long max_iterations, max_ls, n_reset;
  int reuse_first_eta;
  // Algorithm 1 scalars
  double alpha, eta, eta_prev, dnew, dold, dmid, beta, dd, rd;
  long long iterations, i_ls, i_reset, ls_rounds_last;
  int active;     // CG loop still running
  int ls_active;  // secant loop still running
  int do_axpy;    // the round just computed a finite alpha: u += alpha d
  int reset;      // d = r next (line 29)
  int first;      // first secant step of this line search
  int status;     // 0 running, 1 converged, 2 max_iterations, 3 non_finite, 4 line_search_diverged
  int stalled;    // the speculated secant steps did not finish the line search: the host takes over
  long long stalls;
  // Ticket of the last-block reductions (block_dots_epilogue, k_d_update).
  // It lives in the state so that every copy of the state to the host also
  // says whether the last reduction completed: it must read 0 between kernels.
  unsigned int ticket;
};

// Which flag a pass waits on: kAlways, kGo (active && !stalled), kGoLs (kGo && ls_active).
enum Guard : int { kAlways = -1, kGo = 0, kGoLs = 1 };

// Dot products a force pass fuses (mode) and what its last block does with
// them (epilogue). The last block sums the per-block partials in a fixed
// order: the result does not depend on block scheduling (deterministic).
enum ForceMode : int { kNoDot = 0, kDotD = 1, kDotFF_FS = 2, kDotFF = 3 };
enum Epilogue : int { kStore = 0, kEtaPrev = 1, kLsRound = 2, kEndIteration = 3, kInit = 4 };

struct CudaPmbImpl {
  int N = 0, nx = 0, K = 0, W = 0, nw = 0;
  std::uint32_t lastmask = 0;
  Arithmetic arith = Arithmetic::Fp64;
  double a2 = 0, aref = 0, alpha = 0, T_ref = 0;
  // device arrays
  double* T = nullptr;        // N (Fp64Ieee: T as the CPU uses it)
  double* phi = nullptr;      // N (Fp64: 1/2 + alpha/2 (T - T_ref))
  float* theta = nullptr;     // N (Fp32: alpha (T - T_ref))
  std::uint8_t* fixed = nullptr;
  std::uint32_t* words = nullptr;
  double* partials = nullptr;  // 2 per block of any reduction kernel: partial_blocks pairs
  int partial_blocks = 0;       // capacity of partials, in blocks (>= blocks() and vec_blocks())
  unsigned int* ticket = nullptr;  // = &st->ticket (not a separate allocation)
  unsigned long long* evals = nullptr;
  double* out = nullptr;       // kStore results (2)
  NcgState* st = nullptr;
  // host staging for the host-vector API
  double *du = nullptr, *dF = nullptr, *dd = nullptr;
  cudaStream_t stream = nullptr;
  bool prepared = false;
  int block = 256;

  CudaPmbImpl(const Grid& g, const Stencil& s, const Material& m, Arithmetic a);
  ~CudaPmbImpl();
  void prepare(const double* T_host, const std::uint32_t* words_host, std::size_t nwords, const std::uint8_t* fixed_host,
               double T_ref);
  int blocks() const { return (N + block - 1) / block; }
  // Grid of the vector kernels over the 2N dofs (axpy, d update + d.d, r.d).
  // Fixed cap (not the SM count): the block sums, hence the iterates, are
  // the same on every card.
  static constexpr int kVecBlock = 256, kVecBlocksMax = 4 * 132 * 4;
  int vec_blocks() const {
    const long long b = (2LL * N + kVecBlock - 1) / kVecBlock;
    return static_cast<int>(b < kVecBlocksMax ? b : kVecBlocksMax);
  }
  // One force pass F(u) on device vectors. d: the dot partner (mode kDotD:
  // F.d; kDotFF_FS: F.F and F.d); guard: skip the pass when *guard == 0.
  void launch_force(const double* u, double* F, const double* d, ForceMode mode, Epilogue epi,
                    Guard guard = kAlways);
  void upload_constants();  // stencil into __constant__ memory (when another model used it last)
};

}  // namespace peritherm::pmb::cuda
