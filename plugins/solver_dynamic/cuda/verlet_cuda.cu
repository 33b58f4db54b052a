// The device side of verlet's time loop (issue 22, item 1): u, v and F of a
// load step stay on the GPU; the force is the model's device force pass
// (DeviceMechanics::launch_force, the one ncg_cuda.cu and pcg_cuda.cu call),
// the half kicks and the drift one kernel over the 2N dofs calling
// dynamics.hpp's functions (the host loop's, with the IEEE operations one by
// one: the same forces give the host loop's bits). The steps, failure checks
// and non-finite checks are VerletSolver::integrate_device's
// (verlet_solver.cpp). Everything runs in the model's stream.
#include <cuda_runtime.h>

#include <string>

#include "core/error.hpp"
#include "cuda/pmb_cuda_impl.cuh"
#include "dynamic_solvers.hpp"
#include "dynamics.hpp"

namespace peritherm::dynamic {
namespace {
using pmb::cuda::Buffer;
using pmb::cuda::PinnedBuffer;

constexpr int kBlock = 256;
// Grid of the vector kernels: a fixed cap (not the SM count), so that the
// block sums of the reduction, hence the kinetic energy, are the same on every card.
constexpr int kBlocksMax = 4 * 132 * 4;
int vec_blocks(long long n) {
  const long long b = (n + kBlock - 1) / kBlock;
  return static_cast<int>(b < 1 ? 1 : (b < kBlocksMax ? b : kBlocksMax));
}

// MODE 0: first half kick and drift; 1: the previous step's second half kick
// with the same F, then the first half kick and the drift; 2: the second half
// kick only. Fixed dofs do not move (their v is 0: VerletSolver::integrate_device).
template <int MODE>
__global__ void k_verlet(double* __restrict__ u, double* __restrict__ v, const double* __restrict__ F,
                         const std::uint8_t* __restrict__ fixed, int N, double inv_rho, double dt, double c) {
  const int n2 = 2 * N;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n2; i += gridDim.x * blockDim.x) {
    if (fixed[i < N ? i : i - N]) continue;
    double vi = v[i];
    const double Fi = F[i];
    if (MODE >= 1) vi = verlet_second_half(vi, Fi, inv_rho, dt, c);
    if (MODE <= 1) {
      vi = verlet_first_half(vi, Fi, inv_rho, dt, c);
      u[i] = verlet_drift(u[i], vi, dt);
    }
    v[i] = vi;
  }
}

// flag = 1 when some u or v is not finite (the host loop's check)
__global__ void k_nonfinite(const double* __restrict__ u, const double* __restrict__ v, int n2, unsigned int* flag) {
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n2; i += gridDim.x * blockDim.x)
    if (!hd::finite(u[i]) || !hd::finite(v[i])) *flag = 1u;
}

// sum_i kinetic_energy(rho, v_i, dV) and sum_i F_i^2: per-thread strided sums,
// then block_sum2_last (per-block partials summed in block order: deterministic).
__global__ void k_energy(const double* __restrict__ v, const double* __restrict__ F, int n2, double rho, double dV,
                         double* partials, unsigned int* ticket, double* out) {
  double ke = 0, ff = 0;
  for (int i = blockIdx.x * blockDim.x + threadIdx.x; i < n2; i += gridDim.x * blockDim.x) {
    ke += kinetic_energy(rho, v[i], dV);
    ff += F[i] * F[i];
  }
  pmb::cuda::block_sum2_last(ke, ff, partials, ticket, [=](double x, double y) {
    out[0] = x;
    out[1] = y;
  });
}

class CudaVerletLoop final : public DeviceVerletLoop {
 public:
  explicit CudaVerletLoop(DeviceMechanics& dev) : d_(dev), N_(dev.N), blocks_(vec_blocks(2LL * dev.N)) {
    const std::size_t n = 2 * static_cast<std::size_t>(N_);
    u_.allocate(n);
    v_.allocate(n);
    F_.allocate(n);
    fixed_.allocate(static_cast<std::size_t>(N_));
    partials_.allocate(2 * static_cast<std::size_t>(blocks_));
    ticket_.allocate(1);
    flag_.allocate(1);
    out_.allocate(2);
    host_out_.allocate(2);
    host_flag_.allocate(2);  // [0] the non-finite flag, [1] the reduction's ticket
    PT_CUDA(cudaMemsetAsync(ticket_.get(), 0, sizeof(unsigned int), d_.stream));
    PT_CUDA(cudaStreamSynchronize(d_.stream));
  }

  void begin(std::span<const double> u, std::span<const double> v, std::span<const std::uint8_t> fixed) override {
    const std::size_t n = 2 * static_cast<std::size_t>(N_);
    PERITHERM_VERIFY(d_.N == N_ && u.size() == n && v.size() == n && (fixed.empty() || fixed.size() == n / 2),
                     "verlet (cuda): vector sizes differ from the model's 2N");
    const cudaStream_t sm = d_.stream;
    PT_CUDA(cudaMemcpyAsync(u_.get(), u.data(), sizeof(double) * n, cudaMemcpyHostToDevice, sm));
    PT_CUDA(cudaMemcpyAsync(v_.get(), v.data(), sizeof(double) * n, cudaMemcpyHostToDevice, sm));
    if (fixed.empty())
      PT_CUDA(cudaMemsetAsync(fixed_.get(), 0, n / 2, sm));
    else
      PT_CUDA(cudaMemcpyAsync(fixed_.get(), fixed.data(), n / 2, cudaMemcpyHostToDevice, sm));
    force();
  }

  void kick_drift(bool second_half_first, double inv_rho, double dt, double c) override {
    if (second_half_first)
      k_verlet<1><<<blocks_, kBlock, 0, d_.stream>>>(u_.get(), v_.get(), F_.get(), fixed_.get(), N_, inv_rho, dt, c);
    else
      k_verlet<0><<<blocks_, kBlock, 0, d_.stream>>>(u_.get(), v_.get(), F_.get(), fixed_.get(), N_, inv_rho, dt, c);
    PT_CUDA(cudaGetLastError());
  }

  void force() override { d_.launch_force(u_.get(), F_.get(), nullptr, pmb::cuda::kNoDot, pmb::cuda::kStore); }

  void second_half(double inv_rho, double dt, double c) override {
    k_verlet<2><<<blocks_, kBlock, 0, d_.stream>>>(u_.get(), v_.get(), F_.get(), fixed_.get(), N_, inv_rho, dt, c);
    PT_CUDA(cudaGetLastError());
  }

  bool finite() override {
    const cudaStream_t sm = d_.stream;
    PT_CUDA(cudaMemsetAsync(flag_.get(), 0, sizeof(unsigned int), sm));
    k_nonfinite<<<blocks_, kBlock, 0, sm>>>(u_.get(), v_.get(), 2 * N_, flag_.get());
    PT_CUDA(cudaGetLastError());
    PT_CUDA(cudaMemcpyAsync(&host_flag_[0], flag_.get(), sizeof(unsigned int), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    return host_flag_[0] == 0u;
  }

  std::pair<double, double> kinetic_and_residual(double rho, double dV) override {
    const cudaStream_t sm = d_.stream;
    k_energy<<<blocks_, kBlock, 0, sm>>>(v_.get(), F_.get(), 2 * N_, rho, dV, partials_.get(), ticket_.get(),
                                         out_.get());
    PT_CUDA(cudaGetLastError());
    PT_CUDA(cudaMemcpyAsync(host_out_.get(), out_.get(), 2 * sizeof(double), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaMemcpyAsync(&host_flag_[1], ticket_.get(), sizeof(unsigned int), cudaMemcpyDeviceToHost, sm));
    PT_CUDA(cudaStreamSynchronize(sm));
    if (host_flag_[1] != 0u)
      throw RunError("verlet (cuda): internal error: the kinetic-energy reduction did not complete (ticket " +
                     std::to_string(host_flag_[1]) + ", expected 0)");
    return {host_out_[0], host_out_[1]};
  }

  // Without the synchronisation: this u outlives the copy, and the round's
  // kernels follow it in the same stream.
  void keep_u(const double* host_u) override { d_.keep_solution(u_.get(), host_u, false); }

  // The model's prepare copies in the model's stream and synchronises it
  // (DeviceMechanics::prepare): nothing left to wait for.
  void model_prepared() override {}

  void u_to_host(std::span<double> u) override {
    PERITHERM_VERIFY(u.size() == 2 * static_cast<std::size_t>(N_), "verlet (cuda): u has the wrong size");
    PT_CUDA(cudaMemcpyAsync(u.data(), u_.get(), sizeof(double) * u.size(), cudaMemcpyDeviceToHost, d_.stream));
    PT_CUDA(cudaStreamSynchronize(d_.stream));
  }

  void to_host(std::span<double> u, std::span<double> v) override {
    const std::size_t n = 2 * static_cast<std::size_t>(N_);
    PERITHERM_VERIFY(u.size() == n && v.size() == n, "verlet (cuda): u or v has the wrong size");
    PT_CUDA(cudaMemcpyAsync(u.data(), u_.get(), sizeof(double) * n, cudaMemcpyDeviceToHost, d_.stream));
    PT_CUDA(cudaMemcpyAsync(v.data(), v_.get(), sizeof(double) * n, cudaMemcpyDeviceToHost, d_.stream));
    PT_CUDA(cudaStreamSynchronize(d_.stream));
  }

 private:
  DeviceMechanics& d_;
  int N_, blocks_;
  Buffer<double> u_, v_, F_;
  Buffer<std::uint8_t> fixed_;
  Buffer<double> partials_, out_;
  Buffer<unsigned int> ticket_, flag_;
  PinnedBuffer<double> host_out_;
  PinnedBuffer<unsigned int> host_flag_;
};

}  // namespace

std::unique_ptr<DeviceVerletLoop> make_device_verlet_loop(DeviceMechanics& dev) {
  return std::make_unique<CudaVerletLoop>(dev);
}

}  // namespace peritherm::dynamic
