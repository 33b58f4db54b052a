#pragma once
// The geometric multigrid preconditioner of the GPU linear_pcg
// (preconditioner: gmg), CUDA sources only. The method, its SPD argument and
// the formulas are in ../gmg_law.hpp; the CPU twin is
// plugins/solver_linear/gmg.cpp (same hierarchy, same cycle, same order of
// operations; the device contracts multiply-adds, so they agree to rounding).
//
// Setup (after bonds broke or the dof mask changed; every kernel a thread per
// aggregate, per block or per node calling one gmg_law function): level 0's
// inverse 2 x 2 blocks; per coarse level the aggregates' bases and
// prolongation blocks, the Galerkin block stencil (level 1 from the bonds,
// gathered per coarse block: deterministic), the inverse 3 x 3 blocks; the
// coarsest level's dense inverse on the host (a few hundred unknowns), copied
// up. With lag > 0 a setup may keep the coarse levels and refresh level 0's
// blocks only (as linear_pcg's gmg_lag on the CPU).
//
// Apply: z = M r enqueued on a stream (graph-capturable: no host work), each
// kernel skipped while *active == 0 (the PCG stopped inside a graph). Level 0
// a thread a node; levels >= 1 a lane per row of a node (or of an aggregate),
// the rows' sums in the CPU twin's order (gmg_law.hpp's *_row functions).
#include <cuda_runtime.h>

#include <vector>

#include "../gmg_law.hpp"
#include "pmb_cuda_impl.cuh"

namespace peritherm::pmb::cuda {

struct GmgDeviceOptions {
  int aggregate = 3, smoothing = 1, cycle = 2, max_coarse = 100, lag = 0;
  double omega = 0.8, scale = 1.5;
  // levels of at most this many nodes (and every level below) run their part of the cycle in one
  // block, one kernel (k_tail, gmg_cuda.cu); 0: a kernel per step as above them. 128 (session 24, Fig. 5c
  // on an H100): 0.33 s faster than 0 with the levels of 102 and 12 nodes in the tail, 0.4 s slower than
  // 0 with 1024 (850, 102, 12 nodes): one SM reads a level of 850 nodes' 1.5 MB operator slower than four
  int tail_nodes = 128;
};

// One step of the cycle's one-block tail (k_tail, gmg_cuda.cu): a level's shape and operators, the
// next level's shape (restrict, prolong) and the step's vectors.
struct TailOp {
  enum Kind : int { First, Sweep, Resid, Restrict, Prolong, Dense, Copy, Axpy };
  int kind = First, nx = 0, ny = 0, r = 0, cnx = 0, cny = 0;
  const double *A = nullptr, *inv = nullptr, *P = nullptr;
  const double *in = nullptr, *b = nullptr;
  double* out = nullptr;
};

class CudaGmg {
 public:
  CudaGmg(const DeviceMechanics& dev, GmgDeviceOptions o);
  // Every level from the bonds (dev.words), the diagonal blocks dg (3N) and the mask (2N); synchronises.
  void build(const double* dg, const std::uint8_t* mask, cudaStream_t s);
  // Level 0's blocks only (a lagged hierarchy); asynchronous.
  void refresh(const double* dg, const std::uint8_t* mask, cudaStream_t s);
  // z = M r ([x | y] layout, r and z 0 on masked dofs).
  void enqueue_apply(const double* r, double* z, const int* active, cudaStream_t s);
  int levels() const { return static_cast<int>(shape_.size()); }
  // the first level of the one-block tail (levels() when there is none)
  int tail_first() const { return tail_first_; }
  long coarse_inverses() const { return coarse_inverses_; }

 private:
  struct Level {
    Buffer<double> A, inv, R, P, b, x, y, r, w;
  };
  gmg::FineOp fine_op() const;
  gmg::CoarseOp coarse_op(int l) const;
  // enqueues the cycle on level l from lv_[l].b (level 0: from b0); returns where x ends
  double* cycle(int l, const double* b0, double* x0, double* y0, const int* active, cudaStream_t s);
  double* emit_tail(int l, std::vector<TailOp>& ops);  // cycle(l)'s steps as TailOps (constructor)
  const DeviceMechanics& dev_;
  GmgDeviceOptions o_;
  int ny_ = 0;
  const double* dg_ = nullptr;
  const std::uint8_t* mask_ = nullptr;
  std::vector<gmg::LevelShape> shape_;
  std::vector<Level> lv_;
  Buffer<double> inv0_, tmp0_, coarse_inv_;
  Buffer<double> r0_;  // level 0's residual
  std::vector<double> coarse_A_;  // the coarsest operator coarse_inv_ inverts (gmg_law.hpp, coarsest_moved)
  long coarse_inverses_ = 0;
  int tail_first_ = 0;
  Buffer<TailOp> tail_ops_;
  double* tail_result_ = nullptr;  // where cycle(tail_first_) leaves x
};

}  // namespace peritherm::pmb::cuda
