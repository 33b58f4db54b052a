// The GPU geometric multigrid (gmg_cuda.cuh; the method in ../gmg_law.hpp).
// Each kernel is a thread per node, aggregate or coarse block calling the
// gmg_law function the CPU twin (plugins/solver_linear/gmg.cpp) calls in the
// same place of the same sequence.
#include "gmg_cuda.cuh"

#include <algorithm>
#include <cstdlib>
#include <string>

#include "core/error.hpp"

namespace peritherm::pmb::cuda {

using namespace pmb::gmg;

namespace {

constexpr int kB = 256;
int blocks(long long n) { return static_cast<int>((n + kB - 1) / kB); }
__device__ __forceinline__ bool skip(const int* active) { return active && !*active; }

__global__ void k_inverse2(long long N, const double* dg, const std::uint8_t* mask, double* inv) {
  const long long n = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (n >= N) return;
  inverse2(dg[3 * n], dg[3 * n + 1], dg[3 * n + 2], mask[n], mask[n + N], inv + 3 * n);
}
__global__ void k_basis_fine(long long nc, int cnx, int a, int nx, int ny, const std::uint8_t* mask, double* RJ,
                             double* P0) {
  const long long J = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (J >= nc) return;
  basis_fine(static_cast<int>(J % cnx), static_cast<int>(J / cnx), a, nx, ny, mask, RJ + 9 * J, P0);
}
__global__ void k_basis_coarse(long long nc, int cnx, int a, int s, int nxl, int nyl, const double* Rl, double* RJ,
                               double* Pl) {
  const long long J = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (J >= nc) return;
  basis_coarse(static_cast<int>(J % cnx), static_cast<int>(J / cnx), a, s, nxl, nyl, Rl, RJ + 9 * J, Pl);
}
// one thread per coarse block (J, b); fine: level 1 from the bonds, else from level l's operator
template <bool Fine>
__global__ void k_galerkin(FineOp f, CoarseOp c, const double* P, int a, int cnx, int cny, int r, const double* RJ,
                           double* A) {
  const int w = 2 * r + 1, nb = w * w;
  const long long t = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (t >= static_cast<long long>(cnx) * cny * nb) return;
  const long long J = t / nb;
  const int b = static_cast<int>(t % nb), bi = b % w - r, bj = b / w - r;
  const int Ji = static_cast<int>(J % cnx), Jj = static_cast<int>(J / cnx);
  double out[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  if (Ji + bi >= 0 && Ji + bi < cnx && Jj + bj >= 0 && Jj + bj < cny) {
    if constexpr (Fine)
      galerkin_fine(f, P, a, Ji, Jj, bi, bj, out);
    else
      galerkin_coarse(c, P, a, Ji, Jj, bi, bj, out);
    if (bi == 0 && bj == 0) decouple(RJ + 9 * J, out);
  }
  for (int i = 0; i < 9; ++i) A[9 * t + i] = out[i];
}
__global__ void k_inverse3(long long nc, int nb, const double* A, double* inv) {
  const long long J = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (J >= nc) return;
  inverse3(A + 9 * (J * nb + (nb - 1) / 2), inv + 9 * J);
}

// --- the cycle ---
__global__ void k_first0(const int* active, long long N, const double* inv, double om, const double* b, double* x) {
  if (skip(active)) return;
  const long long n = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (n >= N) return;
  fine_first(inv + 3 * n, om, b[n], b[n + N], x[n], x[n + N]);
}
// Level 0's residual and smoother, a thread a node, the force offsets' stiffness and shifts staged in
// shared memory (fine_shared bytes: the same values from another address, as k_matvec). Two lanes a node,
// a row each (the same numbers), were slower on an H200 (session 25 call 2: Fig. 5c +1.7 s, fig13 +4.6 s):
// each lane walks the node's bonds and loads their displacements again.
std::size_t fine_shared(int K) { return sizeof(double) * 3 * K + sizeof(int) * K; }
__device__ __forceinline__ FineOp stage_fine(const FineOp& f, double* sh) {
  int* shift = reinterpret_cast<int*>(sh + 3 * f.K);
  for (int i = threadIdx.x; i < 3 * f.K; i += blockDim.x) sh[i] = f.lin[i];
  for (int i = threadIdx.x; i < f.K; i += blockDim.x) shift[i] = f.shift[i];
  __syncthreads();
  FineOp g = f;
  g.lin = sh, g.shift = shift;
  return g;
}
__global__ void __launch_bounds__(kB) k_sweep0(const int* active, FineOp f, const double* inv, double om,
                                               const double* x, const double* b, double* y) {
  if (skip(active)) return;  // grid-uniform
  extern __shared__ double sh[];
  const FineOp g = stage_fine(f, sh);
  const long long N = static_cast<long long>(f.nx) * f.ny;
  const long long n = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (n >= N) return;
  double rx, ry;
  fine_residual(g, n, x, b, rx, ry);
  fine_smooth(inv + 3 * n, om, rx, ry, x[n], x[n + N], y[n], y[n + N]);
}
__global__ void __launch_bounds__(kB) k_resid0(const int* active, FineOp f, const double* x, const double* b,
                                               double* r) {
  if (skip(active)) return;
  extern __shared__ double sh[];
  const FineOp g = stage_fine(f, sh);
  const long long N = static_cast<long long>(f.nx) * f.ny;
  const long long n = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (n >= N) return;
  fine_residual(g, n, x, b, r[n], r[n + N]);
}
__global__ void k_prolong0(const int* active, long long N, int a, int nx, int ny, const double* P0,
                           const std::uint8_t* mask, const double* xc, int cnx, double alpha, double* x) {
  if (skip(active)) return;
  const long long n = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (n >= N) return;
  prolong_fine(n, a, nx, ny, P0, mask, xc, cnx, alpha, x);
}
// x = Ainv b, row `row` by one warp (the lanes' partial sums added in a fixed order)
__device__ __forceinline__ void dense_row(int row, int n, const double* Ainv, const double* b, double* x) {
  const int lane = threadIdx.x & 31;
  double v = 0;
  for (int j = lane; j < n; j += 32) v += Ainv[static_cast<long long>(row) * n + j] * b[j];
  for (int o = 16; o > 0; o >>= 1) v += __shfl_down_sync(0xffffffffu, v, o);
  if (lane == 0) x[row] = v;
}

// Levels >= 1: a thread a row, row k of a level being dof k % 3 of node (or aggregate) k / 3: the rows are
// independent sums in the CPU twin's order (gmg_law.hpp's *_row functions), so the same numbers as a thread
// a node, with three times the threads. At 67,500 nodes (Fig. 5c) level 1 has 7,500 nodes, 30 blocks of a
// thread a node for 132 multiprocessors: its residual and smoother took 15-16 us each for 13.5 MB of
// operator (ncu, H100, session 24 call 3). The steps of row k below serve the per-level kernels (k the
// thread's index; kC a multiple of 3, so a node's three rows share a block) and the one-block tail (k_tail:
// a loop over the rows).
constexpr int kC = 96;
int cblocks(long long nodes) { return static_cast<int>((3 * nodes + kC - 1) / kC); }
__device__ __forceinline__ long long row_index() { return blockIdx.x * static_cast<long long>(kC) + threadIdx.x; }

__device__ __forceinline__ void first_row(long long k, const double* inv, double om, const double* b, double* x) {
  x[k] = coarse_first_row(inv + 9 * (k / 3), static_cast<int>(k % 3), om, b + 3 * (k / 3));
}
__device__ __forceinline__ double resid_row(const CoarseOp& c, long long k, const double* x, const double* b) {
  return coarse_residual_row(c, k / 3, static_cast<int>(k % 3), x, b);
}
// y_k from x_k and the node's three residual rows r3
__device__ __forceinline__ void smooth_row(long long k, const double* inv, double om, const double* x,
                                          const double* r3, double* y) {
  y[k] = coarse_smooth_row(inv + 9 * (k / 3), static_cast<int>(k % 3), om, x[k], r3[0], r3[1], r3[2]);
}
// row k of rc: component k % 3 of aggregate k / 3 of the next level (cnx aggregates a row)
__device__ __forceinline__ void restrict_row(long long k, int cnx, int a, int nxl, int nyl, const double* Pl,
                                            const double* r, double* rc) {
  const long long J = k / 3;
  rc[k] = restrict_coarse_row(static_cast<int>(J % cnx), static_cast<int>(J / cnx), a, nxl, nyl, Pl, r,
                              static_cast<int>(k % 3));
}
__device__ __forceinline__ void prolong_row(long long k, int a, int nxl, const double* Pl, const double* xc, int cnx,
                                           double alpha, double* x) {
  prolong_coarse_row(k / 3, static_cast<int>(k % 3), a, nxl, Pl, xc, cnx, alpha, x);
}

__global__ void __launch_bounds__(kC) k_firstc(const int* active, long long nodes, const double* inv, double om,
                                               const double* b, double* x) {
  if (skip(active)) return;
  const long long k = row_index();
  if (k < 3 * nodes) first_row(k, inv, om, b, x);
}
// each thread its row of r, then its row of y from the node's three (shared memory)
__global__ void __launch_bounds__(kC) k_sweepc(const int* active, CoarseOp c, const double* inv, double om,
                                               const double* x, const double* b, double* y) {
  if (skip(active)) return;  // block-uniform
  __shared__ double rs[kC];
  const long long k = row_index(), rows = 3 * static_cast<long long>(c.nx) * c.ny;
  rs[threadIdx.x] = k < rows ? resid_row(c, k, x, b) : 0.0;
  __syncthreads();
  if (k < rows) smooth_row(k, inv, om, x, rs + (threadIdx.x - k % 3), y);
}
__global__ void __launch_bounds__(kC) k_residc(const int* active, CoarseOp c, const double* x, const double* b,
                                               double* r) {
  if (skip(active)) return;
  const long long k = row_index();
  if (k < 3 * static_cast<long long>(c.nx) * c.ny) r[k] = resid_row(c, k, x, b);
}
__global__ void __launch_bounds__(kC) k_restrict0(const int* active, long long nc, int cnx, int a, int nx, int ny,
                                                  const double* P0, const double* r, double* rc) {
  if (skip(active)) return;
  const long long k = row_index(), J = k / 3;
  if (k < 3 * nc)
    rc[k] = restrict_fine_row(static_cast<int>(J % cnx), static_cast<int>(J / cnx), a, nx, ny, P0, r,
                              static_cast<int>(k % 3));
}
__global__ void __launch_bounds__(kC) k_restrictc(const int* active, long long nc, int cnx, int a, int nxl, int nyl,
                                                  const double* Pl, const double* r, double* rc) {
  if (skip(active)) return;
  const long long k = row_index();
  if (k < 3 * nc) restrict_row(k, cnx, a, nxl, nyl, Pl, r, rc);
}
__global__ void __launch_bounds__(kC) k_prolongc(const int* active, long long nodes, int a, int nxl, const double* Pl,
                                                 const double* xc, int cnx, double alpha, double* x) {
  if (skip(active)) return;
  const long long k = row_index();
  if (k < 3 * nodes) prolong_row(k, a, nxl, Pl, xc, cnx, alpha, x);
}
// x = Ainv b, one warp per row
__global__ void k_dense(const int* active, int n, const double* Ainv, const double* b, double* x) {
  if (skip(active)) return;
  const int row = (blockIdx.x * blockDim.x + threadIdx.x) / 32;
  if (row >= n) return;
  dense_row(row, n, Ainv, b, x);
}
__global__ void k_copy(const int* active, long long n, const double* a, double* b) {
  if (skip(active)) return;
  const long long i = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (i < n) b[i] = a[i];
}
__global__ void k_axpy1(const int* active, long long n, const double* a, double* b) {  // b += a
  if (skip(active)) return;
  const long long i = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x;
  if (i < n) b[i] += a[i];
}

// --- the cycle's tail in one block (session 24) ---
// The levels of at most tail_nodes nodes, the coarsest included, cost a launch each per kernel (five a
// level) for a few hundred nodes: at 67,500 nodes (Fig. 5c) the two smallest levels and the dense solve
// took 69 of the 187 us of a V-cycle PCG iteration (ncu, H100, session 24 call 3). k_tail runs their
// part of the cycle as one kernel: CudaGmg's constructor writes the steps that CudaGmg::cycle would
// launch for them, in the same order and on the same buffers (emit_tail), as a list of TailOps; the
// block's threads run each step as a loop over the level's nodes calling the same node functions,
// with a __syncthreads between steps: the same numbers, bit for bit (parity test "cuda gmg's one-block
// tail ..."). A list, not a recursion: a recursive device cycle needed 528 + 336 bytes of stack a level
// (ptxas), past the 1 kB default, and overran it (illegal address, session 24 call 4). Only the smallest
// levels gain (calls 5-6, Fig. 5c on an H100): one SM reads the 850-node level's 1.5 MB operator slower
// than the four blocks of its own kernels did (tail_nodes 1024: +0.4 s), while the 102- and 12-node
// levels cost launches only (tail_nodes 128, the default: -0.33 s).
constexpr int kTailThreads = 1024, kTailNodes = 1024;  // kTailNodes: gmg_tail's largest value

// The block's threads run a step as a loop over the level's rows with the per-level kernels' row steps
// (first_row, ...); a sweep's residual rows wait in shared memory for the node's three.
__global__ void __launch_bounds__(kTailThreads) k_tail(const int* active, const TailOp* ops, int nops, int a,
                                                       double om, double scale, const double* coarse_inv) {
  if (skip(active)) return;  // block-uniform
  __shared__ double rs[3 * kTailNodes];
  for (int i = 0; i < nops; ++i) {
    const TailOp o = ops[i];
    const long long nodes = static_cast<long long>(o.nx) * o.ny, rows = 3 * nodes;
    const CoarseOp co{o.nx, o.ny, o.r, o.A};
    switch (o.kind) {
      case TailOp::First:
        for (long long k = threadIdx.x; k < rows; k += blockDim.x) first_row(k, o.inv, om, o.b, o.out);
        break;
      case TailOp::Sweep:
        for (long long k = threadIdx.x; k < rows; k += blockDim.x) rs[k] = resid_row(co, k, o.in, o.b);
        __syncthreads();
        for (long long k = threadIdx.x; k < rows; k += blockDim.x)
          smooth_row(k, o.inv, om, o.in, rs + 3 * (k / 3), o.out);
        break;
      case TailOp::Resid:
        for (long long k = threadIdx.x; k < rows; k += blockDim.x) o.out[k] = resid_row(co, k, o.in, o.b);
        break;
      case TailOp::Restrict:
        for (long long k = threadIdx.x; k < 3 * static_cast<long long>(o.cnx) * o.cny; k += blockDim.x)
          restrict_row(k, o.cnx, a, o.nx, o.ny, o.P, o.in, o.out);
        break;
      case TailOp::Prolong:
        for (long long k = threadIdx.x; k < rows; k += blockDim.x)
          prolong_row(k, a, o.nx, o.P, o.in, o.cnx, scale, o.out);
        break;
      case TailOp::Dense: {
        const int n = static_cast<int>(rows);
        for (int row = threadIdx.x / 32; row < n; row += blockDim.x / 32) dense_row(row, n, coarse_inv, o.b, o.out);
        break;
      }
      case TailOp::Copy:
        for (long long k = threadIdx.x; k < rows; k += blockDim.x) o.out[k] = o.in[k];
        break;
      case TailOp::Axpy:
        for (long long k = threadIdx.x; k < rows; k += blockDim.x) o.out[k] += o.in[k];
        break;
    }
    __syncthreads();
  }
}

}  // namespace

CudaGmg::CudaGmg(const DeviceMechanics& dev, GmgDeviceOptions o) : dev_(dev), o_(o) {
  if (!(o_.aggregate >= 2 && o_.smoothing >= 1 && o_.omega > 0 && o_.omega < 1 && o_.scale > 0 && o_.max_coarse >= 1 &&
        (o_.cycle == 1 || o_.cycle == 2)))
    throw RunError("linear_pcg (cuda): bad gmg options");
  if (o_.tail_nodes > kTailNodes)
    throw RunError("linear_pcg (cuda): gmg_tail " + std::to_string(o_.tail_nodes) + " is above the one-block tail's " +
                   std::to_string(kTailNodes) + " nodes");
  if (fine_shared(dev.K) > 48 * 1024)
    throw RunError("linear_pcg (cuda): gmg's fine level needs " + std::to_string(fine_shared(dev.K)) +
                   " bytes of shared memory for " + std::to_string(dev.K) + " force offsets (at most 49152)");
  ny_ = dev.N / dev.nx;
  std::vector<int> di(dev.K), dj(dev.K);
  PT_CUDA(cudaMemcpy(di.data(), dev.di.get(), sizeof(int) * dev.K, cudaMemcpyDeviceToHost));
  PT_CUDA(cudaMemcpy(dj.data(), dev.dj.get(), sizeof(int) * dev.K, cudaMemcpyDeviceToHost));
  int r0 = 0;
  for (int k = 0; k < dev.K; ++k) r0 = std::max({r0, std::abs(di[k]), std::abs(dj[k])});
  shape_ = plan(dev.nx, ny_, o_.aggregate, r0, o_.max_coarse);
  const int L = static_cast<int>(shape_.size());
  lv_.resize(static_cast<std::size_t>(L));
  const std::size_t N = static_cast<std::size_t>(dev.N);
  inv0_.allocate(3 * N);
  tmp0_.allocate(2 * N);
  r0_.allocate(2 * N);
  for (int l = 0; l < L; ++l) {
    const std::size_t nodes = static_cast<std::size_t>(shape_[l].nx) * shape_[l].ny;
    Level& V = lv_[l];
    if (l + 1 < L) V.P.allocate((l == 0 ? 6 : 9) * nodes);
    if (l == 0) continue;
    V.R.allocate(9 * nodes);
    V.A.allocate(9 * nodes * static_cast<std::size_t>(blocks_of(shape_[l].r)));
    V.inv.allocate(9 * nodes);
    for (Buffer<double>* b : {&V.b, &V.x, &V.y, &V.r, &V.w}) b->allocate(3 * nodes);
  }
  // the tail: the levels from the first of at most tail_nodes nodes to the coarsest (never level 0)
  tail_first_ = L;
  if (o_.tail_nodes > 0)
    for (int l = L - 1; l >= 1 && static_cast<long long>(shape_[l].nx) * shape_[l].ny <= o_.tail_nodes; --l)
      tail_first_ = l;
  if (tail_first_ < L) {
    std::vector<TailOp> ops;
    tail_result_ = emit_tail(tail_first_, ops);  // where cycle(tail_first_) would leave x
    tail_ops_ = Buffer<TailOp>::from_host(ops.data(), ops.size());
  }
}

// The steps cycle(l) launches for a level l >= 1 and those below it, as TailOps (k_tail): the same
// sequence, buffers and pointer swaps; returns where x ends.
double* CudaGmg::emit_tail(int l, std::vector<TailOp>& ops) {
  const int last = levels() - 1;
  Level& V = lv_[l];
  double* x = V.x.get();
  double* y = V.y.get();
  const double* b = V.b.get();
  // a step on level m's shape and operators (cnx, cny: the next level's, for restrict and prolong)
  auto step = [&](int m, TailOp::Kind k, const double* in, const double* rhs, double* out) {
    TailOp o;
    o.kind = k, o.nx = shape_[m].nx, o.ny = shape_[m].ny, o.r = shape_[m].r;
    if (m < last) o.cnx = shape_[m + 1].nx, o.cny = shape_[m + 1].ny;
    o.A = lv_[m].A.get(), o.inv = lv_[m].inv.get(), o.P = lv_[m].P.get();
    o.in = in, o.b = rhs, o.out = out;
    ops.push_back(o);
  };
  auto op = [&](TailOp::Kind k, const double* in, const double* rhs, double* out) { step(l, k, in, rhs, out); };
  if (l == last) {
    op(TailOp::Dense, nullptr, b, x);
    return x;
  }
  Level& C = lv_[l + 1];
  auto sweep = [&]() {
    op(TailOp::Sweep, x, b, y);
    std::swap(x, y);
  };
  op(TailOp::First, nullptr, b, x);
  for (int k = 1; k < o_.smoothing; ++k) sweep();
  op(TailOp::Resid, x, b, V.r.get());
  op(TailOp::Restrict, V.r.get(), nullptr, C.b.get());
  double* xc = emit_tail(l + 1, ops);
  if (o_.cycle == 2 && l + 1 < last) {  // W: the second coarse correction, as cycle(), on level l + 1
    step(l + 1, TailOp::Copy, xc, nullptr, C.w.get());
    step(l + 1, TailOp::Resid, xc, C.b.get(), C.r.get());
    step(l + 1, TailOp::Copy, C.r.get(), nullptr, C.b.get());
    const double* x2 = emit_tail(l + 1, ops);
    step(l + 1, TailOp::Axpy, x2, nullptr, C.w.get());
    xc = C.w.get();
  }
  op(TailOp::Prolong, xc, nullptr, x);
  for (int k = 0; k < o_.smoothing; ++k) sweep();
  return x;
}

FineOp CudaGmg::fine_op() const {
  FineOp f;
  f.nx = dev_.nx, f.ny = ny_, f.K = dev_.K, f.W = dev_.W, f.nw = dev_.nw, f.lastmask = dev_.lastmask;
  f.words = dev_.words.get(), f.shift = dev_.shift.get(), f.di = dev_.di.get(), f.dj = dev_.dj.get();
  f.lin = dev_.lin.get(), f.dg = dg_, f.mask = mask_;
  return f;
}
CoarseOp CudaGmg::coarse_op(int l) const { return {shape_[l].nx, shape_[l].ny, shape_[l].r, lv_[l].A.get()}; }

void CudaGmg::refresh(const double* dg, const std::uint8_t* mask, cudaStream_t s) {
  dg_ = dg, mask_ = mask;
  k_inverse2<<<blocks(dev_.N), kB, 0, s>>>(dev_.N, dg, mask, inv0_.get());
  PT_CUDA(cudaGetLastError());
}

void CudaGmg::build(const double* dg, const std::uint8_t* mask, cudaStream_t s) {
  refresh(dg, mask, s);
  const int L = levels(), a = o_.aggregate;
  const FineOp fo = fine_op();
  for (int l = 0; l + 1 < L; ++l) {
    const LevelShape &fs = shape_[l], &cs = shape_[l + 1];
    const long long nc = static_cast<long long>(cs.nx) * cs.ny;
    Level &F = lv_[l], &C = lv_[l + 1];
    if (l == 0)
      k_basis_fine<<<blocks(nc), kB, 0, s>>>(nc, cs.nx, a, fs.nx, fs.ny, mask, C.R.get(), F.P.get());
    else
      k_basis_coarse<<<blocks(nc), kB, 0, s>>>(nc, cs.nx, a, fs.s, fs.nx, fs.ny, F.R.get(), C.R.get(), F.P.get());
    const int nb = blocks_of(cs.r);
    if (l == 0)
      k_galerkin<true><<<blocks(nc * nb), kB, 0, s>>>(fo, CoarseOp{}, F.P.get(), a, cs.nx, cs.ny, cs.r, C.R.get(),
                                                      C.A.get());
    else
      k_galerkin<false><<<blocks(nc * nb), kB, 0, s>>>(fo, coarse_op(l), F.P.get(), a, cs.nx, cs.ny, cs.r, C.R.get(),
                                                       C.A.get());
    k_inverse3<<<blocks(nc), kB, 0, s>>>(nc, nb, C.A.get(), C.inv.get());
    PT_CUDA(cudaGetLastError());
  }
  // the coarsest level's dense inverse: on the host, the CPU twin's function
  const LevelShape& cs = shape_[L - 1];
  const std::size_t nA = lv_[L - 1].A.size();
  std::vector<double> A(nA);
  PT_CUDA(cudaMemcpyAsync(A.data(), lv_[L - 1].A.get(), sizeof(double) * nA, cudaMemcpyDeviceToHost, s));
  PT_CUDA(cudaStreamSynchronize(s));
  if (!coarsest_moved(coarse_A_, A.data(), A.size())) return;  // the previous inverse still fits (gmg.cpp alike)
  const std::vector<double> inv = coarsest_inverse(CoarseOp{cs.nx, cs.ny, cs.r, A.data()});
  if (coarse_inv_.size() != inv.size()) coarse_inv_.allocate(inv.size());
  PT_CUDA(cudaMemcpyAsync(coarse_inv_.get(), inv.data(), sizeof(double) * inv.size(), cudaMemcpyHostToDevice, s));
  PT_CUDA(cudaStreamSynchronize(s));
  coarse_A_ = std::move(A);
  ++coarse_inverses_;
}

double* CudaGmg::cycle(int l, const double* b0, double* x0, double* y0, const int* act, cudaStream_t s) {
  const int last = levels() - 1, a = o_.aggregate;
  const LevelShape& sh = shape_[l];
  const long long nodes = static_cast<long long>(sh.nx) * sh.ny;
  const double om = o_.omega;
  Level& V = lv_[l];
  double* x = l == 0 ? x0 : V.x.get();
  double* y = l == 0 ? y0 : V.y.get();
  const double* b = l == 0 ? b0 : V.b.get();
  if (l == tail_first_) {  // this level and those below it in one block (k_tail)
    k_tail<<<1, kTailThreads, 0, s>>>(act, tail_ops_.get(), static_cast<int>(tail_ops_.size()), a, om, o_.scale,
                                      coarse_inv_.get());
    PT_CUDA(cudaGetLastError());
    return tail_result_;
  }
  if (l == last) {
    const int n = static_cast<int>(3 * nodes);
    k_dense<<<(32 * n + kB - 1) / kB, kB, 0, s>>>(act, n, coarse_inv_.get(), b, x);
    return x;
  }
  const FineOp fo = fine_op();
  const CoarseOp co = l == 0 ? CoarseOp{} : coarse_op(l);
  auto sweep = [&]() {
    if (l == 0)
      k_sweep0<<<blocks(nodes), kB, fine_shared(fo.K), s>>>(act, fo, inv0_.get(), om, x, b, y);
    else
      k_sweepc<<<cblocks(nodes), kC, 0, s>>>(act, co, V.inv.get(), om, x, b, y);
    std::swap(x, y);
  };
  if (l == 0)
    k_first0<<<blocks(nodes), kB, 0, s>>>(act, nodes, inv0_.get(), om, b, x);
  else
    k_firstc<<<cblocks(nodes), kC, 0, s>>>(act, nodes, V.inv.get(), om, b, x);
  for (int k = 1; k < o_.smoothing; ++k) sweep();
  const LevelShape& cs = shape_[l + 1];
  const long long nc = static_cast<long long>(cs.nx) * cs.ny;
  Level& C = lv_[l + 1];
  if (l == 0) {
    k_resid0<<<blocks(nodes), kB, fine_shared(fo.K), s>>>(act, fo, x, b, r0_.get());
    k_restrict0<<<cblocks(nc), kC, 0, s>>>(act, nc, cs.nx, a, sh.nx, sh.ny, V.P.get(), r0_.get(), C.b.get());
  } else {
    k_residc<<<cblocks(nodes), kC, 0, s>>>(act, co, x, b, V.r.get());
    k_restrictc<<<cblocks(nc), kC, 0, s>>>(act, nc, cs.nx, a, sh.nx, sh.ny, V.P.get(), V.r.get(), C.b.get());
  }
  double* xc = cycle(l + 1, nullptr, nullptr, nullptr, act, s);
  if (o_.cycle == 2 && l + 1 < last) {  // W: the second coarse correction (gmg.cpp, the same steps)
    k_copy<<<blocks(3 * nc), kB, 0, s>>>(act, 3 * nc, xc, C.w.get());
    k_residc<<<cblocks(nc), kC, 0, s>>>(act, coarse_op(l + 1), xc, C.b.get(), C.r.get());
    k_copy<<<blocks(3 * nc), kB, 0, s>>>(act, 3 * nc, C.r.get(), C.b.get());
    const double* x2 = cycle(l + 1, nullptr, nullptr, nullptr, act, s);
    k_axpy1<<<blocks(3 * nc), kB, 0, s>>>(act, 3 * nc, x2, C.w.get());
    xc = C.w.get();
  }
  if (l == 0)
    k_prolong0<<<blocks(nodes), kB, 0, s>>>(act, nodes, a, sh.nx, sh.ny, V.P.get(), mask_, xc, cs.nx, o_.scale, x);
  else
    k_prolongc<<<cblocks(nodes), kC, 0, s>>>(act, nodes, a, sh.nx, V.P.get(), xc, cs.nx, o_.scale, x);
  for (int k = 0; k < o_.smoothing; ++k) sweep();
  return x;
}

void CudaGmg::enqueue_apply(const double* r, double* z, const int* active, cudaStream_t s) {
  // Level 0 starts in the scratch vector and swaps after each of its 2 nu - 1
  // sweeps (an odd number): the result lands in z.
  double* x = cycle(0, r, tmp0_.get(), z, active, s);
  if (x != z) k_copy<<<blocks(2LL * dev_.N), kB, 0, s>>>(active, 2LL * dev_.N, x, z);
  PT_CUDA(cudaGetLastError());
}

}  // namespace peritherm::pmb::cuda
