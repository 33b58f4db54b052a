#include "linear_pcg.hpp"

#include <omp.h>

#include <Eigen/IterativeLinearSolvers>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "core/clock.hpp"
#include "io/h5.hpp"
#include "core/error.hpp"
#include "core/schema.hpp"
#include "ncg_solver.hpp"
#include "pmb_model.hpp"
#include "gmg.hpp"
#include "sa_amg.hpp"

namespace peritherm::linear {

namespace {
using Clock = std::chrono::steady_clock;

Precond parse_precond(const std::string& s) {
  if (s == "none") return Precond::None;
  if (s == "jacobi") return Precond::Jacobi;
  if (s == "block_jacobi") return Precond::BlockJacobi;
  if (s == "amg") return Precond::Amg;
  if (s == "gmg") return Precond::Gmg;
  return Precond::IncompleteCholesky;
}
const char* precond_name(Precond p) {
  switch (p) {
    case Precond::None: return "none";
    case Precond::Jacobi: return "jacobi";
    case Precond::BlockJacobi: return "block_jacobi";
    case Precond::Amg: return "amg";
    case Precond::Gmg: return "gmg";
    default: return "ic";
  }
}

// Deterministic dot product: fixed blocks summed in order (independent of the
// thread count), as pmb::det_dot.
double ddot(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  constexpr Eigen::Index B = 4096;
  const Eigen::Index n = a.size(), nb = (n + B - 1) / B;
  std::vector<double> part(static_cast<std::size_t>(nb), 0.0);
#pragma omp parallel for schedule(static) if (nb > 4)
  for (Eigen::Index q = 0; q < nb; ++q) {
    const Eigen::Index s = q * B, e = std::min(n, s + B);
    part[static_cast<std::size_t>(q)] = a.segment(s, e - s).dot(b.segment(s, e - s));
  }
  double s = 0;
  for (double p : part) s += p;
  return s;
}
double ddot(std::span<const double> a) {
  double s = 0;
  for (double v : a) s += v * v;
  return s;
}
bool all_finite(std::span<const double> v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}
// The unknown nodes (row r -> grid node rows[r]) with their grid indices and positions:
// what sa_amg's setup and rigid_body_modes read.
std::vector<SaAmgNode> unknown_nodes(const std::vector<long>& rows, const Grid& g) {
  std::vector<SaAmgNode> nodes(rows.size());
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const std::size_t n = static_cast<std::size_t>(rows[r]);
    nodes[r] = {static_cast<int>(n % g.nx), static_cast<int>(n / g.nx), g.xn(n), g.yn(n)};
  }
  return nodes;
}

}  // namespace

struct LinearPcgSolver::Impl {
  Eigen::IncompleteCholesky<double, Eigen::Lower, Eigen::NaturalOrdering<int>> ic;
  Eigen::SparseMatrix<double, Eigen::ColMajor> Kc;  // IC works on column-major storage
  std::unique_ptr<SaAmg> amg;
  // amg_lag: the hierarchy keeps its own K, so it stays a fixed SPD operator
  // while K_ changes under it; it is rebuilt when the unknowns change, after
  // amg_lag lagged setups, or when a PCG solve needs more than 2x + 5 the
  // iterations of the first solve after the build (it no longer fits K).
  // amg_remap: a lagged hierarchy built on other unknowns (the front moved a
  // column, a node lost its last bond) acts on the unknowns it shares with the
  // current ones; the others get the inverse diagonal. remap[r] = the
  // hierarchy's unknown of the current unknown r, or -1; empty: the same unknowns.
  Eigen::SparseMatrix<double, Eigen::RowMajor> amg_K;
  std::vector<long> amg_rows;
  std::vector<long> amg_node_unknown;  // grid node -> the hierarchy's unknown, or -1
  std::vector<long> remap;
  mutable Eigen::VectorXd r_old, z_old;  // scratch of the remapped cycle
  long amg_age = 0, amg_fresh_iterations = -1;
  bool amg_stale = false;
  // gmg: the geometric multigrid (the GPU's twin); the same lag rules as amg_lag
  std::unique_ptr<Gmg> gmg;
  mutable std::vector<double> g_r, g_z;  // [x | y] vectors of the cycle
  long gmg_age = 0, gmg_fresh_iterations = -1;
  bool gmg_stale = false;
};

Schema linear_pcg_schema() {
  Schema s("linear_pcg",
           "fast solver for pmb: bond force linearised about the reference configuration, K u = b "
           "(K from the intact bonds, b the thermal load) by preconditioned CG; modified-Newton "
           "polish with the true PMB force until Eq. 13b holds (same stopping rule as ncg)");
  s.add_real("eps_cg", 5e-5, Dimension::None,
             "tolerance eps_CG of Eq. 13b, checked with the true nonlinear PMB force: |F(u)|^2 <= N_DOF "
             "eps_CG^2 F_bmax^2, F_bmax = c s0 dV (Eq. 14); as ncg")
      .positive();
  s.add_real("linear_rtol", 0.5, Dimension::None,
             "each PCG solve stops when its linear residual |rhs - K x| is below linear_rtol x the "
             "Eq. 13b threshold sqrt(N_DOF) eps_CG F_bmax (so the linear error leaves room for the "
             "linearisation error)")
      .range(0, 1, true, false);
  s.add_choice("preconditioner", "ic", {"ic", "amg", "gmg", "block_jacobi", "jacobi", "none"},
               "PCG preconditioner: ic = incomplete Cholesky of K (Eigen::IncompleteCholesky, natural "
               "interleaved node order), amg = one V-cycle of smoothed-aggregation multigrid (geometric "
               "aggregates, rigid-body modes; scalable: iterations nearly independent of the grid), gmg = one cycle "
               "of geometric multigrid (a x a aggregates of the grid, rigid-body modes, unsmoothed prolongation, "
               "coarse operators straight from the bonds, damped block-Jacobi smoothing; the same on the CPU and "
               "the GPU, with operator assembled or matrix_free), block_jacobi = inverse 2x2 diagonal block "
               "per node, jacobi = inverse diagonal, none = plain CG. docs/performance.md compares them. With "
               "execution.backend cuda, gmg / block_jacobi / jacobi / none run the whole solve on the GPU "
               "(matrix-free); ic and amg run their PCG on the CPU");
  s.add_choice("operator", "assembled", {"assembled", "matrix_free"},
               "how K is applied: assembled = Eigen sparse matrix (CSR) built from the stencil and the "
               "bond bits; matrix_free = stencil loop over the bond bits (no matrix; not with "
               "preconditioner ic)");
  s.add_int("max_linear_iterations", 2000, "cap on PCG iterations per linear solve").range(1, std::nullopt);
  s.add_bool("polish", true,
             "true: modified-Newton corrections u += K^{-1} F(u) with the true PMB force F, re-using K and "
             "the preconditioner, until Eq. 13b holds (at most max_corrections); false: solve the "
             "linearised system K u = b only, then evaluate F(u) once and report it (the solve counts as "
             "not converged when Eq. 13b fails: combine with on_failure: continue for a purely linear run)");
  s.add_int("max_corrections", 10,
            "cap on modified-Newton steps per solve with polish (each: one PCG solve and one force "
            "evaluation); measured: 1-2 on the quench deck")
      .range(1, std::nullopt);
  s.add_int("backtrack", 3,
            "polish: when a correction does not reduce |F|, halve it up to this many times (one force "
            "evaluation each) before the fallback; 0: fall back at once (before session 9). Steps whose "
            "full correction reduces |F| are unchanged")
      .range(0, 20);
  s.add_choice("fallback", "ncg", {"ncg", "none"},
               "when a polish correction fails (PCG cap or K not positive on a direction: a mechanism at "
               "the crack; or |F| not reduced; or max_corrections reached): ncg = undo it and finish the "
               "solve with ncg (Algorithm 1, same eps_cg, paper eps_ls) from the best iterate; none = "
               "report the failure (status diverged / max_iterations)");
  s.add_real("ic_shift", 1e-3, Dimension::None,
             "initial diagonal shift of the incomplete Cholesky factorisation (Eigen setInitialShift; "
             "raised automatically on breakdown)")
      .positive();
  s.add_int("amg_aggregate", 3, "amg: a x a nodes (then aggregates) per coarse node").range(2, 8);
  s.add_int("amg_smoothing", 2, "amg: damped-Jacobi sweeps before and after each coarse correction")
      .range(1, 10);
  s.add_int("amg_filter", 1,
            "amg: prolongator smoothing with K filtered to couplings between nodes (aggregates) at "
            "most this many grid indices apart, the rest lumped onto the node's own block; 0: the full "
            "K (sessions 1-2). 1 makes the setup about 3x faster at m = 6 for 20 % more PCG "
            "iterations (docs/performance.md)")
      .range(0, 8);
  s.add_int("amg_lag", 0,
            "amg: how many re-assemblies of K (bonds broke, same unknowns) may keep the previous "
            "hierarchy as preconditioner (it keeps its own copy of K, so it stays symmetric positive "
            "definite); rebuilt earlier when a PCG solve needs more than 2x + 5 the iterations of the "
            "first solve after the build. 0: rebuild with K")
      .range(0, std::nullopt);
  s.add_bool("amg_remap", false,
             "amg with amg_lag > 0: a lagged hierarchy also survives a change of the unknowns (the active "
             "region's front frees a grid column about every 4.4 steps on the Fig. 5 decks; a node loses its "
             "last bond): it preconditions the unknowns it shares with K, the new ones get the inverse "
             "diagonal (still a symmetric positive definite preconditioner); the same rebuild rules as "
             "amg_lag. false: rebuild whenever the unknowns change. Changes the iterates, not the stopping "
             "rule (Eq. 13b): docs/performance.md");
  s.add_choice("amg_fine_precision", "fp64", {"fp64", "fp32"},
               "amg: the entries of the finest level's matrix in the V-cycle's own products (smoothing and "
               "residual). fp32: K rounded to float, multiplied in double (a fixed symmetric matrix within "
               "6e-8 of K: 16 instead of 28 bytes a block in those products; PCG's own products with K and the "
               "coarse levels stay fp64). Changes the iterates at rounding level, not the stopping rule "
               "(Eq. 13b): docs/performance.md");
  s.add_int("gmg_aggregate", 3, "gmg: a x a nodes (then coarse nodes) per aggregate").range(2, 6);
  s.add_int("gmg_smoothing", 1, "gmg: damped block-Jacobi sweeps before and after each coarse correction")
      .range(1, 10);
  s.add_real("gmg_omega", 0.8, Dimension::None,
             "gmg: block-Jacobi weight; below 1 the smoother converges on every level of every cracked plate "
             "(A <= 2 D), which keeps the cycle symmetric positive definite")
      .range(0, 1, true, true);
  s.add_int("gmg_cycle", 2,
            "gmg: 1 = V-cycle, 2 = W-cycle (two coarse corrections per level: iterations flat in the plate "
            "size; the V-cycle's grow with the number of levels, docs/performance.md)")
      .range(1, 2);
  s.add_real("gmg_scale", 1.5, Dimension::None,
             "gmg: each coarse correction is added times this factor (over-correction of the unsmoothed "
             "aggregation's too small coarse step; any value > 0 keeps the cycle symmetric positive definite)")
      .range(0, 4, true, false);
  s.add_int("gmg_coarse", 100,
            "gmg: the hierarchy stops at this many nodes (3 unknowns each), solved there by a dense inverse")
      .range(1, 400);
  s.add_int("gmg_tail", 128,
            "gmg, cuda backend: the levels of at most this many nodes (down to the coarsest) run their part "
            "of each cycle in one block of threads, one kernel instead of five a level (the same numbers; "
            "one block is slower than a kernel per step for a level of 850 nodes, faster for 102 and 12: "
            "docs/performance.md, session 24); 0: off. The CPU ignores it")
      .range(0, 1024);
  s.add_int("gmg_lag", 0,
            "gmg: how many setups (bonds broke or the unknowns changed) may keep the coarse levels; level 0 "
            "(K, its blocks and the mask) always follows the bonds, so the cycle stays symmetric positive "
            "definite. Rebuilt earlier when a PCG solve needs more than 2x + 5 the iterations of the first "
            "solve after the build. 0: rebuild at every setup")
      .range(0, std::nullopt);
  s.add_bool("incremental", true,
             "after bonds broke (same unknowns and pinned rows), update K in place: the broken bonds' "
             "entries set to zero (kept in the pattern) and the touched diagonal blocks recomputed, instead "
             "of assembling K again. Exact: the same operator as a fresh assembly (explicit zeros add "
             "nothing to a product; preconditioners are built from K without them). false: assemble at "
             "every setup");
  s.add_bool("reuse", true,
             "reuse K and the preconditioner between solves while the bond bits and the fixed mask are "
             "unchanged (only the thermal load changes); false rebuilds every solve (same results)");
  s.add_choice("on_failure", "stop", {"stop", "continue"},
               "what the run does when a solve does not reach Eq. 13b (correction cap, NaN/Inf, divergence); "
               "as ncg");
  return s;
}

LinearPcgSolver::LinearPcgSolver(const Params& p, const Setup&) {
  o_.eps_cg = p.real("eps_cg");
  o_.linear_rtol = p.real("linear_rtol");
  o_.preconditioner = parse_precond(p.string("preconditioner"));
  o_.op = p.string("operator") == "matrix_free" ? Operator::MatrixFree : Operator::Assembled;
  o_.max_linear_iterations = p.integer("max_linear_iterations");
  o_.polish = p.boolean("polish");
  o_.max_corrections = p.integer("max_corrections");
  o_.backtrack = static_cast<int>(p.integer("backtrack"));
  o_.ic_shift = p.real("ic_shift");
  o_.amg_aggregate = static_cast<int>(p.integer("amg_aggregate"));
  o_.amg_smoothing = static_cast<int>(p.integer("amg_smoothing"));
  o_.amg_filter = static_cast<int>(p.integer("amg_filter"));
  o_.amg_lag = static_cast<int>(p.integer("amg_lag"));
  o_.reuse = p.boolean("reuse");
  o_.incremental = p.boolean("incremental");
  o_.amg_remap = p.boolean("amg_remap");
  o_.amg_fine_fp32 = p.string("amg_fine_precision") == "fp32";
  o_.gmg_aggregate = static_cast<int>(p.integer("gmg_aggregate"));
  o_.gmg_smoothing = static_cast<int>(p.integer("gmg_smoothing"));
  o_.gmg_omega = p.real("gmg_omega");
  o_.gmg_cycle = static_cast<int>(p.integer("gmg_cycle"));
  o_.gmg_scale = p.real("gmg_scale");
  o_.gmg_coarse = static_cast<int>(p.integer("gmg_coarse"));
  o_.gmg_lag = static_cast<int>(p.integer("gmg_lag"));
  o_.gmg_tail = static_cast<int>(p.integer("gmg_tail"));
  o_.fallback_ncg = p.string("fallback") == "ncg";
  o_.stop_on_failure = p.string("on_failure") == "stop";
  if (o_.op == Operator::MatrixFree &&
      (o_.preconditioner == Precond::IncompleteCholesky || o_.preconditioner == Precond::Amg))
    p.error("preconditioner",
            "preconditioner " + p.string("preconditioner") +
                " needs the assembled matrix; use operator: assembled, or preconditioner "
            "block_jacobi / jacobi / none with operator: matrix_free");
  // backend cuda: register.cpp decides where the solve runs and says so
}

LinearPcgSolver::LinearPcgSolver(LinearPcgOptions o) : o_(o) {
  PERITHERM_VERIFY(!(o_.op == Operator::MatrixFree &&
                     (o_.preconditioner == Precond::IncompleteCholesky || o_.preconditioner == Precond::Amg)),
                   "linear_pcg: preconditioners ic and amg need operator assembled");
}

LinearPcgSolver::~LinearPcgSolver() = default;

std::map<std::string, double> LinearPcgSolver::statistics() const {
  std::map<std::string, double> m{{"linear_setups", double(st_.setups)},
                                  {"linear_reuses", double(st_.reuses)},
                                  {"linear_pcg_solves", double(st_.pcg_solves)},
                                  {"linear_pcg_iterations", double(st_.pcg_iterations)},
                                  {"linear_corrections", double(st_.corrections)},
                                  {"linear_fallbacks", double(st_.fallbacks)},
                                  {"linear_backtracks", double(st_.backtracks)},
                                  {"linear_setup_seconds", st_.setup_seconds},
                                  {"linear_incremental_updates", double(st_.incremental_updates)},
                                  {"linear_precond_seconds", st_.precond_seconds},
                                  {"linear_assembly_seconds", st_.assembly_seconds},
                                  {"linear_pcg_seconds", st_.pcg_seconds}};
  if (o_.preconditioner == Precond::Amg) {
    m["amg_builds"] = double(st_.amg_builds);
    m["amg_lagged"] = double(st_.amg_lagged);
    m["amg_remapped"] = double(st_.amg_remapped);
  }
  if (o_.preconditioner == Precond::Gmg) {
    m["gmg_builds"] = double(st_.gmg_builds);
    m["gmg_lagged"] = double(st_.gmg_lagged);
    m["gmg_levels"] = double(st_.gmg_levels);
    m["gmg_coarse_inverses"] = double(st_.gmg_coarse_inverses);
  }
  return m;
}

namespace {
// The counters of LinearPcgStats that add up over a run, under their statistics() names
// (the CUDA solver's checkpoint uses the same names for the counters it has, so that a run
// can be resumed on the other backend).
template <class Stats, class F>
void each_counter(Stats& st, F&& f) {
  f("linear_setups", st.setups), f("linear_reuses", st.reuses), f("linear_pcg_solves", st.pcg_solves);
  f("linear_pcg_iterations", st.pcg_iterations), f("linear_corrections", st.corrections);
  f("linear_fallbacks", st.fallbacks), f("linear_backtracks", st.backtracks);
  f("linear_setup_seconds", st.setup_seconds), f("linear_assembly_seconds", st.assembly_seconds);
  f("linear_pcg_seconds", st.pcg_seconds), f("amg_builds", st.amg_builds), f("amg_lagged", st.amg_lagged);
  f("amg_remapped", st.amg_remapped), f("linear_incremental_updates", st.incremental_updates);
  f("linear_precond_seconds", st.precond_seconds), f("gmg_builds", st.gmg_builds), f("gmg_lagged", st.gmg_lagged);
  f("gmg_coarse_inverses", st.gmg_coarse_inverses);
}
}  // namespace

void LinearPcgSolver::save(CheckpointWriter& w) const {
  std::vector<std::pair<std::string, double>> c;
  each_counter(st_, [&](const char* name, const auto& x) { c.emplace_back(name, static_cast<double>(x)); });
  write_counters(w, c);
}

void LinearPcgSolver::load(CheckpointReader& r) {
  const auto c = read_counters(r);  // empty for a checkpoint of an older build: counters from 0, as before
  each_counter(st_, [&](const char* name, auto& x) { take_counter(c, name, x); });
}

std::string LinearPcgSolver::resume_rebuilds() const {
  // The hierarchy kept over amg_lag / gmg_lag re-assemblies was built from an earlier K (its bonds
  // and unknowns); the checkpoint holds the current state only, so the first setup after a resume
  // builds a fresh hierarchy from the current K and the lag count starts again.
  if (o_.preconditioner == Precond::Amg && o_.amg_lag > 0)
    return "solver.amg_lag: the lagged amg hierarchy is not in the checkpoint; it is rebuilt from the current K";
  if (o_.preconditioner == Precond::Gmg && o_.gmg_lag > 0)
    return "solver.gmg_lag: the lagged gmg hierarchy is not in the checkpoint; it is rebuilt from the current bonds";
  return {};
}

void LinearPcgSolver::thermal_load(const LinearProblem& pb, double c, std::span<double> b) {
  const Grid& g = pb.grid;
  const Stencil& st = pb.stencil;
  const std::size_t N = g.size();
  PERITHERM_VERIFY(b.size() == 2 * N && pb.T.size() == N, "linear_pcg: vector sizes differ from the grid");
  const pmb::bond::Thermal th = pmb::bond::Thermal::of(pb.material.thermal_expansion, pb.T_ref);
  const auto geom = pmb::bond_geometries(st, c, g.node_volume());
  const auto shift = pmb::bond_shifts(st, g.nx);
  std::fill(b.begin(), b.end(), 0.0);
#pragma omp parallel for schedule(static)
  for (std::size_t n = 0; n < N; ++n) {
    if (!pb.fixed.empty() && pb.fixed[n]) continue;
    double bx = 0, by = 0;
    for (int k = 0; k < st.force_count; ++k) {
      if (!pb.bonds.intact(n, k)) continue;
      const std::size_t nb = static_cast<std::size_t>(static_cast<long long>(n) + shift[k]);
      pmb::bond::add_thermal_load(geom[k], pb.T[n], pb.T[nb], th, bx, by);  // -c mu vf dV alpha dT e
    }
    b[n] = bx;
    b[n + N] = by;
  }
}

bool LinearPcgSolver::setup(const LinearProblem& pb) {
  const Stencil& st = pb.stencil;
  return setup(pb, pmb::linear_bond_stiffness(st, pb.material.micromodulus_c(st.horizon), pb.grid.node_volume()));
}

bool LinearPcgSolver::setup(const LinearProblem& pb, const LinearBondStiffness& ks) {
  const std::size_t N = pb.grid.size();
  PERITHERM_VERIFY(pb.fixed.empty() || pb.fixed.size() == N, "linear_pcg: fixed mask has the wrong size");
  PERITHERM_VERIFY(pb.bonds.words().size() == N * static_cast<std::size_t>(pb.bonds.words_per_node()),
                   "linear_pcg: bond state does not match the grid");
  PERITHERM_VERIFY(ks.xx.size() == static_cast<std::size_t>(pb.stencil.force_count) && ks.xy.size() == ks.xx.size() &&
                       ks.yy.size() == ks.xx.size(),
                   "linear_pcg: the bond stiffness does not match the stencil");
  mf_bonds_ = &pb.bonds;
  if (can_reuse(pb, ks)) {
    ++st_.reuses;
    return true;
  }
  const auto t0 = Clock::now();
  ++st_.setups;
  if (o_.incremental && o_.op == Operator::Assembled && have_setup_ && key_stencil_ == &pb.stencil &&
      pb.grid.size() == N_ && ks.xx == mf_xx_ && ks.xy == mf_xy_ && ks.yy == mf_yy_ && update_incrementally(pb)) {
    ++st_.incremental_updates;
    Kb_.refresh(K_, touched_rows_);  // the same pattern: the changed rows' blocks again
  } else {
    remember_key(pb);
    set_operator_stencil(pb, ks);
    number_unknowns(pb);
    dg_ = diagonal_blocks(pb);
    pin_rows(dg_);
    if (o_.op == Operator::Assembled) {
      assemble(pb, dg_);
      Kb_.assign(K_);
    } else {
      K_.resize(0, 0);
      K_.data().squeeze();
    }
  }
  if (o_.op != Operator::Assembled) Kb_.clear();
  build_preconditioner(pb, dg_);
  have_setup_ = true;
  st_.setup_seconds += seconds_since(t0);
  return false;
}

bool LinearPcgSolver::update_incrementally(const LinearProblem& pb) {
  const std::size_t N = pb.grid.size();
  for (std::size_t n = 0; n < N; ++n)
    if ((key_fixed_[n] != 0) != (!pb.fixed.empty() && pb.fixed[n])) return false;
  const int W = pb.bonds.words_per_node();
  const std::uint32_t* now = pb.bonds.words().data();
  const std::uint32_t* was = key_bonds_.data();
  // nodes whose bond bits changed; a bit that came back (healed) needs the full setup
  std::vector<long> changed;
  for (std::size_t n = 0; n < N; ++n) {
    bool diff = false;
    for (int q = 0; q < W; ++q) {
      const std::uint32_t a = was[n * W + q], b = now[n * W + q];
      if (b & ~a) return false;
      diff = diff || a != b;
    }
    if (diff) changed.push_back(static_cast<long>(n));
  }
  const long R = static_cast<long>(row_node_.size());
  // a large change, or K mostly zeros by now: assembling is as cheap
  if (static_cast<long>(changed.size()) > R / 4 + 1 || dead_count_ > K_.nonZeros() / 4) return false;
  const int nk = pb.stencil.force_count;
  // The touched diagonal blocks, summed as diagonal_blocks() does (same order: bit-identical).
  std::vector<double> dg = dg_;
  for (long n : changed) {
    const long r = node_unknown_[static_cast<std::size_t>(n)];
    if (r < 0) continue;  // fixed or bond-less node: no row (bits only clear, so it stays bond-less)
    // lost its last bond: the unknowns change
    if (!diagonal_block(pb.bonds, static_cast<std::size_t>(n), nk, &dg[3 * r])) return false;
  }
  if (pin_flags(dg) != row_active_) return false;
  if (dead_.size() != static_cast<std::size_t>(K_.nonZeros())) dead_.assign(static_cast<std::size_t>(K_.nonZeros()), 0);
  using SI = Eigen::SparseMatrix<double, Eigen::RowMajor>::StorageIndex;
  const SI* op = K_.outerIndexPtr();
  const SI* ip = K_.innerIndexPtr();
  double* vp = K_.valuePtr();
  auto at = [&](long row, long col) -> long long {  // position of (row, col) in K_ (always there)
    const SI* b = ip + op[row];
    const SI* e = ip + op[row + 1];
    const SI* f = std::lower_bound(b, e, static_cast<SI>(col));
    PERITHERM_VERIFY(f != e && *f == col, "linear_pcg: incremental update outside the pattern of K");
    return f - ip;
  };
  for (long n : changed) {
    const long r = node_unknown_[static_cast<std::size_t>(n)];
    if (r < 0) continue;
    const long rx = 2 * r, ry = 2 * r + 1;
    const bool ax = row_active_[rx], ay = row_active_[ry];
    if (ax) vp[at(rx, rx)] = dg[3 * r];
    if (ax && ay) vp[at(rx, ry)] = dg[3 * r + 1], vp[at(ry, rx)] = dg[3 * r + 1];
    if (ay) vp[at(ry, ry)] = dg[3 * r + 2];
    for (int k = 0; k < nk; ++k) {
      const std::uint32_t bit = 1u << (k & 31);
      const std::size_t w = static_cast<std::size_t>(n) * W + (k >> 5);
      if (!(was[w] & bit) || (now[w] & bit)) continue;  // not broken since the last setup
      const long q = node_unknown_[static_cast<std::size_t>(n + mf_shift_[k])];
      if (q < 0) continue;
      const long qx = 2 * q, qy = 2 * q + 1;
      const bool bx = row_active_[qx], by = row_active_[qy];
      auto kill = [&](long row, long col) {
        const long long p = at(row, col);
        vp[p] = 0.0;
        if (!dead_[p]) dead_[p] = 1, ++dead_count_;
      };
      if (ax && bx) kill(rx, qx);
      if (ax && by) kill(rx, qy);
      if (ay && bx) kill(ry, qx);
      if (ay && by) kill(ry, qy);
    }
  }
  dg_ = std::move(dg);
  key_bonds_.assign(pb.bonds.words().begin(), pb.bonds.words().end());
  touched_rows_.clear();  // only the changed nodes' own rows were written above
  for (long n : changed)
    if (node_unknown_[static_cast<std::size_t>(n)] >= 0) touched_rows_.push_back(node_unknown_[static_cast<std::size_t>(n)]);
  return true;
}

namespace {
// A's arrays can take nnz entries, with 1/8 headroom when they must grow (the
// old entries are dropped, not copied: call it only before A is refilled), so
// that a matrix rebuilt slightly larger (the active region grew) reuses its
// memory. Eigen's resizeNonZeros alone reallocates to the exact size and
// copies the old entries; the fresh pages' faults were most of an assembly's
// time (Fig. 5c on the CPU, session 17: docs/performance.md).
void reserve_nonzeros(Eigen::SparseMatrix<double, Eigen::RowMajor>& A, long long nnz) {
  using SI = Eigen::SparseMatrix<double, Eigen::RowMajor>::StorageIndex;
  if (A.data().allocatedSize() >= static_cast<Eigen::Index>(nnz)) return;
  A.data().clear();
  A.data().squeeze();  // frees the old arrays: nothing to copy
  A.data().reserve(static_cast<Eigen::Index>(
      std::min<long long>(nnz + nnz / 8, static_cast<long long>(std::numeric_limits<SI>::max()))));
}
}  // namespace

Eigen::SparseMatrix<double, Eigen::RowMajor> LinearPcgSolver::compacted() const {
  Eigen::SparseMatrix<double, Eigen::RowMajor> C;
  compact_into(C);
  return C;
}

void LinearPcgSolver::compact_into(Eigen::SparseMatrix<double, Eigen::RowMajor>& C) const {
  using SpMat = Eigen::SparseMatrix<double, Eigen::RowMajor>;
  using SI = SpMat::StorageIndex;
  if (dead_count_ == 0) {  // a copy in C's memory (headroom first: C = K_ alone grows it to the exact size)
    C.resize(K_.rows(), K_.cols());
    reserve_nonzeros(C, K_.nonZeros());
    C = K_;
    return;
  }
  const Eigen::Index rows = K_.rows();
  const SI* op = K_.outerIndexPtr();
  const SI* ip = K_.innerIndexPtr();
  const double* vp = K_.valuePtr();
  std::vector<long long> outer(static_cast<std::size_t>(rows) + 1, 0);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < rows; ++i) {
    long long c = 0;
    for (SI q = op[i]; q < op[i + 1]; ++q) c += !dead_[q];
    outer[i + 1] = c;
  }
  for (Eigen::Index i = 0; i < rows; ++i) outer[i + 1] += outer[i];
  C.resize(rows, K_.cols());
  reserve_nonzeros(C, outer[rows]);
  C.resizeNonZeros(static_cast<Eigen::Index>(outer[rows]));
  SI* cop = C.outerIndexPtr();
  SI* cip = C.innerIndexPtr();
  double* cvp = C.valuePtr();
  for (Eigen::Index i = 0; i <= rows; ++i) cop[i] = static_cast<SI>(outer[i]);
#pragma omp parallel for schedule(static)
  for (Eigen::Index i = 0; i < rows; ++i) {
    long long p = outer[i];
    for (SI q = op[i]; q < op[i + 1]; ++q)
      if (!dead_[q]) cip[p] = ip[q], cvp[p] = vp[q], ++p;
  }
}

bool LinearPcgSolver::can_reuse(const LinearProblem& pb, const LinearBondStiffness& ks) const {
  const std::size_t N = pb.grid.size();
  if (!(o_.reuse && have_setup_ && key_stencil_ == &pb.stencil && N == N_)) return false;
  if (ks.xx != mf_xx_ || ks.xy != mf_xy_ || ks.yy != mf_yy_) return false;
  if (!std::equal(key_bonds_.begin(), key_bonds_.end(), pb.bonds.words().begin(), pb.bonds.words().end()))
    return false;
  for (std::size_t n = 0; n < N; ++n)
    if ((key_fixed_[n] != 0) != (!pb.fixed.empty() && pb.fixed[n])) return false;
  return true;
}

void LinearPcgSolver::remember_key(const LinearProblem& pb) {
  const std::size_t N = pb.grid.size();
  N_ = N;
  key_stencil_ = &pb.stencil;
  key_bonds_.assign(pb.bonds.words().begin(), pb.bonds.words().end());
  key_fixed_.resize(N);
  for (std::size_t n = 0; n < N; ++n) key_fixed_[n] = (!pb.fixed.empty() && pb.fixed[n]) ? 1 : 0;
}

// Per force offset: A e e^T (the model's linearised bond stiffness) and the node shift.
void LinearPcgSolver::set_operator_stencil(const LinearProblem& pb, const LinearBondStiffness& ks) {
  const int nk = pb.stencil.force_count;
  mf_xx_ = ks.xx, mf_xy_ = ks.xy, mf_yy_ = ks.yy;
  mf_shift_ = pmb::bond_shifts(pb.stencil, pb.grid.nx);
  mf_words_ = (nk + 31) / 32;
  const int rem = nk - 32 * (mf_words_ - 1);
  mf_lastmask_ = rem >= 32 ? 0xffffffffu : ((1u << rem) - 1u);
}

// Unknown nodes: not fixed and with at least one intact force-carrying bond.
// A free node without bonds has F = 0 for every u: it is left where it is.
void LinearPcgSolver::number_unknowns(const LinearProblem& pb) {
  const std::size_t N = pb.grid.size();
  const int nk = pb.stencil.force_count;
  node_unknown_.assign(N, -1);
  row_node_.clear();
  for (std::size_t n = 0; n < N; ++n) {
    if (key_fixed_[n]) continue;
    bool any = false;
    for (int k = 0; k < nk && !any; ++k) any = pb.bonds.intact(n, k);
    if (!any) continue;
    node_unknown_[n] = static_cast<long>(row_node_.size());
    row_node_.push_back(static_cast<long>(n));
  }
  const long R = static_cast<long>(row_node_.size());
  dof_row_.assign(2 * N, -1);
  for (long r = 0; r < R; ++r) {
    dof_row_[static_cast<std::size_t>(row_node_[r])] = 2 * r;
    dof_row_[static_cast<std::size_t>(row_node_[r]) + N] = 2 * r + 1;
  }
}

// Diagonal 2x2 blocks (needed by every preconditioner and for the pinned rows).
std::vector<double> LinearPcgSolver::diagonal_blocks(const LinearProblem& pb) const {
  const long R = static_cast<long>(row_node_.size());
  const int nk = pb.stencil.force_count;
  std::vector<double> dg(3 * static_cast<std::size_t>(R), 0.0);
#pragma omp parallel for schedule(static)
  for (long r = 0; r < R; ++r) diagonal_block(pb.bonds, static_cast<std::size_t>(row_node_[r]), nk, &dg[3 * r]);
  return dg;
}

bool LinearPcgSolver::diagonal_block(const BondState& bonds, std::size_t n, int nk, double* out) const {
  double a = 0, b = 0, d = 0;
  bool any = false;
  for (int k = 0; k < nk; ++k)
    if (bonds.intact(n, k)) a += mf_xx_[k], b += mf_xy_[k], d += mf_yy_[k], any = true;
  out[0] = a, out[1] = b, out[2] = d;
  return any;
}

// A row whose diagonal vanishes has no stiffness in that direction (all its
// bonds perpendicular to it: the whole row and column of K are zero). It is
// pinned in the linear solve (K_rr = 1, rhs 0): the linearisation gives it no
// equation. Its nonlinear (geometric) force still enters Eq. 13b.
std::vector<std::uint8_t> LinearPcgSolver::pin_flags(const std::vector<double>& dg) const {
  const long R = static_cast<long>(row_node_.size());
  double dmax = 0;
  for (long r = 0; r < R; ++r) dmax = std::max({dmax, dg[3 * r], dg[3 * r + 2]});
  std::vector<std::uint8_t> active(2 * static_cast<std::size_t>(R), 1);
  for (long r = 0; r < R; ++r) {
    if (dg[3 * r] <= 1e-14 * dmax) active[2 * r] = 0;
    if (dg[3 * r + 2] <= 1e-14 * dmax) active[2 * r + 1] = 0;
  }
  return active;
}

void LinearPcgSolver::pin_rows(const std::vector<double>& dg) { row_active_ = pin_flags(dg); }

// CSR rows built directly (node order, interleaved x/y): row 2r holds
// -A e e^T blocks of each intact bond to an unknown neighbour and the sum
// of A e e^T on the diagonal. Symmetric because bond bits are (Eq. 12 pairs).
// No triplets: the unknown numbering is monotone in the node index, so
// visiting the offsets by increasing node shift (the node's own 2x2 block
// at shift 0) gives every row's columns already sorted. Two passes over
// the rows (count, fill), both OpenMP-parallel; no neighbour repeats
// (distinct offsets reach distinct nodes), so there is nothing to sum.
void LinearPcgSolver::assemble(const LinearProblem& pb, const std::vector<double>& dg) {
  const auto ta = Clock::now();
  const int nk = pb.stencil.force_count;
  const long R = static_cast<long>(row_node_.size());
  std::vector<int> by_shift(static_cast<std::size_t>(nk));
  std::iota(by_shift.begin(), by_shift.end(), 0);
  std::stable_sort(by_shift.begin(), by_shift.end(), [&](int a, int b) { return mf_shift_[a] < mf_shift_[b]; });
  using SI = Eigen::SparseMatrix<double, Eigen::RowMajor>::StorageIndex;
  std::vector<long long> outer(2 * static_cast<std::size_t>(R) + 1, 0);
#pragma omp parallel for schedule(static)
  for (long r = 0; r < R; ++r) {
    const std::size_t n = static_cast<std::size_t>(row_node_[r]);
    const bool ax = row_active_[2 * r], ay = row_active_[2 * r + 1];
    long long cx = 1 + (ax && ay), cy = 1 + (ax && ay);
    for (int k : by_shift) {
      if (!pb.bonds.intact(n, k)) continue;
      const long q = node_unknown_[static_cast<std::size_t>(static_cast<long long>(n) + mf_shift_[k])];
      if (q < 0) continue;
      const bool bx = row_active_[2 * q], by = row_active_[2 * q + 1];
      cx += (ax && bx) + (ax && by);
      cy += (ay && bx) + (ay && by);
    }
    outer[2 * r + 1] = cx, outer[2 * r + 2] = cy;
  }
  for (std::size_t i = 1; i < outer.size(); ++i) outer[i] += outer[i - 1];
  const long long nnz = outer.back();
  PERITHERM_VERIFY(nnz < static_cast<long long>(std::numeric_limits<SI>::max()),
                   "linear_pcg: the assembled matrix has too many entries for 32-bit indices "
                   "(use operator: matrix_free)");
  K_.resize(2 * R, 2 * R);  // keeps the arrays (emptied): reserve_nonzeros grows them with headroom
  reserve_nonzeros(K_, nnz);
  K_.resizeNonZeros(static_cast<Eigen::Index>(nnz));
  SI* op = K_.outerIndexPtr();
  SI* ip = K_.innerIndexPtr();
  double* vp = K_.valuePtr();
  for (std::size_t i = 0; i < outer.size(); ++i) op[i] = static_cast<SI>(outer[i]);
#pragma omp parallel for schedule(static)
  for (long r = 0; r < R; ++r) {
    const std::size_t n = static_cast<std::size_t>(row_node_[r]);
    const long rx = 2 * r, ry = 2 * r + 1;
    const bool ax = row_active_[rx], ay = row_active_[ry];
    long long px = outer[rx], py = outer[ry];
    auto put = [&](long long& p, long col, double v) { ip[p] = static_cast<SI>(col), vp[p] = v, ++p; };
    bool self_done = false;
    auto self = [&] {
      put(px, rx, ax ? dg[3 * r] : 1.0);
      if (ax && ay) put(px, ry, dg[3 * r + 1]), put(py, rx, dg[3 * r + 1]);
      put(py, ry, ay ? dg[3 * r + 2] : 1.0);
      self_done = true;
    };
    for (int k : by_shift) {
      if (!self_done && mf_shift_[k] > 0) self();
      if (!pb.bonds.intact(n, k)) continue;
      const long q = node_unknown_[static_cast<std::size_t>(static_cast<long long>(n) + mf_shift_[k])];
      if (q < 0) continue;  // fixed neighbour: u_j = 0 (or no equation)
      const long qx = 2 * q, qy = 2 * q + 1;
      const bool bx = row_active_[qx], by = row_active_[qy];
      if (ax && bx) put(px, qx, -mf_xx_[k]);
      if (ax && by) put(px, qy, -mf_xy_[k]);
      if (ay && bx) put(py, qx, -mf_xy_[k]);
      if (ay && by) put(py, qy, -mf_yy_[k]);
    }
    if (!self_done) self();
  }
  dead_.clear();
  dead_count_ = 0;
  st_.assembly_seconds += seconds_since(ta);
}

void LinearPcgSolver::build_preconditioner(const LinearProblem& pb, const std::vector<double>& dg) {
  const long R = static_cast<long>(row_node_.size());
  inv_diag_.resize(2 * R);
  for (long r = 0; r < R; ++r) {
    inv_diag_[2 * r] = row_active_[2 * r] ? 1.0 / dg[3 * r] : 1.0;
    inv_diag_[2 * r + 1] = row_active_[2 * r + 1] ? 1.0 / dg[3 * r + 2] : 1.0;
  }
  if (o_.preconditioner == Precond::BlockJacobi) {
    blk_.assign(3 * static_cast<std::size_t>(R), 0.0);
    for (long r = 0; r < R; ++r) {
      const double a = dg[3 * r], b = dg[3 * r + 1], d = dg[3 * r + 2];
      const double det = a * d - b * b;
      if (row_active_[2 * r] && row_active_[2 * r + 1] && det > 1e-10 * a * d) {
        blk_[3 * r] = d / det, blk_[3 * r + 1] = -b / det, blk_[3 * r + 2] = a / det;
      } else {  // (near-)singular block (all bonds parallel): Jacobi on this node
        blk_[3 * r] = inv_diag_[2 * r], blk_[3 * r + 1] = 0, blk_[3 * r + 2] = inv_diag_[2 * r + 1];
      }
    }
  }
  const auto tp = Clock::now();
  if (o_.preconditioner == Precond::Amg) build_amg(pb);
  if (o_.preconditioner == Precond::Gmg) build_gmg(pb);
  if (o_.preconditioner == Precond::IncompleteCholesky) {
    if (!impl_) impl_ = std::make_unique<Impl>();
    impl_->Kc = compacted();  // the fresh assembly's pattern: the factor does not see the broken bonds
    impl_->ic.setInitialShift(o_.ic_shift);
    impl_->ic.compute(impl_->Kc);
    PERITHERM_VERIFY(impl_->ic.info() == Eigen::Success,
                     "linear_pcg: incomplete Cholesky factorisation failed (try preconditioner block_jacobi)");
  }
  st_.precond_seconds += seconds_since(tp);
}

void LinearPcgSolver::build_amg(const LinearProblem& pb) {
  const Grid& g = pb.grid;
  const long R = static_cast<long>(row_node_.size());
  if (!impl_) impl_ = std::make_unique<Impl>();
  Impl& I = *impl_;
  if (o_.amg_lag > 0 && I.amg && I.amg_age < o_.amg_lag && !I.amg_stale) {
    if (I.amg_rows == row_node_) {
      I.remap.clear();
      ++I.amg_age;
      ++st_.amg_lagged;
      return;
    }
    if (o_.amg_remap) {
      std::vector<long> remap(static_cast<std::size_t>(R));
      long fresh = 0;
      for (long r = 0; r < R; ++r) {
        remap[r] = I.amg_node_unknown[static_cast<std::size_t>(row_node_[r])];
        fresh += remap[r] < 0;
      }
      if (fresh <= R / 20) {  // at most 5 % new unknowns (preconditioned by the diagonal only)
        I.remap = std::move(remap);
        ++I.amg_age;
        ++st_.amg_lagged;
        ++st_.amg_remapped;
        return;
      }
    }
  }
  SaAmgOptions ao;
  ao.aggregate = o_.amg_aggregate;
  ao.smoothing = o_.amg_smoothing;
  ao.filter_radius = o_.amg_filter;
  ao.fine_fp32 = o_.amg_fine_fp32;
  if (!I.amg) I.amg = std::make_unique<SaAmg>(ao);  // kept: its setup reuses the fine level's block copy
  const std::vector<SaAmgNode> nodes = unknown_nodes(row_node_, g);
  if (o_.amg_lag > 0 || dead_count_ > 0) {
    compact_into(I.amg_K);  // the fresh assembly's pattern (sa_amg reads pinned rows from it), in amg_K's memory
    I.amg->setup(I.amg_K, nodes);
  } else {
    I.amg_K.resize(0, 0);
    I.amg->setup(K_, nodes, &Kb_);  // K_'s blocks, current: a K change rebuilds the hierarchy here
  }
  I.amg_rows = row_node_;
  I.amg_node_unknown = node_unknown_;
  I.remap.clear();
  I.amg_age = 0;
  I.amg_fresh_iterations = -1;
  I.amg_stale = false;
  ++st_.amg_builds;
  st_.amg_levels = I.amg->levels() + 1;
  st_.amg_complexity = I.amg->operator_complexity();
}

void LinearPcgSolver::build_gmg(const LinearProblem& pb) {
  const Grid& g = pb.grid;
  const std::size_t N = g.size();
  const long R = static_cast<long>(row_node_.size());
  if (!impl_) impl_ = std::make_unique<Impl>();
  Impl& I = *impl_;
  // The fine operator in the GPU's terms: [x | y] mask of the unknowns with
  // stiffness, the nodes' diagonal blocks, the live bond bits, A e e^T per offset.
  GmgFine f;
  f.nx = g.nx, f.ny = g.ny, f.K = pb.stencil.force_count, f.W = pb.bonds.words_per_node(), f.nw = mf_words_;
  f.lastmask = mf_lastmask_;
  f.words = pb.bonds.words().data();
  for (int k = 0; k < f.K; ++k) {
    f.shift.push_back(static_cast<int>(mf_shift_[k]));
    f.di.push_back(pb.stencil.offsets[k].di), f.dj.push_back(pb.stencil.offsets[k].dj);
  }
  f.lin = mf_xx_;
  f.lin.insert(f.lin.end(), mf_xy_.begin(), mf_xy_.end());
  f.lin.insert(f.lin.end(), mf_yy_.begin(), mf_yy_.end());
  f.dg.assign(3 * N, 0.0);
  f.mask.assign(2 * N, 0);
  for (long r = 0; r < R; ++r) {
    const std::size_t n = static_cast<std::size_t>(row_node_[r]);
    for (int c = 0; c < 3; ++c) f.dg[3 * n + c] = dg_[3 * r + c];
    f.mask[n] = row_active_[2 * r], f.mask[n + N] = row_active_[2 * r + 1];
  }
  I.g_r.assign(2 * N, 0.0), I.g_z.assign(2 * N, 0.0);
  if (o_.gmg_lag > 0 && I.gmg && I.gmg_age < o_.gmg_lag && !I.gmg_stale) {
    I.gmg->refresh_fine(std::move(f));
    ++I.gmg_age;
    ++st_.gmg_lagged;
    return;
  }
  GmgOptions go;
  go.aggregate = o_.gmg_aggregate, go.smoothing = o_.gmg_smoothing, go.omega = o_.gmg_omega;
  go.cycle = o_.gmg_cycle, go.max_coarse = o_.gmg_coarse, go.scale = o_.gmg_scale;
  if (!I.gmg) I.gmg = std::make_unique<Gmg>(go);  // the same object: it may keep its coarsest inverse
  I.gmg->setup(std::move(f));
  I.gmg_age = 0;
  I.gmg_fresh_iterations = -1;
  I.gmg_stale = false;
  ++st_.gmg_builds;
  st_.gmg_levels = I.gmg->levels();
  st_.gmg_coarse_inverses = I.gmg->coarse_inverses();
}

void LinearPcgSolver::apply_rows(const Eigen::VectorXd& x, Eigen::VectorXd& y) const {
  const long R = static_cast<long>(row_node_.size());
  y.resize(2 * R);
  if (o_.op == Operator::Assembled) {
    // K_ in 2x2 blocks, OpenMP over the rows: the same sums as Eigen's K_ * x (block_csr.hpp).
    Kb_.multiply(x, y);
    return;
  }
  const std::uint32_t* words = mf_bonds_->words().data();
  const int W = mf_bonds_->words_per_node();
  const int nw = mf_words_;
  const std::uint32_t lastmask = mf_lastmask_;
  const long* nu = node_unknown_.data();
  const std::uint8_t* act = row_active_.data();
#pragma omp parallel for schedule(static)
  for (long r = 0; r < R; ++r) {
    const std::size_t n = static_cast<std::size_t>(row_node_[r]);
    const double xr = x[2 * r], yr = x[2 * r + 1];
    double fx = 0, fy = 0;
    for_each_set_bond(words + n * W, nw, lastmask, [&](int k) {
      const long j = nu[static_cast<long long>(n) + mf_shift_[k]];
      double dxv = xr, dyv = yr;  // u_i - u_j, u_j = 0 when fixed / not an unknown
      if (j >= 0) {
        dxv -= act[2 * j] ? x[2 * j] : 0.0;
        dyv -= act[2 * j + 1] ? x[2 * j + 1] : 0.0;
      }
      fx += mf_xx_[k] * dxv + mf_xy_[k] * dyv;
      fy += mf_xy_[k] * dxv + mf_yy_[k] * dyv;
    });
    y[2 * r] = act[2 * r] ? fx : xr;
    y[2 * r + 1] = act[2 * r + 1] ? fy : yr;
  }
}

void LinearPcgSolver::precondition(const Eigen::VectorXd& r, Eigen::VectorXd& z) const {
  const long R = static_cast<long>(row_node_.size());
  switch (o_.preconditioner) {
    case Precond::None: z = r; break;
    case Precond::Jacobi: z = r.cwiseProduct(inv_diag_); break;
    case Precond::BlockJacobi:
      z.resize(2 * R);
      for (long q = 0; q < R; ++q) {
        const double a = blk_[3 * q], b = blk_[3 * q + 1], d = blk_[3 * q + 2];
        z[2 * q] = a * r[2 * q] + b * r[2 * q + 1];
        z[2 * q + 1] = b * r[2 * q] + d * r[2 * q + 1];
      }
      break;
    case Precond::IncompleteCholesky: z = impl_->ic.solve(r); break;
    case Precond::Gmg: {
      const Impl& I = *impl_;
      for (long q = 0; q < R; ++q) {
        const std::size_t n = static_cast<std::size_t>(row_node_[q]);
        I.g_r[n] = row_active_[2 * q] ? r[2 * q] : 0.0;
        I.g_r[n + N_] = row_active_[2 * q + 1] ? r[2 * q + 1] : 0.0;
      }
      I.gmg->apply(I.g_r.data(), I.g_z.data());
      z.resize(2 * R);
      for (long q = 0; q < R; ++q) {
        const std::size_t n = static_cast<std::size_t>(row_node_[q]);
        z[2 * q] = row_active_[2 * q] ? I.g_z[n] : 0.0;
        z[2 * q + 1] = row_active_[2 * q + 1] ? I.g_z[n + N_] : 0.0;
      }
      break;
    }
    case Precond::Amg: {
      const Impl& I = *impl_;
      if (I.remap.empty()) {
        I.amg->apply(r, z);
        break;
      }
      // z = S^T M_old S r on the shared unknowns + D^-1 r on the new ones (SPD)
      const long R_old = static_cast<long>(I.amg_rows.size());
      I.r_old.setZero(2 * R_old);
      for (long q = 0; q < R; ++q)
        if (const long m = I.remap[q]; m >= 0) I.r_old[2 * m] = r[2 * q], I.r_old[2 * m + 1] = r[2 * q + 1];
      I.amg->apply(I.r_old, I.z_old);
      z.resize(2 * R);
      for (long q = 0; q < R; ++q) {
        const long m = I.remap[q];
        z[2 * q] = m >= 0 ? I.z_old[2 * m] : inv_diag_[2 * q] * r[2 * q];
        z[2 * q + 1] = m >= 0 ? I.z_old[2 * m + 1] : inv_diag_[2 * q + 1] * r[2 * q + 1];
      }
      break;
    }
  }
}

long LinearPcgSolver::pcg(const Eigen::VectorXd& rhs, Eigen::VectorXd& x, double target2, bool& ok,
                          const std::vector<Eigen::VectorXd>* z_modes) {
  const auto t0 = Clock::now();
  const Eigen::Index n = rhs.size();
  x.setZero(n);
  Eigen::VectorXd r = rhs, z(n), p(n), q(n);
  double rr = ddot(r, r);
  long it = 0;
  ok = rr <= target2;
  if (!ok) {
    auto deflate_z = [&] {
      if (z_modes)
        for (const auto& m : *z_modes) z -= m.dot(z) * m;
    };
    precondition(r, z);
    deflate_z();
    p = z;
    double rz = ddot(r, z);
    while (it < o_.max_linear_iterations) {
      apply_rows(p, q);
      const double pq = ddot(p, q);
      if (!(pq > 0) || !std::isfinite(pq)) break;  // K not positive on p (singular part) or NaN
      const double a = rz / pq;
      x += a * p;
      r -= a * q;
      ++it;
      rr = ddot(r, r);
      if (rr <= target2) {
        ok = true;
        break;
      }
      precondition(r, z);
      deflate_z();
      const double rz_new = ddot(r, z);
      p = z + (rz_new / rz) * p;
      rz = rz_new;
    }
  }
  if (o_.preconditioner == Precond::Amg && o_.amg_lag > 0) {
    Impl& I = *impl_;
    if (I.amg_fresh_iterations < 0)
      I.amg_fresh_iterations = it;
    else if (it > 2 * I.amg_fresh_iterations + 5)
      I.amg_stale = true;  // rebuilt at the next setup
  }
  if (o_.preconditioner == Precond::Gmg && o_.gmg_lag > 0) {  // the same rule (and on the GPU, pcg_cuda.cu)
    Impl& I = *impl_;
    if (I.gmg_fresh_iterations < 0)
      I.gmg_fresh_iterations = it;
    else if (it > 2 * I.gmg_fresh_iterations + 5)
      I.gmg_stale = true;
  }
  ++st_.pcg_solves;
  st_.pcg_iterations += it;
  st_.pcg_seconds += seconds_since(t0);
  return it;
}

void LinearPcgSolver::apply(std::span<const double> u, std::span<double> Ku) const {
  PERITHERM_VERIFY(have_setup_ && u.size() == 2 * N_ && Ku.size() == 2 * N_, "linear_pcg: apply before setup");
  const long R = static_cast<long>(row_node_.size());
  // K acting on the unknowns only (fixed neighbours enter with u = 0 in the
  // operator; their actual u is the caller's business: the driver holds them at 0).
  Eigen::VectorXd x(2 * R), y;
  for (long r = 0; r < R; ++r) {
    const std::size_t n = static_cast<std::size_t>(row_node_[r]);
    x[2 * r] = row_active_[2 * r] ? u[n] : 0.0;
    x[2 * r + 1] = row_active_[2 * r + 1] ? u[n + N_] : 0.0;
  }
  apply_rows(x, y);
  std::fill(Ku.begin(), Ku.end(), 0.0);
  for (long r = 0; r < R; ++r) {
    const std::size_t n = static_cast<std::size_t>(row_node_[r]);
    Ku[n] = row_active_[2 * r] ? y[2 * r] : 0.0;
    Ku[n + N_] = row_active_[2 * r + 1] ? y[2 * r + 1] : 0.0;
  }
}

SolveReport LinearPcgSolver::solve(MechanicsModel& model, std::span<double> u, const RunState& state) {
  LinearProblem pb{state.grid,    state.stencil,         state.material, state.bonds, state.fields.T,
                   state.fields.fixed, state.reference_temperature};
  return solve(model, u, pb, state.step.step, &state.log);
}

SolveReport LinearPcgSolver::solve(MechanicsModel& model, std::span<double> u, const LinearProblem& pb, int step,
                                   Log* log) {
  const auto t0 = Clock::now();
  const std::size_t N = pb.grid.size();
  PERITHERM_VERIFY(u.size() == 2 * N && model.dofs() == 2 * N, "linear_pcg: u / model size differs from 2N");
  SolveReport rep;
  const long ev0 = model.force_evaluations();
  const long it0 = st_.pcg_iterations;
  const long co0 = st_.corrections;

  // Eq. 13b / 14 exactly as ncg: N_DOF = 2 x non-fixed nodes, F_bmax = c s0 dV.
  std::size_t nfree = 0;
  for (std::size_t n = 0; n < N; ++n) nfree += (!pb.fixed.empty() && pb.fixed[n]) ? 0 : 1;
  const double tol2 = pmb::residual_tolerance2(model, 2.0 * static_cast<double>(nfree), o_.eps_cg);
  const double lin2 = o_.linear_rtol * o_.linear_rtol * tol2;
  rep.tolerance2 = tol2;
  const LinearBondStiffness* ks = model.linear_bond_stiffness();
  if (!ks)
    throw RunError("linear_pcg linearises the model's bond force: the mechanics model provides no linearised "
                   "bond stiffness (mechanics pmb does)");

  auto finish = [&](const std::string& status, double res2) {
    rep.status = status;
    rep.converged = status == "converged";
    rep.residual2 = res2;
    rep.iterations = st_.pcg_iterations - it0;
    rep.force_evaluations = model.force_evaluations() - ev0;
    rep.seconds = seconds_since(t0);
    st_.last_pcg_iterations = rep.iterations;
    st_.last_corrections = st_.corrections - co0;
    if (log) {
      std::ostringstream os;
      os << "linear_pcg: step " << step << ": " << status << ", " << rep.iterations << " PCG iterations ("
         << precond_name(o_.preconditioner) << "), " << st_.last_corrections << " corrections, "
         << rep.force_evaluations << " force evaluations, |F|^2 = " << res2 << " (tolerance " << tol2 << ")";
      if (rep.converged)
        log->debug(os.str());
      else
        log->warn(os.str());
    }
    return rep;
  };

  if (!all_finite(u)) return finish("non_finite", NAN);
  setup(pb, *ks);
  const long R = static_cast<long>(row_node_.size());
  std::vector<double> F(2 * N);
  Eigen::VectorXd rhs(2 * R), du(2 * R);
  // gmg on a plate with no fixed node (active_region.mode: all): K is singular along the
  // plate's three rigid-body modes and the nonlinear force F(u) is not exactly orthogonal to
  // them; the multigrid's coarse correction resolves that direction and puts a rigid rotation
  // into du, which the nonlinear force rejects (every solve fell back to ncg: session 7). The
  // rigid modes (on the active rows, orthonormalised) are projected out of the right-hand side
  // and out of each correction. The reference rotation's share of F grows with the
  // displacements, and late in a run every preconditioner meets it: amg (the rigid-body modes
  // in its coarse space) on Fig. 6 v 0.3 w 8 and v 0.2 w 9 fell back to ncg at every step from
  // step 1413-1438 (CPU, session 17), GPU block-Jacobi on v 0.2 w 18 from step 1467 (session
  // 14). So since session 18 every preconditioner projects them. The GPU projects the same
  // modes (cuda/pcg_cuda.cu, RigidModes: orthogonalised analytically in grid indices, the same
  // span).
  std::vector<Eigen::VectorXd> rigid;
  if (R > 0 &&
      std::none_of(key_fixed_.begin(), key_fixed_.end(), [](auto f) { return f != 0; })) {
    const Eigen::MatrixXd B = rigid_body_modes(unknown_nodes(row_node_, pb.grid));
    for (int m = 0; m < 3; ++m) {
      Eigen::VectorXd b = B.col(m);
      for (long i = 0; i < 2 * R; ++i)
        if (!row_active_[static_cast<std::size_t>(i)]) b[i] = 0.0;
      for (const auto& q : rigid) b -= q.dot(b) * q;  // Gram-Schmidt
      const double nb = b.norm();
      if (nb > 0) rigid.push_back(b / nb);
    }
  }
  auto deflate = [&](Eigen::VectorXd& v) {
    for (const auto& q : rigid) v -= q.dot(v) * q;
  };
  // amg: the modes out of each preconditioned residual too (pcg's z_modes): the hierarchy's singular
  // coarse level returns an arbitrary (large) share of them, which leaves p nearly in K's null space
  const std::vector<Eigen::VectorXd>* z_modes = o_.preconditioner == Precond::Amg ? &rigid : nullptr;
  auto gather = [&](const std::vector<double>& v) {
    for (long r = 0; r < R; ++r) {
      const std::size_t n = static_cast<std::size_t>(row_node_[r]);
      rhs[2 * r] = row_active_[2 * r] ? v[n] : 0.0;
      rhs[2 * r + 1] = row_active_[2 * r + 1] ? v[n + N] : 0.0;
    }
    deflate(rhs);
  };
  auto update = [&](double a = 1.0) {  // u += a du on the unknowns (a = 1: exactly u += du)
    for (long r = 0; r < R; ++r) {
      const std::size_t n = static_cast<std::size_t>(row_node_[r]);
      u[n] += a * du[2 * r];
      u[n + N] += a * du[2 * r + 1];
    }
  };
  bool lin_ok = true;

  if (!o_.polish) {
    // Linearised problem only: K u = b from the warm start, r_lin = b - K u.
    std::vector<double> b(2 * N), Ku(2 * N);
    thermal_load(pb, model.spring_constant(), b);
    apply(u, Ku);
    for (std::size_t i = 0; i < 2 * N; ++i) b[i] -= Ku[i];
    gather(b);
    bool ok = false;
    pcg(rhs, du, lin2, ok, z_modes);
    lin_ok = ok;
    update();
    model.force(u, F);
    const double res2 = ddot(F);
    if (!std::isfinite(res2)) return finish("non_finite", res2);
    if (res2 <= tol2) return finish("converged", res2);
    return finish(lin_ok ? "linearisation_error" : "max_iterations", res2);
  }

  // Modified Newton with the reference stiffness K: F(u + du) ~ F(u) - K du.
  // Safeguard: a correction whose PCG fails (cap, K not positive on the search
  // direction: a mechanism near the crack) or that does not reduce |F| is
  // undone; the solve then ends with ncg (fallback: ncg) from the best u.
  model.force(u, F);
  double res2 = ddot(F);
  if (!std::isfinite(res2)) return finish("non_finite", res2);
  std::vector<double> u_keep(u.begin(), u.end());
  long k = 0;
  std::string why;
  while (res2 > tol2 && k < o_.max_corrections) {
    gather(F);
    bool ok = false;
    pcg(rhs, du, lin2, ok, z_modes);
    deflate(du);
    if (!ok) {
      why = "PCG did not converge";
      break;
    }
    std::copy(u.begin(), u.end(), u_keep.begin());
    update();
    ++k;
    ++st_.corrections;
    model.force(u, F);
    double r2 = ddot(F);
    // Backtracking: u_keep + a du with a = 1/2, 1/4, ... while |F| is not reduced
    // (the reference K overshoots where the tangent has moved away from it).
    for (int b = 0; b < o_.backtrack && !(std::isfinite(r2) && r2 < res2); ++b) {
      std::copy(u_keep.begin(), u_keep.end(), u.begin());
      update(std::ldexp(1.0, -(b + 1)));
      ++st_.backtracks;
      model.force(u, F);
      r2 = ddot(F);
    }
    if (!std::isfinite(r2) || r2 >= res2) {
      std::copy(u_keep.begin(), u_keep.end(), u.begin());
      model.force(u, F);
      why = std::isfinite(r2) ? "a correction did not reduce |F|" : "a correction gave a non-finite force";
      break;
    }
    res2 = r2;
  }
  if (res2 <= tol2) return finish("converged", res2);
  if (why.empty()) why = "max_corrections reached";
  if (!o_.fallback_ncg) return finish(why == "max_corrections reached" ? "max_iterations" : "diverged", res2);
  // Fallback: the faithful solver from the best iterate, same Eq. 13b.
  ++st_.fallbacks;
  if (log)
    log->info("linear_pcg: step " + std::to_string(step) + ": " + why + "; finishing this solve with ncg");
  pmb::NcgOptions no;
  no.eps_cg = o_.eps_cg;
  no.stop_on_failure = o_.stop_on_failure;
  pmb::NcgSolver ncg{no};
  const SolveReport nr = ncg.solve(model, u, step, log);
  st_.pcg_iterations += nr.iterations;  // reported iterations include ncg's
  return finish(nr.converged ? "converged" : nr.status, nr.residual2);
}

}  // namespace peritherm::linear
