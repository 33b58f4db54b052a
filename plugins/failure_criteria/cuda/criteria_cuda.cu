// The built-in failure criteria on the GPU (issue 15, item 2): the same
// decisions as critical_stretch.cpp, bridging_bonds.cpp and weak_nodes.cpp (the host-device
// functions of criteria_law.hpp) on the resident fields of a failure round
// (DeviceFields: u, v, T, damage and the model's device bond bits), with the
// same decide-then-break as failure_criteria.hpp: every intact owned
// force-carrying bond is decided first (one thread per node, its owned
// offsets in increasing k, marks in its own words), then every node clears
// its own halves from its own marks and its neighbours' (one thread per
// node, writing only its own words). The count is an integer sum: exact in
// any order. Results do not depend on block scheduling.
#include <cuda_runtime.h>

#include <vector>

#include "../failure_criteria.hpp"
#include "core/error.hpp"
#include "cuda/pmb_cuda_impl.cuh"

namespace peritherm::failure::cuda {
using pmb::cuda::Buffer;
using pmb::cuda::PinnedBuffer;

namespace {
constexpr int kBlock = 256;
int blocks_for(long long n) { return static_cast<int>((n + kBlock - 1) / kBlock); }

// Pass 1: decide. mark[n * nw + q] gets bit b for each owned intact bond
// (n, 32 q + b) that decide() breaks; count += their number.
template <class Decide>
__global__ void k_decide(const std::uint32_t* words, int W, int nw, int N, const int* shift,
                         const std::uint32_t* owned, std::uint32_t* mark, unsigned long long* count, Decide decide) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  const std::uint32_t* w = words + static_cast<std::size_t>(n) * W;
  unsigned int c = 0;
  for (int q = 0; q < nw; ++q) {
    std::uint32_t wq = w[q] & owned[q];  // owned intact force-carrying bonds, increasing k
    std::uint32_t m = 0;
    while (wq) {
      const int b = __ffs(wq) - 1;
      wq &= wq - 1;
      const int k = 32 * q + b;
      if (decide(n, n + shift[k], k)) {
        m |= 1u << b;
        ++c;
      }
    }
    mark[static_cast<std::size_t>(n) * nw + q] = m;
  }
  if (c) atomicAdd(count, static_cast<unsigned long long>(c));
}

// Pass 2: each node clears its own halves: the owned ones from its marks,
// the others from the owner's mark (neighbour, opposite offset).
__global__ void k_clear(std::uint32_t* words, int W, int nw, int K, int N, const int* shift,
                        const std::uint32_t* owned, const int* opposite, const std::uint32_t* mark) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  std::uint32_t* w = words + static_cast<std::size_t>(n) * W;
  for (int q = 0; q < nw; ++q) {
    std::uint32_t wq = w[q];
    const int ke = min(32, K - 32 * q);
    for (int b = 0; b < ke; ++b) {
      const std::uint32_t bit = 1u << b;
      if (!(wq & bit)) continue;
      const int k = 32 * q + b;
      bool brk;
      if (owned[q] & bit) {
        brk = mark[static_cast<std::size_t>(n) * nw + q] & bit;
      } else {
        const int nb = n + shift[k];
        const int kb = opposite[k];
        brk = (mark[static_cast<std::size_t>(nb) * nw + (kb >> 5)] >> (kb & 31)) & 1u;
      }
      if (brk) wq &= ~bit;
    }
    w[q] = wq;
  }
}

// The stencil data of decide-then-break (owned masks, opposite offsets) and
// its scratch (marks, count), for one criterion.
class DeviceDecide {
 public:
  DeviceDecide(const Stencil& s, int N) : N_(N), K_(s.force_count), nw_((s.force_count + 31) / 32) {
    const std::vector<std::uint32_t> owned = owned_masks(s);  // the CPU's (failure_criteria.hpp)
    std::vector<int> opp(K_);
    for (int k = 0; k < K_; ++k) opp[k] = s.offsets[k].opposite;
    owned_ = Buffer<std::uint32_t>::from_host(owned.data(), owned.size());
    opposite_ = Buffer<int>::from_host(opp.data(), opp.size());
    mark_.allocate(static_cast<std::size_t>(N) * nw_);
    count_.allocate(1);
    host_count_.allocate(1);
  }
  template <class Decide>
  std::size_t run(DeviceFields& f, const Decide& decide) {
    DeviceMechanics& d = *f.dev;
    PERITHERM_VERIFY(d.N == N_ && d.K == K_ && d.nw == nw_, "failure criterion (cuda): the model's stencil differs");
    const cudaStream_t sm = d.stream;
    PT_CUDA(cudaMemsetAsync(count_.get(), 0, sizeof(unsigned long long), sm));
    k_decide<<<blocks_for(N_), kBlock, 0, sm>>>(d.words.get(), d.W, nw_, N_, d.shift.get(), owned_.get(), mark_.get(),
                                                count_.get(), decide);
    PT_CUDA(cudaGetLastError());
    PT_CUDA(cudaMemcpyAsync(host_count_.get(), count_.get(), sizeof(unsigned long long), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    const std::size_t count = static_cast<std::size_t>(host_count_[0]);
    if (count == 0) return 0;
    k_clear<<<blocks_for(N_), kBlock, 0, sm>>>(d.words.get(), d.W, nw_, K_, N_, d.shift.get(), owned_.get(),
                                               opposite_.get(), mark_.get());
    PT_CUDA(cudaGetLastError());
    return count;
  }

 private:
  int N_, K_, nw_;
  Buffer<std::uint32_t> owned_;
  Buffer<int> opposite_;
  Buffer<std::uint32_t> mark_;
  Buffer<unsigned long long> count_;
  PinnedBuffer<unsigned long long> host_count_;
};

// ---------------------------------------------------------------------------
// critical_stretch: Eqs. 6, 7, 9, 10, A2 per bond (law::CriticalStretch::breaks)
struct StretchDecide {
  law::CriticalStretch c;
  const double* u;     // 2N
  const double* T;     // N
  const double* geom;  // 5K: xi_x, xi_y, 1/|xi|, |xi|, coef (the model's; coef unused)
  int N, K;
  __device__ bool operator()(int n, int nb, int k) const {
    const pmb::bond::Geometry<double> o{geom[k], geom[K + k], geom[2 * K + k], geom[3 * K + k], 0.0};
    return c.breaks(o, hd::sub_rn(u[nb], u[n]), hd::sub_rn(u[N + nb], u[N + n]), T[n], T[nb]);
  }
};

class DeviceCriticalStretch final : public DeviceFailure {
 public:
  DeviceCriticalStretch(const CriticalStretch& c, const Setup& s)
      : enabled_(c.enabled()), s0_fixed_(c.s0_fixed()), mat_(s.material), horizon_(s.stencil.horizon),
        decide_(s.stencil, static_cast<int>(s.grid.size())) {}
  std::size_t apply(DeviceFields& f) override {
    if (!enabled_) return 0;
    const DeviceMechanics& d = *f.dev;
    const StretchDecide sd{law::CriticalStretch::of(mat_, horizon_, s0_fixed_, f.T_ref), f.u, f.T, d.geom_d.get(),
                           d.N, d.K};
    return decide_.run(f, sd);
  }

 private:
  bool enabled_;
  std::optional<double> s0_fixed_;
  Material mat_;
  double horizon_;
  DeviceDecide decide_;
};

// ---------------------------------------------------------------------------
// bridging_bonds: Eq. 16 (law::bridging_*)

// The largest finite |v| (non-negative doubles order as their bit patterns)
__global__ void k_speed_max(const double* v, int N, unsigned long long* vmax_bits) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  const double a = n < N ? law::bridging_speed(v[n], v[N + n]) : 0.0;  // no early return: the block's max
  pmb::cuda::block_max_bits(hd::finite(a) ? static_cast<unsigned long long>(__double_as_longlong(a)) : 0ull,
                            vmax_bits);
}

// Eq. 16a per node, with the floor from the largest |v|
__global__ void k_direction(const double* v, const double* D, int N, const unsigned long long* vmax_bits,
                            double min_velocity, double relative_min_velocity, double d_min, std::uint8_t* has,
                            double* ex, double* ey) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  const double vmax = __longlong_as_double(static_cast<long long>(*vmax_bits));
  const double floor = law::bridging_floor(min_velocity, relative_min_velocity, vmax);
  double x, y;
  has[n] = law::bridging_node(v[n], v[N + n], D[n], floor, d_min, x, y) ? 1 : 0;
  ex[n] = x, ey[n] = y;
}

struct BridgeDecide {
  const std::uint8_t* has;
  const double* ex;
  const double* ey;
  double cos_min;
  __device__ bool operator()(int n, int nb, int) const {
    if (!has[n] || !has[nb]) return false;                              // Eq. 16a at both ends
    return law::bridging_pair(ex[n], ey[n], ex[nb], ey[nb], cos_min);  // Eq. 16b, strict
  }
};

class DeviceBridgingBonds final : public DeviceFailure {
 public:
  DeviceBridgingBonds(const BridgingBonds& c, const Setup& s)
      : enabled_(c.enabled()), d_min_(c.d_min()), cos_min_(c.cos_min()), min_velocity_(c.min_velocity()),
        relative_min_velocity_(c.relative_min_velocity()), N_(static_cast<int>(s.grid.size())),
        decide_(s.stencil, N_) {
    has_.allocate(N_);
    ex_.allocate(N_);
    ey_.allocate(N_);
    vmax_bits_.allocate(1);
  }
  std::size_t apply(DeviceFields& f) override {
    if (!enabled_) return 0;
    const cudaStream_t sm = f.dev->stream;
    PERITHERM_VERIFY(f.dev->N == N_, "bridging_bonds (cuda): the model's grid differs");
    PT_CUDA(cudaMemsetAsync(vmax_bits_.get(), 0, sizeof(unsigned long long), sm));  // +0.0
    k_speed_max<<<blocks_for(N_), kBlock, 0, sm>>>(f.v, N_, vmax_bits_.get());
    PT_CUDA(cudaGetLastError());
    k_direction<<<blocks_for(N_), kBlock, 0, sm>>>(f.v, f.damage, N_, vmax_bits_.get(), min_velocity_,
                                                   relative_min_velocity_, d_min_, has_.get(), ex_.get(), ey_.get());
    PT_CUDA(cudaGetLastError());
    return decide_.run(f, BridgeDecide{has_.get(), ex_.get(), ey_.get(), cos_min_});
  }

 private:
  bool enabled_;
  double d_min_, cos_min_, min_velocity_, relative_min_velocity_;
  int N_;
  DeviceDecide decide_;
  Buffer<std::uint8_t> has_;
  Buffer<double> ex_, ey_;
  Buffer<unsigned long long> vmax_bits_;
};

// ---------------------------------------------------------------------------
// weak_nodes: law::weak_node per node (the host's coefficients and threshold)

__global__ void k_weak(const std::uint32_t* words, int W, int K, int N, const double* c, double threshold,
                       std::uint8_t* weak, unsigned int* count) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  const bool w = law::weak_node(words + static_cast<std::size_t>(n) * W, K, c, threshold);
  weak[n] = w ? 1 : 0;
  if (w) atomicAdd(count, 1u);
}

struct WeakDecide {
  const std::uint8_t* weak;
  __device__ bool operator()(int n, int nb, int) const { return weak[n] || weak[nb]; }
};

class DeviceWeakNodes final : public DeviceFailure {
 public:
  DeviceWeakNodes(const WeakNodes& c, const Setup& s)
      : enabled_(c.enabled()), N_(static_cast<int>(s.grid.size())), K_(s.stencil.force_count),
        decide_(s.stencil, N_) {
    const std::vector<double> coef = law::weak_node_coefficients(s.stencil);  // the CPU's numbers
    threshold_ = law::weak_node_threshold(coef, K_, c.min_stiffness_ratio());
    coef_ = Buffer<double>::from_host(coef.data(), coef.size());
    weak_.allocate(N_);
    count_.allocate(1);
    host_count_.allocate(1);
  }
  std::size_t apply(DeviceFields& f) override {
    if (!enabled_) return 0;
    DeviceMechanics& d = *f.dev;
    PERITHERM_VERIFY(d.N == N_ && d.K == K_, "weak_nodes (cuda): the model's stencil differs");
    const cudaStream_t sm = d.stream;
    PT_CUDA(cudaMemsetAsync(count_.get(), 0, sizeof(unsigned int), sm));
    k_weak<<<blocks_for(N_), kBlock, 0, sm>>>(d.words.get(), d.W, K_, N_, coef_.get(), threshold_, weak_.get(),
                                              count_.get());
    PT_CUDA(cudaGetLastError());
    PT_CUDA(cudaMemcpyAsync(host_count_.get(), count_.get(), sizeof(unsigned int), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    if (host_count_[0] == 0) return 0;  // as the host: no weak node, no decide pass
    return decide_.run(f, WeakDecide{weak_.get()});
  }

 private:
  bool enabled_;
  int N_, K_;
  double threshold_ = 0;
  DeviceDecide decide_;
  Buffer<double> coef_;
  Buffer<std::uint8_t> weak_;
  Buffer<unsigned int> count_;
  PinnedBuffer<unsigned int> host_count_;
};

}  // namespace

std::unique_ptr<DeviceFailure> make_critical_stretch(const CriticalStretch& c, const Setup& s) {
  return std::make_unique<DeviceCriticalStretch>(c, s);
}
std::unique_ptr<DeviceFailure> make_bridging_bonds(const BridgingBonds& c, const Setup& s) {
  return std::make_unique<DeviceBridgingBonds>(c, s);
}
std::unique_ptr<DeviceFailure> make_weak_nodes(const WeakNodes& c, const Setup& s) {
  return std::make_unique<DeviceWeakNodes>(c, s);
}

}  // namespace peritherm::failure::cuda
