// CUDA backend of the solver `linear_pcg` (issue 7: the fast solver on the
// GPU). The same method as plugins/solver_linear/linear_pcg.cpp with the
// operator matrix_free and a (block-)Jacobi preconditioner:
//
//   per solve:   setup     2x2 diagonal blocks of K from the bond bits, the
//                          dof mask (unknown and with stiffness, as the CPU's
//                          rows) and the preconditioner's inverse blocks
//   per correction (modified Newton, at most max_corrections):
//                force     F = F(u), |F|^2 (the true PMB force, Eq. 12)
//                PCG       K du = mask F from du = 0, to |r| <= linear_rtol sqrt(tol2)
//                          (gmg on a plate with no fixed node: the rigid-body
//                          modes projected out of mask F and out of du, as the CPU)
//                update    u_keep = u; u += du; F(u), |F|^2; undo when |F| grew
//   ends at Eq. 13b (|F|^2 <= tol2, as ncg), else the GPU ncg finishes.
//
//   per PCG iteration (B = 8 of them in one CUDA graph, guarded by a device
//   flag, so the host enqueues graph k+1 before it looks at graph k):
//     matvec   q = K p (stencil over the intact bonds), p.q -> alpha   (1 pass)
//     update   x += alpha p, r -= alpha q, z = M r, r.r, r.z -> beta   (1 pass)
//     dir      p = z + beta p                                          (1 pass)
//
// Vectors live in the model's layout (u_x of node n at n, u_y at n + N); a dof
// the CPU has no row for (fixed node, no intact bond, or no stiffness in that
// direction) has mask 0 and stays 0 in r, z, p, x, q. Dot products are
// deterministic (fixed-order block sums, block_sum2_last). The summation order
// over bonds differs from the CPU's matrix-free product, so the iterates agree
// to rounding, not bit for bit (test_cuda_parity).
#include <cstddef>
#include <cuda_runtime.h>

#include <chrono>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/copy_threads.hpp"
#include "core/error.hpp"
#include "core/log.hpp"
#include "io/h5.hpp"
#include "gmg_cuda.cuh"
#include "pmb_cuda_impl.cuh"

namespace peritherm::pmb::cuda {

namespace {

struct PcgState {
  double target2;         // stop the PCG at r.r <= target2
  double rr, rz, alpha, beta;
  long long it, max_it;
  int active;             // the PCG is running
  int ok;                 // it stopped at target2
  int not_positive;       // p.q <= 0 or not finite (K singular on p: a mechanism)
  unsigned int ticket;    // of the block reductions (0 between kernels)
  unsigned long long dmax_bits;  // setup: max diagonal entry (bits of a double >= 0)
};

struct PcgArgs {
  int N, W, nw, K;
  std::uint32_t lastmask;
  const std::uint32_t* words;
  const std::uint8_t* fixed;
  const int* shift;   // K
  const double* lin;  // 3K: xx, xy, yy
  PcgState* st;
  double* partials;
};

__device__ __forceinline__ std::uint32_t bond_word(const PcgArgs& a, int n, int q) {
  std::uint32_t w = a.words[static_cast<std::size_t>(n) * a.W + q];
  return q == a.nw - 1 ? (w & a.lastmask) : w;
}

// Diagonal 2x2 blocks sum_k A e e^T over the intact bonds of each free node;
// the largest diagonal entry of a node with bonds into st->dmax_bits.
__global__ void __launch_bounds__(256) k_diag(PcgArgs a, double* dg, std::uint8_t* has_bonds) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  double xx = 0, xy = 0, yy = 0;
  bool any = false;
  if (n < a.N && !a.fixed[n]) {
    for (int q = 0; q < a.nw; ++q) {
      std::uint32_t w = bond_word(a, n, q);
      while (w) {
        const int k = 32 * q + __ffs(w) - 1;
        w &= w - 1;
        xx += a.lin[k], xy += a.lin[a.K + k], yy += a.lin[2 * a.K + k];
        any = true;
      }
    }
  }
  if (n < a.N) dg[3 * n] = xx, dg[3 * n + 1] = xy, dg[3 * n + 2] = yy, has_bonds[n] = any;
  // no early return above: every thread of the block takes part in the block's max
  block_max_bits(any ? static_cast<unsigned long long>(__double_as_longlong(fmax(xx, yy))) : 0ull, &a.st->dmax_bits);
}

// Dof mask and the preconditioner's inverse blocks (linear_pcg.cpp's setup:
// a row whose diagonal is <= 1e-14 dmax has no equation; block_jacobi falls
// back to Jacobi where the block is (near-)singular).
__global__ void __launch_bounds__(256) k_precond(PcgArgs a, const double* dg, const std::uint8_t* has_bonds,
                                                 std::uint8_t* mask, double* inv, int kind) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= a.N) return;
  const double dmax = __longlong_as_double(static_cast<long long>(a.st->dmax_bits));
  const double xx = dg[3 * n], xy = dg[3 * n + 1], yy = dg[3 * n + 2];
  const bool ax = has_bonds[n] && xx > 1e-14 * dmax, ay = has_bonds[n] && yy > 1e-14 * dmax;
  mask[n] = ax, mask[n + a.N] = ay;
  double i0 = ax ? 1.0 / xx : 0.0, i1 = 0.0, i2 = ay ? 1.0 / yy : 0.0;  // jacobi
  if (kind == CudaPcgOptions::None) i0 = ax ? 1.0 : 0.0, i2 = ay ? 1.0 : 0.0;
  if (kind == CudaPcgOptions::BlockJacobi) {
    const double det = xx * yy - xy * xy;
    if (ax && ay && det > 1e-10 * xx * yy) i0 = yy / det, i1 = -xy / det, i2 = xx / det;
  }
  inv[3 * n] = i0, inv[3 * n + 1] = i1, inv[3 * n + 2] = i2;
}

// r = mask F, x = 0, z = M r, p = z; r.r and r.z; the PCG starts unless r.r <= target2.
// inv == nullptr (gmg): r, x and r.r only; the multigrid then makes z, k_rz p and r.z.
__global__ void __launch_bounds__(256) k_start(PcgArgs a, const double* F, const std::uint8_t* mask,
                                               const double* inv, double* x, double* r, double* z, double* p) {
  const int N = a.N;
  double p0 = 0, p1 = 0;
  for (int n = blockIdx.x * blockDim.x + threadIdx.x; n < N; n += gridDim.x * blockDim.x) {
    const double rx = mask[n] ? F[n] : 0.0, ry = mask[n + N] ? F[n + N] : 0.0;
    x[n] = 0, x[n + N] = 0;
    r[n] = rx, r[n + N] = ry;
    p0 += rx * rx + ry * ry;
    if (!inv) continue;
    const double zx = inv[3 * n] * rx + inv[3 * n + 1] * ry, zy = inv[3 * n + 1] * rx + inv[3 * n + 2] * ry;
    z[n] = zx, z[n + N] = zy;
    p[n] = zx, p[n + N] = zy;
    p1 += rx * zx + ry * zy;
  }
  PcgState* st = a.st;
  block_sum2_last(p0, p1, a.partials, &st->ticket, [=](double rr, double rz) {
    st->rr = rr, st->rz = rz, st->it = 0, st->not_positive = 0;
    st->ok = rr <= st->target2;
    st->active = !st->ok && st->max_it > 0 && isfinite(rr);
  });
}

// q = K p over the intact bonds (G lanes per node split its bonds; the stencil
// staged in shared memory), masked; p.q -> alpha = r.z / p.q.
template <int G>
__global__ void __launch_bounds__(256) k_matvec(PcgArgs a, const std::uint8_t* mask, const double* p, double* q) {
  if (!a.st->active) return;  // grid-uniform: the flag changes only in a last block's epilogue
  extern __shared__ double sh[];
  const int K = a.K;
  for (int i = threadIdx.x; i < 3 * K; i += blockDim.x) sh[i] = a.lin[i];
  int* s_shift = reinterpret_cast<int*>(sh + 3 * K);
  for (int i = threadIdx.x; i < K; i += blockDim.x) s_shift[i] = a.shift[i];
  __syncthreads();
  const int N = a.N;
  const int t = blockIdx.x * blockDim.x + threadIdx.x;
  const int n = t / G, sub = t % G;
  double qx = 0, qy = 0, px = 0, py = 0;
  const bool row = n < N && (mask[n] | mask[n + N]);
  if (row) {
    px = p[n], py = p[n + N];
    for (int w = 0; w < a.nw; ++w) {
      const std::uint32_t bits = bond_word(a, n, w);
      const int kb = 32 * w, ke = min(32, K - kb);
#pragma unroll 4
      for (int b = sub; b < ke; b += G) {
        if (!((bits >> b) & 1u)) continue;
        const int k = kb + b;
        const int nb = n + s_shift[k];
        const double dx = px - __ldg(p + nb), dy = py - __ldg(p + nb + N);
        const double xx = sh[k], xy = sh[K + k], yy = sh[2 * K + k];
        qx = fma(xx, dx, fma(xy, dy, qx));
        qy = fma(xy, dx, fma(yy, dy, qy));
      }
    }
  }
  if constexpr (G > 1) {
#pragma unroll
    for (int o = G / 2; o > 0; o >>= 1) {
      qx += __shfl_down_sync(0xffffffffu, qx, o, G);
      qy += __shfl_down_sync(0xffffffffu, qy, o, G);
    }
  }
  double p0 = 0;
  if (n < N && sub == 0) {
    qx = mask[n] ? qx : 0.0;
    qy = mask[n + N] ? qy : 0.0;
    q[n] = qx, q[n + N] = qy;
    p0 = px * qx + py * qy;
  }
  PcgState* st = a.st;
  block_sum2_last(p0, 0.0, a.partials, &st->ticket, [=](double pq, double) {
    if (!(pq > 0) || !isfinite(pq)) {  // K not positive on p (singular part) or NaN: as the CPU, stop
      st->active = 0, st->ok = 0, st->not_positive = 1;
      return;
    }
    st->alpha = st->rz / pq;
  });
}

// x += alpha p, r -= alpha q, z = M r; r.r, r.z -> stop at target2 or max_it, else beta.
// inv == nullptr (gmg): no z; the stop decision only (k_rz makes beta after the cycle).
__global__ void __launch_bounds__(256) k_update(PcgArgs a, const double* inv, const double* p, const double* q,
                                                double* x, double* r, double* z) {
  PcgState* st = a.st;
  if (!st->active) return;
  const int N = a.N;
  const double al = st->alpha;
  double p0 = 0, p1 = 0;
  for (int n = blockIdx.x * blockDim.x + threadIdx.x; n < N; n += gridDim.x * blockDim.x) {
    x[n] = fma(al, p[n], x[n]), x[n + N] = fma(al, p[n + N], x[n + N]);
    const double rx = fma(-al, q[n], r[n]), ry = fma(-al, q[n + N], r[n + N]);
    r[n] = rx, r[n + N] = ry;
    p0 += rx * rx + ry * ry;
    if (!inv) continue;
    const double zx = inv[3 * n] * rx + inv[3 * n + 1] * ry, zy = inv[3 * n + 1] * rx + inv[3 * n + 2] * ry;
    z[n] = zx, z[n + N] = zy;
    p1 += rx * zx + ry * zy;
  }
  const bool external = inv == nullptr;
  block_sum2_last(p0, p1, a.partials, &st->ticket, [=](double rr, double rz_new) {
    ++st->it;
    st->rr = rr;
    if (rr <= st->target2) {
      st->active = 0, st->ok = 1;
    } else if (st->it >= st->max_it || !isfinite(rr)) {
      st->active = 0, st->ok = 0;
    } else if (!external) {
      st->beta = rz_new / st->rz;
      st->rz = rz_new;
    }
  });
}

// gmg: r.z after the multigrid made z; start: p = z and rz, else beta = r.z / rz_old.
__global__ void __launch_bounds__(256) k_rz(PcgArgs a, const double* r, const double* z, double* p, int start) {
  PcgState* st = a.st;
  if (!st->active) return;
  double p0 = 0;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < 2 * a.N; i += gridDim.x * blockDim.x) {
    p0 += r[i] * z[i];
    if (start) p[i] = z[i];
  }
  block_sum2_last(p0, 0.0, a.partials, &st->ticket, [=](double rz, double) {
    if (!start) st->beta = rz / st->rz;
    st->rz = rz;
  });
}

// gmg: did the bonds, the fixed mask or the dof mask change since the hierarchy was built?
__global__ void __launch_bounds__(256) k_changed(long long nw, const std::uint32_t* w, const std::uint32_t* w_old,
                                                 int N, const std::uint8_t* fixed, const std::uint8_t* fixed_old,
                                                 const std::uint8_t* mask, const std::uint8_t* mask_old, int* flag) {
  bool d = false;
  for (long long i = blockIdx.x * static_cast<long long>(blockDim.x) + threadIdx.x; i < nw;
       i += static_cast<long long>(gridDim.x) * blockDim.x)
    d = d || w[i] != w_old[i];
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < 2 * N; i += gridDim.x * blockDim.x)
    d = d || mask[i] != mask_old[i] || (i < N && fixed[i] != fixed_old[i]);
  if (d) atomicOr(flag, 1);
}

__global__ void __launch_bounds__(256) k_dir(PcgArgs a, const double* z, double* p) {
  if (!a.st->active) return;
  const double be = a.st->beta;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < 2 * a.N; i += gridDim.x * blockDim.x)
    p[i] = fma(be, p[i], z[i]);
}

// Every preconditioner on a plate with no fixed node (active_region.mode: all; gmg since
// session 7, the others since session 18): the rigid-body projection of linear_pcg.cpp (its
// lambda `deflate`: the three rigid modes on the dof mask, orthonormalised, projected out of
// the right-hand side and out of each correction). The span of {t_x, t_y, rotation} on the masked dofs
// does not depend on the origin or the scale of the coordinates, so the modes
// are taken in grid indices (i, j), n = j nx + i, and orthogonalised
// analytically: b0 = e_x on Mx (the masked x dofs), b1 = e_y on My, b2 the
// rotation about (ibar, jbar), ibar the mean i over My, jbar the mean j over
// Mx (b2 = -(j - jbar) on Mx, (i - ibar) on My: orthogonal to b0 and b1).
// The projection is v -= sum_c b_c (b_c.v) / |b_c|^2, |b0|^2 = |Mx|,
// |b1|^2 = |My|, |b2|^2 = sum_Mx (j - jbar)^2 + sum_My (i - ibar)^2, from
// integer sums (exact, deterministic). A mode with |b_c|^2 = 0 is dropped (as
// the CPU's Gram-Schmidt does); with any fixed node nothing is projected.
struct RigidModes {
  // sums over the mask (k_rigid_sums): |Mx|, sum_Mx j, sum_Mx j^2, |My|, sum_My i, sum_My i^2, fixed nodes
  unsigned long long sum[7];
  // k_rigid_finish: the rotation's centre, 1 / |b_c|^2 (0: mode dropped), whether to project at all
  double ibar, jbar, w[3];
  int on;
};

// The modes at node n (gmg_law.hpp: the formula of the multigrid's aggregates).
__device__ __forceinline__ void rigid_modes_at(const RigidModes& m, int n, int nx, bool ax, bool ay, double* Bn) {
  gmg::fine_modes(ax, ay, (n % nx) - m.ibar, (n / nx) - m.jbar, Bn);
}

// Block sum of C values per thread (every thread calls it: it synchronises):
// thread c < C returns the block's sum of value c, the warps taken in order
// (deterministic); other threads return 0.
template <int C, class T>
__device__ __forceinline__ T block_sum_each(T (&s)[C]) {
  __shared__ T sh[C][32];
  const int lane = threadIdx.x & 31, wid = threadIdx.x >> 5, nwarp = (blockDim.x + 31) >> 5;
  for (int c = 0; c < C; ++c) {
    for (int o = 16; o > 0; o >>= 1) s[c] += __shfl_down_sync(0xffffffffu, s[c], o);
    if (lane == 0) sh[c][wid] = s[c];
  }
  __syncthreads();
  T t = 0;
  if (threadIdx.x < C)
    for (int w = 0; w < nwarp; ++w) t += sh[threadIdx.x][w];
  return t;
}

// The integer sums of RigidModes over the dof mask (m->sum zeroed before).
__global__ void __launch_bounds__(256) k_rigid_sums(int N, int nx, const std::uint8_t* mask, const std::uint8_t* fixed,
                                                    RigidModes* m) {
  unsigned long long s[7] = {0, 0, 0, 0, 0, 0, 0};
  for (int n = blockIdx.x * blockDim.x + threadIdx.x; n < N; n += gridDim.x * blockDim.x) {
    const unsigned long long i = static_cast<unsigned long long>(n % nx), j = static_cast<unsigned long long>(n / nx);
    if (mask[n]) s[0] += 1, s[1] += j, s[2] += j * j;
    if (mask[n + N]) s[3] += 1, s[4] += i, s[5] += i * i;
    if (fixed[n]) s[6] += 1;
  }
  const unsigned long long t = block_sum_each(s);
  if (threadIdx.x < 7 && t) atomicAdd(&m->sum[threadIdx.x], t);  // integers: the order does not matter
}

// The derived values (one thread).
__global__ void k_rigid_finish(RigidModes* m) {
  const unsigned long long* s = m->sum;
  const double cx = double(s[0]), cy = double(s[3]);
  m->jbar = s[0] ? double(s[1]) / cx : 0.0;
  m->ibar = s[3] ? double(s[4]) / cy : 0.0;
  const double vx = s[0] ? double(s[2]) - double(s[1]) * double(s[1]) / cx : 0.0;
  const double vy = s[3] ? double(s[5]) - double(s[4]) * double(s[4]) / cy : 0.0;
  const double r2 = vx + vy;
  m->w[0] = s[0] ? 1.0 / cx : 0.0;
  m->w[1] = s[3] ? 1.0 / cy : 0.0;
  m->w[2] = r2 > 0 && isfinite(r2) ? 1.0 / r2 : 0.0;
  m->on = s[6] == 0 && (m->w[0] > 0 || m->w[1] > 0 || m->w[2] > 0);
}

// deflate, pass 1: per block, b_c.v over the masked dofs into part[3 block + c].
__global__ void __launch_bounds__(256) k_rigid_dots(int N, int nx, const std::uint8_t* mask, const RigidModes* rm,
                                                    const double* v, double* part) {
  const RigidModes m = *rm;
  if (!m.on) return;
  double s[3] = {0, 0, 0};
  for (int n = blockIdx.x * blockDim.x + threadIdx.x; n < N; n += gridDim.x * blockDim.x) {
    const bool ax = mask[n], ay = mask[n + N];
    if (!ax && !ay) continue;
    double Bn[6];
    rigid_modes_at(m, n, nx, ax, ay, Bn);
    const double vx = ax ? v[n] : 0.0, vy = ay ? v[n + N] : 0.0;
    for (int c = 0; c < 3; ++c) s[c] += Bn[c] * vx + Bn[3 + c] * vy;
  }
  const double t = block_sum_each(s);
  if (threadIdx.x < 3) part[3 * blockIdx.x + threadIdx.x] = t;
}

// deflate, pass 2: every block sums the nparts partials in block order (the
// same sums in every block: deterministic), then out = mask (v - sum_c b_c
// w_c (b_c.v)) (in place when out == v). Projection off: out = mask v.
__global__ void __launch_bounds__(256) k_rigid_remove(int N, int nx, const std::uint8_t* mask, const RigidModes* rm,
                                                      const double* part, int nparts, const double* v, double* out) {
  const RigidModes m = *rm;
  __shared__ double coef[3];
  if (m.on) {  // the same for every thread of the block
    double s[3] = {0, 0, 0};
    for (int b = threadIdx.x; b < nparts; b += blockDim.x)
      for (int c = 0; c < 3; ++c) s[c] += part[3 * b + c];
    const double t = block_sum_each(s);
    if (threadIdx.x < 3) coef[threadIdx.x] = m.w[threadIdx.x] * t;
    __syncthreads();
  }
  for (int n = blockIdx.x * blockDim.x + threadIdx.x; n < N; n += gridDim.x * blockDim.x) {
    const bool ax = mask[n], ay = mask[n + N];
    double vx = ax ? v[n] : 0.0, vy = ay ? v[n + N] : 0.0;
    if (m.on && (ax || ay)) {
      double Bn[6];
      rigid_modes_at(m, n, nx, ax, ay, Bn);
      for (int c = 0; c < 3; ++c) vx -= coef[c] * Bn[c], vy -= coef[c] * Bn[3 + c];
    }
    out[n] = ax ? vx : 0.0, out[n + N] = ay ? vy : 0.0;
  }
}

__global__ void k_add(double* u, const double* x, int n) {
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x) u[i] += x[i];
}

// Backtracking (linear_pcg.cpp's `update(a)` after u = u_keep): u = keep + a x.
__global__ void k_keep_plus(double* u, const double* keep, const double* x, double a, int n) {
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n; i += gridDim.x * blockDim.x) u[i] = keep[i] + a * x[i];
}

}  // namespace

struct CudaLinearPcgSolver::Buffers {
  int N = 0;
  Buffer<double> u, F, x, r, z, p, q, keep, dg, inv;
  Buffer<std::uint8_t> mask, has_bonds;
  Buffer<PcgState> st;
  PinnedBuffer<PcgState> host;  // 2 slots
  // gmg: the hierarchy, and the bonds, fixed mask and dof mask it was last set up with
  std::unique_ptr<CudaGmg> gmg;
  Buffer<std::uint32_t> gmg_words;
  Buffer<std::uint8_t> gmg_fixed, gmg_mask;
  Buffer<int> gmg_flag;
  bool gmg_built = false;
  // gmg: the rigid-body projection (RigidModes above): its geometry, the
  // per-block partials of its dot products (3 per vector block) and the
  // projected right-hand side fd (2N)
  Buffer<RigidModes> rigid;
  Buffer<double> rigid_part, fd;
  int rigid_on = 0;  // RigidModes::on, read back by rigid_geometry
  std::unique_ptr<GraphPair> graphs;  // gmg: the PCG graphs, captured once (threads per node graphs_G)
  int graphs_G = 0;
  explicit Buffers(int n) : N(n) {
    const std::size_t v = 2 * std::size_t(n);
    for (Buffer<double>* b : {&u, &F, &x, &r, &z, &p, &q, &keep}) b->allocate(v);
    dg.allocate(3 * std::size_t(n));
    inv.allocate(3 * std::size_t(n));
    mask.allocate(2 * std::size_t(n));
    has_bonds.allocate(std::size_t(n));
    st.allocate(1);
    st.zero();
    host.allocate(2);
  }
};

CudaLinearPcgSolver::CudaLinearPcgSolver(CudaPcgOptions o) : o_(o) {
  if (o_.preconditioner < CudaPcgOptions::None || o_.preconditioner > CudaPcgOptions::Gmg)
    throw RunError("linear_pcg (cuda): unknown preconditioner code " + std::to_string(o_.preconditioner));
}
CudaLinearPcgSolver::~CudaLinearPcgSolver() = default;

std::map<std::string, double> CudaLinearPcgSolver::statistics() const {
  std::map<std::string, double> m{{"linear_pcg_solves", double(pcg_solves_)},   {"linear_corrections", double(corrections_)},
                                  {"linear_fallbacks", double(fallbacks_)},     {"linear_pcg_iterations", double(pcg_iterations_)},
                                  {"linear_backtracks", double(backtracks_)},
                                  {"linear_solve_seconds", seconds_},          {"linear_solves", double(solves_)}};
  if (o_.preconditioner == CudaPcgOptions::Gmg) {  // the CPU linear_pcg's keys
    m["gmg_builds"] = double(gmg_builds_);
    m["gmg_lagged"] = double(gmg_lagged_);
    m["gmg_levels"] = double(gmg_levels_);
    m["linear_precond_seconds"] = precond_seconds_;
    m["gmg_coarse_inverses"] = b_ && b_->gmg ? double(b_->gmg->coarse_inverses()) : 0.0;
    // the levels in the one-block tail (gmg_tail; 0: none)
    m["gmg_tail_levels"] = b_ && b_->gmg ? double(b_->gmg->levels() - b_->gmg->tail_first()) : 0.0;
  }
  return m;
}

// The counters under their statistics() names, as the CPU linear_pcg's (a run resumed on the other
// backend takes the ones both keep).
template <class Self, class F>
void CudaLinearPcgSolver::each_counter(Self& s, F&& f) {
  f("linear_solves", s.solves_), f("linear_pcg_solves", s.pcg_solves_);
  f("linear_pcg_iterations", s.pcg_iterations_), f("linear_corrections", s.corrections_);
  f("linear_fallbacks", s.fallbacks_), f("linear_backtracks", s.backtracks_), f("linear_solve_seconds", s.seconds_);
  f("gmg_builds", s.gmg_builds_);
  f("gmg_lagged", s.gmg_lagged_), f("linear_precond_seconds", s.precond_seconds_);
}

void CudaLinearPcgSolver::save(CheckpointWriter& w) const {
  std::vector<std::pair<std::string, double>> c;
  each_counter(*this, [&](const char* name, const auto& x) { c.emplace_back(name, static_cast<double>(x)); });
  write_counters(w, c);
}

void CudaLinearPcgSolver::load(CheckpointReader& r) {
  const auto c = read_counters(r);  // empty for a checkpoint of an older build: counters from 0, as before
  each_counter(*this, [&](const char* name, auto& x) { take_counter(c, name, x); });
}

SolveReport CudaLinearPcgSolver::solve(MechanicsModel& model, std::span<double> u, const RunState& state) {
  return solve(model, u, state.step.step, &state.log);
}

// One solve: the set-up of K's diagonal and the preconditioner on the device,
// the PCG of each modified-Newton correction (graphs of kIterPerGraph
// iterations, pipelined), the corrections, and the ncg fallback.
struct CudaLinearPcgSolver::Run {
  using Clock = std::chrono::steady_clock;
  static constexpr int kIterPerGraph = 8;
  // gmg: an iteration is ~10 + 10 x levels kernels (W-cycle: more); a graph of
  // 2 of them wastes at most 3 iterations' launches after the PCG stopped
  // (skipped kernels still launch), where 8 would waste up to 15.
  static constexpr int kIterPerGraphGmg = 2;
  CudaLinearPcgSolver& S;
  MechanicsModel& model;
  DeviceMechanics& I;
  Buffers& B;
  std::span<double> u_host;
  int step;
  Log* log;
  std::size_t n2;
  int N, nb, vg, G, mb;
  std::size_t shm;
  cudaStream_t sm;
  PcgArgs a;
  double tol2, lin2;
  long ev0, it0, co0;
  Clock::time_point t0;
  GraphPair gp_own;
  GraphPair* gpp = &gp_own;  // gmg: the graphs kept in the buffers (captured once, see setup)
  int ipg = kIterPerGraph;

  Run(CudaLinearPcgSolver& s, MechanicsModel& m, DeviceMechanics& dev, Buffers& b, std::span<double> uh, int step_,
      Log* log_)
      : S(s), model(m), I(dev), B(b), u_host(uh), step(step_), log(log_), n2(m.dofs()), N(dev.N),
        nb((N + 255) / 256), vg(std::min(nb, DeviceMechanics::kVecBlocksMax)), G(dev.group),
        mb(static_cast<int>((static_cast<long long>(N) * G + 255) / 256)),
        shm(std::size_t(dev.K) * (3 * sizeof(double) + sizeof(int))), sm(dev.stream),
        a{N, dev.W, dev.nw, dev.K, dev.lastmask, dev.words.get(), dev.fixed.get(), dev.shift.get(), dev.lin.get(),
          b.st.get(), dev.partials.get()},
        // Eq. 13b exactly as ncg and the CPU linear_pcg: N_DOF = 2 x non-fixed nodes.
        tol2(residual_tolerance2(m, static_cast<double>(m.free_dofs()), s.o_.eps_cg)),
        lin2(s.o_.linear_rtol * s.o_.linear_rtol * tol2), ev0(m.force_evaluations()), it0(s.pcg_iterations_),
        co0(s.corrections_), t0(Clock::now()) {
    PERITHERM_VERIFY(vg <= I.partial_blocks,
                     "linear_pcg (cuda): vector kernels have more blocks than the reduction buffer");
    PERITHERM_VERIFY(mb <= I.partial_blocks, "linear_pcg (cuda): matvec has more blocks than the reduction buffer");
  }

  SolveReport finish(const std::string& status, double res2) {
    SolveReport rep;
    rep.status = status;
    rep.converged = status == "converged";
    rep.residual2 = res2;
    rep.tolerance2 = tol2;
    rep.iterations = S.pcg_iterations_ - it0;
    rep.force_evaluations = model.force_evaluations() - ev0;
    rep.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    S.seconds_ += rep.seconds;
    if (log) {
      std::ostringstream os;
      os << "linear_pcg (cuda): step " << step << ": " << status << ", " << rep.iterations << " PCG iterations, "
         << (S.corrections_ - co0) << " corrections, " << rep.force_evaluations << " force evaluations, |F|^2 = "
         << res2 << " (tolerance " << tol2 << "), " << S.syncs_ << " host syncs";
      if (rep.converged)
        log->debug(os.str());
      else
        log->warn(os.str());
    }
    return rep;
  }

  // Diagonal blocks, mask, preconditioner (bonds may have changed since the
  // last solve); u to the device; the graphs of PCG iterations.
  void setup() {
    PcgState init{};
    init.target2 = lin2;
    init.max_it = S.o_.max_linear_iterations;
    PT_CUDA(cudaMemcpyAsync(B.st.get(), &init, sizeof(PcgState), cudaMemcpyHostToDevice, sm));
    k_diag<<<nb, 256, 0, sm>>>(a, B.dg.get(), B.has_bonds.get());
    const bool mg = S.o_.preconditioner == CudaPcgOptions::Gmg;
    k_precond<<<nb, 256, 0, sm>>>(a, B.dg.get(), B.has_bonds.get(), B.mask.get(), B.inv.get(),
                                  mg ? int(CudaPcgOptions::BlockJacobi) : S.o_.preconditioner);
    PT_CUDA(cudaGetLastError());
    if (mg)
      setup_gmg();
    else
      setup_rigid();
    I.staging.to_device(B.u.get(), u_host.data(), sizeof(double) * n2, sm);
    // One graph per slot: ipg iterations (matvec, update, dir), then the state to pinned slot s.
    // gmg: every pointer the graphs use (the solver's buffers, the model's
    // bond bits and stencil, the hierarchy's levels) lives as long as the
    // buffers, so the graphs (hundreds of nodes) are captured once per buffers
    // and threads per node, not per solve.
    if (mg) {
      ipg = kIterPerGraphGmg;
      if (B.graphs && B.graphs_G == G) {
        gpp = B.graphs.get();
        return;
      }
      B.graphs = std::make_unique<GraphPair>();
      B.graphs_G = G;
      gpp = B.graphs.get();
    }
    gpp->build(sm, [&](int s) {
      for (int j = 0; j < ipg; ++j) {
        if (G == 1)
          k_matvec<1><<<mb, 256, shm, sm>>>(a, B.mask.get(), B.p.get(), B.q.get());
        else if (G == 2)
          k_matvec<2><<<mb, 256, shm, sm>>>(a, B.mask.get(), B.p.get(), B.q.get());
        else
          k_matvec<4><<<mb, 256, shm, sm>>>(a, B.mask.get(), B.p.get(), B.q.get());
        k_update<<<vg, 256, 0, sm>>>(a, mg ? nullptr : B.inv.get(), B.p.get(), B.q.get(), B.x.get(), B.r.get(),
                                     B.z.get());
        if (mg) {  // z = M r by the multigrid, then r.z and beta
          B.gmg->enqueue_apply(B.r.get(), B.z.get(), &B.st.get()->active, sm);
          k_rz<<<vg, 256, 0, sm>>>(a, B.r.get(), B.z.get(), B.p.get(), 0);
        }
        k_dir<<<vg, 256, 0, sm>>>(a, B.z.get(), B.p.get());
      }
      PT_CUDA(cudaMemcpyAsync(&B.host[s], B.st.get(), sizeof(PcgState), cudaMemcpyDeviceToHost, sm));
    });
  }

  // gmg: (re)build the hierarchy when the bonds, the fixed mask or the dof mask
  // changed since its last setup, or keep its coarse levels and refresh level
  // 0 (gmg_lag: at most gmg_lag times in a row, not after a solve that needed
  // more than 2x + 5 the first solve's iterations), as linear_pcg on the CPU.
  void setup_gmg() {
    const std::size_t nw = std::size_t(N) * I.W;
    bool changed = !B.gmg;
    if (!B.gmg) {
      B.gmg = std::make_unique<CudaGmg>(I, GmgDeviceOptions{S.o_.gmg_aggregate, S.o_.gmg_smoothing, S.o_.gmg_cycle,
                                                            S.o_.gmg_coarse, S.o_.gmg_lag, S.o_.gmg_omega,
                                                            S.o_.gmg_scale, S.o_.gmg_tail});
      B.gmg_words.allocate(nw);
      B.gmg_fixed.allocate(N);
      B.gmg_mask.allocate(2 * std::size_t(N));
      B.gmg_flag.allocate(1);
      B.rigid.allocate(1);
      B.rigid_part.allocate(3 * std::size_t(vg));
      B.fd.allocate(2 * std::size_t(N));
    } else {
      PT_CUDA(cudaMemsetAsync(B.gmg_flag.get(), 0, sizeof(int), sm));
      k_changed<<<vg, 256, 0, sm>>>(static_cast<long long>(nw), I.words.get(), B.gmg_words.get(), N, I.fixed.get(),
                                    B.gmg_fixed.get(), B.mask.get(), B.gmg_mask.get(), B.gmg_flag.get());
      PT_CUDA(cudaGetLastError());
      int flag = 0;
      PT_CUDA(cudaMemcpyAsync(&flag, B.gmg_flag.get(), sizeof(int), cudaMemcpyDeviceToHost, sm));
      PT_CUDA(cudaStreamSynchronize(sm));
      ++S.syncs_;
      changed = flag != 0;
    }
    if (!changed) return;
    rigid_geometry();  // the projection's geometry depends on the dof mask and the fixed mask only
    const auto tb = Clock::now();
    if (S.o_.gmg_lag > 0 && B.gmg_built && S.gmg_age_ < S.o_.gmg_lag && !S.gmg_stale_) {
      B.gmg->refresh(B.dg.get(), B.mask.get(), sm);
      ++S.gmg_age_;
      ++S.gmg_lagged_;
    } else {
      B.gmg->build(B.dg.get(), B.mask.get(), sm);
      B.gmg_built = true;
      S.gmg_age_ = 0;
      S.gmg_fresh_iterations_ = -1;
      S.gmg_stale_ = false;
      ++S.gmg_builds_;
      S.gmg_levels_ = B.gmg->levels();
    }
    PT_CUDA(cudaMemcpyAsync(B.gmg_words.get(), I.words.get(), sizeof(std::uint32_t) * nw, cudaMemcpyDeviceToDevice, sm));
    PT_CUDA(cudaMemcpyAsync(B.gmg_fixed.get(), I.fixed.get(), std::size_t(N), cudaMemcpyDeviceToDevice, sm));
    PT_CUDA(cudaMemcpyAsync(B.gmg_mask.get(), B.mask.get(), 2 * std::size_t(N), cudaMemcpyDeviceToDevice, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    S.precond_seconds_ += std::chrono::duration<double>(Clock::now() - tb).count();
  }

  // none / jacobi / block_jacobi: the same rigid-body projection as gmg's (session 18: block-Jacobi on
  // Fig. 6 v 0.2 w 18, a plate with no fixed node, fell back to ncg at every step from step 1467, as the
  // CPU's amg did from the rigid modes' share of F). Its geometry at every setup (one pass over the
  // nodes and one read-back: the dof mask may have changed with the bonds).
  void setup_rigid() {
    if (!B.rigid) {
      B.rigid.allocate(1);
      B.rigid_part.allocate(3 * std::size_t(vg));
      B.fd.allocate(2 * std::size_t(N));
    }
    rigid_geometry();
  }

  // The rigid-body projection's geometry from this setup's dof mask and
  // fixed mask (RigidModes; asynchronous, one pass over the nodes).
  void rigid_geometry() {
    PERITHERM_VERIFY(B.rigid && B.rigid_part.size() >= 3 * std::size_t(vg) && B.fd.size() == n2,
                     "linear_pcg (cuda): the rigid-body projection's buffers are missing or too small");
    PT_CUDA(cudaMemsetAsync(B.rigid.get(), 0, sizeof(RigidModes), sm));
    k_rigid_sums<<<vg, 256, 0, sm>>>(N, I.nx, B.mask.get(), I.fixed.get(), B.rigid.get());
    k_rigid_finish<<<1, 1, 0, sm>>>(B.rigid.get());
    PT_CUDA(cudaGetLastError());
    // whether it projects at all, on the host (one read per geometry change): with
    // a fixed node deflate is a masking only, and the solves skip what they can
    PT_CUDA(cudaMemcpyAsync(&B.rigid_on, reinterpret_cast<const char*>(B.rigid.get()) + offsetof(RigidModes, on),
                            sizeof(int), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    ++S.syncs_;
  }

  // gmg: out = mask v with the rigid-body modes projected out (linear_pcg.cpp's
  // deflate; just mask v where the projection is off: a fixed node). out may be v.
  void deflate(const double* v, double* out) {
    if (B.rigid_on)  // off: k_rigid_remove alone is out = mask v
      k_rigid_dots<<<vg, 256, 0, sm>>>(N, I.nx, B.mask.get(), B.rigid.get(), v, B.rigid_part.get());
    k_rigid_remove<<<vg, 256, 0, sm>>>(N, I.nx, B.mask.get(), B.rigid.get(), B.rigid_part.get(), vg, v, out);
    PT_CUDA(cudaGetLastError());
  }

  // |F(u)|^2 on the device, read back (the residual of Eq. 13b)
  double residual() {
    I.launch_force(B.u.get(), B.F.get(), nullptr, kDotFF, kStore);
    double rr = 0;
    PT_CUDA(cudaMemcpyAsync(&rr, I.out.get(), sizeof(double), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    ++S.syncs_;
    return rr;
  }

  [[noreturn]] void internal(const std::string& what, const PcgState& s) {
    cudaStreamSynchronize(sm);
    cudaGetLastError();
    std::ostringstream os;
    os << "CUDA backend: internal error in linear_pcg (step " << step << "): " << what << " (PCG iteration " << s.it
       << ", active " << s.active << ", ticket " << s.ticket << ")";
    throw RunError(os.str());
  }

  // PCG on K du = mask F from du = 0 (F in B.F; gmg: the rigid modes projected
  // out of mask F first, into B.fd): returns whether it reached target2.
  bool pcg() {
    const bool mg = S.o_.preconditioner == CudaPcgOptions::Gmg;
    const double* rhs = B.F.get();
    if (B.rigid_on) {  // projection off: k_start masks F itself
      deflate(B.F.get(), B.fd.get());
      rhs = B.fd.get();
    }
    k_start<<<vg, 256, 0, sm>>>(a, rhs, B.mask.get(), mg ? nullptr : B.inv.get(), B.x.get(), B.r.get(), B.z.get(),
                                B.p.get());
    if (mg) {  // z = M r, p = z, r.z (skipped when the start already meets the target)
      B.gmg->enqueue_apply(B.r.get(), B.z.get(), &B.st.get()->active, sm);
      k_rz<<<vg, 256, 0, sm>>>(a, B.r.get(), B.z.get(), B.p.get(), 1);
    }
    PT_CUDA(cudaGetLastError());
    PT_CUDA(cudaMemcpyAsync(&B.host[1], B.st.get(), sizeof(PcgState), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    ++S.syncs_;
    PcgState last = B.host[1];
    if (last.ticket != 0) internal("the first reduction did not complete", last);
    // a legal solve ends within max_it iterations: max_it / B + 2 graphs (one queued ahead)
    const long max_graphs = S.o_.max_linear_iterations / ipg + 3;
    GraphPair& gp = *gpp;
    if (last.active) {
      long k = 0;
      gp.launch(0, sm);
      for (;;) {
        const int s = static_cast<int>(k & 1);
        gp.launch(1 - s, sm);  // queue graph k+1 before waiting for graph k
        gp.wait(s);
        ++S.syncs_;
        const PcgState prev = last;
        last = B.host[s];
        if (last.ticket != 0) internal("a reduction did not complete (its last block never ran)", last);
        if (last.active && last.it != prev.it + ipg) internal("the PCG did not advance", last);
        if (!last.active) break;
        if (++k > max_graphs) internal("the PCG did not stop after max_linear_iterations", last);
      }
      PT_CUDA(cudaStreamSynchronize(sm));
    }
    ++S.pcg_solves_;
    S.pcg_iterations_ += last.it;
    if (mg && S.o_.gmg_lag > 0) {  // the lag rule of linear_pcg.cpp
      if (S.gmg_fresh_iterations_ < 0)
        S.gmg_fresh_iterations_ = last.it;
      else if (last.it > 2 * S.gmg_fresh_iterations_ + 5)
        S.gmg_stale_ = true;
    }
    return last.ok != 0;
  }

  // Modified Newton with the reference stiffness K, as the CPU (linear_pcg.cpp):
  // returns |F|^2 at the best iterate; `why` says why it stopped short of Eq. 13b.
  double corrections(std::string& why) {
    double res2 = residual();
    if (!std::isfinite(res2)) return res2;
    long k = 0;
    while (res2 > tol2 && k < S.o_.max_corrections) {
      if (!pcg()) {
        why = "PCG did not converge";
        break;
      }
      if (S.o_.preconditioner == CudaPcgOptions::Gmg || B.rigid_on) deflate(B.x.get(), B.x.get());  // du, as the CPU
      PT_CUDA(cudaMemcpyAsync(B.keep.get(), B.u.get(), sizeof(double) * n2, cudaMemcpyDeviceToDevice, sm));
      const int vb = std::min<int>((int(n2) + 255) / 256, DeviceMechanics::kVecBlocksMax);  // over 2N
      k_add<<<vb, 256, 0, sm>>>(B.u.get(), B.x.get(), int(n2));
      PT_CUDA(cudaGetLastError());
      ++k;
      ++S.corrections_;
      double r2 = residual();
      // Backtracking, as the CPU: u = keep + a du with a = 1/2, 1/4, ... while |F| is not reduced
      // (the reference K overshoots where the tangent has moved away from it).
      for (int b = 0; b < S.o_.backtrack && !(std::isfinite(r2) && r2 < res2); ++b) {
        k_keep_plus<<<vb, 256, 0, sm>>>(B.u.get(), B.keep.get(), B.x.get(), std::ldexp(1.0, -(b + 1)), int(n2));
        PT_CUDA(cudaGetLastError());
        ++S.backtracks_;
        r2 = residual();
      }
      if (!std::isfinite(r2) || r2 >= res2) {
        PT_CUDA(cudaMemcpyAsync(B.u.get(), B.keep.get(), sizeof(double) * n2, cudaMemcpyDeviceToDevice, sm));
        why = std::isfinite(r2) ? "a correction did not reduce |F|" : "a correction gave a non-finite force";
        break;
      }
      res2 = r2;
    }
    I.staging.to_host(u_host.data(), B.u.get(), sizeof(double) * n2, sm);  // waits for sm
    I.keep_solution(B.u.get(), u_host.data());  // for the failure rounds on the device (no copy of u back)
    return res2;
  }

  // The faithful solver (the GPU ncg) from the best iterate, same Eq. 13b.
  SolveReport fallback(const std::string& why) {
    ++S.fallbacks_;
    if (log)
      log->info("linear_pcg (cuda): step " + std::to_string(step) + ": " + why + "; finishing this solve with ncg");
    NcgOptions no;
    no.eps_cg = S.o_.eps_cg;
    no.stop_on_failure = S.o_.stop_on_failure;
    CudaNcgSolver ncg{no};
    const SolveReport nr = ncg.solve(model, u_host, step, log);
    S.pcg_iterations_ += nr.iterations;  // reported iterations include ncg's, as on the CPU
    return finish(nr.converged ? "converged" : nr.status, nr.residual2);
  }
};

SolveReport CudaLinearPcgSolver::solve(MechanicsModel& model, std::span<double> u_host, int step, Log* log) {
  DeviceMechanics* dev = model.device_mechanics();
  if (!dev) throw RunError("solver linear_pcg (cuda backend) needs a mechanics model on the cuda backend (pmb)");
  PERITHERM_VERIFY(u_host.size() == model.dofs(), "linear_pcg (cuda): u has the wrong size");
  if (!b_ || b_->N != dev->N) b_ = std::make_unique<Buffers>(dev->N);
  syncs_ = 0;
  ++solves_;
  Run run(*this, model, *dev, *b_, u_host, step, log);
  if (!finite_on_threads(u_host.data(), u_host.size())) return run.finish("non_finite", NAN);  // 0.31 ms serial at 405k
  run.setup();
  std::string why;
  const double res2 = run.corrections(why);
  if (!std::isfinite(res2)) return run.finish("non_finite", res2);
  if (res2 <= run.tol2) return run.finish("converged", res2);
  if (why.empty()) why = "max_corrections reached";
  if (!o_.fallback_ncg) return run.finish(why == "max_corrections reached" ? "max_iterations" : "diverged", res2);
  return run.fallback(why);
}

}  // namespace peritherm::pmb::cuda
