// Crack-path extraction and classification; see crack_analysis.hpp for the
// steps and docs/analysis.md for the thresholds.
#include "crack_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "core/error.hpp"

namespace peritherm::crack {

CrackOptions CrackOptions::for_plate(const Grid& g, double horizon, double notch_length) {
  CrackOptions o;
  o.horizon = horizon;
  o.notch_tip_x = g.x0 + notch_length;
  o.x_min = g.x0 + notch_length + horizon;
  return o;
}

double Polyline::length() const {
  double s = 0;
  for (std::size_t k = 1; k < x.size(); ++k) s += std::hypot(x[k] - x[k - 1], y[k] - y[k - 1]);
  return s;
}

namespace {

void check(const Grid& g, std::span<const double> damage, double threshold) {
  if (damage.size() != g.size())
    throw RunError("crack analysis: damage field has " + std::to_string(damage.size()) + " values, grid has " +
                   std::to_string(g.size()) + " nodes");
  if (!(threshold > 0 && threshold <= 1))
    throw RunError("crack analysis: damage threshold must be in (0, 1], got " + std::to_string(threshold));
  for (std::size_t n = 0; n < damage.size(); ++n)
    if (!std::isfinite(damage[n]))
      throw RunError("crack analysis: non-finite damage at node " + std::to_string(n));
}

// Runs of D >= threshold in column i: appended to out.
void column_runs(const Grid& g, std::span<const double> D, int i, double thr, std::vector<Cluster>& out) {
  int j = 0;
  while (j < g.ny) {
    if (D[g.index(i, j)] < thr) {
      ++j;
      continue;
    }
    Cluster c;
    c.column = i;
    c.j_lo = j;
    c.x = g.x(i);
    double wy = 0;
    while (j < g.ny && D[g.index(i, j)] >= thr) {
      const double d = D[g.index(i, j)];
      c.weight += d;
      wy += d * g.y(j);
      ++j;
    }
    c.j_hi = j - 1;
    c.y = wy / c.weight;
    out.push_back(c);
  }
}

struct UnionFind {
  std::vector<int> p;
  explicit UnionFind(std::size_t n) : p(n) { std::iota(p.begin(), p.end(), 0); }
  int find(int a) {
    while (p[a] != a) a = p[a] = p[p[a]];
    return a;
  }
  void unite(int a, int b) { p[find(a)] = find(b); }
};

double median(std::vector<double> v) {
  if (v.empty()) return nan;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

Tip find_tip(const Grid& g, std::span<const double> D, double thr) {
  // The tip is the rightmost column of the largest 8-connected set of damaged
  // nodes (the crack grown from the notch, branches included): an isolated
  // damaged node or a separate spurious crack ahead of it does not move it.
  check(g, D, thr);
  Tip t;
  const std::size_t N = g.size();
  UnionFind uf(N);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int n = static_cast<int>(g.index(i, j));
      if (D[n] < thr) continue;
      ++t.damaged_nodes;
      // neighbours already visited: (i-1, j), (i-1, j-1), (i, j-1), (i+1, j-1)
      const int nb[4][2] = {{i - 1, j}, {i - 1, j - 1}, {i, j - 1}, {i + 1, j - 1}};
      for (const auto& q : nb)
        if (q[0] >= 0 && q[0] < g.nx && q[1] >= 0 && D[g.index(q[0], q[1])] >= thr)
          uf.unite(n, static_cast<int>(g.index(q[0], q[1])));
    }
  if (t.damaged_nodes == 0) return t;
  std::vector<int> count(N, 0);
  int root = -1;  // the largest set; the first found on a tie (deterministic)
  for (std::size_t n = 0; n < N; ++n)
    if (D[n] >= thr) ++count[uf.find(static_cast<int>(n))];
  for (std::size_t n = 0; n < N; ++n)
    if (count[n] > (root < 0 ? 0 : count[root])) root = static_cast<int>(n);
  int imax = -1;
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const int n = static_cast<int>(g.index(i, j));
      if (D[n] >= thr && uf.find(n) == root) imax = std::max(imax, i);
    }
  std::vector<Cluster> runs;
  column_runs(g, D, imax, thr, runs);
  const Cluster* best = nullptr;  // the run of column imax that belongs to the crack
  for (const Cluster& c : runs)
    for (int j = c.j_lo; j <= c.j_hi && !best; ++j)
      if (uf.find(static_cast<int>(g.index(imax, j))) == root) best = &c;
  t.found = true;
  t.x = g.x(imax);
  t.y = best->y;
  return t;
}

Oscillation measure_oscillation(std::span<const double> x, std::span<const double> y, double a_thr) {
  Oscillation o;
  const std::size_t n = std::min(x.size(), y.size());
  if (n == 0) return o;
  o.mean = std::accumulate(y.begin(), y.begin() + n, 0.0) / static_cast<double>(n);
  std::vector<double> r(n);
  for (std::size_t k = 0; k < n; ++k) r[k] = y[k] - o.mean;
  o.deviation = 0.5 * (*std::max_element(r.begin(), r.end()) - *std::min_element(r.begin(), r.end()));
  if (n < 2) return o;

  // Hysteresis half-waves (band h = a_thr / 2): a flip from + to - happens
  // when r < -h, and its zero crossing is the last sign change before it.
  const double h = 0.5 * a_thr;
  struct Seg {
    int sign = 0;
    double ext = 0;
    bool has_before = false, has_after = false;
  };
  std::vector<Seg> segs;
  std::vector<double> ups, downs;
  int state = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const int want = r[k] > h ? 1 : (r[k] < -h ? -1 : 0);
    if (want != 0 && want != state) {
      if (state != 0) {
        // zero crossing between q and q+1, searching back from k
        std::size_t q = k - 1;
        while (q > 0 && !((r[q] >= 0) != (r[q + 1] >= 0))) --q;
        double xc;
        if ((r[q] >= 0) != (r[q + 1] >= 0)) {
          const double t = r[q] / (r[q] - r[q + 1]);
          xc = x[q] + t * (x[q + 1] - x[q]);
        } else {
          xc = x[k];
        }
        (want > 0 ? ups : downs).push_back(xc);
        ++o.crossings;
        segs.back().has_after = true;
      }
      Seg s;
      s.sign = want;
      s.has_before = state != 0;
      segs.push_back(s);
      state = want;
    }
    if (state != 0) {
      Seg& s = segs.back();
      s.ext = s.sign > 0 ? std::max(s.ext, r[k]) : std::min(s.ext, r[k]);
    }
  }
  std::vector<double> complete, all;
  for (const Seg& s : segs) {
    const double a = std::abs(s.ext);
    if (a >= a_thr) ++o.half_waves;
    all.push_back(a);
    if (s.has_before && s.has_after) complete.push_back(a);
  }
  o.amplitude = complete.empty() ? median(all) : median(complete);
  // Wavelength: crossings of the same direction are one wavelength apart,
  // which cancels any offset of the mean line (an offset shifts up- and
  // down-crossings in opposite directions).
  double num = 0;
  int cnt = 0;
  if (ups.size() >= 2) {
    num += ups.back() - ups.front();
    cnt += static_cast<int>(ups.size()) - 1;
  }
  if (downs.size() >= 2) {
    num += downs.back() - downs.front();
    cnt += static_cast<int>(downs.size()) - 1;
  }
  if (cnt > 0)
    o.wavelength = num / cnt;
  else if (ups.size() + downs.size() == 2)
    o.wavelength = 2 * std::abs((ups.empty() ? 0.0 : ups[0]) - (downs.empty() ? 0.0 : downs[0]));
  return o;
}

CrackPath analyse_damage(const Grid& g, std::span<const double> D, const CrackOptions& opt) {
  check(g, D, opt.threshold);
  if (!(opt.horizon > 0)) throw RunError("crack analysis: horizon must be > 0");
  if (opt.gap_columns < 0 || opt.link_cells < 0) throw RunError("crack analysis: gap_columns and link_cells must be >= 0");
  const double delta = opt.horizon, dx = g.dx;
  CrackPath out;
  out.amplitude_threshold =
      std::max(opt.straight_amplitude_horizons * delta, opt.straight_amplitude_fraction * g.width());

  // 1. clusters per column
  std::vector<int> col_begin(g.nx + 1, 0);
  std::vector<Cluster>& C = out.clusters;
  for (int i = 0; i < g.nx; ++i) {
    col_begin[i] = static_cast<int>(C.size());
    if (g.x(i) >= opt.x_min) column_runs(g, D, i, opt.threshold, C);
  }
  col_begin[g.nx] = static_cast<int>(C.size());
  for (double d : D)
    if (d >= opt.threshold) ++out.damaged_nodes;

  // 2. links (c -> later column), 3. pieces
  const int nc = static_cast<int>(C.size());
  std::vector<std::vector<int>> pred(nc);
  UnionFind uf(nc);
  for (int a = 0; a < nc; ++a) {
    const int i = C[a].column;
    for (int i2 = i + 1; i2 <= std::min(g.nx - 1, i + 1 + opt.gap_columns); ++i2)
      for (int b = col_begin[i2]; b < col_begin[i2 + 1]; ++b)
        if (C[a].j_lo - opt.link_cells <= C[b].j_hi && C[b].j_lo - opt.link_cells <= C[a].j_hi) {
          pred[b].push_back(a);
          uf.unite(a, b);
        }
  }
  {
    std::vector<int> lo(nc, g.nx), hi(nc, -1);
    for (int a = 0; a < nc; ++a) {
      const int r = uf.find(a);
      lo[r] = std::min(lo[r], C[a].column);
      hi[r] = std::max(hi[r], C[a].column);
    }
    for (int a = 0; a < nc; ++a) {
      const int r = uf.find(a);
      if ((hi[r] - lo[r] + 1) * dx >= opt.min_piece_horizons * delta) C[a].piece = r;
    }
  }

  // tip and advance
  int tip_c = -1;
  for (int a = 0; a < nc; ++a)
    if (C[a].piece >= 0 && (tip_c < 0 || C[a].column > C[tip_c].column ||
                            (C[a].column == C[tip_c].column && C[a].weight > C[tip_c].weight)))
      tip_c = a;
  if (tip_c >= 0) {
    out.tip_x = C[tip_c].x;
    out.tip_y = C[tip_c].y;
    out.tip_advance = out.tip_x - opt.notch_tip_x;
  } else {
    const Tip t = find_tip(g, D, opt.threshold);
    out.tip_x = t.x;
    out.tip_y = t.y;
  }

  // 4. chains: DP over the DAG (clusters are in column order), greedy removal
  std::vector<char> used(nc, 0);
  const double min_len = opt.min_piece_horizons * delta;
  for (int round = 0; round < 64; ++round) {
    std::vector<double> best(nc, -1);
    std::vector<int> from(nc, -1);  // predecessor on the chain; a used one is the junction
    int arg = -1;
    for (int b = 0; b < nc; ++b) {
      if (used[b] || C[b].piece < 0) continue;
      best[b] = 0;
      for (int a : pred[b]) {
        if (C[a].piece < 0) continue;
        // arc length plus a small bonus per cluster, so that a chain never
        // skips a column it could visit (a skip would leave that column's
        // cluster behind as a spurious parallel "branch")
        const double step = std::hypot(C[b].x - C[a].x, C[b].y - C[a].y) + 0.01 * dx;
        const double base = used[a] ? 0.0 : best[a];
        if (base + step > best[b]) {
          best[b] = base + step;
          from[b] = a;
        }
      }
      if (arg < 0 || best[b] > best[arg]) arg = b;
    }
    if (arg < 0 || best[arg] < min_len) break;
    std::vector<int> chain;
    for (int c = arg; c >= 0; c = used[c] ? -1 : from[c]) chain.push_back(c);
    std::reverse(chain.begin(), chain.end());
    Polyline p;
    for (int c : chain) {
      p.x.push_back(C[c].x);
      p.y.push_back(C[c].y);
    }
    for (int c : chain) used[c] = 1;
    out.chains.push_back(std::move(p));
  }
  if (!out.chains.empty()) out.main = out.chains.front();

  // 5. branches: count kept clusters per column
  std::vector<int> count(g.nx, 0);
  int maxcount = 0;
  for (const Cluster& c : C)
    if (c.piece >= 0) maxcount = std::max(maxcount, ++count[c.column]);
  out.branches = maxcount > 0 ? 1 : 0;
  for (int k = maxcount; k >= 2; --k) {
    int run = 0, longest = 0;
    for (int i = 0; i < g.nx; ++i) {
      run = count[i] >= k ? run + 1 : 0;
      longest = std::max(longest, run);
    }
    if (longest * dx >= opt.branch_length_horizons * delta) {
      out.branches = k;
      break;
    }
  }
  if (!out.main.x.empty()) {
    int single = 0;
    for (double x : out.main.x) {
      const int i = static_cast<int>(std::lround((x - g.x0) / dx - 0.5));
      if (count[std::clamp(i, 0, g.nx - 1)] == 1) ++single;
    }
    out.single_fraction = static_cast<double>(single) / static_cast<double>(out.main.x.size());
  }

  // 6. oscillation of the main path
  const Oscillation osc = measure_oscillation(out.main.x, out.main.y, out.amplitude_threshold);
  out.mean_y = osc.mean;
  out.deviation = osc.deviation;
  out.half_waves = osc.half_waves;
  out.crossings = osc.crossings;
  out.wavelength = osc.wavelength;
  out.amplitude = osc.amplitude;

  // 7. type
  const int need_half_waves = static_cast<int>(std::ceil(2 * opt.min_wavelengths - 1e-9));
  if (tip_c < 0 || out.main.x.empty() || out.tip_advance < opt.min_advance_horizons * delta)
    out.type = "none";
  else if (out.branches >= 2)
    out.type = "branched";
  else if (!(out.deviation >= out.amplitude_threshold))
    out.type = "straight";
  else if (out.half_waves >= need_half_waves && out.single_fraction >= opt.single_branch_fraction &&
           out.amplitude >= out.amplitude_threshold)
    out.type = "oscillating";
  else
    out.type = "irregular";
  return out;
}

}  // namespace peritherm::crack
