#pragma once
// Synthetic damage fields for the crack-analysis tests: a real grid, stencil
// and bond store, with bonds cut along a polyline (only bonds near each
// segment are tested, so cutting a long curve is cheap), then Eq. 11 damage.
#include <cmath>
#include <memory>
#include <vector>

#include "grid/grid.hpp"

namespace crack_test {

using namespace peritherm;

struct Plate {
  Grid g;
  Stencil s;
  std::unique_ptr<BondState> b;  // points at g and s: Plate must not move after init
  std::vector<double> damage;
  // Plate [0, L] x [-w/2, w/2], horizon delta, m = 6 (the paper's ratio).
  void init(double L, double w, double delta, int m = 6) {
    s = Stencil::build(delta, m);
    g = Grid::rectangle(L, w, delta / m, 0.0, -w / 2);
    b = std::make_unique<BondState>(g, s);
    damage.assign(g.size(), 0.0);
  }
  void update_damage() { compute_damage(g, s, *b, damage); }
};

inline bool segments_cross(double px, double py, double qx, double qy, double ax, double ay, double bx, double by) {
  auto orient = [](double ax, double ay, double bx, double by, double cx, double cy) {
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
  };
  const double d1 = orient(ax, ay, bx, by, px, py), d2 = orient(ax, ay, bx, by, qx, qy);
  const double d3 = orient(px, py, qx, qy, ax, ay), d4 = orient(px, py, qx, qy, bx, by);
  return ((d1 > 0) != (d2 > 0) || d1 == 0 || d2 == 0) && ((d3 > 0) != (d4 > 0) || d3 == 0 || d4 == 0) &&
         !(d1 == 0 && d2 == 0);
}

inline void cut_segment(Plate& p, double ax, double ay, double bx, double by) {
  const Grid& g = p.g;
  const double r = p.s.horizon + 2 * g.dx;
  const int i0 = std::max(0, static_cast<int>((std::min(ax, bx) - r - g.x0) / g.dx));
  const int i1 = std::min(g.nx - 1, static_cast<int>((std::max(ax, bx) + r - g.x0) / g.dx));
  const int j0 = std::max(0, static_cast<int>((std::min(ay, by) - r - g.y0) / g.dx));
  const int j1 = std::min(g.ny - 1, static_cast<int>((std::max(ay, by) + r - g.y0) / g.dx));
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      const std::size_t n = g.index(i, j);
      const double px = g.x(i), py = g.y(j);
      for (int k = 0; k < p.s.size(); ++k) {
        if (!p.b->intact(n, k)) continue;
        const auto& o = p.s.offsets[k];
        if (segments_cross(px, py, px + o.xi_x, py + o.xi_y, ax, ay, bx, by)) p.b->break_bond(n, k);
      }
    }
}

// The tests' pre-crack: a horizontal 1 mm notch from the left edge at height y.
inline void notch(Plate& p, double y) { cut_segment(p, 0.0, y, 1e-3, y); }

inline void cut_polyline(Plate& p, const std::vector<double>& x, const std::vector<double>& y) {
  for (std::size_t k = 1; k < x.size(); ++k) cut_segment(p, x[k - 1], y[k - 1], x[k], y[k]);
}

// y = y_off + A sin(2 pi (x - x_start) / lambda) for x in [x_start, x_end], step h.
inline void cut_sine(Plate& p, double x_start, double x_end, double A, double lambda, double y_off, double h) {
  std::vector<double> x, y;
  for (double xx = x_start; xx <= x_end + 1e-12; xx += h) {
    x.push_back(xx);
    y.push_back(y_off + A * std::sin(2 * M_PI * (xx - x_start) / lambda));
  }
  cut_polyline(p, x, y);
}

}  // namespace crack_test
