#pragma once
// Smoothed-aggregation algebraic multigrid (Vanek, Mandel, Brezina 1996) as a
// preconditioner of linear_pcg (preconditioner: amg).
//
// Why: the incomplete Cholesky preconditioner removes the short-wavelength
// error of K but not the long-wavelength (plate-scale) part, so its PCG
// iteration count grows with the plate size in grid spacings; a multigrid
// cycle treats every wavelength on a grid where it is short.
//
// Construction (setup):
//  - aggregates: geometric, a x a blocks of nodes on the grid index (i, j),
//    and again a x a blocks of aggregates on each coarser level;
//  - near-null space B: the plate's rigid-body modes (x, y translation and the
//    in-plane rotation, from the node positions), orthonormalised per
//    aggregate (tentative prolongator P0 = Q, coarse B = R); a mode that is
//    not independent on an aggregate (one node: no rotation) gets a zero
//    column, and its coarse row is decoupled (diagonal 1);
//  - prolongator smoothing P = (I - 4/(3 rho) D^-1 A_f) P0, rho the spectral
//    radius of D^-1 A_f (power iteration, 20 steps, times 1.05), A_f = A or
//    A filtered to near couplings (filter_radius; the PD stencil couples each
//    node to ~108 others, which makes P, A P and every coarse level dense);
//  - Galerkin coarse operators A_c = P^T A P, down to at most max_coarse
//    unknowns, solved there by sparse Cholesky (Eigen::SimplicialLDLT).
// Cycle (apply): one V-cycle, nu damped-Jacobi sweeps (weight 4/(3 rho)) before
// and after the coarse correction: a symmetric positive-definite operator, as
// PCG needs (with fine_fp32 that of the matrix rounded to float on the finest level).
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <memory>
#include <vector>

#include "block_csr.hpp"

namespace peritherm::linear {

struct SaAmgOptions {
  int aggregate = 3;     // a: a x a nodes (or aggregates) per coarse node
  int smoothing = 2;     // nu: Jacobi sweeps before and after the coarse correction
  long max_coarse = 3000;  // unknowns at which the hierarchy stops (direct solve there)
  // Prolongator smoothing with a filtered operator: only couplings between
  // nodes (aggregates) at most this far apart in the level's grid index
  // (Chebyshev distance) are kept, the dropped ones lumped onto the node's own
  // block (row sums kept: translations stay in its null space). 0: the full
  // operator. A sparser P makes A P and P^T A P, and every coarse level, cheaper.
  int filter_radius = 0;
  int max_levels = 10;
  // The finest level's products of the cycle (smoothing and residual) with A's entries rounded to
  // float, in double arithmetic (block_csr.hpp, BlockCsr2f): the V-cycle of a fixed, symmetric
  // matrix within 6e-8 of A, 16 instead of 28 bytes a block. The coarse levels are built from A
  // itself and PCG's own products are unchanged.
  bool fine_fp32 = false;
};

struct SaAmgNode {  // one fine unknown node: grid indices, position; its dofs are 2 r, 2 r + 1
  int i = 0, j = 0;
  double x = 0, y = 0;
};

// The plate's three rigid-body modes (x, y translation, in-plane rotation) on the
// unknown nodes, 2 R x 3, rows interleaved (x, y) as in SaAmg::setup; positions
// centred and scaled to O(1) so that the three columns are comparable. The amg's
// near-null space, and what linear_pcg projects out on a plate with no fixed node.
Eigen::MatrixXd rigid_body_modes(const std::vector<SaAmgNode>& nodes);

class SaAmg {
 public:
  using SpMat = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  explicit SaAmg(SaAmgOptions o = {}) : o_(o) {}
  // A: 2R x 2R, rows interleaved (x, y) per unknown node as nodes[r].
  // blocks: A in 2x2 blocks if the caller has it (kept alive and unchanged while the setup is
  // used); else the setup builds its own.
  void setup(const SpMat& A, const std::vector<SaAmgNode>& nodes, const BlockCsr2* blocks = nullptr);
  // z = M^-1 r (one V-cycle from z = 0).
  void apply(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;
  int levels() const { return static_cast<int>(lv_.size()); }
  long unknowns(int level) const { return static_cast<long>(level == 0 ? A0_->rows() : lv_[level - 1].Ac.rows()); }
  // sum of nnz over the levels / nnz of A (memory and cost per cycle relative to one K product)
  double operator_complexity() const { return complexity_; }

 private:
  struct Level {
    SpMat P, R;  // prolongator (fine x coarse) and R = P^T
    SpMat Ac;    // coarse operator
    Eigen::VectorXd inv_diag;  // of this level's fine operator
    double omega = 0;          // Jacobi weight on this level's fine operator
  };
  const SpMat& fine(int l) const { return l == 0 ? *A0_ : lv_[l - 1].Ac; }
  void cycle(int l, const Eigen::VectorXd& b, Eigen::VectorXd& x) const;

  SaAmgOptions o_;
  const SpMat* A0_ = nullptr;  // not owned: the solver's K (kept alive while the setup is reused)
  BlockCsr2 own_blocks_;       // A0_ in 2x2 blocks when the caller passed none
  BlockCsr2f own_blocks_f_;    // A0_ in 2x2 blocks rounded to float (fine_fp32)
  const BlockCsr2* A0b_ = nullptr;  // A0_ in 2x2 blocks: the finest level's products in the cycle (bit-identical)
  std::vector<Level> lv_;
  std::unique_ptr<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>> coarse_;
  double complexity_ = 1;
};

}  // namespace peritherm::linear
