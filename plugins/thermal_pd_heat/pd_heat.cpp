// pd_heat: peridynamic transient heat conduction with SUNDIALS CVODE.
// See pd_heat.hpp for the model and docs/heat.md for the derivations.
#include "pd_heat.hpp"
#include "nvector_threads.hpp"

#include <cvode/cvode.h>
#include <cvode/cvode_bandpre.h>
#include <cvode/cvode_ls.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_band.h>
#include <sunlinsol/sunlinsol_spgmr.h>
#include <sunmatrix/sunmatrix_band.h>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "core/error.hpp"
#include "core/registry.hpp"
#include "io/h5.hpp"

namespace peritherm::plugins {

namespace {

std::string fmt_g(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

// Every SUNDIALS return code goes through here: names the call, the time and
// the flag (with its symbolic name), plus the last message of CVODE's error
// handler. Throws RunError.
void check(int flag, const char* call, double t, const std::string& cvode_msg, bool linsol = false) {
  if (flag >= 0) return;
  char* nm = linsol ? CVodeGetLinReturnFlagName(flag) : CVodeGetReturnFlagName(flag);
  std::string name = nm ? nm : "unknown";
  std::free(nm);
  std::string m = std::string("pd_heat: ") + call + " failed at t = " + fmt_g(t) + " s with flag " +
                  std::to_string(flag) + " (" + name + ")";
  if (!cvode_msg.empty()) m += ": " + cvode_msg;
  throw RunError(m);
}
template <class P>
P check_ptr(P p, const char* call, double t) {
  if (!p) throw RunError(std::string("pd_heat: ") + call + " failed at t = " + fmt_g(t) + " s (returned NULL)");
  return p;
}

PdHeat::Mode mode_of(const std::string& s) {
  if (s == "prescribed") return PdHeat::Mode::Prescribed;
  if (s == "convective") return PdHeat::Mode::Convective;
  return PdHeat::Mode::Adiabatic;
}

const char* kCounterNames[] = {"steps",          "rhs_evals",       "linear_iterations", "error_test_failures",
                               "nonlinear_iterations", "nonlinear_failures", "linear_setups",  "jacobian_evals",
                               "preconditioner_evals", "linear_convergence_failures", "jtimes_evals",
                               "bandpre_rhs_evals"};
constexpr int kCounters = sizeof(kCounterNames) / sizeof(kCounterNames[0]);

}  // namespace

struct PdHeat::Cv {
  SUNContext ctx = nullptr;
  void* mem = nullptr;
  N_Vector y = nullptr;
  SUNLinearSolver ls = nullptr;
  SUNMatrix A = nullptr;
  std::string msg;  // last message from CVODE's error handler
  ~Cv() {
    if (mem) CVodeFree(&mem);
    if (ls) SUNLinSolFree(ls);
    if (A) SUNMatDestroy(A);
    if (y) N_VDestroy(y);
    if (ctx) SUNContext_Free(&ctx);
  }
};

// C callbacks for CVODE (user_data is the PdHeat).
struct PdHeatCallbacks {
  static int rhs(realtype t, N_Vector y, N_Vector ydot, void* ud) {
    static_cast<PdHeat*>(ud)->rhs(t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot));
    return 0;
  }
  // Jv for the Krylov solver: the model is linear in T, so J v is the
  // conduction + exchange part applied to v (exact, no difference quotient).
  static int jtimes(N_Vector v, N_Vector Jv, realtype, N_Vector, N_Vector, void* ud, N_Vector) {
    const auto* self = static_cast<const PdHeat*>(ud);
    self->rhs_linear(N_VGetArrayPointer(v), N_VGetArrayPointer(Jv));
    return 0;
  }
  static int psetup(realtype, N_Vector, N_Vector, booleantype, booleantype* jcur, realtype gamma, void* ud) {
    static_cast<PdHeat*>(ud)->jacobi_setup(gamma);
    *jcur = SUNTRUE;
    return 0;
  }
  static int psolve(realtype, N_Vector, N_Vector, N_Vector r, N_Vector z, realtype, realtype, int, void* ud) {
    const auto* self = static_cast<const PdHeat*>(ud);
    const double* rr = N_VGetArrayPointer(r);
    double* zz = N_VGetArrayPointer(z);
    const long n = static_cast<long>(self->jdiag_inv_.size());
    for (long p = 0; p < n; ++p) zz[p] = rr[p] * self->jdiag_inv_[p];
    return 0;
  }
  static int jac(realtype, N_Vector, N_Vector, SUNMatrix J, void* ud, N_Vector, N_Vector, N_Vector) {
    static_cast<PdHeat*>(ud)->band_jacobian(J);
    return 0;
  }
  static void err(int code, const char* module, const char* function, char* msg, void* ud) {
    auto* self = static_cast<PdHeat*>(ud);
    std::string m = std::string(module ? module : "CVODE") + "/" + (function ? function : "") + ": " + (msg ? msg : "");
    if (self->cv_) self->cv_->msg = m;
    if (code > 0) self->log_.warn("pd_heat: " + m);  // CVODE warnings (e.g. t + h = t)
  }
};

// ----------------------------------------------------------------------------
Schema pd_heat_schema() {
  Schema s("pd_heat",
           "peridynamic transient heat conduction (Bobaru & Duangpanya 2010) of the moving plate, "
           "integrated with SUNDIALS CVODE (BDF)");
  s.add_real("T_bath", 293.15, Dimension::Temperature, "water bath temperature").positive();
  s.add_real("T_oven", 428.15, Dimension::Temperature,
             "oven temperature; also the default initial and stress-free reference temperature")
      .positive();
  s.add_optional_real("T_air", Dimension::Temperature, "air temperature in the gap (default: T_bath)").positive();
  s.add_optional_real("initial_temperature", Dimension::Temperature, "uniform initial plate temperature (default: T_oven)")
      .positive();
  s.add_real("gap", 5e-3, Dimension::Length, "gap h between the water surface and the oven entrance").positive();
  s.add_real("thickness", 1e-3, Dimension::Length,
             "plate thickness b: a face coefficient H acts in 2D as the volumetric sink H/b (T - T_env)")
      .positive();
  s.add_choice("bath", "convective", {"prescribed", "convective"},
               "bath (x < x_front): T = T_bath held, or exchange with h_water");
  s.add_choice("gap_mode", "convective", {"convective", "adiabatic"},
               "gap (x_front <= x < x_front + gap): exchange with air (h_air, T_air), or none");
  s.add_choice("oven", "prescribed", {"prescribed", "convective"},
               "oven (x >= x_front + gap): T = T_oven held, or exchange with h_oven");
  s.add_real("h_water", 1000, Dimension::HeatTransfer,
             "water exchange coefficient per unit plate area (both faces together)")
      .range(0, std::nullopt);
  s.add_real("h_air", 20, Dimension::HeatTransfer, "air exchange coefficient in the gap per unit plate area (both faces)")
      .range(0, std::nullopt);
  s.add_real("h_oven", 50, Dimension::HeatTransfer, "oven exchange coefficient per unit plate area (oven: convective)")
      .range(0, std::nullopt);
  s.add_choice("calibration", "discrete", {"discrete", "continuum"},
               "micro-conductivity: 'continuum' kappa = 6k/(pi delta^3); 'discrete' scales kappa so the "
               "stencil sum reproduces k exactly for quadratic fields");
  s.add_real("rtol", 1e-6, Dimension::None, "CVODE relative tolerance").range(0, 1, true, false);
  s.add_real("atol", 1e-4, Dimension::TemperatureDiff, "CVODE absolute tolerance").positive();
  s.add_choice("linear_solver", "spgmr_jacobi", {"spgmr_jacobi", "spgmr_band", "band"},
               "Newton linear solver: GMRES with a Jacobi (diagonal) preconditioner, GMRES with "
               "CVODE's banded difference-quotient preconditioner, or a banded direct LU (analytic Jacobian); "
               "see docs/heat.md for the measured costs");
  s.add_int("krylov_dim", 20, "maximum Krylov subspace dimension (spgmr_*)").range(1, 500);
  s.add_int("band_preconditioner_width", 0,
            "half-bandwidth of the spgmr_band preconditioner (0 = the stencil reach m)")
      .range(0, std::nullopt);
  s.add_int("max_steps", 100000, "CVODE step limit per mechanics step").range(1, std::nullopt);
  s.add_choice("vector_sums", "serial", {"serial", "chunked"},
               "CVODE's vector sums (dot products, norms): serial = SUNDIALS' left-to-right sum on one "
               "thread (the results of earlier sessions bit for bit); chunked = fixed chunks of 4096 "
               "elements on the threads, then the chunk sums in order: the same result for any number of "
               "threads, not the serial sum's bits (rounding level). Element-by-element vector operations "
               "always run on the threads with the serial bits (docs/heat.md, \"Cost of the coupling\")");
  s.add_choice("coupling", "one_way", {"one_way", "two_way"},
               "one_way: every heat bond conducts, cracks or not (the paper's coupling); two_way: a heat "
               "bond conducts iff its mechanical bond is intact, so a crack is an insulating cut (Bobaru & "
               "Duangpanya 2012); the heat bonds of step k follow the bond state at the end of step k-1 "
               "(docs/heat.md)");
  s.add_choice("heat_bonds", "auto", {"auto", "all_offsets", "force_carrying"},
               "which stencil offsets conduct: all_offsets (every offset with an HHB volume factor > 0, "
               "including the partial ring delta <= |xi| < delta + dx/2 that carries no force and that no "
               "failure criterion breaks) or force_carrying (|xi| < delta: exactly the mechanical bonds); "
               "auto = all_offsets for one_way, force_carrying for two_way (two_way refuses all_offsets)");
  s.add_choice("restart", "every_step", {"every_step", "on_region_change"},
               "re-initialise CVODE at every mechanics step (a resumed checkpoint then gives the same "
               "result bit for bit) or only when a node changes region");
  return s;
}

// ----------------------------------------------------------------------------
PdHeat::PdHeat(const Params& p, const Setup& s) : grid_(s.grid), stencil_(s.stencil), log_(s.log) {
  const Material& mat = s.material;
  rho_c_ = mat.density * mat.heat_capacity;
  k_ = mat.conductivity;
  T_bath_ = p.real("T_bath");
  T_oven_ = p.real("T_oven");
  T_air_ = p.optional_real("T_air").value_or(T_bath_);
  T_init_ = p.optional_real("initial_temperature").value_or(T_oven_);
  gap_ = p.real("gap");
  thickness_ = p.real("thickness");
  H_water_ = p.real("h_water");
  H_air_ = p.real("h_air");
  H_oven_ = p.real("h_oven");
  mode_[0] = mode_of(p.string("bath"));
  mode_[1] = mode_of(p.string("gap_mode"));
  mode_[2] = mode_of(p.string("oven"));
  beta_[0] = H_water_ / (thickness_ * rho_c_);
  beta_[1] = H_air_ / (thickness_ * rho_c_);
  beta_[2] = H_oven_ / (thickness_ * rho_c_);
  Tenv_[0] = T_bath_, Tenv_[1] = T_air_, Tenv_[2] = T_oven_;
  calibration_ = p.string("calibration");
  rtol_ = p.real("rtol");
  atol_ = p.real("atol");
  max_steps_ = static_cast<long>(p.integer("max_steps"));
  krylov_dim_ = static_cast<int>(p.integer("krylov_dim"));
  band_width_ = static_cast<int>(p.integer("band_preconditioner_width"));
  solver_name_ = p.string("linear_solver");
  chunked_sums_ = p.string("vector_sums") == "chunked";
  restart_every_step_ = p.string("restart") == "every_step";
  speed_ = s.front.speed;
  threads_ = s.threads;
  two_way_ = p.string("coupling") == "two_way";
  {
    const std::string hb = p.string("heat_bonds");
    if (two_way_ && hb == "all_offsets")
      p.error("heat_bonds",
              "coupling: two_way needs heat_bonds: force_carrying (or auto): the partial-ring offsets "
              "delta <= |xi| < delta + dx/2 carry no force, so no failure criterion ever breaks them, and they "
              "would keep conducting heat across every grown crack");
    force_only_ = hb == "force_carrying" || (hb == "auto" && two_way_);
  }
  if (two_way_) {
    if (!s.bonds)
      throw RunError("pd_heat: coupling: two_way needs the run's mechanical bond state (Setup::bonds), and "
                     "this caller gave none");
    const Stencil& ms = s.bonds->stencil();
    if (ms.size() != stencil_.size() || ms.m != stencil_.m ||
        std::abs(ms.horizon - stencil_.horizon) > 1e-12 * stencil_.horizon ||
        s.bonds->grid().nx != grid_.nx || s.bonds->grid().ny != grid_.ny)
      throw RunError("pd_heat: coupling: two_way shares the mechanics' stencil and bond bits, but the bond "
                     "state given has another grid or stencil");
    mech_ = s.bonds;
  }
  if (!(speed_ > 0))
    throw InputError(SourceMark{}, "cold_front.speed",
                     "the thermal field pd_heat integrates in time and needs cold_front.speed > 0 "
                     "(the immersion speed v; time = (x_front - start) / v)");
  if (mode_[0] == Mode::Convective && H_water_ <= 0 && p.given("bath"))
    p.error("h_water", "bath: convective needs h_water > 0");
  if (grid_.nx < 1 || grid_.ny < 1 || grid_.dx <= 0) throw RunError("pd_heat: empty grid");
  if (std::abs(stencil_.dx - grid_.dx) > 1e-9 * grid_.dx)
    throw RunError("pd_heat: stencil spacing " + fmt_g(stencil_.dx) + " differs from grid spacing " + fmt_g(grid_.dx));

  // State layout: the shorter grid direction is the fastest index (smaller band).
  if (grid_.ny <= grid_.nx) {
    sj_ = 1, si_ = grid_.ny;
  } else {
    si_ = 1, sj_ = grid_.nx;
  }
  const double dV = grid_.node_volume();  // per unit thickness (2D)
  const double delta = stencil_.horizon;
  // Calibration (docs/heat.md): for T = q x^2 the PD term is
  //   kappa q sum_k vf_k dV xi_x^2 / |xi|  =  2 q k_eff,  k_eff = kappa * moment,
  // continuum (disk of radius delta, constant kappa): k = pi kappa delta^3 / 6.
  // The heat bonds: offsets with an HHB volume factor > 0, and with heat_bonds:
  // force_carrying only the first force_count (|xi| < delta), the mechanical bonds.
  auto conducting_offset = [&](int k) {
    return stencil_.offsets[k].volume_factor > 0 && (!force_only_ || k < stencil_.force_count);
  };
  moment_ = 0;
  for (int k = 0; k < stencil_.size(); ++k) {
    const auto& o = stencil_.offsets[k];
    if (conducting_offset(k)) moment_ += o.volume_factor * dV * o.xi_x * o.xi_x / (2.0 * o.length);
  }
  kappa_continuum_ = 6.0 * k_ / (M_PI * delta * delta * delta);
  kappa_ = calibration_ == "continuum" ? kappa_continuum_ : k_ / moment_;
  reach_ = 0;
  for (int k = 0; k < stencil_.size(); ++k) {
    const auto& o = stencil_.offsets[k];
    if (!conducting_offset(k)) continue;
    Bond b;
    b.k = k;
    b.di = o.di, b.dj = o.dj;
    b.doff = static_cast<long>(o.di) * si_ + static_cast<long>(o.dj) * sj_;
    b.w = kappa_ * o.volume_factor * dV / (o.length * rho_c_);
    bonds_.push_back(b);
    reach_ = std::max({reach_, std::abs(o.di), std::abs(o.dj)});
  }
  // By stencil offset k: the weight and state offset of the heat bond, and the bits of
  // the conducting offsets (the two-way kernel walks a node's intact bits).
  w_of_.assign(stencil_.size(), 0.0);
  doff_of_.assign(stencil_.size(), 0);
  heat_mask_.assign(static_cast<std::size_t>(stencil_.words_per_node()), 0u);
  for (const auto& b : bonds_) {
    w_of_[b.k] = b.w;
    doff_of_[b.k] = b.doff;
    heat_mask_[b.k >> 5] |= 1u << (b.k & 31);
  }
  const std::size_t N = grid_.size();
  if (two_way_) refresh_bonds();
  else rebuild_weights();
  xs_.resize(grid_.nx), ys_.resize(grid_.ny);
  for (int i = 0; i < grid_.nx; ++i) xs_[i] = grid_.x(i);
  for (int j = 0; j < grid_.ny; ++j) ys_[j] = grid_.y(j);
  region_.assign(grid_.nx, 255);

  t_ = s.front.time_at(0);
  front_ = s.front.at(0);
  cv_ = std::make_unique<Cv>();
  check(SUNContext_Create(nullptr, &cv_->ctx), "SUNContext_Create", t_, "");
  cv_->y = check_ptr(N_VNew_Serial(static_cast<sunindextype>(N), cv_->ctx), "N_VNew_Serial", t_);
  // CVODE's and SPGMR's vectors are clones of y: they share its threaded operations
  nvthreads::use_threaded_ops(cv_->y, chunked_sums_ ? nvthreads::Sums::Chunked : nvthreads::Sums::Serial);
  double* y = N_VGetArrayPointer(cv_->y);
  for (std::size_t q = 0; q < N; ++q) y[q] = T_init_;
  for (auto& c : kCounterNames) totals_[c] = 0;
}

PdHeat::~PdHeat() = default;

double PdHeat::continuum_calibration_ratio() const { return kappa_continuum_ * moment_ / k_; }

PdHeat::Region PdHeat::region_of(double x, double front) const {
  if (x < front) return Region::Bath;
  if (x < front + gap_) return Region::Gap;
  return Region::Oven;
}

// Does the heat bond b of node (i, j) conduct? One-way: iff its other end is
// on the grid. Two-way: iff the mechanical bond (n, b.k) is intact in the
// snapshot taken at the start of the step (an intact bit implies an in-grid
// neighbour: BondState starts off-grid bonds cleared).
bool PdHeat::conducts(int i, int j, const Bond& b) const {
  if (two_way_) {
    const std::size_t n = grid_.index(i, j);
    return (bond_words_[n * words_ + (b.k >> 5)] >> (b.k & 31)) & 1u;
  }
  const int ii = i + b.di, jj = j + b.dj;
  return ii >= 0 && ii < grid_.nx && jj >= 0 && jj < grid_.ny;
}

// Per node: the sum of the conducting bonds' weights (the diagonal of the
// conduction operator), and whether the node takes the fast path (interior,
// every bond conducts: sum w T_j - wsum T_i).
void PdHeat::rebuild_weights() {
  const std::size_t N = grid_.size();
  wsum_.assign(N, 0.0);
  simple_.assign(N, 0);
  long cut = 0;
  const int R = reach_;
  for (int j = 0; j < grid_.ny; ++j)
    for (int i = 0; i < grid_.nx; ++i) {
      double sw = 0;
      bool all = true;
      for (const auto& b : bonds_) {
        const int ii = i + b.di, jj = j + b.dj;
        const bool in = ii >= 0 && ii < grid_.nx && jj >= 0 && jj < grid_.ny;
        if (conducts(i, j, b)) {
          sw += b.w;
        } else {
          all = false;
          if (in) ++cut;
        }
      }
      const long p = to_state(i, j);
      wsum_[p] = sw;
      simple_[p] = (all && i >= R && i < grid_.nx - R && j >= R && j < grid_.ny - R) ? 1 : 0;
    }
  heat_bonds_cut_ = cut / 2;  // each pair is counted from both ends
}

bool PdHeat::refresh_bonds() {
  if (!two_way_) return false;
  const auto w = mech_->words();
  if (w.size() == bond_words_.size() && std::equal(w.begin(), w.end(), bond_words_.begin())) return false;
  bond_words_.assign(w.begin(), w.end());
  words_ = static_cast<std::size_t>(mech_->words_per_node());
  rebuild_weights();
  return true;
}

void PdHeat::classify(double front, std::vector<std::uint8_t>& reg) const {
  reg.resize(grid_.nx);
  for (int i = 0; i < grid_.nx; ++i) reg[i] = static_cast<std::uint8_t>(region_of(xs_[i], front));
}

void PdHeat::apply_prescribed() {
  double* y = N_VGetArrayPointer(cv_->y);
  for (int i = 0; i < grid_.nx; ++i) {
    const int r = region_[i];
    if (mode_[r] != Mode::Prescribed) continue;
    const double v = r == 0 ? T_bath_ : T_oven_;
    for (int j = 0; j < grid_.ny; ++j) y[to_state(i, j)] = v;
  }
}

// ----------------------------------------------------------------------------
// rho c dT/dt = PD conduction + exchange + source; prescribed nodes: dT/dt = 0.
void PdHeat::rhs(double t, const double* y, double* ydot) const { rhs_impl(t, y, ydot, true); }
void PdHeat::rhs_linear(const double* v, double* out) const { rhs_impl(0.0, v, out, false); }

void PdHeat::rhs_impl(double t, const double* y, double* ydot, bool affine) const {
  const int nx = grid_.nx, ny = grid_.ny;
  const bool yfast = sj_ == 1;
  const int ns = yfast ? nx : ny, nf = yfast ? ny : nx;
  const int nb = static_cast<int>(bonds_.size());
  const Bond* bonds = bonds_.data();
  const double inv_rc = 1.0 / rho_c_;
  // Threads only where a pass is worth it (~1 ms): on a loaded 2-core machine
  // a parallel region per small pass costs more than the pass itself.
  const bool par = static_cast<double>(grid_.size()) * nb > 2e6;
  const int nthreads = threads_ > 0 ? threads_ : omp_get_max_threads();
  // One node's rhs from its bond sum s (the node's intact bonds, in increasing k).
  auto finish = [&](long p, int r, int i, int j, double s) {
    const double Tp = y[p];
    if (mode_[r] == Mode::Convective) s -= beta_[r] * (affine ? Tp - Tenv_[r] : Tp);
    if (affine && source_) s += source_(xs_[i], ys_[j], t) * inv_rc;
    ydot[p] = s;
  };
  // Interior nodes whose every bond conducts (simple_) in blocks of kLanes consecutive nodes
  // along the fast direction (state index p, p + 1, ...): for each bond, kLanes contiguous loads
  // into kLanes sums kept in registers, so that the loop vectorises across nodes. Every node's sum
  // takes the same operations in the same order as the one-node loop below (0, + w_k y_k in k
  // order, - wsum T_p), so the result is the same bit for bit.
  constexpr int kLanes = 8;
#pragma omp parallel for schedule(static) if (par) num_threads(nthreads)
  for (int a = 0; a < ns; ++a) {
    for (int f = 0; f < nf;) {
      const int i0 = yfast ? a : f, j0 = yfast ? f : a;
      const long p0 = static_cast<long>(i0) * si_ + static_cast<long>(j0) * sj_;
      bool block = f + kLanes <= nf;
      for (int l = 0; block && l < kLanes; ++l) block = simple_[p0 + l] != 0;
      if (block) {
        double acc[kLanes] = {};
        for (int k = 0; k < nb; ++k) {
          const double w = bonds[k].w;
          const double* yk = y + p0 + bonds[k].doff;
          for (int l = 0; l < kLanes; ++l) acc[l] += w * yk[l];
        }
        for (int l = 0; l < kLanes; ++l) {
          const int i = yfast ? a : f + l, j = yfast ? f + l : a;
          const int r = region_[i];
          if (mode_[r] == Mode::Prescribed) {
            ydot[p0 + l] = 0.0;
            continue;
          }
          finish(p0 + l, r, i, j, acc[l] - wsum_[p0 + l] * y[p0 + l]);
        }
        f += kLanes;
        continue;
      }
      const int i = i0, j = j0;
      const long p = p0;
      ++f;
      const int r = region_[i];
      if (mode_[r] == Mode::Prescribed) {
        ydot[p] = 0.0;
        continue;
      }
      const double Tp = y[p];
      double s = 0;
      if (simple_[p]) {
        for (int k = 0; k < nb; ++k) s += bonds[k].w * y[p + bonds[k].doff];
        s -= wsum_[p] * Tp;
      } else if (two_way_) {
        // the node's intact heat bonds, by their bits (in increasing k: the order of bonds_)
        const std::uint32_t* nw = bond_words_.data() + grid_.index(i, j) * words_;
        for (std::size_t q = 0; q < words_; ++q) {
          std::uint32_t w = nw[q] & heat_mask_[q];
          while (w) {
            const int k = 32 * static_cast<int>(q) + __builtin_ctz(w);
            w &= w - 1;
            s += w_of_[k] * (y[p + doff_of_[k]] - Tp);
          }
        }
      } else {
        for (int k = 0; k < nb; ++k)
          if (conducts(i, j, bonds[k])) s += bonds[k].w * (y[p + bonds[k].doff] - Tp);
      }
      finish(p, r, i, j, s);
    }
  }
}

void PdHeat::apply_conduction(std::span<const double> T, std::span<double> out) const {
  PERITHERM_VERIFY(T.size() == grid_.size() && out.size() == grid_.size(), "apply_conduction sizes");
  for (int j = 0; j < grid_.ny; ++j)
    for (int i = 0; i < grid_.nx; ++i) {
      const std::size_t n = grid_.index(i, j);
      double s = 0;
      for (const auto& b : bonds_)
        if (conducts(i, j, b)) s += b.w * (T[grid_.index(i + b.di, j + b.dj)] - T[n]);
      out[n] = s * rho_c_;
    }
}

double PdHeat::jac_diag(long p, int i) const {
  const int r = region_[i];
  if (mode_[r] == Mode::Prescribed) return 0.0;
  return -wsum_[p] - (mode_[r] == Mode::Convective ? beta_[r] : 0.0);
}

void PdHeat::jacobi_setup(double gamma) {
  const std::size_t N = grid_.size();
  jdiag_inv_.resize(N);
  for (int i = 0; i < grid_.nx; ++i)
    for (int j = 0; j < grid_.ny; ++j) {
      const long p = to_state(i, j);
      jdiag_inv_[p] = 1.0 / (1.0 - gamma * jac_diag(p, i));
    }
}

void PdHeat::band_jacobian(void* Jm) const {
  SUNMatrix J = static_cast<SUNMatrix>(Jm);
  SUNMatZero(J);
  for (int i = 0; i < grid_.nx; ++i) {
    const int r = region_[i];
    if (mode_[r] == Mode::Prescribed) continue;
    for (int j = 0; j < grid_.ny; ++j) {
      const long p = to_state(i, j);
      SM_ELEMENT_B(J, p, p) += jac_diag(p, i);
      for (const auto& b : bonds_)
        if (conducts(i, j, b)) SM_ELEMENT_B(J, p, p + b.doff) += b.w;
    }
  }
}

// ----------------------------------------------------------------------------
void PdHeat::init_cvode(double t0) {
  const sunindextype N = static_cast<sunindextype>(grid_.size());
  cv_->mem = check_ptr(CVodeCreate(CV_BDF, cv_->ctx), "CVodeCreate", t0);
  void* mem = cv_->mem;
  check(CVodeSetErrHandlerFn(mem, &PdHeatCallbacks::err, this), "CVodeSetErrHandlerFn", t0, cv_->msg);
  check(CVodeInit(mem, &PdHeatCallbacks::rhs, t0, cv_->y), "CVodeInit", t0, cv_->msg);
  check(CVodeSetUserData(mem, this), "CVodeSetUserData", t0, cv_->msg);
  check(CVodeSStolerances(mem, rtol_, atol_), "CVodeSStolerances", t0, cv_->msg);
  check(CVodeSetMaxNumSteps(mem, max_steps_), "CVodeSetMaxNumSteps", t0, cv_->msg);
  long bw = 0;
  for (const auto& b : bonds_) bw = std::max(bw, std::labs(b.doff));
  bw = std::min<long>(bw, static_cast<long>(N) - 1);
  if (solver_name_ == "band") {
    cv_->A = check_ptr(SUNBandMatrix(N, bw, bw, cv_->ctx), "SUNBandMatrix", t0);
    cv_->ls = check_ptr(SUNLinSol_Band(cv_->y, cv_->A, cv_->ctx), "SUNLinSol_Band", t0);
    check(CVodeSetLinearSolver(mem, cv_->ls, cv_->A), "CVodeSetLinearSolver", t0, cv_->msg, true);
    check(CVodeSetJacFn(mem, &PdHeatCallbacks::jac), "CVodeSetJacFn", t0, cv_->msg, true);
  } else {
    cv_->ls = check_ptr(SUNLinSol_SPGMR(cv_->y, SUN_PREC_LEFT, krylov_dim_, cv_->ctx), "SUNLinSol_SPGMR", t0);
    check(CVodeSetLinearSolver(mem, cv_->ls, nullptr), "CVodeSetLinearSolver", t0, cv_->msg, true);
    check(CVodeSetJacTimes(mem, nullptr, &PdHeatCallbacks::jtimes), "CVodeSetJacTimes", t0, cv_->msg, true);
    if (solver_name_ == "spgmr_band") {
      const long w = std::min<long>(band_width_ > 0 ? band_width_ : stencil_.m, static_cast<long>(N) - 1);
      check(CVBandPrecInit(mem, N, w, w), "CVBandPrecInit", t0, cv_->msg, true);
    } else {
      check(CVodeSetPreconditioner(mem, &PdHeatCallbacks::psetup, &PdHeatCallbacks::psolve),
            "CVodeSetPreconditioner", t0, cv_->msg, true);
    }
  }
  initialised_ = true;
}

void PdHeat::harvest() {
  if (!initialised_) return;
  void* mem = cv_->mem;
  long v[kCounters] = {0};
  const double t = t_;
  check(CVodeGetNumSteps(mem, &v[0]), "CVodeGetNumSteps", t, cv_->msg);
  check(CVodeGetNumRhsEvals(mem, &v[1]), "CVodeGetNumRhsEvals", t, cv_->msg);
  check(CVodeGetNumLinIters(mem, &v[2]), "CVodeGetNumLinIters", t, cv_->msg, true);
  check(CVodeGetNumErrTestFails(mem, &v[3]), "CVodeGetNumErrTestFails", t, cv_->msg);
  check(CVodeGetNumNonlinSolvIters(mem, &v[4]), "CVodeGetNumNonlinSolvIters", t, cv_->msg);
  check(CVodeGetNumNonlinSolvConvFails(mem, &v[5]), "CVodeGetNumNonlinSolvConvFails", t, cv_->msg);
  check(CVodeGetNumLinSolvSetups(mem, &v[6]), "CVodeGetNumLinSolvSetups", t, cv_->msg);
  check(CVodeGetNumJacEvals(mem, &v[7]), "CVodeGetNumJacEvals", t, cv_->msg, true);
  check(CVodeGetNumPrecEvals(mem, &v[8]), "CVodeGetNumPrecEvals", t, cv_->msg, true);
  check(CVodeGetNumLinConvFails(mem, &v[9]), "CVodeGetNumLinConvFails", t, cv_->msg, true);
  check(CVodeGetNumJtimesEvals(mem, &v[10]), "CVodeGetNumJtimesEvals", t, cv_->msg, true);
  if (solver_name_ == "spgmr_band") check(CVBandPrecGetNumRhsEvals(mem, &v[11]), "CVBandPrecGetNumRhsEvals", t, cv_->msg, true);
  for (int c = 0; c < kCounters; ++c) totals_[kCounterNames[c]] += static_cast<double>(v[c]);
}

void PdHeat::reinit(double t0) {
  if (!initialised_) {
    init_cvode(t0);
  } else {
    harvest();
    check(CVodeReInit(cv_->mem, t0, cv_->y), "CVodeReInit", t0, cv_->msg);
  }
  ++reinits_;
}

// ----------------------------------------------------------------------------
void PdHeat::evaluate(const StepInfo& step, std::span<double> T) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (T.size() != grid_.size()) throw RunError("pd_heat: temperature array has the wrong size");
  const double t0 = t_, t1 = step.time, f0 = front_, f1 = step.front;
  if (t1 < t0 - 1e-12 * std::max(1.0, std::abs(t0)))
    throw RunError("pd_heat: step " + std::to_string(step.step) + " asks for time " + fmt_g(t1) +
                   " s, before the current time " + fmt_g(t0) + " s (time must not go backwards)");
  auto front_at = [&](double t) { return t1 > t0 ? f0 + (f1 - f0) * (t - t0) / (t1 - t0) : f1; };

  // Break points: times in (t0, t1) where a column of nodes changes region.
  std::vector<double> bp{t0};
  if (t1 > t0 && f1 != f0) {
    const double lo = std::min(f0, f1), hi = std::max(f0, f1);
    for (int i = 0; i < grid_.nx; ++i)
      for (double xb : {xs_[i], xs_[i] - gap_})
        if (xb > lo && xb < hi) bp.push_back(t0 + (xb - f0) / (f1 - f0) * (t1 - t0));
  }
  bp.push_back(t1);
  std::sort(bp.begin(), bp.end());
  const double tiny = 1e-13 * std::max({1.0, std::abs(t1)});
  std::vector<double> pts{bp.front()};
  for (double b : bp)
    if (b - pts.back() > tiny) pts.push_back(b);
  if (pts.size() == 1) pts.push_back(t1);  // no time advance: classify at f1 only
  // Two-way: the heat bonds follow the mechanical bonds as they are now (the
  // end of the previous step); a change is a discontinuity of the rhs.
  if (refresh_bonds()) need_init_ = true;
  if (restart_every_step_) need_init_ = true;

  std::vector<std::uint8_t> reg;
  for (std::size_t s = 0; s + 1 < pts.size(); ++s) {
    const double a = pts[s], b = std::max(pts[s + 1], a);
    classify(b > a ? front_at(0.5 * (a + b)) : f1, reg);
    if (reg != region_) {
      region_ = reg;
      apply_prescribed();
      need_init_ = true;
    }
    if (!(b > a)) continue;
    if (need_init_) {
      reinit(a);
      need_init_ = false;
    }
    check(CVodeSetStopTime(cv_->mem, b), "CVodeSetStopTime", a, cv_->msg);
    realtype tret = a;
    const int flag = CVode(cv_->mem, b, cv_->y, &tret, CV_NORMAL);
    check(flag, "CVode", tret, cv_->msg);
    if (std::abs(tret - b) > 1e-9 * std::max(1.0, std::abs(b)))
      throw RunError("pd_heat: CVode stopped at t = " + fmt_g(tret) + " s instead of " + fmt_g(b) + " s (flag " +
                     std::to_string(flag) + ")");
  }
  t_ = t1;
  front_ = f1;
  const double* y = N_VGetArrayPointer(cv_->y);
  for (int j = 0; j < grid_.ny; ++j)
    for (int i = 0; i < grid_.nx; ++i) {
      const double v = y[to_state(i, j)];
      if (!std::isfinite(v))
        throw RunError("pd_heat: non-finite temperature at node (" + std::to_string(i) + ", " + std::to_string(j) +
                       ") at t = " + fmt_g(t1) + " s");
      T[grid_.index(i, j)] = v;
    }
  seconds_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
}

std::map<std::string, double> PdHeat::statistics() const {
  std::map<std::string, double> out;
  // Totals of earlier CVODE runs plus the live counters of the current one.
  auto* self = const_cast<PdHeat*>(this);
  auto saved = totals_;
  self->harvest();
  for (const auto& [k, v] : totals_) out["cvode." + k] = v;
  self->totals_ = saved;
  out["cvode.reinits"] = static_cast<double>(reinits_);
  out["heat.seconds"] = seconds_;
  out["heat.time"] = t_;
  out["heat.kappa"] = kappa_;
  out["heat.calibration_ratio_continuum"] = continuum_calibration_ratio();
  out["heat.two_way"] = two_way_ ? 1.0 : 0.0;
  out["heat.bonds_per_node"] = static_cast<double>(bonds_.size());
  if (two_way_) out["heat.bonds_cut"] = static_cast<double>(heat_bonds_cut_);
  return out;
}

void PdHeat::save(CheckpointWriter& w) const {
  std::vector<double> T(grid_.size());
  const double* y = N_VGetArrayPointer(cv_->y);
  for (int j = 0; j < grid_.ny; ++j)
    for (int i = 0; i < grid_.nx; ++i) T[grid_.index(i, j)] = y[to_state(i, j)];
  w.write("temperature", T);
  const std::vector<double> tf{t_, front_};
  w.write("time_front", tf);
  auto all = statistics();
  std::vector<double> c;
  for (auto& n : kCounterNames) c.push_back(all["cvode." + std::string(n)]);
  c.push_back(static_cast<double>(reinits_));
  c.push_back(seconds_);
  w.write("counters", c);
  w.write_string("linear_solver", solver_name_);
}

void PdHeat::load(CheckpointReader& r) {
  const auto T = r.doubles("temperature");
  if (T.size() != grid_.size())
    throw RunError("pd_heat: checkpoint temperature has " + std::to_string(T.size()) + " values, the grid " +
                   std::to_string(grid_.size()));
  const auto tf = r.doubles("time_front");
  if (tf.size() != 2) throw RunError("pd_heat: checkpoint time_front must hold 2 values");
  double* y = N_VGetArrayPointer(cv_->y);
  for (int j = 0; j < grid_.ny; ++j)
    for (int i = 0; i < grid_.nx; ++i) y[to_state(i, j)] = T[grid_.index(i, j)];
  t_ = tf[0];
  front_ = tf[1];
  if (r.has("counters")) {
    const auto c = r.doubles("counters");
    if (c.size() == static_cast<std::size_t>(kCounters) + 2) {
      for (int k = 0; k < kCounters; ++k) totals_[kCounterNames[k]] = c[k];
      reinits_ = static_cast<long>(c[kCounters]);
      seconds_ = c[kCounters + 1];
    }
  }
  // Fresh CVODE: the next evaluate classifies the regions and re-initialises.
  if (initialised_) {
    CVodeFree(&cv_->mem);
    if (cv_->ls) SUNLinSolFree(cv_->ls);
    if (cv_->A) SUNMatDestroy(cv_->A);
    cv_->mem = nullptr, cv_->ls = nullptr, cv_->A = nullptr;
    initialised_ = false;
  }
  classify(front_, region_);
  need_init_ = true;
}

// ----------------------------------------------------------------------------
void register_thermal_pd_heat(Registry& reg) {
  reg.add_thermal(pd_heat_schema(), [](const Params& p, const Setup& s) { return std::make_unique<PdHeat>(p, s); });
  register_thermal_profile_command(reg);
}

}  // namespace peritherm::plugins
