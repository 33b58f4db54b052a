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
  // Ticket of the last-block reductions (block_sum2_last: force-pass dots, k_d_update).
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

#ifdef __CUDACC__
// Block sum of (p0, p1); the last block to finish then sums the per-block
// partials in block order (deterministic, threadFenceReduction pattern), and
// its thread 0 calls done(x, y) and resets the ticket. Every thread of the
// block must call this (it synchronises).
template <class Done>
__device__ __forceinline__ void block_sum2_last(double p0, double p1, double* partials, unsigned int* ticket,
                                                Done done) {
  __shared__ double s0[32], s1[32];
  __shared__ bool last;
  for (int o = 16; o > 0; o >>= 1) {
    p0 += __shfl_down_sync(0xffffffffu, p0, o);
    p1 += __shfl_down_sync(0xffffffffu, p1, o);
  }
  const int lane = threadIdx.x & 31, wid = threadIdx.x >> 5, nwarp = (blockDim.x + 31) >> 5;
  if (lane == 0) s0[wid] = p0, s1[wid] = p1;
  __syncthreads();
  if (threadIdx.x == 0) {
    double a = 0, b = 0;
    for (int i = 0; i < nwarp; ++i) a += s0[i], b += s1[i];
    partials[2 * blockIdx.x] = a;
    partials[2 * blockIdx.x + 1] = b;
    __threadfence();
    last = atomicAdd(ticket, 1u) == gridDim.x - 1;
  }
  __syncthreads();
  if (!last) return;
  __threadfence();
  double a = 0, b = 0;
  for (unsigned int i = threadIdx.x; i < gridDim.x; i += blockDim.x) {
    a += __ldcg(partials + 2 * i);
    b += __ldcg(partials + 2 * i + 1);
  }
  for (int o = 16; o > 0; o >>= 1) {
    a += __shfl_down_sync(0xffffffffu, a, o);
    b += __shfl_down_sync(0xffffffffu, b, o);
  }
  __syncthreads();
  if (lane == 0) s0[wid] = a, s1[wid] = b;
  __syncthreads();
  if (threadIdx.x == 0) {
    double x = 0, y = 0;
    for (int i = 0; i < nwarp; ++i) x += s0[i], y += s1[i];
    done(x, y);
    *ticket = 0u;
  }
}
#endif

// Two CUDA graphs captured from the same enqueue function (slot 0 and 1) and an
// event per slot, destroyed with the object: the pipelined host loops of
// ncg_cuda.cu and pcg_cuda.cu launch slot 1 - s and record its event before
// they wait for slot s.
struct GraphPair {
  cudaGraphExec_t graph[2] = {nullptr, nullptr};
  cudaEvent_t ev[2] = {nullptr, nullptr};
  GraphPair() = default;
  GraphPair(const GraphPair&) = delete;
  GraphPair& operator=(const GraphPair&) = delete;
  ~GraphPair() {
    for (int s = 0; s < 2; ++s) {
      if (graph[s]) cudaGraphExecDestroy(graph[s]);
      if (ev[s]) cudaEventDestroy(ev[s]);
    }
  }
  // enqueue(slot) puts one graph's work on `stream` (captured, not run).
  template <class Enqueue>
  void build(cudaStream_t stream, Enqueue enqueue) {
    for (int s = 0; s < 2; ++s) {
      cudaGraph_t g;
      PT_CUDA(cudaStreamBeginCapture(stream, cudaStreamCaptureModeThreadLocal));
      enqueue(s);
      PT_CUDA(cudaStreamEndCapture(stream, &g));
      const cudaError_t e = cudaGraphInstantiate(&graph[s], g, 0);
      cudaGraphDestroy(g);
      PT_CUDA(e);
      PT_CUDA(cudaEventCreateWithFlags(&ev[s], cudaEventDisableTiming));
    }
  }
  void launch(int s, cudaStream_t stream) {
    PT_CUDA(cudaGraphLaunch(graph[s], stream));
    PT_CUDA(cudaEventRecord(ev[s], stream));
  }
  void wait(int s) { PT_CUDA(cudaEventSynchronize(ev[s])); }
};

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
  // the stencil in global memory too: the G > 1 kernels stage it in shared
  // memory (G lanes of a warp read G different offsets; constant memory
  // would serialise them)
  int* g_shift = nullptr;      // K
  double* g_dbl = nullptr;     // 4K: xi_x, xi_y, 1/|xi|, coef
  float* g_flt = nullptr;      // 5K: the same in FP32, and |xi|
  // The linearised bond stiffness A e e^T per offset (A = c mu vf dV / |xi|,
  // e = xi / |xi|), computed as linear_pcg.cpp does: 3K doubles xx, xy, yy
  // (the GPU linear_pcg's matrix-free K, pcg_cuda.cu).
  double* g_lin = nullptr;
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
  // Threads per node of the force pass (G = 1, 2, 4): G lanes split a node's
  // offsets (k = sub, sub + G, ... within each 32-bit word) and sum their
  // partial forces with warp shuffles in a fixed order. G = 2 halves each
  // thread's serial bond chain and doubles the threads in flight: 1.25x
  // (67,500 nodes) to 1.6x (405,000) faster than G = 1 on an H200.
  // Fp64Ieee keeps G = 1 (the CPU's summation order).
  int group = 1;
  static constexpr int kMaxGroup = 4;

  CudaPmbImpl(const Grid& g, const Stencil& s, const Material& m, Arithmetic a);
  ~CudaPmbImpl();
  void prepare(const double* T_host, const std::uint32_t* words_host, std::size_t nwords, const std::uint8_t* fixed_host,
               double T_ref);
  int blocks() const { return static_cast<int>((static_cast<long long>(N) * group + block - 1) / block); }
  // Sets G (1, 2 or 4; RunError otherwise, or G > 1 with Fp64Ieee).
  void set_group(int g);
  // The default G: 2 (the fastest measured at 67,500 and 405,000 nodes on an
  // H200), 1 for Fp64Ieee.
  int auto_group() const;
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
