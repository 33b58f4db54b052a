// The CPU twin of the GPU geometric multigrid; the method is in gmg.hpp and
// plugins/mechanics_pmb/gmg_law.hpp. Every loop below calls one of the
// host-device functions of gmg_law.hpp per node, aggregate or block, in the
// order the CUDA kernels do (cuda/gmg_cuda.cu).
#include "gmg.hpp"

#include <algorithm>
#include <cstdlib>
#include <utility>

#include "core/error.hpp"

namespace peritherm::linear {

using namespace pmb::gmg;

FineOp Gmg::fine_op() const {
  FineOp o;
  o.nx = f_.nx, o.ny = f_.ny, o.K = f_.K, o.W = f_.W, o.nw = f_.nw, o.lastmask = f_.lastmask;
  o.words = f_.words, o.shift = f_.shift.data(), o.di = f_.di.data(), o.dj = f_.dj.data();
  o.lin = f_.lin.data(), o.dg = f_.dg.data(), o.mask = f_.mask.data();
  return o;
}

CoarseOp Gmg::coarse_op(int l) const { return {shape_[l].nx, shape_[l].ny, shape_[l].r, lv_[l].A.data()}; }

void Gmg::fine_inverse() {
  const long long N = static_cast<long long>(f_.nx) * f_.ny;
  inv0_.assign(static_cast<std::size_t>(3 * N), 0.0);
#pragma omp parallel for schedule(static)
  for (long long n = 0; n < N; ++n)
    inverse2(f_.dg[3 * n], f_.dg[3 * n + 1], f_.dg[3 * n + 2], f_.mask[n], f_.mask[n + N], &inv0_[3 * n]);
}

void Gmg::refresh_fine(GmgFine f) {
  PERITHERM_VERIFY(!shape_.empty() && f.nx == f_.nx && f.ny == f_.ny && f.K == f_.K, "gmg: refresh before setup");
  f_ = std::move(f);
  fine_inverse();
}

void Gmg::setup(GmgFine f) {
  PERITHERM_VERIFY(o_.aggregate >= 2 && o_.smoothing >= 1 && o_.omega > 0 && o_.omega < 1 && o_.scale > 0 && o_.max_coarse >= 1 &&
                       (o_.cycle == 1 || o_.cycle == 2),
                   "gmg: bad options");
  const long long N = static_cast<long long>(f.nx) * f.ny;
  PERITHERM_VERIFY(f.dg.size() == static_cast<std::size_t>(3 * N) && f.mask.size() == static_cast<std::size_t>(2 * N) &&
                       f.lin.size() == static_cast<std::size_t>(3 * f.K),
                   "gmg: fine operator sizes");
  f_ = std::move(f);
  const int a = o_.aggregate;
  int r0 = 0;
  for (int k = 0; k < f_.K; ++k) r0 = std::max({r0, std::abs(f_.di[k]), std::abs(f_.dj[k])});
  shape_ = plan(f_.nx, f_.ny, a, r0, o_.max_coarse);
  const int L = static_cast<int>(shape_.size());
  lv_.assign(static_cast<std::size_t>(L), Level{});
  fine_inverse();
  const FineOp fo = fine_op();
  for (int l = 0; l + 1 < L; ++l) {
    const LevelShape &fs = shape_[l], &cs = shape_[l + 1];
    const long long nf = static_cast<long long>(fs.nx) * fs.ny, nc = static_cast<long long>(cs.nx) * cs.ny;
    Level &F = lv_[l], &C = lv_[l + 1];
    F.P.assign(static_cast<std::size_t>((l == 0 ? 6 : 9) * nf), 0.0);
    C.R.assign(static_cast<std::size_t>(9 * nc), 0.0);
#pragma omp parallel for schedule(static)
    for (long long J = 0; J < nc; ++J) {
      const int Ji = static_cast<int>(J % cs.nx), Jj = static_cast<int>(J / cs.nx);
      if (l == 0)
        basis_fine(Ji, Jj, a, fs.nx, fs.ny, f_.mask.data(), &C.R[9 * J], F.P.data());
      else
        basis_coarse(Ji, Jj, a, fs.s, fs.nx, fs.ny, F.R.data(), &C.R[9 * J], F.P.data());
    }
    const int nb = blocks_of(cs.r), w = 2 * cs.r + 1;
    C.A.assign(static_cast<std::size_t>(9 * nb * nc), 0.0);
    const CoarseOp co = l == 0 ? CoarseOp{} : coarse_op(l);
#pragma omp parallel for schedule(static)
    for (long long J = 0; J < nc; ++J) {
      const int Ji = static_cast<int>(J % cs.nx), Jj = static_cast<int>(J / cs.nx);
      for (int b = 0; b < nb; ++b) {
        const int bi = b % w - cs.r, bj = b / w - cs.r;
        double* out = &C.A[9 * (J * nb + b)];
        if (Ji + bi < 0 || Ji + bi >= cs.nx || Jj + bj < 0 || Jj + bj >= cs.ny) continue;
        if (l == 0)
          galerkin_fine(fo, F.P.data(), a, Ji, Jj, bi, bj, out);
        else
          galerkin_coarse(co, F.P.data(), a, Ji, Jj, bi, bj, out);
        if (bi == 0 && bj == 0) decouple(&C.R[9 * J], out);
      }
    }
    C.inv.assign(static_cast<std::size_t>(9 * nc), 0.0);
    const int mid = (nb - 1) / 2;
#pragma omp parallel for schedule(static)
    for (long long J = 0; J < nc; ++J) inverse3(&C.A[9 * (J * nb + mid)], &C.inv[9 * J]);
  }
  const std::vector<double>& Ac = lv_[L - 1].A;
  if (coarsest_moved(coarse_A_, Ac.data(), Ac.size())) {
    coarse_inv_ = coarsest_inverse(coarse_op(L - 1));
    coarse_A_ = Ac;
    ++coarse_inverses_;
  }
  for (int l = 0; l < L; ++l) {
    const std::size_t n = static_cast<std::size_t>((l == 0 ? 2 : 3) * static_cast<long long>(shape_[l].nx) * shape_[l].ny);
    Level& V = lv_[l];
    V.b.assign(n, 0.0), V.x.assign(n, 0.0), V.y.assign(n, 0.0), V.r.assign(n, 0.0), V.w.assign(n, 0.0);
  }
}

const double* Gmg::cycle(int l) const {
  const Level& V = lv_[l];
  const int last = levels() - 1;
  const LevelShape& s = shape_[l];
  const long long nodes = static_cast<long long>(s.nx) * s.ny;
  const double om = o_.omega;
  double* x = V.x.data();
  double* y = V.y.data();
  const double* b = V.b.data();
  if (l == last) {
    const long long n = 3 * nodes;
#pragma omp parallel for schedule(static)
    for (long long i = 0; i < n; ++i) {
      double v = 0;
      for (long long j = 0; j < n; ++j) v += coarse_inv_[i * n + j] * b[j];
      x[i] = v;
    }
    return x;
  }
  const FineOp fo = fine_op();
  const CoarseOp co = l == 0 ? CoarseOp{} : coarse_op(l);
  auto first = [&]() {  // x = omega D^-1 b
    if (l == 0) {
#pragma omp parallel for schedule(static)
      for (long long n = 0; n < nodes; ++n) fine_first(&inv0_[3 * n], om, b[n], b[n + nodes], x[n], x[n + nodes]);
    } else {
#pragma omp parallel for schedule(static)
      for (long long p = 0; p < nodes; ++p) coarse_first(p, V.inv.data(), om, b, x);
    }
  };
  auto sweep = [&]() {  // y = x + omega D^-1 (b - A x); swap
    if (l == 0) {
#pragma omp parallel for schedule(static)
      for (long long n = 0; n < nodes; ++n) {
        double rx, ry;
        fine_residual(fo, n, x, b, rx, ry);
        fine_smooth(&inv0_[3 * n], om, rx, ry, x[n], x[n + nodes], y[n], y[n + nodes]);
      }
    } else {
#pragma omp parallel for schedule(static)
      for (long long p = 0; p < nodes; ++p) coarse_sweep(co, p, V.inv.data(), om, x, b, y);
    }
    std::swap(x, y);
  };
  first();
  for (int k = 1; k < o_.smoothing; ++k) sweep();
  // residual, restricted to level l + 1
  double* r = V.r.data();
  Level& C = const_cast<Level&>(lv_[l + 1]);
  const LevelShape& cs = shape_[l + 1];
  const long long nc = static_cast<long long>(cs.nx) * cs.ny;
  if (l == 0) {
#pragma omp parallel for schedule(static)
    for (long long n = 0; n < nodes; ++n) fine_residual(fo, n, x, b, r[n], r[n + nodes]);
#pragma omp parallel for schedule(static)
    for (long long J = 0; J < nc; ++J)
      restrict_fine(static_cast<int>(J % cs.nx), static_cast<int>(J / cs.nx), o_.aggregate, s.nx, s.ny, V.P.data(), r,
                    &C.b[3 * J]);
  } else {
#pragma omp parallel for schedule(static)
    for (long long p = 0; p < nodes; ++p) coarse_residual(co, p, x, b, &r[3 * p]);
#pragma omp parallel for schedule(static)
    for (long long J = 0; J < nc; ++J)
      restrict_coarse(static_cast<int>(J % cs.nx), static_cast<int>(J / cs.nx), o_.aggregate, s.nx, s.ny, V.P.data(),
                      r, &C.b[3 * J]);
  }
  const double* xc = cycle(l + 1);
  if (o_.cycle == 2 && l + 1 < last) {  // W: a second coarse correction from the new coarse residual
    const CoarseOp cc = coarse_op(l + 1);
    std::copy(xc, xc + 3 * nc, C.w.begin());
#pragma omp parallel for schedule(static)
    for (long long p = 0; p < nc; ++p) coarse_residual(cc, p, xc, C.b.data(), &C.r[3 * p]);
    std::copy(C.r.begin(), C.r.end(), C.b.begin());
    const double* x2 = cycle(l + 1);
#pragma omp parallel for schedule(static)
    for (long long i = 0; i < 3 * nc; ++i) C.w[i] += x2[i];
    xc = C.w.data();
  }
  if (l == 0) {
#pragma omp parallel for schedule(static)
    for (long long n = 0; n < nodes; ++n)
      prolong_fine(n, o_.aggregate, s.nx, s.ny, V.P.data(), f_.mask.data(), xc, cs.nx, o_.scale, x);
  } else {
#pragma omp parallel for schedule(static)
    for (long long p = 0; p < nodes; ++p) prolong_coarse(p, o_.aggregate, s.nx, V.P.data(), xc, cs.nx, o_.scale, x);
  }
  for (int k = 0; k < o_.smoothing; ++k) sweep();
  return x;
}

void Gmg::apply(const double* r, double* z) const {
  PERITHERM_VERIFY(!shape_.empty(), "gmg: apply before setup");
  Level& V = const_cast<Level&>(lv_[0]);
  std::copy(r, r + V.b.size(), V.b.begin());
  const double* x = cycle(0);
  std::copy(x, x + V.b.size(), z);
}

}  // namespace peritherm::linear
