#pragma once
// Geometric multigrid preconditioner of linear_pcg (preconditioner: gmg), the
// CPU twin of the GPU's (plugins/mechanics_pmb/cuda/gmg_cuda.cu): the same
// aggregates, coarse operators and cycle, built and applied by the same
// host-device functions (plugins/mechanics_pmb/gmg_law.hpp, where the method
// and its SPD argument are written down); the two differ in rounding only.
//
//   level 0      the grid, [x | y] vectors with linear_pcg's dof mask; K
//                matrix-free over the bond bits; damped 2 x 2 block Jacobi
//   level l + 1  a x a aggregates of level l, 3 rigid-body dofs per node,
//                unsmoothed (tentative) prolongation, Galerkin operator as a
//                block stencil (level 1 straight from the bonds)
//   coarsest     at most max_coarse nodes: dense inverse of its operator
//   cycle        V (cycle 1) or W (cycle 2), nu damped block-Jacobi sweeps
//                before and after each coarse correction (weight omega < 1)
//
// Nothing of the hierarchy's shape depends on the bonds; setup() rebuilds the
// operators (milliseconds on the GPU; on the same object it keeps the
// coarsest inverse when the coarsest operator hardly moved), refresh_fine()
// only level 0's data (for amg_lag-like reuse: the coarse levels stay as they were).
#include <cstdint>
#include <vector>

#include "gmg_law.hpp"

namespace peritherm::linear {

struct GmgOptions {
  int aggregate = 3;     // a
  int smoothing = 1;     // nu
  double omega = 0.8;    // block-Jacobi weight, in (0, 1)
  int cycle = 2;         // 1: V, 2: W
  double scale = 1.5;    // coarse-correction scale alpha (> 0)
  int max_coarse = 100;  // nodes of the coarsest level (dense inverse: 3 x that unknowns)
};

// The fine operator: what the GPU holds on the device (pcg_cuda.cu) and the
// CPU solver has in its own arrays. words: the live bond bits (N W words);
// shift, di, dj, lin: per force offset; dg: 3 per node; mask: 2N.
struct GmgFine {
  int nx = 0, ny = 0, K = 0, W = 0, nw = 0;
  std::uint32_t lastmask = 0;
  const std::uint32_t* words = nullptr;
  std::vector<int> shift, di, dj;
  std::vector<double> lin;  // 3K: xx | xy | yy
  std::vector<double> dg;   // 3N
  std::vector<std::uint8_t> mask;  // 2N
};

class Gmg {
 public:
  explicit Gmg(GmgOptions o = {}) : o_(o) {}
  void setup(GmgFine f);
  void refresh_fine(GmgFine f);
  // z = M^-1 r, [x | y] layout (2N), r 0 on masked dofs; z is 0 there.
  void apply(const double* r, double* z) const;
  int levels() const { return static_cast<int>(shape_.size()); }
  long long unknowns(int l) const {
    return l == 0 ? 2LL * shape_[0].nx * shape_[0].ny : 3LL * shape_[l].nx * shape_[l].ny;
  }
  const std::vector<pmb::gmg::LevelShape>& shape() const { return shape_; }
  // dense inverses of the coarsest level computed (a setup whose coarsest operator moved
  // by at most 1e-3 of its largest entry keeps the previous one: gmg_law.hpp, coarsest_moved)
  long coarse_inverses() const { return coarse_inverses_; }
  // the coarse operator of level l >= 1 (block stencil; tests)
  const std::vector<double>& op(int l) const { return lv_[l].A; }

 private:
  struct Level {
    std::vector<double> A, inv, R, P;  // A, inv, R: levels >= 1; P: prolongation from level + 1 (6 or 9 per node)
    mutable std::vector<double> b, x, y, r, w;
  };
  pmb::gmg::FineOp fine_op() const;
  pmb::gmg::CoarseOp coarse_op(int l) const;
  void fine_inverse();
  const double* cycle(int l) const;  // solves level l from lv_[l].b; returns where x is
  GmgOptions o_;
  GmgFine f_;
  std::vector<double> inv0_;
  std::vector<pmb::gmg::LevelShape> shape_;
  std::vector<Level> lv_;
  std::vector<double> coarse_inv_;
  std::vector<double> coarse_A_;  // the coarsest operator coarse_inv_ inverts (coarsest_moved)
  long coarse_inverses_ = 0;
};

}  // namespace peritherm::linear
