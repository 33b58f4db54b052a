#pragma once
// Device side of the CUDA pmb model and ncg solver (CUDA sources only).
#include <cuda_runtime.h>

#include <cstdint>
#include <span>
#include <string>

#include "../ncg_steps.hpp"
#include "pmb_cuda.hpp"

namespace peritherm::pmb::cuda {

void check(cudaError_t e, const char* what);  // throws RunError with the CUDA message
#define PT_CUDA(call) ::peritherm::pmb::cuda::check((call), #call)

// The one owner of device memory in the CUDA backend: n elements of T from
// cudaMalloc (Device) or pinned host memory from cudaMallocHost (Pinned),
// freed by the destructor; movable, not copyable. A constructor that throws
// half-way leaves nothing behind: every buffer already made is a member that
// frees itself.
enum class Memory { Device, Pinned };
template <class T, Memory M = Memory::Device>
class Buffer {
 public:
  Buffer() = default;
  explicit Buffer(std::size_t n) { allocate(n); }
  ~Buffer() { release(); }
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept : p_(o.p_), n_(o.n_) { o.p_ = nullptr, o.n_ = 0; }
  Buffer& operator=(Buffer&& o) noexcept {
    if (this != &o) {
      release();
      p_ = o.p_, n_ = o.n_;
      o.p_ = nullptr, o.n_ = 0;
    }
    return *this;
  }
  void allocate(std::size_t n) {
    release();
    if (n == 0) return;
    void* v = nullptr;
    if constexpr (M == Memory::Device)
      PT_CUDA(cudaMalloc(&v, sizeof(T) * n));
    else
      PT_CUDA(cudaMallocHost(&v, sizeof(T) * n));
    p_ = static_cast<T*>(v), n_ = n;
  }
  // A device buffer holding a copy of host[0, n) (synchronous).
  static Buffer from_host(const T* host, std::size_t n) {
    Buffer b(n);
    if (n) PT_CUDA(cudaMemcpy(b.p_, host, sizeof(T) * n, cudaMemcpyHostToDevice));
    return b;
  }
  void zero() {
    if (n_) PT_CUDA(cudaMemset(p_, 0, sizeof(T) * n_));
  }
  T* get() const { return p_; }
  T& operator[](std::size_t i) const { return p_[i]; }  // pinned host memory only
  std::size_t size() const { return n_; }
  explicit operator bool() const { return p_ != nullptr; }

 private:
  void release() {
    if (!p_) return;
    if constexpr (M == Memory::Device)
      cudaFree(p_);
    else
      cudaFreeHost(p_);
    p_ = nullptr, n_ = 0;
  }
  T* p_ = nullptr;
  std::size_t n_ = 0;
};
template <class T>
using PinnedBuffer = Buffer<T, Memory::Pinned>;

// Copies between large host arrays in pageable memory (the host's std::vector fields: u, T, the
// bond bits, the damage) and the device through one pinned buffer: the DMA runs at the pinned rate
// and the host side is a copy on the host's threads (core/copy_threads.hpp). From pageable memory
// the driver stages each copy itself, on one thread (session 22, 405,000 nodes: the failure round's
// bond bits and damage came back at about 9 GB/s). The same bytes arrive; only the route differs.
// Copies under 1 MiB go directly. Not thread-safe: one per DeviceMechanics, used in its stream's order.
class PinnedStaging {
 public:
  PinnedStaging() = default;
  ~PinnedStaging();
  PinnedStaging(const PinnedStaging&) = delete;
  PinnedStaging& operator=(const PinnedStaging&) = delete;
  // host -> device, queued in stream s like a cudaMemcpyAsync (kernels queued after it in s see
  // the data). Returns once the host data is in the staging buffer; the buffer's next use waits
  // for this DMA.
  void to_device(void* dev, const void* host, std::size_t bytes, cudaStream_t s);
  // device -> host: waits for s (all work queued in it), then the data is in `host`.
  void to_host(void* host, const void* dev, std::size_t bytes, cudaStream_t s);

 private:
  void reserve(std::size_t bytes);  // waits for the buffer's last DMA, grows it if needed
  Buffer<unsigned char, Memory::Pinned> buf_;
  cudaEvent_t done_ = nullptr;  // recorded after each to_device's DMA
  bool pending_ = false;
};

// A device array copied back to a host array that already holds its previous copy: only the 32-bit
// words that changed since then travel (session 23: at 405,000 nodes the failure round's bond bits,
// 6.5 MB, and damage, 3.2 MB, came back whole in every step that broke bonds, for the few hundred
// words of the bonds that broke). The device keeps a copy of what the host holds (the shadow); a kernel
// compares the array with it, updates it and lists the changed words (index and value), and the host
// writes those into its array. The same bytes arrive as with a whole copy, in whatever order the list
// has them (each word once). A whole copy instead when the host's array is not the last one this
// object wrote (host_current false, another array or size: the first copy, a resume, the host changed
// it itself) or when more than a sixteenth of the words changed. One per array, in its stream's order:
// whatever changes the device array must be queued in the same stream (or done before to_host is called).
class ChangedCopy {
 public:
  ChangedCopy() = default;
  ChangedCopy(const ChangedCopy&) = delete;
  ChangedCopy& operator=(const ChangedCopy&) = delete;
  // dev[0, bytes) into host (bytes a multiple of 4); waits for s. host_current: the caller knows that
  // host holds exactly what this object's last to_host (or host_sent) left there.
  void to_host(void* host, const void* dev, std::size_t bytes, bool host_current, cudaStream_t s,
               PinnedStaging& staging);
  // The host array was just copied to dev (queued in s): it is what the host holds.
  void host_sent(const void* host, const void* dev, std::size_t bytes, cudaStream_t s);
  // Words that travelled in the last to_host (all of them for a whole copy).
  std::size_t last_words() const { return last_; }

 private:
  void whole(void* host, const void* dev, std::size_t bytes, cudaStream_t s, PinnedStaging& staging);
  Buffer<std::uint32_t> shadow_, idx_, val_;
  Buffer<unsigned int> count_;
  Buffer<std::uint32_t, Memory::Pinned> idx_h_, val_h_;
  Buffer<unsigned int, Memory::Pinned> count_h_;
  const void* host_ = nullptr;  // the host array the shadow mirrors (null: none); its length: shadow_'s
  std::size_t last_ = 0;
};

// A CUDA stream owned like a buffer.
class Stream {
 public:
  Stream() { PT_CUDA(cudaStreamCreateWithFlags(&s_, cudaStreamNonBlocking)); }
  ~Stream() {
    if (s_) cudaStreamDestroy(s_);
  }
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;
  operator cudaStream_t() const { return s_; }

 private:
  cudaStream_t s_ = nullptr;
};

// Everything Algorithm 1 keeps between kernels lives here, on the device, so
// that the line search runs without the host (tiny epilogues update it).
struct NcgState {
  // constants of the solve
  double tol2, ls_tol2, sigma0, blowup_factor, blowup;
  long long max_iterations, max_ls, n_reset;
  int reuse_first_eta;
  // Algorithm 1 scalars, as the CPU solver keeps them (ncg_steps.hpp)
  ncg::LineSearch ls;
  ncg::CgScalars cg;
  double dd, rd;  // d.d (line 11) and r.d (the reused first eta) from the last d update
  long long ls_rounds_last;
  int active;     // CG loop still running
  int ls_active;  // secant loop still running
  int do_axpy;    // the round just computed a finite alpha: u += alpha d
  int first;      // first secant step of this line search
  int status;     // ncg::Status: 0 running, 1 converged, 2 max_iterations, 3 non_finite, 4 line_search_diverged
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
// The largest of the block's bit patterns v into *dst by one atomicMax a block (a non-negative double
// orders as its bits; 0 = +0.0 adds nothing). The max is exact in any order. Session 24's profile: a
// per-thread atomicMax on one address over 405,000 threads took 300-320 us (k_diag, k_speed_max), the
// atomics serialised at the one L2 address. Every thread of the block must call this (it synchronises).
__device__ __forceinline__ void block_max_bits(unsigned long long v, unsigned long long* dst) {
  __shared__ unsigned long long s[32];
  for (int o = 16; o > 0; o >>= 1) v = max(v, __shfl_xor_sync(0xffffffffu, v, o));
  const int lane = threadIdx.x & 31, wid = threadIdx.x >> 5, nwarp = (blockDim.x + 31) >> 5;
  if (lane == 0) s[wid] = v;
  __syncthreads();
  if (threadIdx.x == 0) {
    unsigned long long m = 0;
    for (int i = 0; i < nwarp; ++i) m = max(m, s[i]);
    if (m) atomicMax(dst, m);
  }
}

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

#ifdef __CUDACC__
// The device epilogues of Algorithm 1 (single thread, device scalars): the
// steps of ncg_steps.hpp on the state, run by the last block of a force pass
// or by a one-thread kernel.
// Lines 17-21 of Algorithm 1 for one secant step with eta = F(u).d.
__device__ inline void ls_round(NcgState* st, double eta) {
  st->do_axpy = 0;
  if (!(st->active && !st->stalled && st->ls_active)) return;
  st->first = 0;
  const int status = ncg::secant_step(st->ls, eta);  // lines 17, 19, 20
  if (status != ncg::kRunning) {
    ++st->cg.iterations;
    st->status = status;
    st->active = 0;
    st->ls_active = 0;
    return;
  }
  st->do_axpy = 1;                                                                  // line 18 (next kernel)
  st->ls_active = ncg::line_search_continues(st->ls, st->max_ls, st->dd, st->ls_tol2);  // line 21
}

// Lines 22-33 after r = F(u) with r.r and r.s fused into the pass.
__device__ inline void end_iteration(NcgState* st, double rr, double rs) {
  const int status = ncg::end_iteration(st->cg, rr, rs, st->n_reset, st->blowup, st->max_iterations, st->tol2);
  st->ls_rounds_last = st->ls.i_ls;
  if (status != ncg::kRunning) st->status = status, st->active = 0;
}

// Lines 4-9: r = F(u_0), d = s = r, delta_new = r.r.
__device__ inline void init_solve(NcgState* st, double rr) {
  st->cg.dnew = rr;
  const int status = ncg::start_status(rr, st->max_iterations, st->tol2);
  st->status = status;
  st->active = status == ncg::kRunning;
  if (status == ncg::kNonFinite) return;
  st->blowup = ncg::blowup_bound(st->blowup_factor, rr, st->tol2);
  st->cg.reset = 1;  // d = r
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

}  // namespace peritherm::pmb::cuda

namespace peritherm {

// The device view of the pmb model (MechanicsModel::device_mechanics): what
// the GPU solvers (ncg_cuda.cu, pcg_cuda.cu) need of a model on the device,
// owned by one model instance: its stencil (the reference geometry per
// offset, in this instance's global memory, staged into shared memory by
// each block of the force pass: no stencil shared between instances), bond
// bits, fixed mask, node thermal values, reduction buffers, the Algorithm 1
// state and the stream, and the force pass on device vectors.
struct DeviceMechanics {
  using Arithmetic = pmb::cuda::Arithmetic;
  template <class T>
  using Buffer = pmb::cuda::Buffer<T>;

  int N = 0, nx = 0, K = 0, W = 0, nw = 0;
  std::uint32_t lastmask = 0;
  Arithmetic arith = Arithmetic::Fp64;
  pmb::bond::Thermal thermal;
  // per node
  Buffer<double> node_d;  // N: the node thermal value of Ieee (T) or Fast (phi) (bond_law.hpp)
  Buffer<float> node_f;   // N: the same of Fp32 (theta)
  Buffer<std::uint8_t> fixed;
  Buffer<std::uint32_t> words;
  // The stencil of this instance: K shifts, and the reference geometry as
  // 5K reals (xi_x, xi_y, 1/|xi|, |xi|, coef; bond::Geometry) in FP64 and in FP32.
  Buffer<int> shift;
  Buffer<double> geom_d;
  Buffer<float> geom_f;
  // The linearised bond stiffness A e e^T per offset (the model's
  // linear_bond_stiffness, the CPU's values): 3K doubles xx, xy, yy (the GPU
  // linear_pcg's matrix-free K, pcg_cuda.cu).
  Buffer<double> lin;
  // The force offsets' grid displacements di, dj (K each): the GPU multigrid's
  // aggregates (gmg_cuda.cu) find a bond's far node's aggregate from them.
  Buffer<int> di, dj;
  Buffer<double> partials;  // 2 per block of any reduction kernel: partial_blocks pairs
  int partial_blocks = 0;   // capacity of partials, in blocks (>= blocks() and vec_blocks())
  Buffer<unsigned long long> evals;
  Buffer<double> out;               // kStore results (2)
  Buffer<pmb::cuda::NcgState> st;   // Algorithm 1 state (ncg_cuda.cu)
  unsigned int* ticket = nullptr;   // = &st->ticket (not a separate allocation)
  // device staging for the host-vector API
  Buffer<double> du, dF, dd;
  pmb::cuda::Stream stream;
  // the large host <-> device copies of the step cycle (T, bits, u, damage) go through it
  pmb::cuda::PinnedStaging staging;
  // The host's bits into the device's (queued in the stream), which then are that version of them.
  void words_from_host(const std::uint32_t* host, std::size_t nwords, std::uint64_t version);
  // The device's bits into the host's BondState (a new host version, which the device bits then are):
  // only the words that changed since the host's were the device's (words_back), else all of them.
  void words_to_host(BondState& bonds);
  pmb::cuda::ChangedCopy words_back;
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

  // c: the model's spring constant (Eq. 8), alpha its thermal expansion;
  // stiffness: its linearised bond stiffness (the CPU model's values).
  DeviceMechanics(const Grid& g, const Stencil& s, double c, double alpha, Arithmetic a,
                  const LinearBondStiffness& stiffness);
  // bonds_version: BondState::version() of the host bits (0: unknown, always
  // copied). The bits are copied only when the device does not hold that
  // version of these host bits already (words_host, words_version below).
  void prepare(const double* T_host, const std::uint32_t* words_host, std::size_t nwords, const std::uint8_t* fixed_host,
               double T_ref, std::uint64_t bonds_version = 0);

  // --- the resident step fields (issue 15; DeviceStep, step_cuda.cu) ---
  // Which host bits the device bits equal: the host array and its
  // BondState::version. Set by prepare (after a copy) and by whoever changes
  // the device bits and refreshes the host from them (DeviceStep::bonds_to_host).
  const std::uint32_t* words_host = nullptr;
  std::uint64_t words_version = 0;
  // The temperature itself (K) on the device, exactly the host's: the
  // criteria need T, and the Fast / Fp32 node values are not T (they are
  // computed from it on the device). Copied by every prepare since session 18
  // (the Ieee node value is T: no second copy); the device step copies it
  // itself when T was set after a prepare (step_cuda.cu, !T_prepared).
  bool T_prepared = false;  // prepare copied this step's T (or node_d is T)
  Buffer<double> T;
  const double* T_device() const { return arith == Arithmetic::Fp64Ieee ? node_d.get() : T.get(); }
  // The last solve's u on the device (2N), and the host array the solver
  // copied it into; null when it is not current (prepare clears it: a step
  // or a re-solve begins). The GPU solvers call keep_solution where they
  // copy u back to the host, so that the failure round needs no copy of u.
  Buffer<double> u_solved;
  const double* u_solved_for = nullptr;
  // wait: synchronise the stream after the copy (for a solver that frees d_u
  // right after); false where d_u outlives it (verlet's device loop).
  void keep_solution(const double* d_u, const double* host_u, bool wait = true);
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
  void launch_force(const double* u, double* F, const double* d, pmb::cuda::ForceMode mode,
                    pmb::cuda::Epilogue epi, pmb::cuda::Guard guard = pmb::cuda::kAlways);

 private:
  void upload_stencil(const Grid& g, const Stencil& s, double c, const LinearBondStiffness& stiffness);
  void allocate_state();
};

// The fields of a failure round on the device (run/plugin.hpp), what a
// criterion's device implementation reads: the model's device view (bond
// bits `words`, stencil `shift` / `geom_d`, N, nx, K, W, nw, stream) and the
// resident fields, [x | y] layout as the host's Fields.
struct DeviceFields {
  DeviceMechanics* dev = nullptr;
  const double* u = nullptr;       // 2N: this round's solution
  const double* u_prev = nullptr;  // 2N: the previous step's
  const double* v = nullptr;       // 2N: u - u_prev
  const double* T = nullptr;       // N: temperature (K)
  const double* damage = nullptr;  // N: Eq. 11 of the current bits
  int ny = 0;
  double T_ref = 0;  // stress-free temperature (K)
  StepInfo step;
};

// The model's DeviceStep (step_cuda.cu): see run/plugin.hpp.
class CudaDeviceStep final : public DeviceStep {
 public:
  CudaDeviceStep(DeviceMechanics& dev, const Grid& g, const Stencil& s);
  void begin_round(const RunState& state) override;
  void update_damage() override;
  void bonds_to_host(BondState& bonds) override;
  void damage_to_host(std::span<double> damage, bool host_current) override;
  void velocity_to_host(std::span<double> velocity) override;
  void end_step() override;
  void host_fields_changed() override;
  DeviceFields& fields() override { return f_; }

 private:
  DeviceMechanics& dev_;
  int ny_;
  pmb::cuda::Buffer<int> di_, dj_;  // K force offsets (Eq. 11)
  pmb::cuda::Buffer<double> vf_;    // their HHB volume factors
  pmb::cuda::Buffer<double> u_prev_, v_, damage_;
  pmb::cuda::ChangedCopy damage_back_;  // damage_ to the host: the changed words only
  bool u_prev_valid_ = false;  // u_prev_ holds the previous step's u (end_step)
  bool round_begun_ = false;
  DeviceFields f_;
};

}  // namespace peritherm
