// CUDA backend of the mechanics `pmb` (issue 7): the stencil force kernel.
// One thread per node; the node's own displacement and temperature in
// registers; neighbours read through the read-only cache (__ldg) at the
// constant shift dj*nx + di of each offset; offsets with their reference
// geometry in __constant__ memory (the loop over k is warp-uniform, so every
// constant read is a broadcast); one bit per bond, no per-bond index lists.
// The bit loop visits the offsets in increasing k like the CPU kernel, so
// the per-node sums are taken in the same order.
#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <vector>

#include "core/error.hpp"
#include "core/schema.hpp"
#include "pmb_cuda_impl.cuh"

namespace peritherm::pmb::cuda {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess)
    throw RunError(std::string("CUDA backend: ") + what + ": " + cudaGetErrorString(e));
}

bool device_available(std::string* why) {
  int n = 0;
  const cudaError_t e = cudaGetDeviceCount(&n);
  if (e != cudaSuccess || n == 0) {
    if (why) *why = e != cudaSuccess ? std::string(cudaGetErrorString(e)) : std::string("no CUDA device");
    cudaGetLastError();  // clear the sticky error of a failed query
    return false;
  }
  return true;
}

std::string device_name() {
  if (!device_available()) return "";
  int dev = 0;
  cudaGetDevice(&dev);
  cudaDeviceProp p{};
  cudaGetDeviceProperties(&p, dev);
  return std::string(p.name) + ", " + std::to_string(p.multiProcessorCount) + " SMs, sm_" +
         std::to_string(p.major) + std::to_string(p.minor);
}

Arithmetic arithmetic_from(const std::string& precision, const std::string& fp64_variant) {
  if (precision == "fp32") return Arithmetic::Fp32;
  return fp64_variant == "ieee" ? Arithmetic::Fp64Ieee : Arithmetic::Fp64;
}
const char* arithmetic_name(Arithmetic a) {
  switch (a) {
    case Arithmetic::Fp64: return "fp64";
    case Arithmetic::Fp64Ieee: return "fp64_ieee";
    case Arithmetic::Fp32: return "fp32";
  }
  return "?";
}

// ---------------------------------------------------------------------------
// Stencil in constant memory (force-carrying offsets [0, K) only).
constexpr int kMaxK = 512;
__constant__ int c_shift[kMaxK];
__constant__ double c_xx[kMaxK], c_xy[kMaxK], c_inv_len[kMaxK], c_coef[kMaxK];
__constant__ float f_xx[kMaxK], f_xy[kMaxK], f_len[kMaxK], f_inv_len[kMaxK], f_coef[kMaxK];

namespace {
std::mutex g_const_mutex;
const CudaPmbImpl* g_const_owner = nullptr;  // whose stencil is in constant memory
struct HostStencil {
  std::vector<int> shift;
  std::vector<double> xx, xy, inv_len, coef;
  std::vector<float> fxx, fxy, flen, finv, fcoef;
};
std::vector<std::pair<const CudaPmbImpl*, HostStencil>> g_stencils;
HostStencil* stencil_of(const CudaPmbImpl* p) {
  for (auto& e : g_stencils)
    if (e.first == p) return &e.second;
  return nullptr;
}
}  // namespace

// ---------------------------------------------------------------------------
// Guards and epilogues of Algorithm 1 (single thread, device scalars).
__device__ __forceinline__ bool guard_ok(const NcgState* st, int g) {
  if (g == kAlways) return true;
  const bool go = st->active && !st->stalled;
  return g == kGo ? go : (go && st->ls_active);
}

// Lines 17-21 of Algorithm 1 for one secant step with eta = F(u).d.
__device__ void ls_round(NcgState* st, double eta) {
  st->do_axpy = 0;
  if (!(st->active && !st->stalled && st->ls_active)) return;
  st->first = 0;
  const double alpha = st->alpha * eta / (st->eta_prev - eta);  // line 17
  if (!isfinite(alpha)) {
    ++st->iterations;
    st->status = isfinite(eta) ? 4 : 3;
    st->active = 0;
    st->ls_active = 0;
    return;
  }
  st->alpha = alpha;
  st->do_axpy = 1;      // line 18 (next kernel)
  st->eta_prev = eta;   // line 19
  ++st->i_ls;           // line 20
  st->ls_active = (st->i_ls < st->max_ls && alpha * alpha * st->dd > st->ls_tol2);  // line 21
}

// Lines 22-33 after r = F(u) with r.r and r.s fused into the pass.
__device__ void end_iteration(NcgState* st, double rr, double rs) {
  st->dold = st->dnew;                     // line 23
  st->dnew = rr;                           // line 24
  st->dmid = rs;                           // line 25
  st->beta = (rr - rs) / st->dold;         // line 27
  ++st->iterations;
  st->ls_rounds_last = st->i_ls;
  if (!isfinite(rr)) {
    st->status = 3, st->active = 0;
    return;
  }
  if (sqrt(rr) > st->blowup) {
    st->status = 4, st->active = 0;
    return;
  }
  ++st->i_reset;                                                          // line 28
  if ((st->n_reset > 0 && st->i_reset == st->n_reset) || st->beta <= 0) {  // line 29
    st->reset = 1;                                                        // line 30 (d update kernel)
    st->i_reset = 0;                                                      // line 31
  } else {
    st->reset = 0;                                                        // line 33
  }
  if (!(st->iterations < st->max_iterations && rr > st->tol2)) {         // line 9
    st->active = 0;
    st->status = rr <= st->tol2 ? 1 : 2;
  }
}

// Lines 4-9: r = F(u_0), d = s = r, delta_new = r.r.
__device__ void init_solve(NcgState* st, double rr) {
  st->dnew = rr;
  if (!isfinite(rr)) {
    st->status = 3, st->active = 0;
    return;
  }
  st->blowup = st->blowup_factor * fmax(sqrt(rr), sqrt(st->tol2));
  st->reset = 1;  // d = r
  if (!(st->iterations < st->max_iterations && rr > st->tol2)) {
    st->active = 0;
    st->status = rr <= st->tol2 ? 1 : 2;
  } else {
    st->active = 1;
  }
}

__device__ void run_epilogue(int epi, NcgState* st, double* out, double p0, double p1) {
  switch (epi) {
    case kStore: out[0] = p0, out[1] = p1; break;
    case kEtaPrev: st->eta_prev = p0; break;           // line 14
    case kLsRound: ls_round(st, p0); break;            // lines 16-21
    case kEndIteration: end_iteration(st, p0, p1); break;
    case kInit: init_solve(st, p0); break;
  }
}

// Block sum of (p0, p1); the last block runs the epilogue on the totals.
__device__ __forceinline__ void block_dots_epilogue(double p0, double p1, double* partials, unsigned int* ticket,
                                                    int epi, NcgState* st, double* out) {
  block_sum2_last(p0, p1, partials, ticket, [=](double x, double y) { run_epilogue(epi, st, out, x, y); });
}

struct ForceArgs {
  const double* u;
  double* F;
  const double* d;
  const double* T;
  const double* phi;
  const float* theta;
  const std::uint8_t* fixed;
  const std::uint32_t* words;
  const int* g_shift;    // the stencil in global memory (staged into shared by G > 1)
  const double* g_dbl;
  const float* g_flt;
  int N, W, K, nw;
  std::uint32_t lastmask;
  double a2, aref;
  NcgState* st;
  int guard, epi;
  double* partials;
  unsigned int* ticket;
  unsigned long long* evals;
  double* out;
};

// 1/sqrt(r2) from the hardware's approximate FP64 reciprocal square root
// (MUFU.RSQ64H, about 2^-22 relative), then one correction of third order:
// y (1 + e/2 + 3e^2/8) with e = 1 - r2 y^2 leaves ~1 ulp.
__device__ __forceinline__ double rsqrt_refined(double r2) {
  double y;
  asm("rsqrt.approx.ftz.f64 %0, %1;" : "=d"(y) : "d"(r2));
  const double h = r2 * y;
  const double e = fma(-h, y, 1.0);
  const double p = fma(0.375, e, 0.5);
  return fma(y * e, p, y);
}

// Shared-memory bytes of the staged stencil (G > 1): A = 0 4K doubles, A = 2
// 5K floats, then K ints (shifts).
inline std::size_t staged_stencil_bytes(int A, int K) {
  return A == 2 ? std::size_t(K) * (5 * sizeof(float) + sizeof(int))
                : std::size_t(K) * (4 * sizeof(double) + sizeof(int));
}

// G threads per node (G = 1: the offsets' geometry from __constant__ memory;
// G > 1: staged in shared memory). Lane `sub` of a node's group visits bits
// sub, sub + G, ... of each word in increasing k; the group's partial forces
// are summed by shuffles in a fixed tree order (deterministic).
template <int A, int MODE, int G>
__global__ void __launch_bounds__(256) force_kernel(ForceArgs a) {
  // A skipped pass returns in every block before any block takes a ticket
  // (the flags it reads change only in the last block's epilogue, after all
  // blocks have taken theirs): the return is grid-uniform, the ticket stays 0.
  if (!guard_ok(a.st, a.guard)) {
    // A skipped secant step produced no alpha: the axpy after it must not
    // re-apply the previous step's alpha (do_axpy is read by the next kernel,
    // never by this one's blocks).
    if (a.epi == kLsRound && blockIdx.x == 0 && threadIdx.x == 0) a.st->do_axpy = 0;
    return;
  }
  extern __shared__ double staged[];
  const double *s_dbl = nullptr;
  const float* s_flt = nullptr;
  const int* s_shift = nullptr;
  if constexpr (G > 1) {
    const int K = a.K;
    if constexpr (A == 2) {
      float* f = reinterpret_cast<float*>(staged);
      for (int i = threadIdx.x; i < 5 * K; i += blockDim.x) f[i] = a.g_flt[i];
      int* sh = reinterpret_cast<int*>(f + 5 * K);
      for (int i = threadIdx.x; i < K; i += blockDim.x) sh[i] = a.g_shift[i];
      s_flt = f, s_shift = sh;
    } else {
      for (int i = threadIdx.x; i < 4 * K; i += blockDim.x) staged[i] = a.g_dbl[i];
      int* sh = reinterpret_cast<int*>(staged + 4 * K);
      for (int i = threadIdx.x; i < K; i += blockDim.x) sh[i] = a.g_shift[i];
      s_dbl = staged, s_shift = sh;
    }
    __syncthreads();
  }
  const int K = a.K;
  auto shift = [&](int k) {
    if constexpr (G == 1) return c_shift[k];
    else return s_shift[k];
  };
  auto dxx = [&](int k) {
    if constexpr (G == 1) return c_xx[k];
    else return s_dbl[k];
  };
  auto dxy = [&](int k) {
    if constexpr (G == 1) return c_xy[k];
    else return s_dbl[K + k];
  };
  auto dinv = [&](int k) {
    if constexpr (G == 1) return c_inv_len[k];
    else return s_dbl[2 * K + k];
  };
  auto dcoef = [&](int k) {
    if constexpr (G == 1) return c_coef[k];
    else return s_dbl[3 * K + k];
  };
  auto fxx_ = [&](int k) {
    if constexpr (G == 1) return f_xx[k];
    else return s_flt[k];
  };
  auto fxy_ = [&](int k) {
    if constexpr (G == 1) return f_xy[k];
    else return s_flt[K + k];
  };
  auto flen_ = [&](int k) {
    if constexpr (G == 1) return f_len[k];
    else return s_flt[2 * K + k];
  };
  auto finv_ = [&](int k) {
    if constexpr (G == 1) return f_inv_len[k];
    else return s_flt[3 * K + k];
  };
  auto fcoef_ = [&](int k) {
    if constexpr (G == 1) return f_coef[k];
    else return s_flt[4 * K + k];
  };
  const int t = blockIdx.x * blockDim.x + threadIdx.x;
  const int n = t / G, sub = t % G;  // G divides 32: a node's lanes share a warp
  if (t == 0) atomicAdd(a.evals, 1ull);
  const int N = a.N;
  double fx = 0, fy = 0;
  if (n < N && !a.fixed[n]) {
    const double* __restrict__ ux = a.u;
    const double* __restrict__ uy = a.u + N;
    const double uxn = ux[n], uyn = uy[n];
    double Tn = 0, phin = 0;
    float thn = 0;
    if (A == 1) Tn = a.T[n];
    if (A == 0) phin = a.phi[n];
    if (A == 2) thn = a.theta[n];
    float gx = 0, gy = 0;  // FP32 accumulators
    const std::uint32_t* wp = a.words + static_cast<std::size_t>(n) * a.W;
    for (int q = 0; q < a.nw; ++q) {
      std::uint32_t w = wp[q];
      if (q == a.nw - 1) w &= a.lastmask;
      const int kb = 32 * q;
      const int ke = min(32, K - kb);
#pragma unroll 4
      for (int b = sub; b < ke; b += G) {
        if (!((w >> b) & 1u)) continue;
        const int k = kb + b;
        const int nb = n + shift(k);
        const double ex = __ldg(ux + nb) - uxn;  // eta (Eq. 4)
        const double ey = __ldg(uy + nb) - uyn;
        if (A == 0) {
          const double yx = dxx(k) + ex, yy = dxy(k) + ey;  // xi + eta
          const double r2 = fma(yx, yx, yy * yy);
          const double ri = rsqrt_refined(r2);
          const double L = r2 * ri;
          // s - alpha (T_avg - T_ref) = |y|/|xi| - (phi_i + phi_j), phi = 1/2 + alpha/2 (T - T_ref)
          const double e = fma(L, dinv(k), -(phin + __ldg(a.phi + nb)));
          const double f = dcoef(k) * e * ri;
          fx = fma(f, yx, fx);
          fy = fma(f, yy, fy);
        } else if (A == 1) {
          // pmb_model.cpp, operation by operation, IEEE rounding, no contraction
          const double yx = __dadd_rn(dxx(k), ex);
          const double yy = __dadd_rn(dxy(k), ey);
          const double L = __dsqrt_rn(__dadd_rn(__dmul_rn(yx, yx), __dmul_rn(yy, yy)));
          const double s = __dsub_rn(__dmul_rn(L, dinv(k)), 1.0);
          const double e = __dsub_rn(s, __dsub_rn(__dmul_rn(a.a2, __dadd_rn(Tn, __ldg(a.T + nb))), a.aref));
          const double f = __ddiv_rn(__dmul_rn(dcoef(k), e), L);
          fx = __dadd_rn(fx, __dmul_rn(f, yx));
          fy = __dadd_rn(fy, __dmul_rn(f, yy));
        } else {
          // FP32 without cancellation: |y| - |xi| = q / (|y| + |xi|), q = eta.(2 xi + eta)
          const float hx = static_cast<float>(ex), hy = static_cast<float>(ey);
          const float xx = fxx_(k), xy = fxy_(k);
          const float yx = xx + hx, yy = xy + hy;
          const float q = fmaf(hx, xx + yx, hy * (xy + yy));
          const float r2 = fmaf(yx, yx, yy * yy);
          const float ri = rsqrtf(r2);
          const float L = r2 * ri;
          const float s = __fdividef(q * finv_(k), L + flen_(k));
          const float e = s - 0.5f * (thn + __ldg(a.theta + nb));
          const float f = fcoef_(k) * e * ri;
          gx = fmaf(f, yx, gx);
          gy = fmaf(f, yy, gy);
        }
      }
    }
    if (A == 2) fx = gx, fy = gy;
  }
  if constexpr (G > 1) {
    // every lane of the warp takes part (also those past N)
#pragma unroll
    for (int o = G / 2; o > 0; o >>= 1) {
      fx += __shfl_down_sync(0xffffffffu, fx, o, G);
      fy += __shfl_down_sync(0xffffffffu, fy, o, G);
    }
  }
  double p0 = 0, p1 = 0;
  if (n < N && sub == 0) {
    a.F[n] = fx;
    a.F[n + N] = fy;
    if (MODE == kDotD) p0 = fx * a.d[n] + fy * a.d[n + N];
    if (MODE == kDotFF_FS) {
      p0 = fx * fx + fy * fy;
      p1 = fx * a.d[n] + fy * a.d[n + N];
    }
    if (MODE == kDotFF) p0 = fx * fx + fy * fy;
  }
  if (MODE != kNoDot) block_dots_epilogue(p0, p1, a.partials, a.ticket, a.epi, a.st, a.out);
}

// ---------------------------------------------------------------------------
CudaPmbImpl::CudaPmbImpl(const Grid& g, const Stencil& s, const Material& m, Arithmetic a) : arith(a) {
  std::string why;
  if (!device_available(&why)) throw RunError("CUDA backend: no CUDA device (" + why + ")");
  N = static_cast<int>(g.size());
  PERITHERM_VERIFY(g.size() < (1u << 30), "pmb (cuda): grid too large for 32-bit node indices");
  nx = g.nx;
  K = s.force_count;
  W = s.words_per_node();
  nw = (K + 31) / 32;
  const int rem = K - 32 * (nw - 1);
  lastmask = rem >= 32 ? 0xffffffffu : ((1u << rem) - 1u);
  if (K > kMaxK) throw RunError("CUDA backend: stencil has " + std::to_string(K) + " force offsets; at most " +
                                std::to_string(kMaxK) + " fit in constant memory");
  alpha = m.thermal_expansion;
  a2 = 0.5 * alpha;
  // The same coefficients, computed the same way, as PmbModel::init().
  const double c = m.micromodulus_c(s.horizon);
  const double dV = g.node_volume();
  HostStencil h;
  for (int k = 0; k < K; ++k) {
    const auto& o = s.offsets[k];
    const double coef = c * o.micromodulus * o.volume_factor * dV;
    h.shift.push_back(o.dj * g.nx + o.di);
    h.xx.push_back(o.xi_x), h.xy.push_back(o.xi_y);
    h.inv_len.push_back(1.0 / o.length);
    h.coef.push_back(coef);
    h.fxx.push_back(float(o.xi_x)), h.fxy.push_back(float(o.xi_y)), h.flen.push_back(float(o.length));
    h.finv.push_back(float(1.0 / o.length)), h.fcoef.push_back(float(coef));
  }
  // the same stencil in global memory, for the G > 1 kernels to stage in shared memory
  std::vector<double> dbl;
  std::vector<float> flt;
  for (const auto* v : {&h.xx, &h.xy, &h.inv_len, &h.coef}) dbl.insert(dbl.end(), v->begin(), v->end());
  for (const auto* v : {&h.fxx, &h.fxy, &h.flen, &h.finv, &h.fcoef}) flt.insert(flt.end(), v->begin(), v->end());
  // the linearised bond stiffness of linear_pcg (the same values as the CPU's)
  const LinearBondStiffness ks = linear_bond_stiffness(s, c, dV);
  std::vector<double> lin;
  for (const auto* v : {&ks.xx, &ks.xy, &ks.yy}) lin.insert(lin.end(), v->begin(), v->end());
  PT_CUDA(cudaMalloc(&g_lin, sizeof(double) * lin.size()));
  PT_CUDA(cudaMemcpy(g_lin, lin.data(), sizeof(double) * lin.size(), cudaMemcpyHostToDevice));
  PT_CUDA(cudaMalloc(&g_shift, sizeof(int) * K));
  PT_CUDA(cudaMalloc(&g_dbl, sizeof(double) * dbl.size()));
  PT_CUDA(cudaMalloc(&g_flt, sizeof(float) * flt.size()));
  PT_CUDA(cudaMemcpy(g_shift, h.shift.data(), sizeof(int) * K, cudaMemcpyHostToDevice));
  PT_CUDA(cudaMemcpy(g_dbl, dbl.data(), sizeof(double) * dbl.size(), cudaMemcpyHostToDevice));
  PT_CUDA(cudaMemcpy(g_flt, flt.data(), sizeof(float) * flt.size(), cudaMemcpyHostToDevice));
  {
    std::lock_guard<std::mutex> lk(g_const_mutex);
    g_stencils.emplace_back(this, std::move(h));
  }
  PT_CUDA(cudaStreamCreateWithFlags(&stream, cudaStreamNonBlocking));
  PT_CUDA(cudaMalloc(&fixed, N));
  PT_CUDA(cudaMalloc(&words, sizeof(std::uint32_t) * std::size_t(N) * W));
  if (arith == Arithmetic::Fp64Ieee) PT_CUDA(cudaMalloc(&T, sizeof(double) * N));
  if (arith == Arithmetic::Fp64) PT_CUDA(cudaMalloc(&phi, sizeof(double) * N));
  if (arith == Arithmetic::Fp32) PT_CUDA(cudaMalloc(&theta, sizeof(float) * N));
  // Every reduction kernel writes 2 partials per block: the force pass has
  // blocks() blocks (over N nodes), the d update vec_blocks() (over 2N dofs,
  // up to twice as many). Sized for the larger of the two; launches check it.
  // The force pass has blocks() blocks for any G up to kMaxGroup.
  partial_blocks = std::max(static_cast<int>((static_cast<long long>(N) * kMaxGroup + block - 1) / block),
                            vec_blocks());
  PT_CUDA(cudaMalloc(&partials, sizeof(double) * 2 * std::size_t(partial_blocks)));
  PT_CUDA(cudaMalloc(&evals, sizeof(unsigned long long)));
  PT_CUDA(cudaMemset(evals, 0, sizeof(unsigned long long)));
  PT_CUDA(cudaMalloc(&out, 2 * sizeof(double)));
  PT_CUDA(cudaMalloc(&st, sizeof(NcgState)));
  PT_CUDA(cudaMemset(st, 0, sizeof(NcgState)));
  ticket = &st->ticket;  // device address inside the state (see NcgState::ticket)
  PT_CUDA(cudaMalloc(&du, sizeof(double) * 2 * N));
  PT_CUDA(cudaMalloc(&dF, sizeof(double) * 2 * N));
  PT_CUDA(cudaMalloc(&dd, sizeof(double) * 2 * N));
}

CudaPmbImpl::~CudaPmbImpl() {
  {
    std::lock_guard<std::mutex> lk(g_const_mutex);
    if (g_const_owner == this) g_const_owner = nullptr;
    for (auto it = g_stencils.begin(); it != g_stencils.end(); ++it)
      if (it->first == this) {
        g_stencils.erase(it);
        break;
      }
  }
  for (void* p : {(void*)T, (void*)phi, (void*)theta, (void*)fixed, (void*)words, (void*)partials, (void*)evals,
                  (void*)out, (void*)st, (void*)du, (void*)dF, (void*)dd, (void*)g_shift, (void*)g_dbl,
                  (void*)g_flt, (void*)g_lin})
    if (p) cudaFree(p);
  if (stream) cudaStreamDestroy(stream);
}

void CudaPmbImpl::upload_constants() {
  std::lock_guard<std::mutex> lk(g_const_mutex);
  if (g_const_owner == this) return;
  HostStencil* h = stencil_of(this);
  PERITHERM_VERIFY(h != nullptr, "pmb (cuda): stencil not registered");
  const std::size_t nd = sizeof(double) * K, nf = sizeof(float) * K;
  PT_CUDA(cudaMemcpyToSymbolAsync(c_shift, h->shift.data(), sizeof(int) * K, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(c_xx, h->xx.data(), nd, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(c_xy, h->xy.data(), nd, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(c_inv_len, h->inv_len.data(), nd, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(c_coef, h->coef.data(), nd, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(f_xx, h->fxx.data(), nf, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(f_xy, h->fxy.data(), nf, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(f_len, h->flen.data(), nf, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(f_inv_len, h->finv.data(), nf, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaMemcpyToSymbolAsync(f_coef, h->fcoef.data(), nf, 0, cudaMemcpyHostToDevice, stream));
  PT_CUDA(cudaStreamSynchronize(stream));  // host vectors may go away; other streams see it after this
  g_const_owner = this;
}

void CudaPmbImpl::prepare(const double* T_host, const std::uint32_t* words_host, std::size_t nwords,
                          const std::uint8_t* fixed_host, double T_ref_) {
  PERITHERM_VERIFY(nwords == std::size_t(N) * W, "pmb (cuda): bond state does not match the grid");
  T_ref = T_ref_;
  aref = alpha * T_ref;
  PT_CUDA(cudaStreamSynchronize(stream));
  PT_CUDA(cudaMemcpy(words, words_host, sizeof(std::uint32_t) * nwords, cudaMemcpyHostToDevice));
  PT_CUDA(cudaMemcpy(fixed, fixed_host, N, cudaMemcpyHostToDevice));
  if (arith == Arithmetic::Fp64Ieee) {
    PT_CUDA(cudaMemcpy(T, T_host, sizeof(double) * N, cudaMemcpyHostToDevice));
  } else if (arith == Arithmetic::Fp64) {
    std::vector<double> h(N);
    for (int n = 0; n < N; ++n) h[n] = 0.5 + a2 * (T_host[n] - T_ref);
    PT_CUDA(cudaMemcpy(phi, h.data(), sizeof(double) * N, cudaMemcpyHostToDevice));
  } else {
    std::vector<float> h(N);
    for (int n = 0; n < N; ++n) h[n] = static_cast<float>(alpha * (T_host[n] - T_ref));
    PT_CUDA(cudaMemcpy(theta, h.data(), sizeof(float) * N, cudaMemcpyHostToDevice));
  }
  prepared = true;
}

void CudaPmbImpl::set_group(int g) {
  if (g != 1 && g != 2 && g != 4)
    throw RunError("CUDA backend: threads per node must be 1, 2 or 4 (got " + std::to_string(g) + ")");
  if (g != 1 && arith == Arithmetic::Fp64Ieee)
    throw RunError("CUDA backend: cuda_threads_per_node " + std::to_string(g) +
                   " needs cuda_fp64 fast or precision fp32 (the ieee variant keeps the CPU kernel's summation "
                   "order, one thread per node)");
  group = g;
}

int CudaPmbImpl::auto_group() const {
  // Measured on an H200 (docs/performance.md, session 3): G = 2 is the fastest
  // force pass at 67,500 nodes (24.6 us; G = 1 30.7, G = 4 25.4) and at
  // 405,000 nodes (109 us; G = 1 175, G = 4 120), in fp64 and fp32 alike.
  return arith == Arithmetic::Fp64Ieee ? 1 : 2;
}

void CudaPmbImpl::launch_force(const double* u, double* F, const double* d, ForceMode mode, Epilogue epi,
                               Guard guard) {
  PERITHERM_VERIFY(prepared, "pmb (cuda): prepare() was not called before use");
  upload_constants();
  ForceArgs a{u, F, d, T, phi, theta, fixed, words, g_shift, g_dbl, g_flt, N, W, K, nw, lastmask, a2, aref, st, guard, epi, partials,
              ticket, evals, out};
  const int nb = blocks();
  PERITHERM_VERIFY(nb <= partial_blocks, "pmb (cuda): force pass has more blocks than the reduction buffer");
  const int A = static_cast<int>(arith);
  const std::size_t shm = group > 1 ? staged_stencil_bytes(A, K) : 0;
#define PT_LAUNCH_G(AR, G)                                                                       \
  switch (mode) {                                                                                \
    case kNoDot: force_kernel<AR, kNoDot, G><<<nb, block, shm, stream>>>(a); break;              \
    case kDotD: force_kernel<AR, kDotD, G><<<nb, block, shm, stream>>>(a); break;                \
    case kDotFF_FS: force_kernel<AR, kDotFF_FS, G><<<nb, block, shm, stream>>>(a); break;        \
    case kDotFF: force_kernel<AR, kDotFF, G><<<nb, block, shm, stream>>>(a); break;              \
  }
#define PT_LAUNCH(AR)                  \
  switch (group) {                     \
    case 1: PT_LAUNCH_G(AR, 1) break;  \
    case 2: PT_LAUNCH_G(AR, 2) break;  \
    default: PT_LAUNCH_G(AR, 4) break; \
  }
  switch (arith) {
    case Arithmetic::Fp64: PT_LAUNCH(0) break;
    case Arithmetic::Fp64Ieee: PT_LAUNCH_G(1, 1) break;  // G = 1 only (set_group)
    case Arithmetic::Fp32: PT_LAUNCH(2) break;
  }
#undef PT_LAUNCH_G
#undef PT_LAUNCH
  PT_CUDA(cudaGetLastError());
}

// ---------------------------------------------------------------------------
static const std::string& option_or(const Params& p, const char* key, const std::string& def, std::string& buf) {
  buf = p.has(key) ? p.string(key) : def;
  return buf;
}

CudaPmbModel::CudaPmbModel(const Params& p, const Setup& s)
    : grid_(s.grid), cpu_(s.grid, s.stencil, s.material, s.threads) {
  if (p.has("kernel") && p.string("kernel") != "conical") p.error("kernel", "only the conical kernel is implemented");
  std::string buf;
  arith_ = arithmetic_from(s.precision, option_or(p, "cuda_fp64", "fast", buf));
  impl_ = std::make_unique<CudaPmbImpl>(s.grid, s.stencil, s.material, arith_);
  const std::string g = option_or(p, "cuda_threads_per_node", "auto", buf);
  try {
    impl_->set_group(g == "auto" ? impl_->auto_group() : std::stoi(g));
  } catch (const RunError& e) {
    p.error("cuda_threads_per_node", e.what());
  }
  if (s.run_info) {
    (*s.run_info)["execution.device"] = device_name();
    (*s.run_info)["execution.cuda_arithmetic"] = arithmetic_name(arith_);
  }
  s.log.info(std::string("mechanics.pmb: CUDA backend on ") + device_name() + ", arithmetic " +
             arithmetic_name(arith_) + ", " + std::to_string(impl_->group) + " thread(s) per node" +
             (g == "auto" ? " (auto)" : ""));
}

CudaPmbModel::CudaPmbModel(const Grid& g, const Stencil& st, const Material& mat, Arithmetic a)
    : grid_(g), cpu_(g, st, mat), arith_(a), impl_(std::make_unique<CudaPmbImpl>(g, st, mat, a)) {}

CudaPmbModel::~CudaPmbModel() = default;

void CudaPmbModel::prepare(const RunState& state) {
  prepare(state.fields.T, state.bonds, state.fields.fixed, state.reference_temperature);
}

void CudaPmbModel::prepare(std::span<const double> T, const BondState& bonds, std::span<const std::uint8_t> fixed,
                           double T_ref) {
  cpu_.prepare(T, bonds, fixed, T_ref);  // checks sizes and finiteness; keeps the mask
  impl_->prepare(T.data(), bonds.words().data(), bonds.words().size(), cpu_.fixed_mask().data(), T_ref);
}

void CudaPmbModel::force(std::span<const double> u, std::span<double> F) {
  const std::size_t n = dofs();
  PERITHERM_VERIFY(u.size() == n && F.size() == n, "pmb (cuda): vector sizes differ from 2N");
  auto& I = *impl_;
  PT_CUDA(cudaMemcpyAsync(I.du, u.data(), sizeof(double) * n, cudaMemcpyHostToDevice, I.stream));
  I.launch_force(I.du, I.dF, nullptr, kNoDot, kStore);
  PT_CUDA(cudaMemcpyAsync(F.data(), I.dF, sizeof(double) * n, cudaMemcpyDeviceToHost, I.stream));
  PT_CUDA(cudaStreamSynchronize(I.stream));
}

double CudaPmbModel::force_dot(std::span<const double> u, std::span<const double> d, std::span<double> F) {
  const std::size_t n = dofs();
  PERITHERM_VERIFY(u.size() == n && F.size() == n && d.size() == n, "pmb (cuda): vector sizes differ from 2N");
  auto& I = *impl_;
  PT_CUDA(cudaMemcpyAsync(I.du, u.data(), sizeof(double) * n, cudaMemcpyHostToDevice, I.stream));
  PT_CUDA(cudaMemcpyAsync(I.dd, d.data(), sizeof(double) * n, cudaMemcpyHostToDevice, I.stream));
  I.launch_force(I.du, I.dF, I.dd, kDotD, kStore);
  double dot[2] = {0, 0};
  PT_CUDA(cudaMemcpyAsync(F.data(), I.dF, sizeof(double) * n, cudaMemcpyDeviceToHost, I.stream));
  PT_CUDA(cudaMemcpyAsync(dot, I.out, sizeof(dot), cudaMemcpyDeviceToHost, I.stream));
  unsigned int ticket = 0;
  PT_CUDA(cudaMemcpyAsync(&ticket, I.ticket, sizeof(ticket), cudaMemcpyDeviceToHost, I.stream));
  PT_CUDA(cudaStreamSynchronize(I.stream));
  if (ticket != 0)
    throw RunError("CUDA backend: internal error: the reduction of F.d did not complete (ticket " +
                   std::to_string(ticket) + ", expected 0)");
  return dot[0];
}

void CudaPmbModel::set_threads_per_node(int g) { impl_->set_group(g); }
int CudaPmbModel::threads_per_node() const { return impl_->group; }
int CudaPmbModel::auto_threads_per_node() const { return impl_->auto_group(); }

long CudaPmbModel::force_evaluations() const {
  unsigned long long e = 0;
  PT_CUDA(cudaStreamSynchronize(impl_->stream));
  PT_CUDA(cudaMemcpy(&e, impl_->evals, sizeof(e), cudaMemcpyDeviceToHost));
  return static_cast<long>(e);
}

}  // namespace peritherm::pmb::cuda
