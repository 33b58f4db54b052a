#pragma once
// Turns a displacement field rigidly: u <- u + (R(theta) - 1)(X + u - c), the nodes' current
// positions X + u rotated by theta about the plate's centre c. PMB forces turn with the body, so a
// solution turned this way is still a solution; the reference-configuration K of linear_pcg
// cannot follow the rotation (the large-displacement state of a plate with no fixed node).
#include <cmath>
#include <vector>

#include "grid/grid.hpp"

namespace peritherm_test {

inline void turn_rigidly(const peritherm::Grid& g, std::vector<double>& u, double theta) {
  const std::size_t N = g.size();
  const double xc = g.x0 + 0.5 * g.length(), yc = g.y0 + 0.5 * g.ny * g.dx;
  for (std::size_t n = 0; n < N; ++n) {
    const double X = g.xn(n) + u[n] - xc, Y = g.yn(n) + u[n + N] - yc;
    u[n] += (std::cos(theta) - 1) * X - std::sin(theta) * Y;
    u[n + N] += std::sin(theta) * X + (std::cos(theta) - 1) * Y;
  }
}

}  // namespace peritherm_test
