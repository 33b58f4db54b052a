// The resident fields of the failure rounds on the GPU (issue 15, item 2):
// CudaDeviceStep (run/plugin.hpp's DeviceStep) of the CUDA pmb model. u is the
// last GPU solve's result where the solver left it (DeviceMechanics::
// u_solved), u_prev the previous step's u kept on the device, T the host's
// temperature copied by prepare, the bond bits the model's device bits; the
// velocity v = u - u_prev and the damage of Eq. 11 (grid.hpp node_damage,
// the CPU's own function) are computed here. One thread per node.
#include <cuda_runtime.h>

#include <vector>

#include "core/error.hpp"
#include "pmb_cuda_impl.cuh"

namespace peritherm {
using namespace pmb::cuda;

namespace {
constexpr int kBlock = 256;
int blocks_for(long long n) { return static_cast<int>((n + kBlock - 1) / kBlock); }

// v = u - u_prev over the 2N dofs (the host's fields_.velocity, the same rounding)
__global__ void k_velocity(const double* u, const double* up, double* v, int n2) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i < n2) v[i] = hd::sub_rn(u[i], up[i]);
}

// Eq. 11 per node, node_damage of grid.hpp (as compute_damage)
__global__ void k_damage(const std::uint32_t* words, int W, int nx, int ny, int K, const int* di, const int* dj,
                         const double* vf, double* D) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= nx * ny) return;
  D[n] = node_damage(n % nx, n / nx, nx, ny, K, di, dj, vf, words + static_cast<std::size_t>(n) * W);
}
}  // namespace

CudaDeviceStep::CudaDeviceStep(DeviceMechanics& dev, const Grid& g, const Stencil& s) : dev_(dev), ny_(g.ny) {
  PERITHERM_VERIFY(static_cast<int>(g.size()) == dev.N && g.nx == dev.nx && s.force_count == dev.K,
                   "pmb (cuda): the device step's grid differs from the model's");
  const int K = s.force_count;
  std::vector<int> di(K), dj(K);
  std::vector<double> vf(K);
  for (int k = 0; k < K; ++k) di[k] = s.offsets[k].di, dj[k] = s.offsets[k].dj, vf[k] = s.offsets[k].volume_factor;
  di_ = Buffer<int>::from_host(di.data(), di.size());
  dj_ = Buffer<int>::from_host(dj.data(), dj.size());
  vf_ = Buffer<double>::from_host(vf.data(), vf.size());
  const std::size_t N = static_cast<std::size_t>(dev.N);
  u_prev_.allocate(2 * N);
  v_.allocate(2 * N);
  damage_.allocate(N);
  if (!dev.u_solved) dev.u_solved.allocate(2 * N);
  f_.dev = &dev_;
  f_.ny = ny_;
}

void CudaDeviceStep::begin_round(const RunState& state) {
  DeviceMechanics& d = dev_;
  const std::size_t N = static_cast<std::size_t>(d.N);
  const Fields& F = state.fields;
  PERITHERM_VERIFY(F.u.size() == 2 * N && F.u_prev.size() == 2 * N && F.T.size() == N &&
                       state.bonds.words().size() == N * static_cast<std::size_t>(d.W),
                   "pmb (cuda): the run state does not match the device step");
  PERITHERM_VERIFY(d.prepared, "pmb (cuda): prepare() was not called before the failure round");
  const cudaStream_t sm = d.stream;
  // u: where the last GPU solve left it (it wrote the same into the host's
  // array), else from the host (a CPU solver on the cuda model).
  if (d.u_solved_for != F.u.data()) {
    d.staging.to_device(d.u_solved.get(), F.u.data(), sizeof(double) * 2 * N, sm);
    d.u_solved_for = F.u.data();
  }
  // u_prev: kept from end_step, else (the first step, a resume) from the host
  if (!u_prev_valid_) {
    d.staging.to_device(u_prev_.get(), F.u_prev.data(), sizeof(double) * 2 * N, sm);
    u_prev_valid_ = true;
  }
  // The bond bits: the device holds the current ones unless the host changed
  // its bits since the device's copy (BondState::version).
  const BondState& b = state.bonds;
  if (d.words_host != b.words().data() || d.words_version != b.version())
    d.words_from_host(b.words().data(), b.words().size(), b.version());
  // T: copied by this step's prepare; without a prepare since T was set, here.
  if (!d.T_prepared) {
    if (!d.T) d.T.allocate(N);
    d.staging.to_device(d.T.get(), F.T.data(), sizeof(double) * N, sm);
  }
  // (the copies above and the kernels below are in the model's stream: in order)
  f_.u = d.u_solved.get();
  f_.u_prev = u_prev_.get();
  f_.v = v_.get();
  f_.T = d.T_prepared ? d.T_device() : d.T.get();
  f_.damage = damage_.get();
  f_.T_ref = state.reference_temperature;
  f_.step = state.step;
  k_velocity<<<blocks_for(2LL * d.N), kBlock, 0, sm>>>(f_.u, f_.u_prev, v_.get(), 2 * d.N);
  PT_CUDA(cudaGetLastError());
  update_damage();
  round_begun_ = true;
}

void CudaDeviceStep::update_damage() {
  DeviceMechanics& d = dev_;
  k_damage<<<blocks_for(d.N), kBlock, 0, d.stream>>>(d.words.get(), d.W, d.nx, ny_, d.K, di_.get(), dj_.get(),
                                                      vf_.get(), damage_.get());
  PT_CUDA(cudaGetLastError());
}

void CudaDeviceStep::bonds_to_host(BondState& bonds) { dev_.words_to_host(bonds); }

void CudaDeviceStep::damage_to_host(std::span<double> damage, bool host_current) {
  PERITHERM_VERIFY(damage.size() == std::size_t(dev_.N), "pmb (cuda): damage array size");
  damage_back_.to_host(damage.data(), damage_.get(), sizeof(double) * damage.size(), host_current, dev_.stream,
                       dev_.staging);
}

void CudaDeviceStep::velocity_to_host(std::span<double> velocity) {
  PERITHERM_VERIFY(velocity.size() == 2 * std::size_t(dev_.N), "pmb (cuda): velocity array size");
  dev_.staging.to_host(velocity.data(), v_.get(), sizeof(double) * velocity.size(), dev_.stream);
}

void CudaDeviceStep::end_step() {
  // The last round of the step began from the step's final u (every solve is
  // followed by a round), so u_solved is the step's u: the next u_prev.
  if (!round_begun_) {
    u_prev_valid_ = false;
    return;
  }
  PT_CUDA(cudaMemcpyAsync(u_prev_.get(), dev_.u_solved.get(), sizeof(double) * 2 * std::size_t(dev_.N),
                          cudaMemcpyDeviceToDevice, dev_.stream));
  u_prev_valid_ = true;
  round_begun_ = false;
}

void CudaDeviceStep::host_fields_changed() {
  u_prev_valid_ = false;
  dev_.u_solved_for = nullptr;
}

}  // namespace peritherm
