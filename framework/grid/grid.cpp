#include "grid/grid.hpp"

#include <atomic>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"

namespace peritherm {

Grid Grid::rectangle(double length, double width, double dx, double x0, double y0) {
  PERITHERM_VERIFY(dx > 0 && length > 0 && width > 0, "grid needs positive sizes");
  Grid g;
  g.dx = dx;
  g.nx = static_cast<int>(std::lround(length / dx));
  g.ny = static_cast<int>(std::lround(width / dx));
  g.x0 = x0;
  g.y0 = y0;
  PERITHERM_VERIFY(g.nx >= 1 && g.ny >= 1, "grid has no nodes");
  return g;
}

Stencil Stencil::build(double horizon, int m) {
  PERITHERM_VERIFY(horizon > 0 && m >= 1, "stencil needs horizon > 0 and m >= 1");
  Stencil s;
  s.horizon = horizon;
  s.m = m;
  s.dx = horizon / m;
  const double dx = s.dx;
  const int r = m + 1;
  for (int dj = -r; dj <= r; ++dj) {
    for (int di = -r; di <= r; ++di) {
      if (di == 0 && dj == 0) continue;
      const double len = dx * std::sqrt(double(di * di + dj * dj));
      if (len > horizon + 0.5 * dx + 1e-12 * dx) continue;
      StencilOffset o;
      o.di = di, o.dj = dj;
      o.xi_x = di * dx, o.xi_y = dj * dx;
      o.length = len;
      o.micromodulus = std::max(0.0, 1.0 - len / horizon);  // Eq. 7, g = 0 for |xi| >= delta
      if (len <= horizon - 0.5 * dx)
        o.volume_factor = 1.0;  // HHB: fully inside
      else
        o.volume_factor = std::clamp((horizon + 0.5 * dx - len) / dx, 0.0, 1.0);
      s.offsets.push_back(o);
    }
  }
  // Force-carrying first; within each group by (length, dj, di) for locality.
  std::stable_sort(s.offsets.begin(), s.offsets.end(), [](const StencilOffset& a, const StencilOffset& b) {
    bool fa = a.micromodulus > 0, fb = b.micromodulus > 0;
    if (fa != fb) return fa;
    if (a.dj != b.dj) return a.dj < b.dj;
    return a.di < b.di;
  });
  s.force_count = 0;
  for (const auto& o : s.offsets) s.force_count += (o.micromodulus > 0) ? 1 : 0;
  for (std::size_t k = 0; k < s.offsets.size(); ++k)
    for (std::size_t q = 0; q < s.offsets.size(); ++q)
      if (s.offsets[q].di == -s.offsets[k].di && s.offsets[q].dj == -s.offsets[k].dj)
        s.offsets[k].opposite = static_cast<int>(q);
  return s;
}

// Versions are drawn from one counter of the process, so that no two states
// (nor two moments of one state) share one unless one is a copy of the other.
void BondState::touch() {
  static std::atomic<std::uint64_t> counter{0};
  version_ = ++counter;
}

BondState::BondState(const Grid& g, const Stencil& s) : grid_(&g), stencil_(&s), w_(s.words_per_node()) {
  touch();
  bits_.assign(g.size() * w_, 0u);
#pragma omp parallel for schedule(static)  // each node writes its own words only
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const std::size_t n = g.index(i, j);
      for (int k = 0; k < s.size(); ++k) {
        const int ii = i + s.offsets[k].di, jj = j + s.offsets[k].dj;
        if (ii >= 0 && ii < g.nx && jj >= 0 && jj < g.ny) bits_[n * w_ + (k >> 5)] |= (1u << (k & 31));
      }
    }
}

std::size_t BondState::neighbour(std::size_t n, int k) const {
  const auto& o = stencil_->offsets[k];
  return static_cast<std::size_t>(static_cast<long long>(n) + static_cast<long long>(o.dj) * grid_->nx + o.di);
}

bool BondState::break_bond(std::size_t n, int k) {
  if (!intact(n, k)) return false;
  touch();
  bits_[n * w_ + (k >> 5)] &= ~(1u << (k & 31));
  const std::size_t nb = neighbour(n, k);
  const int kb = stencil_->offsets[k].opposite;
  bits_[nb * w_ + (kb >> 5)] &= ~(1u << (kb & 31));
  return true;
}

std::size_t BondState::count_intact() const {
  std::size_t c = 0;
  for (auto w : bits_) c += static_cast<std::size_t>(__builtin_popcount(w));
  return c;
}

void compute_damage(const Grid& g, const Stencil& s, const BondState& b, std::span<double> damage) {
  PERITHERM_VERIFY(damage.size() == g.size(), "damage array size");
  const int K = s.force_count;
  std::vector<int> di(K), dj(K);
  std::vector<double> vf(K);
  for (int k = 0; k < K; ++k) di[k] = s.offsets[k].di, dj[k] = s.offsets[k].dj, vf[k] = s.offsets[k].volume_factor;
  const std::uint32_t* words = b.words().data();
  const std::size_t W = static_cast<std::size_t>(b.words_per_node());
#pragma omp parallel for schedule(static)
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const std::size_t n = g.index(i, j);
      damage[n] = node_damage(i, j, g.nx, g.ny, K, di.data(), dj.data(), vf.data(), words + n * W);  // Eq. 11
    }
}

// Does bond p-q cross the pre-crack a-b? A node lying on the crack line (to
// round-off) counts as being on the crack's left (positive) side: every bond
// then has its two ends on definite sides, so a node on the line keeps the
// bonds to its own side instead of being left with only bonds along the crack
// (which would leave it a loose, singular mode). A crack end point counts when
// it lies on the bond segment itself, not merely on the bond's extended line.
bool bond_crosses_segment(double px, double py, double qx, double qy, double ax, double ay, double bx, double by) {
  auto orient = [](double ax, double ay, double bx, double by, double cx, double cy) {
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
  };
  const double lab = std::hypot(bx - ax, by - ay), lpq = std::hypot(qx - px, qy - py);
  const double tol = 1e-9 * lab * lpq;
  auto side = [&](double d) { return d >= -tol; };  // on the line -> positive side
  const double d1 = orient(ax, ay, bx, by, px, py), d2 = orient(ax, ay, bx, by, qx, qy);
  const double d3 = orient(px, py, qx, qy, ax, ay), d4 = orient(px, py, qx, qy, bx, by);
  auto within = [](double px, double py, double qx, double qy, double rx, double ry) {
    return std::min(px, qx) <= rx && rx <= std::max(px, qx) && std::min(py, qy) <= ry && ry <= std::max(py, qy);
  };
  const bool ab_splits_pq = side(d1) != side(d2);
  const bool z3 = std::abs(d3) <= tol, z4 = std::abs(d4) <= tol;
  const bool pq_splits_ab = (!z3 && !z4 && (d3 > 0) != (d4 > 0)) || (z3 && within(px, py, qx, qy, ax, ay)) ||
                            (z4 && within(px, py, qx, qy, bx, by));
  return ab_splits_pq && pq_splits_ab;
}

std::size_t cut_bonds_crossing(const Grid& g, const Stencil& s, BondState& b, double ax, double ay,
                               double bx, double by) {
  // A crossing point lies on both segments, so a node whose bond crosses lies within its bond's
  // length of the pre-crack's bounding box. The nodes outside that box (widened by the longest bond,
  // plus a margin far above the crossing test's tolerance of 1e-9 relative) are skipped: the same
  // bonds break, in the same order (increasing n, then k). Session 24: the whole-grid scan took
  // 0.9 s of the 1.2-1.5 s set-up at 405,000 nodes.
  double reach = 0;
  for (const auto& o : s.offsets) reach = std::max(reach, o.length);
  reach = reach * (1 + 1e-6) + 2 * g.dx;
  const int i0 = std::max(0, static_cast<int>(std::floor((std::min(ax, bx) - reach - g.x0) / g.dx)));
  const int i1 = std::min(g.nx - 1, static_cast<int>(std::ceil((std::max(ax, bx) + reach - g.x0) / g.dx)));
  const int j0 = std::max(0, static_cast<int>(std::floor((std::min(ay, by) - reach - g.y0) / g.dx)));
  const int j1 = std::min(g.ny - 1, static_cast<int>(std::ceil((std::max(ay, by) + reach - g.y0) / g.dx)));
  std::size_t cut = 0;
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const std::size_t n = g.index(i, j);
      const double px = g.xn(n), py = g.yn(n);
      for (int k = 0; k < s.size(); ++k) {
        if (!b.intact(n, k)) continue;
        const auto& o = s.offsets[k];
        if (bond_crosses_segment(px, py, px + o.xi_x, py + o.xi_y, ax, ay, bx, by)) cut += b.break_bond(n, k);
      }
    }
  return cut;
}

}  // namespace peritherm
