#include "pmb_model.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "core/copy_threads.hpp"
#include "core/error.hpp"
#include "core/schema.hpp"

namespace peritherm::pmb {

Schema pmb_schema() {
  Schema s("pmb",
           "bond-based PMB thermo-mechanics, 2D plane stress (Eqs. 4-8, 12): conical micromodulus "
           "c = 36E/(pi delta^3), HHB partial volumes, thermal strain alpha_T (T_avg - T_ref)");
  s.add_choice("kernel", "conical", {"conical"},
               "micromodulus function: conical c (1 - |xi|/delta) of Eq. 7 (the only one implemented)");
  return s;
}

PmbModel::PmbModel(const Params& p, const Setup& s)
    : grid_(s.grid), stencil_(s.stencil), mat_(s.material), threads_(s.threads) {
  if (p.has("kernel") && p.string("kernel") != "conical") p.error("kernel", "only the conical kernel is implemented");
  if (s.backend != "cpu")
    s.log.warn("mechanics.pmb: backend '" + s.backend + "' has no pmb implementation here; using the CPU (OpenMP) kernel");
  init();
}

PmbModel::PmbModel(const Grid& g, const Stencil& st, const Material& mat, int threads)
    : grid_(g), stencil_(st), mat_(mat), threads_(threads) {
  init();
}

void PmbModel::init() {
  PERITHERM_VERIFY(std::abs(stencil_.dx - grid_.dx) <= 1e-9 * grid_.dx,
                   "pmb: stencil spacing (delta/m) differs from the grid spacing");
  const double delta = stencil_.horizon;
  c_ = mat_.micromodulus_c(delta);                                        // Eq. 8
  s0_ = mat_.critical_stretch(mat_.fracture_energy.reference(), delta);  // Eq. 10 at G0_ref
  alpha_ = mat_.thermal_expansion;
  const double dV = grid_.node_volume();
  const auto geom = bond_geometries(stencil_, c_, dV);
  const auto shift = bond_shifts(stencil_, grid_.nx);
  off_.clear();
  for (int k = 0; k < stencil_.force_count; ++k) off_.push_back({shift[k], geom[k]});
  stiffness_ = pmb::linear_bond_stiffness(stencil_, c_, dV);
  force_words_ = (stencil_.force_count + 31) / 32;
  const int rem = stencil_.force_count - 32 * (force_words_ - 1);
  last_mask_ = rem >= 32 ? 0xffffffffu : ((1u << rem) - 1u);
  row_partial_.assign(static_cast<std::size_t>(grid_.ny), 0.0);
}

void PmbModel::prepare(const RunState& state) {
  PERITHERM_VERIFY(&state.grid == &grid_ || (state.grid.nx == grid_.nx && state.grid.ny == grid_.ny),
                   "pmb: run state grid differs from the model's");
  prepare(state.fields.T, state.bonds, state.fields.fixed, state.reference_temperature);
}

void PmbModel::prepare(std::span<const double> T, const BondState& bonds, std::span<const std::uint8_t> fixed,
                       double T_ref) {
  const std::size_t N = grid_.size();
  PERITHERM_VERIFY(T.size() == N, "pmb: temperature field has the wrong size");
  PERITHERM_VERIFY(fixed.empty() || fixed.size() == N, "pmb: fixed mask has the wrong size");
  PERITHERM_VERIFY(bonds.words().size() == N * static_cast<std::size_t>(bonds.words_per_node()),
                   "pmb: bond state does not match the grid");
  // one pass on the threads, then the first bad node for the message (the serial pass with its throw:
  // 0.51 ms at 405,000 nodes on the 2-core VM, session 23, in every prepare of the cuda model as well,
  // which runs this one before each solve)
  const bool T_ok = finite_on_threads(T.data(), N);
  for (std::size_t n = 0; !T_ok && n < N; ++n)
    PERITHERM_VERIFY(std::isfinite(T[n]), "pmb: temperature is not finite at node " + std::to_string(n));
  T_ = T.data();
  bonds_ = &bonds;
  T_ref_ = T_ref;
  thermal_ = bond::Thermal::of(alpha_, T_ref);
  if (fixed.empty())
    fixed_.assign(N, 0);
  else
    fixed_.assign(fixed.begin(), fixed.end());
}

void PmbModel::check_prepared() const {
  PERITHERM_VERIFY(bonds_ != nullptr && T_ != nullptr, "pmb: prepare() was not called before use");
}

std::size_t PmbModel::free_dofs() const {
  std::size_t c = 0;
  for (auto f : fixed_) c += f ? 0 : 1;
  return 2 * c;
}

std::size_t PmbModel::active_bond_count() const {
  check_prepared();
  const std::size_t N = grid_.size();
  const int W = bonds_->words_per_node();
  const auto words = bonds_->words();
  std::size_t c = 0;
  for (std::size_t n = 0; n < N; ++n) {
    if (fixed_[n]) continue;
    for (int q = 0; q < force_words_; ++q) {
      std::uint32_t w = words[n * W + q];
      if (q == force_words_ - 1) w &= last_mask_;
      c += static_cast<std::size_t>(__builtin_popcount(w));
    }
  }
  return c;
}

static int thread_count(int t) { return t > 0 ? t : omp_get_max_threads(); }

double PmbModel::kernel(std::span<const double> u, std::span<const double> d, std::span<double> F, bool dot) {
  check_prepared();
  const std::size_t N = grid_.size();
  PERITHERM_VERIFY(u.size() == 2 * N && F.size() == 2 * N && (!dot || d.size() == 2 * N),
                   "pmb: vector sizes differ from 2N");
  const double* ux = u.data();
  const double* uy = ux + N;
  double* Fx = F.data();
  double* Fy = Fx + N;
  const double* dx_ = dot ? d.data() : nullptr;
  const double* T = T_;
  const bond::Thermal th = thermal_;
  const std::uint32_t* words = bonds_->words().data();
  const int W = bonds_->words_per_node();
  const int nw = force_words_;
  const std::uint32_t lastmask = last_mask_;
  const Off* off = off_.data();
  const std::uint8_t* fixed = fixed_.data();
  const int nx = grid_.nx, ny = grid_.ny;
  double* part = row_partial_.data();

#pragma omp parallel for schedule(static) num_threads(thread_count(threads_))
  for (int j = 0; j < ny; ++j) {
    double p = 0;
    for (int i = 0; i < nx; ++i) {
      const std::size_t n = static_cast<std::size_t>(j) * nx + i;
      if (fixed[n]) {
        Fx[n] = 0, Fy[n] = 0;
        continue;
      }
      const double uxn = ux[n], uyn = uy[n], Tn = T[n];
      double fx = 0, fy = 0;
      for_each_set_bond(words + n * W, nw, lastmask, [&](int k) {
        const Off& o = off[k];
        const std::size_t nb = static_cast<std::size_t>(static_cast<long long>(n) + o.shift);
        bond::add_bond_force<bond::Ieee>(o.g, ux[nb] - uxn, uy[nb] - uyn, Tn, T[nb], th, fx, fy);  // Eq. 12
      });
      Fx[n] = fx;
      Fy[n] = fy;
      if (dot) p += fx * dx_[n] + fy * dx_[n + N];
    }
    part[j] = p;
  }
  ++evaluations_;
  double s = 0;
  if (dot)
    for (int j = 0; j < ny; ++j) s += part[j];
  return s;
}

double PmbModel::dot_like_force(std::span<const double> a, std::span<const double> b) {
  const std::size_t N = grid_.size();
  PERITHERM_VERIFY(a.size() == 2 * N && b.size() == 2 * N, "pmb: vector sizes differ from 2N");
  const int nx = grid_.nx, ny = grid_.ny;
  double* part = row_partial_.data();
#pragma omp parallel for schedule(static) num_threads(thread_count(threads_))
  for (int j = 0; j < ny; ++j) {
    double p = 0;
    for (int i = 0; i < nx; ++i) {
      const std::size_t n = static_cast<std::size_t>(j) * nx + i;
      if (fixed_[n]) continue;
      p += a[n] * b[n] + a[n + N] * b[n + N];
    }
    part[j] = p;
  }
  double s = 0;
  for (int j = 0; j < ny; ++j) s += part[j];
  return s;
}

void PmbModel::force(std::span<const double> u, std::span<double> F) { kernel(u, {}, F, false); }

double PmbModel::force_dot(std::span<const double> u, std::span<const double> d, std::span<double> F) {
  return kernel(u, d, F, true);
}

double PmbModel::energy_density(std::span<const double> u, std::size_t n) const {
  check_prepared();
  const std::size_t N = grid_.size();
  const int W = bonds_->words_per_node();
  const auto words = bonds_->words();
  double e2 = 0;
  for (int k = 0; k < stencil_.force_count; ++k) {
    if (!((words[n * W + (k >> 5)] >> (k & 31)) & 1u)) continue;
    const Off& o = off_[k];
    const std::size_t nb = static_cast<std::size_t>(static_cast<long long>(n) + o.shift);
    const double e = bond::mechanical_stretch(o.g, u[nb] - u[n], u[nb + N] - u[n + N], T_[n], T_[nb], thermal_);
    e2 += bond::half_bond_energy(o.g, e);
  }
  return e2;
}

double PmbModel::energy(std::span<const double> u) {
  check_prepared();
  const std::size_t N = grid_.size();
  PERITHERM_VERIFY(u.size() == 2 * N, "pmb: u has the wrong size");
  const int nx = grid_.nx, ny = grid_.ny;
  const double dV = grid_.node_volume();
  double* part = row_partial_.data();
  // Every node, fixed or not: a bond between a fixed and a free node must be
  // counted from both ends for dW/du = -F dV to hold on the free dofs.
#pragma omp parallel for schedule(static) num_threads(thread_count(threads_))
  for (int j = 0; j < ny; ++j) {
    double p = 0;
    for (int i = 0; i < nx; ++i) p += energy_density(u, static_cast<std::size_t>(j) * nx + i);
    part[j] = p * dV;
  }
  double s = 0;
  for (int j = 0; j < ny; ++j) s += part[j];
  return s;
}

void PmbModel::thermal_expansion_guess(std::span<double> u) {
  check_prepared();
  const std::size_t N = grid_.size();
  PERITHERM_VERIFY(u.size() == 2 * N, "pmb: u has the wrong size");
  const int nx = grid_.nx, ny = grid_.ny;
  const double dx = grid_.dx;
  auto th = [&](std::size_t n) { return alpha_ * (T_[n] - T_ref_); };  // thermal strain
  // u_x: integrate the thermal strain along x, leftwards from the fixed
  // (inactive) region at the right; a row with no fixed node is anchored at its
  // right-most node. Trapezoidal rule between nodes.
  for (int j = 0; j < ny; ++j) {
    double ux = 0;
    for (int i = nx - 1; i >= 0; --i) {
      const std::size_t n = grid_.index(i, j);
      if (fixed_[n] || i == nx - 1)
        ux = 0;
      else
        ux -= dx * 0.5 * (th(n) + th(n + 1));
      u[n] = fixed_[n] ? 0.0 : ux;
    }
  }
  // u_y: integrate across y from the centre line y = 0 (the plate's symmetry
  // line), with the thermal strain at y = 0 interpolated between the two
  // nodes that bracket it (clamped to the grid when 0 lies outside).
  int jb = static_cast<int>(std::floor(-grid_.y0 / dx - 0.5));  // node just below y = 0
  for (int i = 0; i < nx; ++i) {
    auto thy = [&](int j) { return th(grid_.index(i, std::clamp(j, 0, ny - 1))); };
    const double yb = grid_.y(jb);
    const double t = (0.0 - yb) / dx;
    const double th0 = (1 - t) * thy(jb) + t * thy(jb + 1);
    // upwards
    double uy = 0, yprev = 0, thprev = th0;
    for (int j = std::max(jb, 0); j < ny; ++j) {
      const double yj = grid_.y(j);
      if (yj < 0) continue;
      uy += (yj - yprev) * 0.5 * (thprev + thy(j));
      yprev = yj, thprev = thy(j);
      const std::size_t n = grid_.index(i, j);
      u[n + N] = fixed_[n] ? 0.0 : uy;
    }
    uy = 0, yprev = 0, thprev = th0;
    for (int j = std::min(jb, ny - 1); j >= 0; --j) {
      const double yj = grid_.y(j);
      if (yj >= 0) continue;
      uy += (yj - yprev) * 0.5 * (thprev + thy(j));
      yprev = yj, thprev = thy(j);
      const std::size_t n = grid_.index(i, j);
      u[n + N] = fixed_[n] ? 0.0 : uy;
    }
  }
}

bond::Geometry<double> bond_geometry(const StencilOffset& o, double c, double dV) {
  bond::Geometry<double> g;
  g.xx = o.xi_x, g.xy = o.xi_y;
  g.len = o.length;
  g.inv_len = 1.0 / o.length;
  g.coef = bond::coefficient(c, o.micromodulus, o.volume_factor, dV);  // Eq. 7 factor, HHB, Delta V_j of Eq. 12
  return g;
}

std::vector<bond::Geometry<double>> bond_geometries(const Stencil& st, double c, double dV) {
  std::vector<bond::Geometry<double>> g;
  g.reserve(static_cast<std::size_t>(st.force_count));
  for (int k = 0; k < st.force_count; ++k) g.push_back(bond_geometry(st.offsets[k], c, dV));
  return g;
}

std::vector<long long> bond_shifts(const Stencil& st, int nx) {
  std::vector<long long> s(static_cast<std::size_t>(st.force_count));
  for (int k = 0; k < st.force_count; ++k) s[k] = static_cast<long long>(st.offsets[k].dj) * nx + st.offsets[k].di;
  return s;
}

LinearBondStiffness linear_bond_stiffness(const Stencil& st, double c, double dV) {
  const int nk = st.force_count;
  LinearBondStiffness s;
  s.xx.resize(nk), s.xy.resize(nk), s.yy.resize(nk);
  for (int k = 0; k < nk; ++k) {
    const bond::Stiffness b = bond::linear_stiffness(bond_geometry(st.offsets[k], c, dV));
    s.xx[k] = b.xx, s.xy[k] = b.xy, s.yy[k] = b.yy;
  }
  return s;
}

double det_dot(std::span<const double> a, std::span<const double> b) {
  PERITHERM_VERIFY(a.size() == b.size(), "det_dot: sizes differ");
  constexpr std::size_t B = 8192;
  const std::size_t n = a.size(), nb = (n + B - 1) / B;
  std::vector<double> part(nb, 0.0);
#pragma omp parallel for schedule(static) if (nb > 4)
  for (std::size_t q = 0; q < nb; ++q) {
    double s = 0;
    const std::size_t e = std::min(n, (q + 1) * B);
    for (std::size_t i = q * B; i < e; ++i) s += a[i] * b[i];
    part[q] = s;
  }
  double s = 0;
  for (double p : part) s += p;
  return s;
}

}  // namespace peritherm::pmb
