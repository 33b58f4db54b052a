#pragma once
// The geometric multigrid of linear_pcg (preconditioner: gmg), its formulas
// once: host-device (PERITHERM_HD) functions that the CPU twin
// (plugins/solver_linear/gmg.cpp) and the CUDA kernels (cuda/gmg_cuda.cu)
// both call, so the two build the same hierarchy and run the same cycle
// (to rounding: the device contracts multiply-adds). docs/theory.md,
// "Geometric multigrid (gmg)".
//
// Levels. Level 0 is the grid itself (nx x ny nodes, 2 dofs per node, the
// [x | y] layout of the solvers: u_x of node n at n, u_y at n + N), with the
// dof mask of linear_pcg (1: the dof is a linear unknown; fixed nodes, nodes
// without an intact bond and directions without stiffness are 0) and K
// applied matrix-free over the bond bits. Level l + 1 has one node per a x a
// block of level-l nodes (the aggregate; partial at the plate's edges), 3
// dofs per node (the amplitudes of the aggregate's rigid-body modes: x, y
// translation and the in-plane rotation), on a ceil(nx_l / a) x ceil(ny_l / a)
// grid. Nothing of this depends on the bonds: only the operators do.
//
// Tentative prolongation (unsmoothed aggregation). A level-l node p has its
// own local rigid modes about its centre X_p; R_p (rows x 3) says how they
// are represented by its dofs (level 0: R = the 2 x 3 selection of the
// masked translations). The aggregate J's local modes about X_J, seen on p,
// are B_p = R_p C(X_p - X_J) with C(d) = [[1, 0, -d_y], [0, 1, d_x], [0, 0, 1]]
// (a rotation about X_J is a rotation about X_p plus a translation).
// Gram G_J = sum_p B_p^T B_p = R_J^T R_J (Cholesky, a mode not independent on
// the aggregate dropped: its column and R_J's row are zero; Gram-Schmidt of
// sa_amg.cpp by another name), T_J = R_J^+ (upper triangular), and the
// prolongation block of p is P_p = B_p T_J: orthonormal columns on the
// aggregate. Positions are in fine grid spacings (exact small numbers).
//
// Galerkin operators A_{l+1} = P^T A_l P, stored as a block stencil: per
// node, (2r + 1)^2 blocks of 3 x 3 (row-major, rows its dofs) for the
// neighbours at offsets (bi, bj) in [-r, r]^2, zero where outside the grid.
// Level 1 from the bonds: each intact bond k of node p (to q) contributes
// P_p^T D_p P_p (through p's diagonal block D_p = sum_k A_k e_k e_k^T) to
// its aggregate's own block and -P_p^T (A_k e_k e_k^T) P_q to the block of
// q's aggregate (P_q = 0 where q is not an unknown). One call computes one
// 3 x 3 block, summing in a fixed order (deterministic, no atomics).
//
// Smoother: damped block Jacobi, x += omega D^-1 (b - A x), D the node's
// own block. For every level, A <= 2 D (each fine bond's energy involves at
// most two aggregates: (a - c)^T M (a - c) <= 2 a^T M a + 2 c^T M c), so
// rho(D^-1 A) <= 2 and any omega < 1 gives a convergent smoother on every
// cracked plate: the V-cycle with the same sweeps before and after the
// coarse correction and an exact coarsest solve is symmetric positive
// definite, as PCG needs. A (near) singular block is replaced by n diag(D)
// (>= D for an n x n PSD block: the bound holds, the inverse stays bounded).
#include <cmath>
#include <cstdint>
#include <vector>

#include "hd.hpp"

namespace peritherm::pmb::gmg {

PERITHERM_HD inline int lowest_bit(std::uint32_t w) { return PERITHERM_PICK(__ffs(static_cast<int>(w)) - 1, __builtin_ctz(w)); }
PERITHERM_HD inline int floor_div(int x, int a) { return x >= 0 ? x / a : -((-x + a - 1) / a); }
// centre of a node of a level whose nodes span s x s fine nodes, in fine spacings
PERITHERM_HD inline double centre(int I, int s) { return s * static_cast<double>(I) + 0.5 * (s - 1); }

// B = R C(d) for a node with `rows` dofs, d = X_p - X_J.
PERITHERM_HD inline void shifted_modes(const double* R, int rows, double dx, double dy, double* B) {
  for (int r = 0; r < rows; ++r) {
    B[3 * r] = R[3 * r];
    B[3 * r + 1] = R[3 * r + 1];
    B[3 * r + 2] = R[3 * r + 2] - dy * R[3 * r] + dx * R[3 * r + 1];
  }
}
// G += B^T B (3 x 3, full)
PERITHERM_HD inline void add_gram(const double* B, int rows, double* G) {
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < 3; ++c)
      for (int d = 0; d < 3; ++d) G[3 * c + d] += B[3 * r + c] * B[3 * r + d];
}
// G = R^T R, R upper triangular; a mode whose remaining norm is below 1e-8 of
// its own (squares: 1e-16) is dropped (zero row of R). T = R^+ (zero row and
// column for a dropped mode).
PERITHERM_HD inline void factor_modes(const double* G, double* R, double* T) {
  for (int i = 0; i < 9; ++i) R[i] = 0, T[i] = 0;
  for (int c = 0; c < 3; ++c) {
    double s = G[4 * c];
    for (int k = 0; k < c; ++k) s -= R[3 * k + c] * R[3 * k + c];
    if (!(G[4 * c] > 0 && s > 1e-16 * G[4 * c])) continue;
    const double rc = hd::sqrt(s);
    R[4 * c] = rc;
    for (int d = c + 1; d < 3; ++d) {
      double v = G[3 * c + d];
      for (int k = 0; k < c; ++k) v -= R[3 * k + c] * R[3 * k + d];
      R[3 * c + d] = v / rc;
    }
  }
  for (int c = 0; c < 3; ++c) {
    if (R[4 * c] == 0) continue;
    T[4 * c] = 1.0 / R[4 * c];
    for (int k = c - 1; k >= 0; --k) {
      if (R[4 * k] == 0) continue;
      double v = 0;
      for (int m = k; m < c; ++m) v += T[3 * k + m] * R[3 * m + c];
      T[3 * k + c] = -v / R[4 * c];
    }
  }
}
// P = B T (rows x 3)
PERITHERM_HD inline void times_T(const double* B, int rows, const double* T, double* P) {
  for (int r = 0; r < rows; ++r)
    for (int d = 0; d < 3; ++d) {
      double v = 0;
      for (int c = 0; c < 3; ++c) v += B[3 * r + c] * T[3 * c + d];
      P[3 * r + d] = v;
    }
}

// The three rigid-body modes (x, y translation, in-plane rotation about a
// centre X) at a level-0 node with dof mask (ax, ay), d = X_n - X in fine
// spacings: B (2 x 3, rows x, y) = S C(d), S the node's selection of its
// masked translations. The aggregates' bases below, and the GPU linear_pcg's
// projection of a floating plate's rigid modes (cuda/pcg_cuda.cu).
PERITHERM_HD inline void fine_modes(bool ax, bool ay, double dx, double dy, double* B) {
  const double S[6] = {ax ? 1.0 : 0.0, 0, 0, 0, ay ? 1.0 : 0.0, 0};
  shifted_modes(S, 2, dx, dy, B);
}

// Level 0 -> 1: the basis of aggregate (Ji, Jj): R_J (9) and the prolongation
// blocks of its fine nodes (6 per node: x row, y row; P0 + 6 n).
PERITHERM_HD inline void basis_fine(int Ji, int Jj, int a, int nx, int ny, const std::uint8_t* mask, double* RJ,
                                    double* P0) {
  const int N = nx * ny;
  const double cx = centre(Ji, a), cy = centre(Jj, a);
  double G[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, T[9], B[6];
  for (int pass = 0; pass < 2; ++pass) {
    for (int pj = 0; pj < a; ++pj)
      for (int pi = 0; pi < a; ++pi) {
        const int i = a * Ji + pi, j = a * Jj + pj;
        if (i >= nx || j >= ny) continue;
        const int n = j * nx + i;
        fine_modes(mask[n] != 0, mask[n + N] != 0, i - cx, j - cy, B);
        if (pass == 0) add_gram(B, 2, G);
        else times_T(B, 2, T, P0 + 6 * static_cast<long long>(n));
      }
    if (pass == 0) factor_modes(G, RJ, T);
  }
}
// Level l -> l + 1 (l >= 1): the same from the level-l nodes' R (9 each) on an
// nxl x nyl grid whose nodes span s x s fine nodes; P_l + 9 p per node.
PERITHERM_HD inline void basis_coarse(int Ji, int Jj, int a, int s, int nxl, int nyl, const double* Rl, double* RJ,
                                      double* Pl) {
  const double cx = centre(Ji, a * s), cy = centre(Jj, a * s);
  double G[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0}, T[9], B[9];
  for (int pass = 0; pass < 2; ++pass) {
    for (int pj = 0; pj < a; ++pj)
      for (int pi = 0; pi < a; ++pi) {
        const int i = a * Ji + pi, j = a * Jj + pj;
        if (i >= nxl || j >= nyl) continue;
        const long long p = static_cast<long long>(j) * nxl + i;
        shifted_modes(Rl + 9 * p, 3, centre(i, s) - cx, centre(j, s) - cy, B);
        if (pass == 0) add_gram(B, 3, G);
        else times_T(B, 3, T, Pl + 9 * p);
      }
    if (pass == 0) factor_modes(G, RJ, T);
  }
}

// out (3 x 3) += P_p^T M P_q, P_p rows_p x 3, M rows_p x rows_q (row-major), P_q rows_q x 3
PERITHERM_HD inline void add_PtMP(const double* Pp, int rp, const double* M, const double* Pq, int rq, double s,
                                  double* out) {
  for (int r = 0; r < rp; ++r) {
    double w[3] = {0, 0, 0};  // (M P_q) row r
    for (int t = 0; t < rq; ++t)
      for (int d = 0; d < 3; ++d) w[d] += M[rq * r + t] * Pq[3 * t + d];
    for (int c = 0; c < 3; ++c)
      for (int d = 0; d < 3; ++d) out[3 * c + d] += s * Pp[3 * r + c] * w[d];
  }
}

// The fine operator as the multigrid sees it: K of linear_pcg over the bond
// bits (per force offset k: node shift, grid offset di, dj, A e e^T as
// lin[k], lin[K + k], lin[2K + k]), the nodes' diagonal blocks dg (3 per
// node: xx, xy, yy = sum of A e e^T over the intact bonds) and the mask (2N).
struct FineOp {
  int nx = 0, ny = 0, K = 0, W = 0, nw = 0;
  std::uint32_t lastmask = 0;
  const std::uint32_t* words = nullptr;
  const int* shift = nullptr;
  const int* di = nullptr;
  const int* dj = nullptr;
  const double* lin = nullptr;
  const double* dg = nullptr;
  const std::uint8_t* mask = nullptr;
};
PERITHERM_HD inline std::uint32_t fine_word(const FineOp& f, long long n, int q) {
  const std::uint32_t w = f.words[n * f.W + q];
  return q == f.nw - 1 ? (w & f.lastmask) : w;
}

// Level 1's block (Ji, Jj) -> (Ji + bi, Jj + bj) from the bonds (P0: 6 per fine node).
PERITHERM_HD inline void galerkin_fine(const FineOp& f, const double* P0, int a, int Ji, int Jj, int bi, int bj,
                                       double* out) {
  for (int i = 0; i < 9; ++i) out[i] = 0;
  const int ti = Ji + bi, tj = Jj + bj;
  for (int pj = 0; pj < a; ++pj)
    for (int pi = 0; pi < a; ++pi) {
      const int i = a * Ji + pi, j = a * Jj + pj;
      if (i >= f.nx || j >= f.ny) continue;
      const long long n = static_cast<long long>(j) * f.nx + i;
      const double* Pp = P0 + 6 * n;
      if (bi == 0 && bj == 0) {
        const double D[4] = {f.dg[3 * n], f.dg[3 * n + 1], f.dg[3 * n + 1], f.dg[3 * n + 2]};
        add_PtMP(Pp, 2, D, Pp, 2, 1.0, out);
      }
      for (int q = 0; q < f.nw; ++q) {
        std::uint32_t w = fine_word(f, n, q);
        while (w) {
          const int k = 32 * q + lowest_bit(w);
          w &= w - 1;
          if (floor_div(i + f.di[k], a) != ti || floor_div(j + f.dj[k], a) != tj) continue;
          const long long m = n + f.shift[k];
          const double M[4] = {f.lin[k], f.lin[f.K + k], f.lin[f.K + k], f.lin[2 * f.K + k]};
          add_PtMP(Pp, 2, M, P0 + 6 * m, 2, -1.0, out);
        }
      }
    }
}

// A level >= 1 operator: block stencil of radius r on an nx x ny grid.
struct CoarseOp {
  int nx = 0, ny = 0, r = 0;
  const double* A = nullptr;  // (2r + 1)^2 blocks of 9 per node
};
PERITHERM_HD inline int blocks_of(int r) { return (2 * r + 1) * (2 * r + 1); }

// Level l + 1's block from level l's operator and prolongation (Pl: 9 per node).
PERITHERM_HD inline void galerkin_coarse(const CoarseOp& c, const double* Pl, int a, int Ji, int Jj, int bi, int bj,
                                         double* out) {
  for (int i = 0; i < 9; ++i) out[i] = 0;
  const int ti = Ji + bi, tj = Jj + bj, nb = blocks_of(c.r), w = 2 * c.r + 1;
  for (int pj = 0; pj < a; ++pj)
    for (int pi = 0; pi < a; ++pi) {
      const int i = a * Ji + pi, j = a * Jj + pj;
      if (i >= c.nx || j >= c.ny) continue;
      const long long p = static_cast<long long>(j) * c.nx + i;
      for (int oj = -c.r; oj <= c.r; ++oj) {
        const int qj = j + oj;
        if (qj < 0 || qj >= c.ny || floor_div(qj, a) != tj) continue;
        for (int oi = -c.r; oi <= c.r; ++oi) {
          const int qi = i + oi;
          if (qi < 0 || qi >= c.nx || floor_div(qi, a) != ti) continue;
          const long long q = static_cast<long long>(qj) * c.nx + qi;
          add_PtMP(Pl + 9 * p, 3, c.A + 9 * (p * nb + (oj + c.r) * w + (oi + c.r)), Pl + 9 * q, 3, 1.0, out);
        }
      }
    }
}
// A dropped mode of aggregate J (zero row of R_J: zero row and column of its
// blocks) gets a unit diagonal, so that the level stays nonsingular.
PERITHERM_HD inline void decouple(const double* RJ, double* centre_block) {
  for (int c = 0; c < 3; ++c)
    if (RJ[4 * c] == 0) centre_block[4 * c] = 1.0;
}

// The smoother's inverse blocks. The smoother needs a D_s >= D (then A <= 2 D
// <= 2 D_s) whose inverse stays bounded: the node's own block where it is
// well conditioned; where it is (near) singular (all of a node's bonds nearly
// collinear: a mechanism of the crack, which K shares), n diag(D) for an n x n
// block (a PSD block satisfies D <= n diag(D)), not the block's huge inverse,
// which would amplify K's null direction by 1/eps and stall the PCG.
// Level 0: the node's 2 x 2 block (xx, xy, yy) with its mask; out (xx, xy, yy)
// of the inverse (0 on masked dofs).
PERITHERM_HD inline void inverse2(double xx, double xy, double yy, bool ax, bool ay, double* out) {
  out[0] = out[1] = out[2] = 0;
  if (ax && ay) {
    const double det = xx * yy - xy * xy;
    if (det > 1e-6 * xx * yy) {
      out[0] = yy / det, out[1] = -xy / det, out[2] = xx / det;
    } else {
      out[0] = 0.5 / xx, out[2] = 0.5 / yy;
    }
  } else if (ax) {
    out[0] = 1.0 / xx;
  } else if (ay) {
    out[2] = 1.0 / yy;
  }
}
// Level >= 1: the symmetrised centre block; its inverse (cofactors) when its
// reciprocal condition estimate det / (d0 d1 d2) exceeds 1e-9, else 3 diag(D)
// (0 on a zero diagonal).
PERITHERM_HD inline void inverse3(const double* A, double* out) {
  double S[9];
  for (int c = 0; c < 3; ++c)
    for (int d = 0; d < 3; ++d) S[3 * c + d] = 0.5 * (A[3 * c + d] + A[3 * d + c]);
  const double c00 = S[4] * S[8] - S[5] * S[7], c01 = S[5] * S[6] - S[3] * S[8], c02 = S[3] * S[7] - S[4] * S[6];
  const double det = S[0] * c00 + S[1] * c01 + S[2] * c02;
  for (int i = 0; i < 9; ++i) out[i] = 0;
  if (!(S[0] > 0 && S[4] > 0 && S[8] > 0 && det > 1e-9 * S[0] * S[4] * S[8])) {
    for (int c = 0; c < 3; ++c) out[4 * c] = S[4 * c] > 0 ? 1.0 / (3.0 * S[4 * c]) : 0.0;
    return;
  }
  out[0] = c00 / det, out[1] = c01 / det, out[2] = c02 / det;
  out[3] = c01 / det, out[4] = (S[0] * S[8] - S[2] * S[6]) / det, out[5] = (S[2] * S[3] - S[0] * S[5]) / det;
  out[6] = c02 / det, out[7] = out[5], out[8] = (S[0] * S[4] - S[1] * S[3]) / det;
}

// --- the cycle's node operations ---
// (K x)_n over the intact bonds (x 0 on masked dofs), then r = b - K x on the
// node's unmasked dofs (0 on masked ones). (Two lanes a node, a row each, gave
// the same numbers on the GPU and were slower: docs/performance.md, session 25.)
PERITHERM_HD inline void fine_residual(const FineOp& f, long long n, const double* x, const double* b, double& rx,
                                       double& ry) {
  const long long N = static_cast<long long>(f.nx) * f.ny;
  const double xx0 = x[n], xy0 = x[n + N];
  double qx = 0, qy = 0;
  for (int q = 0; q < f.nw; ++q) {
    std::uint32_t w = fine_word(f, n, q);
    while (w) {
      const int k = 32 * q + lowest_bit(w);
      w &= w - 1;
      const long long m = n + f.shift[k];
      const double dx = xx0 - x[m], dy = xy0 - x[m + N];
      qx += f.lin[k] * dx + f.lin[f.K + k] * dy;
      qy += f.lin[f.K + k] * dx + f.lin[2 * f.K + k] * dy;
    }
  }
  rx = f.mask[n] ? b[n] - qx : 0.0;
  ry = f.mask[n + N] ? b[n + N] - qy : 0.0;
}
// Row t (0, 1, 2) of r = b - A x at a level >= 1 node. The three rows are
// independent sums in the same order: the CPU twin computes them one after
// the other (coarse_residual), the GPU on three lanes (cuda/gmg_cuda.cu).
PERITHERM_HD inline double coarse_residual_row(const CoarseOp& c, long long p, int t, const double* x, const double* b) {
  const int i = static_cast<int>(p % c.nx), j = static_cast<int>(p / c.nx), nb = blocks_of(c.r), w = 2 * c.r + 1;
  double s = b[3 * p + t];
  for (int oj = -c.r; oj <= c.r; ++oj) {
    const int qj = j + oj;
    if (qj < 0 || qj >= c.ny) continue;
    for (int oi = -c.r; oi <= c.r; ++oi) {
      const int qi = i + oi;
      if (qi < 0 || qi >= c.nx) continue;
      const long long q = static_cast<long long>(qj) * c.nx + qi;
      const double* A = c.A + 9 * (p * nb + (oj + c.r) * w + (oi + c.r)) + 3 * t;
      s -= A[0] * x[3 * q] + A[1] * x[3 * q + 1] + A[2] * x[3 * q + 2];
    }
  }
  return s;
}
PERITHERM_HD inline void coarse_residual(const CoarseOp& c, long long p, const double* x, const double* b, double* r) {
  for (int t = 0; t < 3; ++t) r[t] = coarse_residual_row(c, p, t, x, b);
}

// The smoother, damped block Jacobi, at one node: its first step from x = 0,
// x = omega D^-1 b, and a later one, y = x + omega D^-1 r with r = b - A x.
// Level 0: D^-1 as (xx, xy, yy) (inverse2), the [x | y] layout; levels >= 1:
// D^-1 3 x 3 (inverse3), row t of the node's three dofs (b, r: its 3 values).
PERITHERM_HD inline void fine_first(const double* v, double om, double bx, double by, double& x, double& y) {
  x = om * (v[0] * bx + v[1] * by), y = om * (v[1] * bx + v[2] * by);
}
PERITHERM_HD inline void fine_smooth(const double* v, double om, double rx, double ry, double xx, double xy, double& yx,
                                     double& yy) {
  yx = xx + om * (v[0] * rx + v[1] * ry), yy = xy + om * (v[1] * rx + v[2] * ry);
}
PERITHERM_HD inline double coarse_first_row(const double* v, int t, double om, const double* b) {
  return om * (v[3 * t] * b[0] + v[3 * t + 1] * b[1] + v[3 * t + 2] * b[2]);
}
PERITHERM_HD inline double coarse_smooth_row(const double* v, int t, double om, double x, double r0, double r1,
                                             double r2) {
  return x + om * (v[3 * t] * r0 + v[3 * t + 1] * r1 + v[3 * t + 2] * r2);
}
// a whole level >= 1 node: y_p = x_p + omega D_p^-1 (b - A x)_p (inv: 9 per node)
PERITHERM_HD inline void coarse_sweep(const CoarseOp& c, long long p, const double* inv, double om, const double* x,
                                      const double* b, double* y) {
  double r[3];
  coarse_residual(c, p, x, b, r);
  for (int t = 0; t < 3; ++t) y[3 * p + t] = coarse_smooth_row(inv + 9 * p, t, om, x[3 * p + t], r[0], r[1], r[2]);
}
PERITHERM_HD inline void coarse_first(long long p, const double* inv, double om, const double* b, double* x) {
  for (int t = 0; t < 3; ++t) x[3 * p + t] = coarse_first_row(inv + 9 * p, t, om, b + 3 * p);
}

// Restriction to aggregate (Ji, Jj) of level l + 1: rc = sum_p P_p^T r_p.
// Level 0: r in [x | y] layout, P0 6 per node; level >= 1: r 3 per node, Pl 9.
// component d of rc (a lane each on the GPU)
PERITHERM_HD inline double restrict_fine_row(int Ji, int Jj, int a, int nx, int ny, const double* P0, const double* r,
                                             int d) {
  const long long N = static_cast<long long>(nx) * ny;
  double s = 0;
  for (int pj = 0; pj < a; ++pj)
    for (int pi = 0; pi < a; ++pi) {
      const int i = a * Ji + pi, j = a * Jj + pj;
      if (i >= nx || j >= ny) continue;
      const long long n = static_cast<long long>(j) * nx + i;
      s += P0[6 * n + d] * r[n] + P0[6 * n + 3 + d] * r[n + N];
    }
  return s;
}
PERITHERM_HD inline void restrict_fine(int Ji, int Jj, int a, int nx, int ny, const double* P0, const double* r,
                                       double* rc) {
  for (int d = 0; d < 3; ++d) rc[d] = restrict_fine_row(Ji, Jj, a, nx, ny, P0, r, d);
}
// component d of rc (the three are independent sums: the GPU computes them on three lanes)
PERITHERM_HD inline double restrict_coarse_row(int Ji, int Jj, int a, int nxl, int nyl, const double* Pl,
                                               const double* r, int d) {
  double s = 0;
  for (int pj = 0; pj < a; ++pj)
    for (int pi = 0; pi < a; ++pi) {
      const int i = a * Ji + pi, j = a * Jj + pj;
      if (i >= nxl || j >= nyl) continue;
      const long long p = static_cast<long long>(j) * nxl + i;
      const double* P = Pl + 9 * p;
      s += P[d] * r[3 * p] + P[3 + d] * r[3 * p + 1] + P[6 + d] * r[3 * p + 2];
    }
  return s;
}
PERITHERM_HD inline void restrict_coarse(int Ji, int Jj, int a, int nxl, int nyl, const double* Pl, const double* r,
                                         double* rc) {
  for (int d = 0; d < 3; ++d) rc[d] = restrict_coarse_row(Ji, Jj, a, nxl, nyl, Pl, r, d);
}

// Prolongation x_p += alpha P_p xc of the node's aggregate (alpha: the
// coarse-correction scale; any alpha > 0 keeps the cycle SPD). Level 0: node
// n, the current mask applied (a lagged hierarchy may have been built on another).
PERITHERM_HD inline void prolong_fine(long long n, int a, int nx, int ny, const double* P0, const std::uint8_t* mask,
                                      const double* xc0, int nxc, double alpha, double* x) {
  const long long N = static_cast<long long>(nx) * ny;
  const int i = static_cast<int>(n % nx), j = static_cast<int>(n / nx);
  const double* xc = xc0 + 3 * (static_cast<long long>(j / a) * nxc + i / a);
  const double c[3] = {alpha * xc[0], alpha * xc[1], alpha * xc[2]};
  const double* P = P0 + 6 * n;
  if (mask[n]) x[n] += P[0] * c[0] + P[1] * c[1] + P[2] * c[2];
  if (mask[n + N]) x[n + N] += P[3] * c[0] + P[4] * c[1] + P[5] * c[2];
}
// row t of x_p += alpha P_p xc (the GPU: a lane per row)
PERITHERM_HD inline void prolong_coarse_row(long long p, int t, int a, int nxl, const double* Pl, const double* xc0,
                                            int nxc, double alpha, double* x) {
  const int i = static_cast<int>(p % nxl), j = static_cast<int>(p / nxl);
  const double* xc = xc0 + 3 * (static_cast<long long>(j / a) * nxc + i / a);
  const double* P = Pl + 9 * p + 3 * t;
  x[3 * p + t] += P[0] * (alpha * xc[0]) + P[1] * (alpha * xc[1]) + P[2] * (alpha * xc[2]);
}
PERITHERM_HD inline void prolong_coarse(long long p, int a, int nxl, const double* Pl, const double* xc0, int nxc,
                                        double alpha, double* x) {
  for (int t = 0; t < 3; ++t) prolong_coarse_row(p, t, a, nxl, Pl, xc0, nxc, alpha, x);
}

// --- the hierarchy's shape (host) ---
struct LevelShape {
  int nx = 0, ny = 0;  // nodes of this level
  int s = 1;           // fine nodes per node side (a^l)
  int r = 0;           // block-stencil radius of the operator (levels >= 1)
};
// Levels until at most max_coarse nodes (or no more coarsening); r0 the
// largest |di|, |dj| of a force offset.
inline std::vector<LevelShape> plan(int nx, int ny, int a, int r0, int max_coarse, int max_levels = 12) {
  std::vector<LevelShape> L{{nx, ny, 1, 0}};
  int r = r0;
  while (static_cast<int>(L.size()) < max_levels) {
    const LevelShape& f = L.back();
    if (static_cast<long long>(f.nx) * f.ny <= max_coarse && L.size() > 1) break;
    if (f.nx == 1 && f.ny == 1) break;
    r = (a - 1 + r) / a;
    L.push_back({(f.nx + a - 1) / a, (f.ny + a - 1) / a, f.s * a, r});
  }
  return L;
}

// The coarsest level's operator as a dense matrix (n = 3 nodes), symmetrised,
// its inverse from a modified Cholesky factorisation: a pivot that falls below
// 1e-10 of its diagonal entry (a fragment floating free, a coarse mechanism)
// is replaced by that entry, so L L^T = A + E with E >= 0 and the inverse stays
// SPD and bounded. Host only; both backends call it on the host.
inline std::vector<double> coarsest_inverse(const CoarseOp& c) {
  const long long nodes = static_cast<long long>(c.nx) * c.ny, n = 3 * nodes;
  std::vector<double> A(static_cast<std::size_t>(n * n), 0.0);
  const int nb = blocks_of(c.r), w = 2 * c.r + 1;
  for (long long p = 0; p < nodes; ++p) {
    const int i = static_cast<int>(p % c.nx), j = static_cast<int>(p / c.nx);
    for (int oj = -c.r; oj <= c.r; ++oj)
      for (int oi = -c.r; oi <= c.r; ++oi) {
        const int qi = i + oi, qj = j + oj;
        if (qi < 0 || qi >= c.nx || qj < 0 || qj >= c.ny) continue;
        const long long q = static_cast<long long>(qj) * c.nx + qi;
        const double* B = c.A + 9 * (p * nb + (oj + c.r) * w + (oi + c.r));
        for (int t = 0; t < 3; ++t)
          for (int d = 0; d < 3; ++d) A[(3 * p + t) * n + 3 * q + d] += 0.5 * B[3 * t + d];
      }
  }
  for (long long r = 0; r < n; ++r)  // A = (B + B^T) / 2
    for (long long s = r + 1; s < n; ++s) {
      const double v = A[r * n + s] + A[s * n + r];
      A[r * n + s] = A[s * n + r] = v;
    }
  for (long long r = 0; r < n; ++r) A[r * n + r] *= 2.0;
  // Cholesky A = L L^T (lower, in place)
  for (long long k = 0; k < n; ++k) {
    const double akk = A[k * n + k] > 0 ? A[k * n + k] : 1.0;
    double d = A[k * n + k];
    for (long long m = 0; m < k; ++m) d -= A[k * n + m] * A[k * n + m];
    d = std::sqrt(d > 1e-10 * akk ? d : akk);
    A[k * n + k] = d;
    for (long long r = k + 1; r < n; ++r) {
      double v = A[r * n + k];
      for (long long m = 0; m < k; ++m) v -= A[r * n + m] * A[k * n + m];
      A[r * n + k] = v / d;
    }
  }
  // inverse = L^-T L^-1, column by column
  std::vector<double> inv(static_cast<std::size_t>(n * n), 0.0), y(static_cast<std::size_t>(n));
  for (long long c2 = 0; c2 < n; ++c2) {
    for (long long r = 0; r < n; ++r) {  // L y = e_c
      double v = r == c2 ? 1.0 : 0.0;
      for (long long m = 0; m < r; ++m) v -= A[r * n + m] * y[m];
      y[r] = v / A[r * n + r];
    }
    for (long long r = n - 1; r >= 0; --r) {  // L^T x = y
      double v = y[r];
      for (long long m = r + 1; m < n; ++m) v -= A[m * n + r] * inv[m * n + c2];
      inv[r * n + c2] = v / A[r * n + r];
    }
  }
  for (long long r = 0; r < n; ++r)  // exactly symmetric
    for (long long s = r + 1; s < n; ++s) inv[r * n + s] = inv[s * n + r] = 0.5 * (inv[r * n + s] + inv[s * n + r]);
  return inv;
}

// Whether the coarsest operator (n entries, now) moved by more than tol of its
// largest entry since its inverse was computed from `was`. If not, the old
// inverse is kept: an SPD approximation of the new one, so the cycle stays SPD
// (docs/theory.md), and a few broken bonds hardly move a level whose nodes
// span thousands of fine nodes, while the dense inverse costs ~10 ms on the
// host at 216 unknowns (405,000 nodes), in most steps of a paper-scale run.
inline bool coarsest_moved(const std::vector<double>& was, const double* now, std::size_t n, double tol = 1e-3) {
  if (was.size() != n) return true;
  double m = 0, d = 0;
  for (std::size_t i = 0; i < n; ++i) m = std::fmax(m, std::fabs(was[i])), d = std::fmax(d, std::fabs(now[i] - was[i]));
  return d > tol * m;
}

}  // namespace peritherm::pmb::gmg
