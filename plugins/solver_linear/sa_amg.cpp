// Smoothed-aggregation AMG; the method and its choices are in sa_amg.hpp.
#include "sa_amg.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "core/error.hpp"

namespace peritherm::linear {

namespace {

Eigen::VectorXd inverse_diagonal(const SaAmg::SpMat& A) {
  Eigen::VectorXd d = A.diagonal();
  for (Eigen::Index i = 0; i < d.size(); ++i) d[i] = d[i] > 0 ? 1.0 / d[i] : 1.0;
  return d;
}

// Spectral radius of D^-1 A (power iteration from a fixed, non-smooth start:
// deterministic), slightly overestimated so that 4/(3 rho) stays a safe weight.
double spectral_radius(const SaAmg::SpMat& A, const Eigen::VectorXd& inv_diag) {
  const Eigen::Index n = A.rows();
  Eigen::VectorXd x(n), y(n);
  for (Eigen::Index i = 0; i < n; ++i) x[i] = 1.0 + 0.5 * std::sin(1.7 * static_cast<double>(i));
  x.normalize();
  double rho = 0;
  for (int it = 0; it < 20; ++it) {
    y.noalias() = A * x;
    y = y.cwiseProduct(inv_diag);
    const double ny = y.norm();
    if (!(ny > 0) || !std::isfinite(ny)) break;
    rho = ny;
    x = y / ny;
  }
  return rho > 0 ? 1.05 * rho : 1.0;
}

// C = A B for row-major A, B, computed in row blocks of A on the OpenMP
// threads and concatenated. Each row of C depends on its row of A only, so the
// result is the serial product's, entry for entry (Eigen's sparse-sparse
// product is single-threaded; these products are most of the setup).
SaAmg::SpMat parallel_product(const SaAmg::SpMat& A, const SaAmg::SpMat& B) {
  using SpMat = SaAmg::SpMat;
  const Eigen::Index n = A.rows();
  const int nt = omp_get_max_threads();
  if (nt <= 1 || n < 4096 || omp_in_parallel()) return SpMat(A * B);
  const int nb = 2 * nt;
  // split by nonzeros of A (rows of similar cost)
  std::vector<Eigen::Index> cut(static_cast<std::size_t>(nb) + 1, n);
  cut[0] = 0;
  const double per = static_cast<double>(A.nonZeros()) / nb;
  for (int b = 1, r = 0; b < nb; ++b) {
    while (r < n && static_cast<double>(A.outerIndexPtr()[r]) < per * b) ++r;
    cut[b] = r;
  }
  std::vector<SpMat> part(static_cast<std::size_t>(nb));
#pragma omp parallel for schedule(dynamic, 1)
  for (int b = 0; b < nb; ++b) {
    const Eigen::Index r0 = cut[b], r1 = std::max(cut[b], cut[b + 1]);
    part[b] = SpMat(A.middleRows(r0, r1 - r0) * B);
    part[b].makeCompressed();
  }
  std::vector<Eigen::Index> off(static_cast<std::size_t>(nb) + 1, 0);
  for (int b = 0; b < nb; ++b) off[b + 1] = off[b] + part[b].nonZeros();
  SpMat C(n, B.cols());
  C.resizeNonZeros(off[nb]);
  auto* op = C.outerIndexPtr();
  op[0] = 0;
#pragma omp parallel for schedule(static, 1)
  for (int b = 0; b < nb; ++b) {
    const SpMat& P = part[b];
    const Eigen::Index r0 = cut[b];
    std::copy(P.innerIndexPtr(), P.innerIndexPtr() + P.nonZeros(), C.innerIndexPtr() + off[b]);
    std::copy(P.valuePtr(), P.valuePtr() + P.nonZeros(), C.valuePtr() + off[b]);
    for (Eigen::Index r = 0; r < P.rows(); ++r)
      op[r0 + r + 1] = static_cast<SpMat::StorageIndex>(off[b] + P.outerIndexPtr()[r + 1]);
  }
  return C;
}

// A with the couplings between nodes farther apart than `radius` (Chebyshev
// distance of the level's grid indices ci, cj; bs dofs per node) dropped and
// added to the node's own block, same component: row sums are kept. An entry
// whose own-block target is not in the row (a pinned component) is kept.
// Built as CSR directly, rows in parallel (the kept entries keep their order).
SaAmg::SpMat filtered(const SaAmg::SpMat& A, const std::vector<int>& ci, const std::vector<int>& cj, int bs,
                      int radius) {
  using SpMat = SaAmg::SpMat;
  using SI = SpMat::StorageIndex;
  const Eigen::Index n = A.rows();
  const SI* aop = A.outerIndexPtr();
  const SI* aip = A.innerIndexPtr();
  const double* av = A.valuePtr();
  constexpr int kMaxBs = 8;
  // per row: position (in A) of the own-block entry of each component, or -1
  auto own_block = [&](Eigen::Index i, long long* pos) {
    const long r = static_cast<long>(i / bs);
    for (int c = 0; c < bs; ++c) pos[c] = -1;
    for (SI q = aop[i]; q < aop[i + 1]; ++q)
      if (aip[q] / bs == r) pos[aip[q] % bs] = q;
  };
  auto near = [&](Eigen::Index i, SI col) {
    const long r = static_cast<long>(i / bs), s = static_cast<long>(col / bs);
    return std::max(std::abs(ci[r] - ci[s]), std::abs(cj[r] - cj[s])) <= radius;
  };
  std::vector<long long> cnt(static_cast<std::size_t>(n) + 1, 0);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < n; ++i) {
    long long pos[kMaxBs];
    own_block(i, pos);
    long long k = 0;
    for (SI q = aop[i]; q < aop[i + 1]; ++q) k += near(i, aip[q]) || pos[aip[q] % bs] < 0;
    cnt[i + 1] = k;
  }
  for (Eigen::Index i = 0; i < n; ++i) cnt[i + 1] += cnt[i];
  SpMat F(n, A.cols());
  F.resizeNonZeros(static_cast<Eigen::Index>(cnt[n]));
  SI* fop = F.outerIndexPtr();
  SI* fip = F.innerIndexPtr();
  double* fv = F.valuePtr();
  for (Eigen::Index i = 0; i <= n; ++i) fop[i] = static_cast<SI>(cnt[i]);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < n; ++i) {
    long long pos[kMaxBs], fpos[kMaxBs];
    double lump[kMaxBs] = {0};
    own_block(i, pos);
    long long p = cnt[i];
    for (SI q = aop[i]; q < aop[i + 1]; ++q) {
      const int c = aip[q] % bs;
      if (near(i, aip[q]) || pos[c] < 0) {
        if (q == pos[c]) fpos[c] = p;
        fip[p] = aip[q], fv[p] = av[q], ++p;
      } else {
        lump[c] += av[q];
      }
    }
    for (int c = 0; c < bs; ++c)
      if (pos[c] >= 0) fv[fpos[c]] += lump[c];
  }
  return F;
}

}  // namespace

Eigen::MatrixXd rigid_body_modes(const std::vector<SaAmgNode>& nodes) {
  const long R0 = static_cast<long>(nodes.size());
  double xm = 0, ym = 0, ext = 0;
  for (const auto& p : nodes) xm += p.x, ym += p.y;
  if (R0) xm /= static_cast<double>(R0), ym /= static_cast<double>(R0);
  for (const auto& p : nodes) ext = std::max({ext, std::abs(p.x - xm), std::abs(p.y - ym)});
  if (!(ext > 0)) ext = 1;
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(2 * R0, 3);
  for (long r = 0; r < R0; ++r) {
    const double x = (nodes[r].x - xm) / ext, y = (nodes[r].y - ym) / ext;
    B(2 * r, 0) = 1, B(2 * r + 1, 1) = 1, B(2 * r, 2) = -y, B(2 * r + 1, 2) = x;
  }
  return B;
}

void SaAmg::setup(const SpMat& A, const std::vector<SaAmgNode>& nodes, const BlockCsr2* blocks) {
  PERITHERM_VERIFY(A.rows() == A.cols() && A.rows() == 2 * static_cast<Eigen::Index>(nodes.size()),
                   "sa_amg: the matrix must have 2 rows per node");
  PERITHERM_VERIFY(o_.aggregate >= 2 && o_.smoothing >= 1 && o_.max_coarse >= 1, "sa_amg: bad options");
  A0_ = &A;
  PERITHERM_VERIFY(!blocks || blocks->rows() * 2 == A.rows(), "sa_amg: the 2x2 blocks are not of this matrix");
  if (o_.fine_fp32) {  // the cycle's finest products with A rounded to float (its own copy)
    own_blocks_.clear();
    own_blocks_f_.assign(A);
    A0b_ = nullptr;
  } else if (blocks) {
    own_blocks_.clear(), own_blocks_f_.clear();
    A0b_ = blocks;
  } else {
    own_blocks_f_.clear();
    own_blocks_.assign(A);
    A0b_ = &own_blocks_;
  }
  lv_.clear();
  coarse_.reset();
  const long R0 = static_cast<long>(nodes.size());
  // Level 0: 2 dofs per node; near-null space = rigid-body modes (positions
  // centred and scaled to O(1) so that the three columns are comparable).
  std::vector<int> ci(R0), cj(R0);
  Eigen::MatrixXd B = rigid_body_modes(nodes);
  const Eigen::VectorXd d0 = A.diagonal();
  for (long r = 0; r < R0; ++r) ci[r] = nodes[r].i, cj[r] = nodes[r].j;
  // Pinned rows (identity rows of K: no stiffness in that direction) carry no mode.
  for (long r = 0; r < R0; ++r)
    for (int c = 0; c < 2; ++c) {
      const Eigen::Index row = 2 * r + c;
      if (A.row(row).nonZeros() <= 1 && d0[row] == 1.0) B.row(row).setZero();
    }
  int bs = 2;
  double nnz_sum = static_cast<double>(A.nonZeros());
  const int a = o_.aggregate;
  for (int l = 0; l < o_.max_levels; ++l) {
    const SpMat& Af = fine(l);
    const long nf_nodes = static_cast<long>(ci.size());
    const Eigen::Index nf = Af.rows();
    if (nf <= o_.max_coarse) break;
    // aggregates: a x a blocks of (ci, cj), numbered in order of first node
    int imax = 0, jmax = 0;
    for (long r = 0; r < nf_nodes; ++r) imax = std::max(imax, ci[r]), jmax = std::max(jmax, cj[r]);
    const long ka = imax / a + 1, kb = jmax / a + 1;
    std::vector<long> key_agg(static_cast<std::size_t>(ka * kb), -1);
    std::vector<long> agg_of(nf_nodes);
    std::vector<int> cci, ccj;
    for (long r = 0; r < nf_nodes; ++r) {
      const long key = static_cast<long>(cj[r] / a) * ka + ci[r] / a;
      long& g = key_agg[static_cast<std::size_t>(key)];
      if (g < 0) {
        g = static_cast<long>(cci.size());
        cci.push_back(ci[r] / a);
        ccj.push_back(cj[r] / a);
      }
      agg_of[r] = g;
    }
    const long nagg = static_cast<long>(cci.size());
    const Eigen::Index nc = 3 * nagg;
    if (nc >= nf * 4 / 5) break;  // not coarsening any more: stop here
    std::vector<std::vector<long>> members(nagg);
    for (long r = 0; r < nf_nodes; ++r) members[agg_of[r]].push_back(r);
    // Tentative prolongator P0 = Q (Gram-Schmidt of B on each aggregate), coarse B = R.
    std::vector<Eigen::Triplet<double>> t;
    t.reserve(static_cast<std::size_t>(nf) * 3);
    Eigen::MatrixXd Bc = Eigen::MatrixXd::Zero(nc, 3);
    for (long g = 0; g < nagg; ++g) {
      std::vector<Eigen::Index> rows;
      for (long r : members[g])
        for (int c = 0; c < bs; ++c) rows.push_back(static_cast<Eigen::Index>(r) * bs + c);
      const Eigen::Index m = static_cast<Eigen::Index>(rows.size());
      Eigen::MatrixXd Bl(m, 3), Q = Eigen::MatrixXd::Zero(m, 3);
      for (Eigen::Index q = 0; q < m; ++q) Bl.row(q) = B.row(rows[q]);
      for (int c = 0; c < 3; ++c) {
        Eigen::VectorXd v = Bl.col(c);
        const double n0 = v.norm();
        for (int k = 0; k < c; ++k) {
          const double rkc = Q.col(k).dot(Bl.col(c));
          Bc(3 * g + k, c) = rkc;
          v -= rkc * Q.col(k);
        }
        const double nv = v.norm();
        if (n0 > 0 && nv > 1e-8 * n0) {
          Q.col(c) = v / nv;
          Bc(3 * g + c, c) = nv;
        }
      }
      for (Eigen::Index q = 0; q < m; ++q)
        for (int c = 0; c < 3; ++c)
          if (Q(q, c) != 0.0) t.emplace_back(rows[q], 3 * g + c, Q(q, c));
    }
    SpMat P0(nf, nc);
    P0.setFromTriplets(t.begin(), t.end());
    Level L;
    L.inv_diag = inverse_diagonal(Af);
    const double rho = spectral_radius(Af, L.inv_diag);
    L.omega = 4.0 / (3.0 * rho);
    // the operator of the prolongator smoothing (full, or filtered: see SaAmgOptions)
    SpMat Af_filtered;
    PERITHERM_VERIFY(bs <= 8, "sa_amg: at most 8 dofs per node");
    if (o_.filter_radius > 0) Af_filtered = filtered(Af, ci, cj, bs, o_.filter_radius);
    const SpMat& As = o_.filter_radius > 0 ? Af_filtered : Af;
    const Eigen::VectorXd inv_diag_s = o_.filter_radius > 0 ? inverse_diagonal(As) : L.inv_diag;
    const double omega_s = o_.filter_radius > 0 ? 4.0 / (3.0 * spectral_radius(As, inv_diag_s)) : L.omega;
    SpMat AP0 = parallel_product(As, P0);
    // P = P0 - omega D^-1 A P0, row by row in place of A P0: every entry of
    // P0 sits in A P0's pattern (A_ii P0_ic is one of its terms), so the rows
    // only need scaling and the P0 entries added in.
    L.P = std::move(AP0);
    {
      const Eigen::Index nrow = L.P.rows();
      const double om = omega_s;
      auto* pop = L.P.outerIndexPtr();
      auto* pip = L.P.innerIndexPtr();
      double* pv = L.P.valuePtr();
      bool missing = false;
#pragma omp parallel for schedule(static) reduction(|| : missing)
      for (Eigen::Index i = 0; i < nrow; ++i) {
        const double sc = -om * inv_diag_s[i];
        for (auto q = pop[i]; q < pop[i + 1]; ++q) pv[q] *= sc;
        for (SpMat::InnerIterator it(P0, i); it; ++it) {
          auto* b = pip + pop[i];
          auto* e = pip + pop[i + 1];
          auto* f = std::lower_bound(b, e, static_cast<SpMat::StorageIndex>(it.col()));
          if (f != e && *f == it.col()) pv[f - pip] += it.value();
          else missing = true;
        }
      }
      PERITHERM_VERIFY(!missing, "sa_amg: tentative prolongator entry outside the pattern of A P0");
    }
    L.P.prune(0.0);
    L.R = L.P.transpose();
    SpMat AP = parallel_product(Af, L.P);
    L.Ac = parallel_product(L.R, AP);
    // Decouple the coarse dofs of modes that were not independent on their
    // aggregate (zero P column: zero row and column of Ac).
    std::vector<Eigen::Triplet<double>> fix;
    const Eigen::VectorXd dc = L.Ac.diagonal();
    const double dmax = dc.cwiseAbs().maxCoeff();
    for (Eigen::Index q = 0; q < nc; ++q)
      if (!(std::abs(dc[q]) > 1e-14 * dmax)) fix.emplace_back(q, q, dmax > 0 ? dmax : 1.0);
    if (!fix.empty()) {
      SpMat Fx(nc, nc);
      Fx.setFromTriplets(fix.begin(), fix.end());
      L.Ac += Fx;
    }
    L.Ac.makeCompressed();
    nnz_sum += static_cast<double>(L.Ac.nonZeros());
    lv_.push_back(std::move(L));
    ci = std::move(cci);
    cj = std::move(ccj);
    B = std::move(Bc);
    bs = 3;
  }
  complexity_ = A.nonZeros() ? nnz_sum / static_cast<double>(A.nonZeros()) : 1.0;
  const SpMat& Ac = fine(static_cast<int>(lv_.size()));
  Eigen::SparseMatrix<double> Acc = Ac;
  coarse_ = std::make_unique<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>>();
  coarse_->compute(Acc);
  PERITHERM_VERIFY(coarse_->info() == Eigen::Success, "sa_amg: the coarsest-level Cholesky factorisation failed");
}

void SaAmg::cycle(int l, const Eigen::VectorXd& b, Eigen::VectorXd& x) const {
  if (l == static_cast<int>(lv_.size())) {
    x = coarse_->solve(b);
    return;
  }
  const SpMat& A = fine(l);
  const Level& L = lv_[l];
  // r = A x; on the finest level in 2x2 blocks (the same sums, block_csr.hpp)
  auto product = [&](const Eigen::VectorXd& v, Eigen::VectorXd& out) {
    if (l == 0 && A0b_) A0b_->multiply(v, out);
    else if (l == 0) own_blocks_f_.multiply(v, out);
    else out.noalias() = A * v;
  };
  x = L.omega * b.cwiseProduct(L.inv_diag);  // first sweep from x = 0
  Eigen::VectorXd r(b.size());
  for (int s = 1; s < o_.smoothing; ++s) {
    product(x, r);
    x += L.omega * (b - r).cwiseProduct(L.inv_diag);
  }
  product(x, r);
  r = b - r;
  Eigen::VectorXd rc = L.R * r, xc;
  cycle(l + 1, rc, xc);
  x.noalias() += L.P * xc;
  for (int s = 0; s < o_.smoothing; ++s) {
    product(x, r);
    x += L.omega * (b - r).cwiseProduct(L.inv_diag);
  }
}

void SaAmg::apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
  PERITHERM_VERIFY(A0_ && coarse_ && r.size() == A0_->rows(), "sa_amg: apply before setup");
  cycle(0, r, z);
}

}  // namespace peritherm::linear
