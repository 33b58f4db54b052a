// CUDA backend of the mechanics `pmb` (issue 7): the stencil force kernel.
// G threads per node; the node's own displacement and thermal value in
// registers; neighbours read through the read-only cache (__ldg) at the
// constant shift dj*nx + di of each offset; the offsets with their reference
// geometry staged from this model instance's global memory into shared
// memory by each block (with G = 1 the loop over k is warp-uniform, so every
// shared read is a broadcast); one bit per bond, no per-bond index lists.
// The bond law is bond_law.hpp's add_bond_force, the same template the CPU
// kernel calls (with the Ieee policy the very same operations). The bit loop
// visits the offsets in increasing k like the CPU kernel, so the per-node
// sums are taken in the same order.
#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/copy_threads.hpp"
#include "core/error.hpp"
#include "core/schema.hpp"
#include "pmb_cuda_impl.cuh"

namespace peritherm::pmb::cuda {

void check(cudaError_t e, const char* what) {
  if (e != cudaSuccess)
    throw RunError(std::string("CUDA backend: ") + what + ": " + cudaGetErrorString(e));
}

namespace {
constexpr std::size_t kStageMin = std::size_t(1) << 20;  // below: a direct cudaMemcpyAsync
}

PinnedStaging::~PinnedStaging() {
  if (done_) {
    if (pending_) cudaEventSynchronize(done_);  // the DMA from buf_ must end before buf_ is freed
    cudaEventDestroy(done_);
  }
}

void PinnedStaging::reserve(std::size_t bytes) {
  if (pending_) {
    PT_CUDA(cudaEventSynchronize(done_));
    pending_ = false;
  }
  if (buf_.size() < bytes) buf_.allocate(bytes);
}

void PinnedStaging::to_device(void* dev, const void* host, std::size_t bytes, cudaStream_t s) {
  if (bytes < kStageMin) {
    PT_CUDA(cudaMemcpyAsync(dev, host, bytes, cudaMemcpyHostToDevice, s));
    return;
  }
  reserve(bytes);
  copy_on_threads(buf_.get(), host, bytes);
  PT_CUDA(cudaMemcpyAsync(dev, buf_.get(), bytes, cudaMemcpyHostToDevice, s));
  if (!done_) PT_CUDA(cudaEventCreateWithFlags(&done_, cudaEventDisableTiming));
  PT_CUDA(cudaEventRecord(done_, s));
  pending_ = true;
}

void PinnedStaging::to_host(void* host, const void* dev, std::size_t bytes, cudaStream_t s) {
  if (bytes < kStageMin) {
    PT_CUDA(cudaMemcpyAsync(host, dev, bytes, cudaMemcpyDeviceToHost, s));
    PT_CUDA(cudaStreamSynchronize(s));
    return;
  }
  reserve(bytes);
  PT_CUDA(cudaMemcpyAsync(buf_.get(), dev, bytes, cudaMemcpyDeviceToHost, s));
  PT_CUDA(cudaStreamSynchronize(s));
  copy_on_threads(host, buf_.get(), bytes);
}

namespace {
// The words of cur that differ from shadow: shadow takes them, and the first cap go into the list
// (idx, val); count ends as the number of changed words (more than cap: the list is incomplete).
__global__ void __launch_bounds__(256) k_changed_words(const std::uint32_t* cur, std::uint32_t* shadow,
                                                       long long n, unsigned int cap, unsigned int* count,
                                                       std::uint32_t* idx, std::uint32_t* val) {
  for (long long i = blockIdx.x * 256LL + threadIdx.x; i < n; i += 256LL * gridDim.x) {
    const std::uint32_t c = cur[i];
    if (c == shadow[i]) continue;
    shadow[i] = c;
    const unsigned int p = atomicAdd(count, 1u);
    if (p < cap) idx[p] = static_cast<std::uint32_t>(i), val[p] = c;
  }
}
}  // namespace

void ChangedCopy::whole(void* host, const void* dev, std::size_t bytes, cudaStream_t s, PinnedStaging& staging) {
  staging.to_host(host, dev, bytes, s);
  host_sent(host, dev, bytes, s);
  PT_CUDA(cudaStreamSynchronize(s));  // to_host returns with its work done (the shadow's copy included)
  last_ = bytes / 4;
}

void ChangedCopy::host_sent(const void* host, const void* dev, std::size_t bytes, cudaStream_t s) {
  PERITHERM_VERIFY(bytes % 4 == 0 && bytes / 4 < (std::size_t(1) << 32), "ChangedCopy: not a 32-bit word array");
  const std::size_t n = bytes / 4;
  if (shadow_.size() != n) shadow_.allocate(n);
  PT_CUDA(cudaMemcpyAsync(shadow_.get(), dev, bytes, cudaMemcpyDeviceToDevice, s));
  host_ = host;
}

void ChangedCopy::to_host(void* host, const void* dev, std::size_t bytes, bool host_current, cudaStream_t s,
                          PinnedStaging& staging) {
  const std::size_t n = bytes / 4;
  if (!host_current || host != host_ || n == 0 || n != shadow_.size() || bytes % 4 != 0)
    return whole(host, dev, bytes, s, staging);
  const unsigned int cap = static_cast<unsigned int>(std::max<std::size_t>(n / 16, 1));
  if (idx_.size() < cap) {
    idx_.allocate(cap), val_.allocate(cap);
    idx_h_.allocate(cap), val_h_.allocate(cap);
  }
  if (!count_) count_.allocate(1), count_h_.allocate(1);
  PT_CUDA(cudaMemsetAsync(count_.get(), 0, sizeof(unsigned int), s));
  const int nb = static_cast<int>(std::min<long long>((static_cast<long long>(n) + 255) / 256, 4 * 132 * 4));
  k_changed_words<<<nb, 256, 0, s>>>(static_cast<const std::uint32_t*>(dev), shadow_.get(), static_cast<long long>(n),
                                     cap, count_.get(), idx_.get(), val_.get());
  PT_CUDA(cudaGetLastError());
  PT_CUDA(cudaMemcpyAsync(count_h_.get(), count_.get(), sizeof(unsigned int), cudaMemcpyDeviceToHost, s));
  PT_CUDA(cudaStreamSynchronize(s));
  const unsigned int c = count_h_[0];
  if (c > cap) {  // the shadow is dev already: the whole array to the host
    staging.to_host(host, dev, bytes, s);
    last_ = n;
    return;
  }
  if (c) {
    PT_CUDA(cudaMemcpyAsync(idx_h_.get(), idx_.get(), sizeof(std::uint32_t) * c, cudaMemcpyDeviceToHost, s));
    PT_CUDA(cudaMemcpyAsync(val_h_.get(), val_.get(), sizeof(std::uint32_t) * c, cudaMemcpyDeviceToHost, s));
    PT_CUDA(cudaStreamSynchronize(s));
    std::uint32_t* h = static_cast<std::uint32_t*>(host);
    for (unsigned int k = 0; k < c; ++k) h[idx_h_[k]] = val_h_[k];
  }
  last_ = c;
}

std::string changed_copy_check(std::size_t n, unsigned seed) {
  std::vector<std::uint32_t> truth(n), host(n, 0);
  std::uint64_t x = 0x9E3779B97F4A7C15ull ^ seed;
  auto next = [&x] {  // xorshift64*
    x ^= x >> 12, x ^= x << 25, x ^= x >> 27;
    return static_cast<std::uint32_t>((x * 0x2545F4914F6CDD1Dull) >> 32);
  };
  for (auto& w : truth) w = next();
  Stream stream;
  PinnedStaging staging;
  ChangedCopy copy;
  Buffer<std::uint32_t> dev = Buffer<std::uint32_t>::from_host(truth.data(), n);
  const std::size_t cap = std::max<std::size_t>(n / 16, 1);
  struct Round {
    std::size_t change;
    bool current;
  };
  const Round rounds[] = {{0, true}, {0, true}, {1, true}, {7, true}, {cap, true}, {cap + 1, true},
                          {n / 2, true}, {3, false}, {5, true}};
  std::string err;
  std::vector<std::size_t> perm(n);
  for (std::size_t i = 0; i < n; ++i) perm[i] = i;
  int r = 0;
  for (const Round& rd : rounds) {
    // rd.change distinct words changed (a partial Fisher-Yates shuffle picks them), each by a nonzero xor
    for (std::size_t k = 0; k < rd.change && r > 0; ++k) {
      std::swap(perm[k], perm[k + next() % (n - k)]);
      truth[perm[k]] ^= 1u << (k % 32);
    }
    // in the copy's stream, as the failure round's kernels change the bits and damage (a copy in another
    // stream, unordered with the shadow's update, could be overtaken by it)
    PT_CUDA(cudaMemcpyAsync(dev.get(), truth.data(), sizeof(std::uint32_t) * n, cudaMemcpyHostToDevice, stream));
    copy.to_host(host.data(), dev.get(), sizeof(std::uint32_t) * n, rd.current && r > 0, stream, staging);
    const std::size_t want = r == 0 || !rd.current || rd.change > cap ? n : rd.change;
    if (host != truth) err += "round " + std::to_string(r) + ": the host differs from the device; ";
    if (copy.last_words() != want)
      err += "round " + std::to_string(r) + ": " + std::to_string(copy.last_words()) + " words sent, expected " +
             std::to_string(want) + "; ";
    ++r;
  }
  return err;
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
// The arithmetic policies of the bond law (bond_law.hpp), by Arithmetic code.
template <int A>
struct Policy;
template <>
struct Policy<0> {
  using type = bond::Fast;
};
template <>
struct Policy<1> {
  using type = bond::Ieee;
};
template <>
struct Policy<2> {
  using type = bond::Fp32;
};

// Guards of the force pass (single flag read, device scalars).
__device__ __forceinline__ bool guard_ok(const NcgState* st, int g) {
  if (g == kAlways) return true;
  const bool go = st->active && !st->stalled;
  return g == kGo ? go : (go && st->ls_active);
}

__device__ void run_epilogue(int epi, NcgState* st, double* out, double p0, double p1) {
  switch (epi) {
    case kStore: out[0] = p0, out[1] = p1; break;
    case kEtaPrev: st->ls.eta_prev = p0; break;        // line 14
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
  const double* node_d;  // the node thermal values (Ieee: T, Fast: phi)
  const float* node_f;   // (Fp32: theta)
  const std::uint8_t* fixed;
  const std::uint32_t* words;
  const int* shift;      // the instance's stencil in global memory (staged into shared)
  const double* geom_d;  // 5K: xi_x, xi_y, 1/|xi|, |xi|, coef
  const float* geom_f;
  int N, W, K, nw;
  std::uint32_t lastmask;
  bond::Thermal thermal;
  NcgState* st;
  int guard, epi;
  double* partials;
  unsigned int* ticket;
  unsigned long long* evals;
  double* out;
};

// Shared-memory bytes of the staged stencil: 5K reals of the policy, then K ints (shifts).
inline std::size_t staged_stencil_bytes(int A, int K) {
  return std::size_t(K) * ((A == 2 ? 5 * sizeof(float) : 5 * sizeof(double)) + sizeof(int));
}

template <int A>
__device__ __forceinline__ typename Policy<A>::type::node node_value(const ForceArgs& a, int n) {
  if constexpr (A == 2)
    return __ldg(a.node_f + n);
  else
    return __ldg(a.node_d + n);
}

// Stages the instance's stencil into shared memory: returns the 5K reals; the
// K shifts follow them.
template <class R>
__device__ __forceinline__ const R* stage_stencil(const R* geom, const int* shift, int K, void* staged,
                                                  const int*& s_shift) {
  R* g = static_cast<R*>(staged);
  for (int i = threadIdx.x; i < 5 * K; i += blockDim.x) g[i] = geom[i];
  int* sh = reinterpret_cast<int*>(g + 5 * K);
  for (int i = threadIdx.x; i < K; i += blockDim.x) sh[i] = shift[i];
  __syncthreads();
  s_shift = sh;
  return g;
}

// G threads per node. Lane `sub` of a node's group visits bits sub, sub + G,
// ... of each word in increasing k; the group's partial forces are summed by
// shuffles in a fixed tree order (deterministic).
template <int A, int MODE, int G>
__global__ void __launch_bounds__(256) force_kernel(ForceArgs a) {
  using P = typename Policy<A>::type;
  using R = typename P::real;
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
  const int K = a.K;
  const int* s_shift = nullptr;
  const R* sg;
  if constexpr (A == 2)
    sg = stage_stencil<float>(a.geom_f, a.shift, K, staged, s_shift);
  else
    sg = stage_stencil<double>(a.geom_d, a.shift, K, staged, s_shift);
  const int t = blockIdx.x * blockDim.x + threadIdx.x;
  const int n = t / G, sub = t % G;  // G divides 32: a node's lanes share a warp
  if (t == 0) atomicAdd(a.evals, 1ull);
  const int N = a.N;
  double fx = 0, fy = 0;
  if (n < N && !a.fixed[n]) {
    const double* __restrict__ ux = a.u;
    const double* __restrict__ uy = a.u + N;
    const double uxn = ux[n], uyn = uy[n];
    const auto tn = node_value<A>(a, n);
    R gx = 0, gy = 0;  // accumulators in the policy's precision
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
        const int nb = n + s_shift[k];
        const double ex = __ldg(ux + nb) - uxn;  // eta (Eq. 4), in FP64
        const double ey = __ldg(uy + nb) - uyn;
        const bond::Geometry<R> o{sg[k], sg[K + k], sg[2 * K + k], sg[3 * K + k], sg[4 * K + k]};
        bond::add_bond_force<P>(o, static_cast<R>(ex), static_cast<R>(ey), tn, node_value<A>(a, nb), a.thermal,
                                gx, gy);  // Eqs. 6, 7, 12
      }
    }
    fx = gx, fy = gy;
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

}  // namespace peritherm::pmb::cuda

// ---------------------------------------------------------------------------
namespace peritherm {
using namespace pmb::cuda;

// At most this many force offsets: their staged stencil must fit a block's
// shared memory (48 KiB without opt-in) with room to spare.
constexpr int kMaxK = 1024;

DeviceMechanics::DeviceMechanics(const Grid& g, const Stencil& s, double c, double alpha, Arithmetic a,
                                 const LinearBondStiffness& stiffness)
    : arith(a) {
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
                                std::to_string(kMaxK) + " fit in a block's shared memory");
  thermal = pmb::bond::Thermal::of(alpha, 0.0);  // T_ref comes with prepare
  upload_stencil(g, s, c, stiffness);
  allocate_state();
}

// The stencil of this instance: the same geometry and coefficients as the CPU
// model (pmb::bond_geometries with the CPU model's c), and its linearised stiffness.
void DeviceMechanics::upload_stencil(const Grid& g, const Stencil& s, double c, const LinearBondStiffness& stiffness) {
  const auto geom = pmb::bond_geometries(s, c, g.node_volume());
  const auto sh = pmb::bond_shifts(s, g.nx);
  std::vector<int> shift_h(K);
  std::vector<double> gd(5 * std::size_t(K));
  std::vector<float> gf(5 * std::size_t(K));
  for (int k = 0; k < K; ++k) {
    const pmb::bond::Geometry<double>& o = geom[k];
    shift_h[k] = static_cast<int>(sh[k]);
    const double v[5] = {o.xx, o.xy, o.inv_len, o.len, o.coef};
    for (int j = 0; j < 5; ++j) gd[j * K + k] = v[j], gf[j * K + k] = static_cast<float>(v[j]);
  }
  std::vector<double> l;
  for (const auto* v : {&stiffness.xx, &stiffness.xy, &stiffness.yy}) l.insert(l.end(), v->begin(), v->end());
  PERITHERM_VERIFY(l.size() == 3 * std::size_t(K), "pmb (cuda): the bond stiffness does not match the stencil");
  std::vector<int> di_h(K), dj_h(K);
  for (int k = 0; k < K; ++k) di_h[k] = s.offsets[k].di, dj_h[k] = s.offsets[k].dj;
  di = Buffer<int>::from_host(di_h.data(), di_h.size());
  dj = Buffer<int>::from_host(dj_h.data(), dj_h.size());
  shift = Buffer<int>::from_host(shift_h.data(), shift_h.size());
  geom_d = Buffer<double>::from_host(gd.data(), gd.size());
  geom_f = Buffer<float>::from_host(gf.data(), gf.size());
  lin = Buffer<double>::from_host(l.data(), l.size());
}

void DeviceMechanics::allocate_state() {
  fixed.allocate(N);
  words.allocate(std::size_t(N) * W);
  if (arith == Arithmetic::Fp32)
    node_f.allocate(N);
  else
    node_d.allocate(N);
  // Every reduction kernel writes 2 partials per block: the force pass has
  // blocks() blocks (over N nodes), the d update vec_blocks() (over 2N dofs,
  // up to twice as many). Sized for the larger of the two; launches check it.
  // The force pass has blocks() blocks for any G up to kMaxGroup.
  partial_blocks = std::max(static_cast<int>((static_cast<long long>(N) * kMaxGroup + block - 1) / block),
                            vec_blocks());
  partials.allocate(2 * std::size_t(partial_blocks));
  evals.allocate(1);
  evals.zero();
  out.allocate(2);
  st.allocate(1);
  st.zero();
  ticket = &st.get()->ticket;  // device address inside the state (see NcgState::ticket)
  du.allocate(2 * std::size_t(N));
  dF.allocate(2 * std::size_t(N));
  dd.allocate(2 * std::size_t(N));
}

// The node values of the thermal term (bond_law.hpp, node_thermal) from T on the device. Until
// session 18 the host computed them into a fresh array each prepare and uploaded it from pageable
// memory, besides T itself (14 s of a 192 s run at 1.62M nodes, session 18): now only T travels.
template <class P, class V>
__global__ void __launch_bounds__(256) k_node_thermal(int N, const double* T, pmb::bond::Thermal t, V* out) {
  for (int n = blockIdx.x * blockDim.x + threadIdx.x; n < N; n += gridDim.x * blockDim.x)
    out[n] = P::node_thermal(T[n], t);
}

void DeviceMechanics::words_from_host(const std::uint32_t* host, std::size_t nwords, std::uint64_t version) {
  PERITHERM_VERIFY(nwords == std::size_t(N) * W, "pmb (cuda): bond state does not match the grid");
  staging.to_device(words.get(), host, sizeof(std::uint32_t) * nwords, stream);
  words_back.host_sent(host, words.get(), sizeof(std::uint32_t) * nwords, stream);
  words_host = host;
  words_version = version;
}

void DeviceMechanics::words_to_host(BondState& bonds) {
  PERITHERM_VERIFY(bonds.words().size() == std::size_t(N) * W, "pmb (cuda): bond state does not match the grid");
  // the host's bits are the device's of the last exchange when they are still that version (words_back
  // then holds them as well: words_from_host and this are the only exchanges)
  const bool current = words_host == bonds.words().data() && words_version == bonds.version();
  std::span<std::uint32_t> w = bonds.words_mut();  // a new host version ...
  words_back.to_host(w.data(), words.get(), sizeof(std::uint32_t) * w.size(), current, stream, staging);
  words_host = w.data();  // ... which the device bits are
  words_version = bonds.version();
}

void DeviceMechanics::prepare(const double* T_host, const std::uint32_t* words_host, std::size_t nwords,
                              const std::uint8_t* fixed_host, double T_ref, std::uint64_t bonds_version) {
  PERITHERM_VERIFY(nwords == std::size_t(N) * W, "pmb (cuda): bond state does not match the grid");
  thermal = pmb::bond::Thermal::of(thermal.alpha, T_ref);
  PT_CUDA(cudaStreamSynchronize(stream));
  // Every upload goes into the model's stream (non-blocking: a plain cudaMemcpy
  // on the legacy stream returns from pageable memory before its DMA lands and
  // is not ordered before this stream's kernels).
  // The device bits are copied from the host unless they already are this
  // version of these host bits (the failure rounds on the device changed
  // them and refreshed the host from them: DeviceStep::bonds_to_host).
  if (bonds_version == 0 || this->words_host != words_host || words_version != bonds_version)
    words_from_host(words_host, nwords, bonds_version);
  PT_CUDA(cudaMemcpyAsync(fixed.get(), fixed_host, N, cudaMemcpyHostToDevice, stream));
  // T to the device (for Ieee the node value is T itself), then the node values from it
  if (arith == Arithmetic::Fp64Ieee) {
    staging.to_device(node_d.get(), T_host, sizeof(double) * N, stream);
  } else {
    if (!T) T.allocate(N);
    staging.to_device(T.get(), T_host, sizeof(double) * N, stream);
    const int nb = std::min((N + 255) / 256, kVecBlocksMax);
    if (arith == Arithmetic::Fp64)
      k_node_thermal<pmb::bond::Fast><<<nb, 256, 0, stream>>>(N, T.get(), thermal, node_d.get());
    else
      k_node_thermal<pmb::bond::Fp32><<<nb, 256, 0, stream>>>(N, T.get(), thermal, node_f.get());
    PT_CUDA(cudaGetLastError());
  }
  T_prepared = true;  // T is on the device: T.get(), or node_d for Ieee (T_device())
  // the host arrays are the caller's again when this returns, pinned or not
  PT_CUDA(cudaStreamSynchronize(stream));
  u_solved_for = nullptr;  // a solve follows: the last one's u is no longer current
  prepared = true;
}

void DeviceMechanics::keep_solution(const double* d_u, const double* host_u, bool wait) {
  if (!u_solved) u_solved.allocate(2 * std::size_t(N));
  PT_CUDA(cudaMemcpyAsync(u_solved.get(), d_u, sizeof(double) * 2 * std::size_t(N), cudaMemcpyDeviceToDevice, stream));
  // a solver that frees its buffers after this needs the copy done first
  if (wait) PT_CUDA(cudaStreamSynchronize(stream));
  u_solved_for = host_u;
}

void DeviceMechanics::set_group(int g) {
  if (g != 1 && g != 2 && g != 4)
    throw RunError("CUDA backend: threads per node must be 1, 2 or 4 (got " + std::to_string(g) + ")");
  if (g != 1 && arith == Arithmetic::Fp64Ieee)
    throw RunError("CUDA backend: cuda_threads_per_node " + std::to_string(g) +
                   " needs cuda_fp64 fast or precision fp32 (the ieee variant keeps the CPU kernel's summation "
                   "order, one thread per node)");
  group = g;
}

int DeviceMechanics::auto_group() const {
  // Measured on an H200 (docs/performance.md, session 3): G = 2 is the fastest
  // force pass at 67,500 nodes (24.6 us; G = 1 30.7, G = 4 25.4) and at
  // 405,000 nodes (109 us; G = 1 175, G = 4 120), in fp64 and fp32 alike.
  return arith == Arithmetic::Fp64Ieee ? 1 : 2;
}

namespace {
template <int A, int G>
void launch_mode(ForceMode mode, int nb, int block, std::size_t shm, cudaStream_t stream, const ForceArgs& a) {
  switch (mode) {
    case kNoDot: force_kernel<A, kNoDot, G><<<nb, block, shm, stream>>>(a); break;
    case kDotD: force_kernel<A, kDotD, G><<<nb, block, shm, stream>>>(a); break;
    case kDotFF_FS: force_kernel<A, kDotFF_FS, G><<<nb, block, shm, stream>>>(a); break;
    case kDotFF: force_kernel<A, kDotFF, G><<<nb, block, shm, stream>>>(a); break;
  }
}
template <int A>
void launch_group(int group, ForceMode mode, int nb, int block, std::size_t shm, cudaStream_t stream,
                  const ForceArgs& a) {
  switch (group) {
    case 1: launch_mode<A, 1>(mode, nb, block, shm, stream, a); break;
    case 2: launch_mode<A, 2>(mode, nb, block, shm, stream, a); break;
    default: launch_mode<A, 4>(mode, nb, block, shm, stream, a); break;
  }
}
}  // namespace

void DeviceMechanics::launch_force(const double* u, double* F, const double* d, ForceMode mode, Epilogue epi,
                                   Guard guard) {
  PERITHERM_VERIFY(prepared, "pmb (cuda): prepare() was not called before use");
  ForceArgs a{u,         F,          d,        node_d.get(), node_f.get(), fixed.get(), words.get(),
              shift.get(), geom_d.get(), geom_f.get(), N,     W,            K,           nw,
              lastmask,  thermal,    st.get(), guard,        epi,          partials.get(), ticket,
              evals.get(), out.get()};
  const int nb = blocks();
  PERITHERM_VERIFY(nb <= partial_blocks, "pmb (cuda): force pass has more blocks than the reduction buffer");
  const std::size_t shm = staged_stencil_bytes(static_cast<int>(arith), K);
  switch (arith) {
    case Arithmetic::Fp64: launch_group<0>(group, mode, nb, block, shm, stream, a); break;
    case Arithmetic::Fp64Ieee: launch_mode<1, 1>(mode, nb, block, shm, stream, a); break;  // G = 1 only (set_group)
    case Arithmetic::Fp32: launch_group<2>(group, mode, nb, block, shm, stream, a); break;
  }
  PT_CUDA(cudaGetLastError());
}

}  // namespace peritherm

namespace peritherm::pmb::cuda {

// ---------------------------------------------------------------------------
static const std::string& option_or(const Params& p, const char* key, const std::string& def, std::string& buf) {
  buf = p.has(key) ? p.string(key) : def;
  return buf;
}

CudaPmbModel::CudaPmbModel(const Params& p, const Setup& s)
    : grid_(s.grid), stencil_(s.stencil), cpu_(s.grid, s.stencil, s.material, s.threads) {
  if (p.has("kernel") && p.string("kernel") != "conical") p.error("kernel", "only the conical kernel is implemented");
  std::string buf;
  arith_ = arithmetic_from(s.precision, option_or(p, "cuda_fp64", "fast", buf));
  impl_ = std::make_unique<DeviceMechanics>(s.grid, s.stencil, cpu_.spring_constant(), s.material.thermal_expansion,
                                            arith_, *cpu_.linear_bond_stiffness());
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
    : grid_(g),
      stencil_(st),
      cpu_(g, st, mat),
      arith_(a),
      impl_(std::make_unique<DeviceMechanics>(g, st, cpu_.spring_constant(), mat.thermal_expansion, a,
                                              *cpu_.linear_bond_stiffness())) {}

CudaPmbModel::~CudaPmbModel() = default;

void CudaPmbModel::prepare(const RunState& state) {
  prepare(state.fields.T, state.bonds, state.fields.fixed, state.reference_temperature);
}

void CudaPmbModel::prepare(std::span<const double> T, const BondState& bonds, std::span<const std::uint8_t> fixed,
                           double T_ref) {
  cpu_.prepare(T, bonds, fixed, T_ref);  // checks sizes and finiteness; keeps the mask
  impl_->prepare(T.data(), bonds.words().data(), bonds.words().size(), cpu_.fixed_mask().data(), T_ref,
                 bonds.version());
}

DeviceStep* CudaPmbModel::device_step() {
  if (!step_) step_ = std::make_unique<CudaDeviceStep>(*impl_, grid_, stencil_);
  return step_.get();
}

void CudaPmbModel::force(std::span<const double> u, std::span<double> F) {
  const std::size_t n = dofs();
  PERITHERM_VERIFY(u.size() == n && F.size() == n, "pmb (cuda): vector sizes differ from 2N");
  auto& I = *impl_;
  PT_CUDA(cudaMemcpyAsync(I.du.get(), u.data(), sizeof(double) * n, cudaMemcpyHostToDevice, I.stream));
  I.launch_force(I.du.get(), I.dF.get(), nullptr, kNoDot, kStore);
  PT_CUDA(cudaMemcpyAsync(F.data(), I.dF.get(), sizeof(double) * n, cudaMemcpyDeviceToHost, I.stream));
  PT_CUDA(cudaStreamSynchronize(I.stream));
}

double CudaPmbModel::force_dot(std::span<const double> u, std::span<const double> d, std::span<double> F) {
  const std::size_t n = dofs();
  PERITHERM_VERIFY(u.size() == n && F.size() == n && d.size() == n, "pmb (cuda): vector sizes differ from 2N");
  auto& I = *impl_;
  PT_CUDA(cudaMemcpyAsync(I.du.get(), u.data(), sizeof(double) * n, cudaMemcpyHostToDevice, I.stream));
  PT_CUDA(cudaMemcpyAsync(I.dd.get(), d.data(), sizeof(double) * n, cudaMemcpyHostToDevice, I.stream));
  I.launch_force(I.du.get(), I.dF.get(), I.dd.get(), kDotD, kStore);
  double dot[2] = {0, 0};
  PT_CUDA(cudaMemcpyAsync(F.data(), I.dF.get(), sizeof(double) * n, cudaMemcpyDeviceToHost, I.stream));
  PT_CUDA(cudaMemcpyAsync(dot, I.out.get(), sizeof(dot), cudaMemcpyDeviceToHost, I.stream));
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
  PT_CUDA(cudaMemcpy(&e, impl_->evals.get(), sizeof(e), cudaMemcpyDeviceToHost));
  return static_cast<long>(e);
}

}  // namespace peritherm::pmb::cuda
