#pragma once
// The test of the weak_nodes criterion, once (host-device, core/hd.hpp): the
// CPU criterion (plugins/failure_criteria/weak_nodes.cpp), its device
// implementation (cuda/criteria_cuda.cu) and the kernel's diagnostic (a run
// whose solve crawls says how many such nodes it has: framework/run) call it;
// weak_node_flags below is the host's pass over all nodes.
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/hd.hpp"
#include "grid/grid.hpp"

namespace peritherm {

// weak_nodes (not in the paper; docs/failure.md). The linearised bond-based
// force of node i with its neighbours held is K_i du_i with the 2 x 2 matrix
// K_i = sum over intact force-carrying bonds of c g(xi) vf / |xi| e e^T (Eq. 7's
// micromodulus g, the HHB volume factor vf, e = xi / |xi|; c and V cancel in the
// ratio). A node is weak when the smallest eigenvalue of K_i is below
// `threshold` = min_stiffness_ratio times that of an intact interior node: its
// bonds nearly all lie along one line, so it hangs on a near-mechanism that
// makes the solvers crawl (issue 21, session 10; docs/failure.md).
//
// Per offset k of [0, force_count): (xx, xy, yy) of g vf / |xi| e e^T, in three
// blocks of K (the host computes them once; the device gets the same numbers).
inline std::vector<double> weak_node_coefficients(const Stencil& s) {
  const int K = s.force_count;
  std::vector<double> c(3 * static_cast<std::size_t>(K));
  for (int k = 0; k < K; ++k) {
    const StencilOffset& o = s.offsets[k];
    const double w = o.micromodulus * o.volume_factor / o.length;
    const double ex = o.xi_x / o.length, ey = o.xi_y / o.length;
    c[k] = w * ex * ex, c[K + k] = w * ex * ey, c[2 * K + k] = w * ey * ey;
  }
  return c;
}
// min_stiffness_ratio times the smallest eigenvalue of the full stencil's K.
inline double weak_node_threshold(const std::vector<double>& c, int K, double min_stiffness_ratio) {
  double a = 0, b = 0, d = 0;
  for (int k = 0; k < K; ++k) a += c[k], b += c[K + k], d += c[2 * K + k];
  const double lmin = 0.5 * (a + d) - std::sqrt(0.25 * (a - d) * (a - d) + b * b);
  return min_stiffness_ratio * lmin;
}
// One node: `w` its bond words, the force-carrying offsets [0, K) visited in
// increasing k. True when it has an intact bond and lambda_min(K_i) < threshold,
// decided without a square root: lambda_min < t iff 2t > tr K_i, or
// (a - t)(d - t) - b^2 < 0 (t strictly between the two eigenvalues).
PERITHERM_HD inline bool weak_node(const std::uint32_t* w, int K, const double* c, double threshold) {
  double a = 0, b = 0, d = 0;
  bool any = false;
  for (int k = 0; k < K; ++k) {
    if (!((w[k >> 5] >> (k & 31)) & 1u)) continue;
    any = true;
    a = hd::add_rn(a, c[k]);
    b = hd::add_rn(b, c[K + k]);
    d = hd::add_rn(d, c[2 * K + k]);
  }
  if (!any) return false;  // nothing left to break
  if (hd::mul_rn(2.0, threshold) > hd::add_rn(a, d)) return true;
  return hd::sub_rn(hd::mul_rn(hd::sub_rn(a, threshold), hd::sub_rn(d, threshold)), hd::mul_rn(b, b)) < 0.0;
}

// The weak nodes of a bond state at `min_stiffness_ratio`: their number, and
// (flags not null) 1 per weak node, 0 otherwise, in flags[0, N). Host only,
// OpenMP-parallel; the criterion (weak_nodes.cpp) and the kernel's diagnostic
// (framework/run/simulation.cpp) both call it.
inline long weak_node_flags(const Stencil& s, const BondState& bonds, std::size_t N, double min_stiffness_ratio,
                            std::vector<std::uint8_t>* flags = nullptr) {
  const int K = s.force_count;
  const std::vector<double> c = weak_node_coefficients(s);
  const double t = weak_node_threshold(c, K, min_stiffness_ratio);
  const int W = bonds.words_per_node();
  const std::uint32_t* bits = bonds.words().data();
  if (flags) flags->assign(N, 0);
  std::uint8_t* f = flags ? flags->data() : nullptr;
  const long long NN = static_cast<long long>(N);
  long count = 0;
#pragma omp parallel for schedule(static) reduction(+ : count)
  for (long long n = 0; n < NN; ++n) {
    const bool w = weak_node(bits + n * W, K, c.data(), t);
    if (f) f[n] = w ? 1 : 0;
    count += w ? 1 : 0;
  }
  return count;
}

}  // namespace peritherm
