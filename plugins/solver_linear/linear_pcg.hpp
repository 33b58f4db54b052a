#pragma once
// `linear_pcg`: a fast solver for the PMB model (issue 9, item 2). The PMB
// bond force (Eq. 12) is linearised about the reference configuration
// (small displacements, eta << xi):
//
//   f_ij ~ c mu vf dV ( e.eta/|xi| - alpha_T (T_avg - T_ref) ) e,   e = xi/|xi|
//
// so that F(u) ~ b - K u with a symmetric positive (semi-)definite stiffness
// K (only bonds change it) and the thermal load b (changes every step). K is
// assembled (Eigen SparseMatrix, from the stencil and the bond bits) or
// applied matrix-free, and solved with a preconditioned conjugate gradient
// (none | jacobi | block_jacobi 2x2 | ic = Eigen::IncompleteCholesky). The
// preconditioner (and matrix) are reused between solves while the bond bits
// and the fixed mask have not changed.
//
// Stopping rule: Eq. 13b of the paper with the TRUE nonlinear PMB force
// (model.force), so ncg and linear_pcg stop on the same criterion. With
// polish (default) the solver runs modified-Newton corrections
//   u <- u + K^{-1} F(u)
// (same K, same preconditioner) until Eq. 13b holds or max_corrections is
// reached. Never changes bond state. See docs/theory.md, "Linearised solver".
#include <Eigen/Sparse>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "block_csr.hpp"
#include "run/plugin.hpp"

namespace peritherm {
class Schema;
}

namespace peritherm::linear {

Schema linear_pcg_schema();

enum class Precond { None, Jacobi, BlockJacobi, IncompleteCholesky, Amg, Gmg };
enum class Operator { Assembled, MatrixFree };

struct LinearPcgOptions {
  double eps_cg = 5e-5;               // Eq. 13b, as ncg
  double linear_rtol = 0.5;           // PCG stops at |r_lin| <= linear_rtol sqrt(N_DOF) eps_CG F_bmax
  Precond preconditioner = Precond::IncompleteCholesky;
  Operator op = Operator::Assembled;
  long max_linear_iterations = 2000;  // per PCG solve
  bool polish = true;
  long max_corrections = 10;           // modified-Newton steps per solve (polish)
  int backtrack = 3;                   // polish: halvings of a correction that does not reduce |F|
  double ic_shift = 1e-3;              // Eigen IncompleteCholesky initial shift
  int amg_aggregate = 3;               // amg: a x a nodes per aggregate
  int amg_smoothing = 2;               // amg: Jacobi sweeps before and after the coarse correction
  int amg_filter = 1;                  // amg: filter radius of the prolongator smoothing (0: full K)
  int amg_lag = 0;                     // amg: rebuilds of K the hierarchy may survive (0: rebuild with K)
  bool fallback_ncg = true;            // finish a failed polish with ncg
  bool reuse = true;                   // reuse K / preconditioner while bonds and fixed mask are unchanged
  bool incremental = true;             // bonds broke (same unknowns, same pinned rows): update K's values in place
  bool amg_remap = false;              // amg_lag: a lagged hierarchy also survives a change of the unknowns
  bool amg_fine_fp32 = false;          // amg: the cycle's finest-level products with K rounded to float
  int gmg_aggregate = 3;               // gmg: a x a nodes (then coarse nodes) per aggregate
  int gmg_smoothing = 1;               // gmg: block-Jacobi sweeps before and after each coarse correction
  double gmg_omega = 0.8;              // gmg: block-Jacobi weight (0, 1)
  int gmg_cycle = 2;                   // gmg: 1 V-cycle, 2 W-cycle
  double gmg_scale = 1.5;              // gmg: coarse-correction scale (> 0)
  int gmg_coarse = 100;                // gmg: nodes of the coarsest level (dense inverse)
  int gmg_lag = 0;                     // gmg: setups (bonds broke) that keep the coarse levels
  int gmg_tail = 128;                  // gmg, cuda only: levels of <= this many nodes in one block
  bool stop_on_failure = true;
  double divergence_factor = 1e6;      // |F| > factor max(|F_0|, tol): diverged
};

// What a solve works on, without a RunState (tests, benchmarks).
struct LinearProblem {
  const Grid& grid;
  const Stencil& stencil;
  const Material& material;
  const BondState& bonds;
  std::span<const double> T;               // N, K
  std::span<const std::uint8_t> fixed;     // N (empty: nothing fixed)
  double T_ref = 0;
};

// Counters over the solver's life (summed over solves).
struct LinearPcgStats {
  long setups = 0;              // assemblies + preconditioner builds
  long reuses = 0;              // solves that reused the previous K / preconditioner
  long pcg_solves = 0;
  long pcg_iterations = 0;
  long corrections = 0;         // modified-Newton steps (polish)
  long fallbacks = 0;           // solves finished by ncg
  long backtracks = 0;          // halved corrections (backtrack), one force evaluation each
  double setup_seconds = 0;     // assembly + factorisation
  double assembly_seconds = 0;  // of which: building the CSR matrix K (operator assembled)
  double pcg_seconds = 0;       // PCG iterations
  long last_pcg_iterations = 0; // of the last solve()
  long last_corrections = 0;
  int amg_levels = 0;           // amg: levels of the last setup (fine included)
  long amg_builds = 0;          // amg: hierarchies built
  long amg_lagged = 0;          // amg: setups that kept the previous hierarchy (amg_lag)
  long amg_remapped = 0;        // amg: of those, setups with other unknowns than the hierarchy's (amg_remap)
  long incremental_updates = 0; // setups that updated K in place (incremental) instead of assembling it
  double precond_seconds = 0;   // of setup_seconds: building the preconditioner (amg hierarchy, ic factor)
  double amg_complexity = 0;    // amg: operator complexity of the last setup
  long gmg_builds = 0;          // gmg: hierarchies built (coarse operators from the bonds)
  long gmg_lagged = 0;          // gmg: setups that kept the coarse levels (gmg_lag), level 0 refreshed
  int gmg_levels = 0;           // gmg: levels of the last build (fine included)
  long gmg_coarse_inverses = 0; // gmg: dense inverses of the coarsest level (builds keep it while it hardly moved)
};

class LinearPcgSolver final : public Solver {
 public:
  LinearPcgSolver(const Params& p, const Setup& s);
  explicit LinearPcgSolver(LinearPcgOptions o);
  ~LinearPcgSolver() override;

  SolveReport solve(MechanicsModel& model, std::span<double> u, const RunState& state) override;
  SolveReport solve(MechanicsModel& model, std::span<double> u, const LinearProblem& pb, int step = 0,
                    Log* log = nullptr);
  bool stop_on_failure() const override { return o_.stop_on_failure; }
  std::map<std::string, double> statistics() const override;
  // The counters of statistics() go into a checkpoint and on from there, so that a
  // resumed run's summary counts the whole run (the preconditioner is rebuilt).
  void save(CheckpointWriter& w) const override;
  void load(CheckpointReader& r) override;
  // amg with amg_lag, gmg with gmg_lag: the lagged hierarchy is not in the checkpoint
  std::string resume_rebuilds() const override;
  const LinearPcgOptions& options() const { return o_; }
  const LinearPcgStats& stats() const { return st_; }

  // --- the linear operator (tests) ---
  // Build (or reuse) K and the preconditioner for this bond state / fixed mask
  // from the per-offset bond stiffness ks (solve() passes the model's,
  // MechanicsModel::linear_bond_stiffness). Returns true if the previous one
  // was reused (same bonds, fixed mask and ks).
  bool setup(const LinearProblem& pb, const LinearBondStiffness& ks);
  // The same with the pmb bond stiffness of the problem's material (tests).
  bool setup(const LinearProblem& pb);
  // K restricted to the linear unknowns, rows interleaved (2 r, 2 r + 1) =
  // (x, y) of the r-th unknown node; only when operator = assembled.
  // After an incremental update it holds explicit zeros where bonds broke
  // (compact_matrix() gives the fresh assembly's pattern).
  const Eigen::SparseMatrix<double, Eigen::RowMajor>& matrix() const { return K_; }
  Eigen::SparseMatrix<double, Eigen::RowMajor> compact_matrix() const { return compacted(); }
  // the same into a kept matrix, reusing its memory (as the lagged amg's copy does)
  void compact_matrix(Eigen::SparseMatrix<double, Eigen::RowMajor>& into) const { compact_into(into); }
  // Row of a dof in SoA numbering (n for x, n + N for y), or -1 (fixed node,
  // node without a stiff direction).
  const std::vector<long>& dof_row() const { return dof_row_; }
  // K u for a full SoA vector u (2N; fixed dofs read as given), result on the
  // linear unknowns scattered to SoA (0 elsewhere). Uses the configured operator.
  void apply(std::span<const double> u, std::span<double> Ku) const;
  // Thermal load b (SoA, 2N): F(u) = b - K u to first order in u (F(0) = b exactly).
  static void thermal_load(const LinearProblem& pb, double c, std::span<double> b);

 private:
  struct Impl;
  // The steps of setup().
  bool can_reuse(const LinearProblem& pb, const LinearBondStiffness& ks) const;
  void remember_key(const LinearProblem& pb);
  void set_operator_stencil(const LinearProblem& pb, const LinearBondStiffness& ks);
  void number_unknowns(const LinearProblem& pb);
  std::vector<double> diagonal_blocks(const LinearProblem& pb) const;  // 3 per unknown node: xx, xy, yy
  // One node's block (xx, xy, yy: sum of A e e^T over its intact bonds, in k order); false if none is intact.
  bool diagonal_block(const BondState& bonds, std::size_t n, int nk, double* out) const;
  void pin_rows(const std::vector<double>& dg);
  std::vector<std::uint8_t> pin_flags(const std::vector<double>& dg) const;  // per row: 1 active, 0 pinned
  void assemble(const LinearProblem& pb, const std::vector<double>& dg);
  // Bonds broke since the last setup, nothing else changed: K's entries of the
  // broken bonds are set to zero in place (kept in the pattern, marked dead_)
  // and the touched diagonal blocks recomputed. False (nothing changed) when a
  // full setup is needed: other stencil, ks or fixed mask, a bond that healed,
  // a node that lost its last bond or a row whose pinning changes.
  bool update_incrementally(const LinearProblem& pb);
  // K without the entries of bonds broken since its assembly: exactly the
  // matrix a fresh assembly gives (pattern and values).
  Eigen::SparseMatrix<double, Eigen::RowMajor> compacted() const;
  void compact_into(Eigen::SparseMatrix<double, Eigen::RowMajor>& C) const;  // the same, in C's memory
  void build_preconditioner(const LinearProblem& pb, const std::vector<double>& dg);
  void build_amg(const LinearProblem& pb);
  void build_gmg(const LinearProblem& pb);
  // PCG on the linear unknowns: K x = rhs to |rhs - K x|^2 <= target2, x0 = 0.
  // z_modes: orthonormal vectors projected out of each preconditioned residual (amg on a plate with no
  // fixed node), or null
  long pcg(const Eigen::VectorXd& rhs, Eigen::VectorXd& x, double target2, bool& ok,
           const std::vector<Eigen::VectorXd>* z_modes = nullptr);
  void apply_rows(const Eigen::VectorXd& x, Eigen::VectorXd& y) const;
  void precondition(const Eigen::VectorXd& r, Eigen::VectorXd& z) const;

  LinearPcgOptions o_;
  LinearPcgStats st_;
  // cache key
  std::vector<std::uint32_t> key_bonds_;
  std::vector<std::uint8_t> key_fixed_;
  const Stencil* key_stencil_ = nullptr;
  bool have_setup_ = false;
  // operator
  std::size_t N_ = 0;
  std::vector<long> dof_row_;
  std::vector<long> row_node_;     // unknown node r -> grid node n
  std::vector<long> node_unknown_; // grid node -> unknown node r (or -1 when not an unknown)
  std::vector<std::uint8_t> row_active_;  // per row: 1 if it has stiffness (else pinned)
  Eigen::SparseMatrix<double, Eigen::RowMajor> K_;
  BlockCsr2 Kb_;                         // K_ in 2x2 blocks: PCG's products (bit-identical, faster)
  std::vector<long> touched_rows_;       // unknown nodes whose rows the last incremental update changed
  std::vector<double> dg_;               // diagonal 2x2 blocks of the last setup (xx, xy, yy per unknown)
  std::vector<std::uint8_t> dead_;       // per entry of K_: 1 if zeroed by an incremental update
  long long dead_count_ = 0;
  std::vector<int> by_shift_;            // force offsets in increasing node shift (CSR column order)
  // matrix-free: per force offset A e e^T (xx, xy, yy)
  std::vector<double> mf_xx_, mf_xy_, mf_yy_;
  std::vector<long long> mf_shift_;
  const BondState* mf_bonds_ = nullptr;
  int mf_words_ = 0;
  std::uint32_t mf_lastmask_ = 0;
  // preconditioners
  Eigen::VectorXd inv_diag_;             // jacobi
  std::vector<double> blk_;              // block jacobi: per unknown node the inverse 2x2 (a, b, d)
  std::unique_ptr<Impl> impl_;           // incomplete Cholesky
};

}  // namespace peritherm::linear
