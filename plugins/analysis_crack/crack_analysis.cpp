// Crack-path extraction and classification; see crack_analysis.hpp for the
// steps and docs/analysis.md for the thresholds.
#include "core/format.hpp"
#include "crack_analysis.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <omp.h>
#include <string>

#include "core/error.hpp"

namespace peritherm::crack {

CrackOptions CrackOptions::for_plate(const Grid& g, double horizon, double notch_length) {
  CrackOptions o;
  o.horizon = horizon;
  o.notch_tip_x = g.x0 + notch_length;
  o.notch_tip_y = g.y0 + 0.5 * g.width();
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

// Path halving over a parent array: the one find of both union-finds below.
int find_root(std::vector<int>& p, int a) {
  while (p[a] != a) a = p[a] = p[p[a]];
  return a;
}

struct UnionFind {
  std::vector<int> p;
  explicit UnionFind(std::size_t n) : p(n) { std::iota(p.begin(), p.end(), 0); }
  int find(int a) { return find_root(p, a); }
  void unite(int a, int b) { p[find(a)] = find(b); }
};

// The damaged nodes (D >= thr) in index order, into `out`: the plate split into contiguous parts of
// its nodes, one a thread, each part's nodes in order, the parts joined in order (the per-step tip
// search's one pass over the plate, 405,000 doubles; the rest of the search is over the damaged nodes).
void damaged_in_order(const Grid& g, std::span<const double> D, double thr, std::vector<int>& out) {
  out.clear();
  const int threads = omp_in_parallel() ? 1 : omp_get_max_threads();
  if (threads <= 1 || g.size() < 100000) {
    for (std::size_t n = 0; n < g.size(); ++n)
      if (D[n] >= thr) out.push_back(static_cast<int>(n));
    return;
  }
  std::vector<std::vector<int>> part(threads);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int p = 0; p < threads; ++p) {
    const std::size_t a = g.size() * static_cast<std::size_t>(p) / threads;
    const std::size_t b = g.size() * static_cast<std::size_t>(p + 1) / threads;
    for (std::size_t n = a; n < b; ++n)
      if (D[n] >= thr) part[p].push_back(static_cast<int>(n));
  }
  for (const auto& v : part) out.insert(out.end(), v.begin(), v.end());
}

// Walks the nodes with D >= thr in index order (j, then i): visit(n) first,
// then link(n, q) for each damaged 8-neighbour q already visited ((i-1, j),
// (i-1, j-1), (i, j-1), (i+1, j-1), in that order); returns how many nodes are
// damaged.
// `damaged`: a buffer for the list of damaged nodes.
template <class Visit, class Link>
std::size_t connect_damaged(const Grid& g, std::span<const double> D, double thr, Visit&& visit, Link&& link,
                            std::vector<int>& damaged) {
  damaged_in_order(g, D, thr, damaged);
  for (const int n : damaged) {
    const int i = static_cast<int>(static_cast<std::size_t>(n) % g.nx), j = static_cast<int>(static_cast<std::size_t>(n) / g.nx);
    visit(n);
    const int nb[4][2] = {{i - 1, j}, {i - 1, j - 1}, {i, j - 1}, {i + 1, j - 1}};
    for (const auto& q : nb)
      if (q[0] >= 0 && q[0] < g.nx && q[1] >= 0 && D[g.index(q[0], q[1])] >= thr)
        link(n, static_cast<int>(g.index(q[0], q[1])));
  }
  return damaged.size();
}

double median(std::vector<double> v) {
  if (v.empty()) return nan;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

Tip find_tip(const Grid& g, std::span<const double> D, double thr) { return TipFinder{}(g, D, thr); }

Tip TipFinder::operator()(const Grid& g, std::span<const double> D, double thr) {
  // The tip is the rightmost column of the largest 8-connected set of damaged
  // nodes (the crack grown from the notch, branches included): an isolated
  // damaged node or a separate spurious crack ahead of it does not move it.
  // The union-find runs over the damaged nodes only, numbered in index order
  // (c = 0, 1, ...), with the same unions in the same order as over the node
  // indices: the same sets, and the same representatives mapped by the
  // numbering, so the tie rule (the first largest set in index order) and the
  // result are those of a union-find over the whole plate. Work: one pass over
  // the plate, the rest over the damaged nodes; the buffers stay between calls.
  check(g, D, thr);
  Tip t;
  const std::size_t N = g.size();
  // id_ is read only at damaged nodes, each numbered by this call's walk before it is read: the
  // entries left from an earlier call are never read, so id_ is not reset
  if (id_.size() != N) id_.assign(N, -1);
  node_.clear();
  parent_.clear();
  t.damaged_nodes += connect_damaged(
      g, D, thr,
      [&](int n) {
        id_[n] = static_cast<int>(node_.size());
        parent_.push_back(id_[n]);
        node_.push_back(n);
      },
      [&](int n, int q) { parent_[find_root(parent_, id_[n])] = find_root(parent_, id_[q]); }, damaged_);
  const int nd = static_cast<int>(node_.size());
  if (nd > 0) {
    count_.assign(nd, 0);
    for (int c = 0; c < nd; ++c) ++count_[find_root(parent_, c)];
    int root = -1;  // the largest set; the first found on a tie (deterministic)
    for (int c = 0; c < nd; ++c)
      if (count_[c] > (root < 0 ? 0 : count_[root])) root = c;
    int imax = -1;
    for (int c = 0; c < nd; ++c)
      if (find_root(parent_, c) == root) imax = std::max(imax, static_cast<int>(static_cast<std::size_t>(node_[c]) % g.nx));
    std::vector<Cluster> runs;
    column_runs(g, D, imax, thr, runs);
    const Cluster* best = nullptr;  // the run of column imax that belongs to the crack
    for (const Cluster& c : runs)
      for (int j = c.j_lo; j <= c.j_hi && !best; ++j)
        if (find_root(parent_, id_[g.index(imax, j)]) == root) best = &c;
    t.found = true;
    t.x = g.x(imax);
    t.y = best->y;
  }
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
    double ext = 0, ext_x = 0;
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
      s.ext_x = x[k];
      segs.push_back(s);
      state = want;
    }
    if (state != 0) {
      Seg& s = segs.back();
      if (s.sign > 0 ? r[k] > s.ext : r[k] < s.ext) {
        s.ext = r[k];
        s.ext_x = x[k];
      }
    }
  }
  std::vector<double> complete, all;
  for (const Seg& s : segs) {
    const double a = std::abs(s.ext);
    if (a >= a_thr) ++o.half_waves;
    all.push_back(a);
    if (s.has_before && s.has_after) complete.push_back(a);
    o.waves.push_back({s.sign, s.ext_x, a, s.has_before && s.has_after});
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

  // Trend. Start: the first complete half-wave (the first one after the notch
  // is cut short by x_min). End: half peak-to-peak of r over the last
  // wavelength, which holds one crest and one trough of a wave that keeps
  // its amplitude, and only the straight remainder of one that died.
  for (const HalfWave& w : o.waves)
    if (w.complete) {
      o.amplitude_start = w.amplitude;
      break;
    }
  if (!std::isfinite(o.amplitude_start) && !o.waves.empty()) o.amplitude_start = o.waves.front().amplitude;
  if (std::isfinite(o.wavelength) && o.wavelength > 0) {
    const double x_end = x[n - 1];
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t k = 0; k < n; ++k)
      if (x[k] >= x_end - o.wavelength) {
        lo = std::min(lo, r[k]);
        hi = std::max(hi, r[k]);
      }
    o.amplitude_end = 0.5 * (hi - lo);
    if (o.amplitude_start > 0) o.amplitude_trend = o.amplitude_end / o.amplitude_start;
    // Decay length: ln A = c - x / l over the half-waves whose extremum is a
    // real turning point: at least a quarter wavelength inside both ends of
    // the path, so not cut short by x_min or the tip. Every hysteresis
    // half-wave (|extremum| > h = a_thr / 2) counts: the small ones of a dying
    // wave carry errors of up to a cell, but they span the decay.
    std::vector<double> fx, fy;
    const double x_begin = x[0];
    for (const Seg& s : segs) {
      if (s.ext_x < x_begin + 0.25 * o.wavelength || s.ext_x > x_end - 0.25 * o.wavelength) continue;
      if (!(std::abs(s.ext) > 0)) continue;
      fx.push_back(s.ext_x);
      fy.push_back(std::log(std::abs(s.ext)));
    }
    if (fx.size() >= 3) {
      const double m = static_cast<double>(fx.size());
      const double mx = std::accumulate(fx.begin(), fx.end(), 0.0) / m;
      const double my = std::accumulate(fy.begin(), fy.end(), 0.0) / m;
      double sxy = 0, sxx = 0;
      for (std::size_t k = 0; k < fx.size(); ++k) {
        sxy += (fx[k] - mx) * (fy[k] - my);
        sxx += (fx[k] - mx) * (fx[k] - mx);
      }
      const double slope = sxx > 0 ? sxy / sxx : 0;
      o.decay_length = slope != 0 ? -1 / slope : std::numeric_limits<double>::infinity();
    }
  }
  return o;
}

std::string type_of_class(const std::string& c) {
  if (c == "no_growth") return "none";
  if (c == "straight" || c == "irregular") return c;
  if (c == "dying_oscillation" || c == "stable_oscillation") return "oscillating";
  if (c == "branched" || c == "hybrid" || c == "multiple_branching") return "branched";
  throw RunError("crack analysis: unknown class " + c);
}

namespace {

// x-extent of a polyline
double extent(const Polyline& p) { return p.x.empty() ? 0.0 : p.x.back() - p.x.front(); }

std::string mm(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g mm", v * 1e3);
  return b;
}

}  // namespace

CrackPath analyse_damage(const Grid& g, std::span<const double> D, const CrackOptions& opt) {
  check(g, D, opt.threshold);
  if (!(opt.horizon > 0)) throw RunError("crack analysis: horizon must be > 0");
  if (opt.gap_columns < 0 || opt.link_cells < 0) throw RunError("crack analysis: gap_columns and link_cells must be >= 0");
  const double delta = opt.horizon, dx = g.dx, w = g.width();
  const double thr = opt.threshold;
  CrackPath out;
  out.amplitude_threshold = std::max(opt.straight_amplitude_fraction * w, opt.straight_amplitude_cells * dx);
  out.branch_length = std::max(opt.branch_length_fraction * w, opt.branch_length_cells * dx);
  const double a_thr = out.amplitude_threshold;

  // 1. clusters per column
  std::vector<int> col_begin(g.nx + 1, 0);
  std::vector<Cluster>& C = out.clusters;
  for (int i = 0; i < g.nx; ++i) {
    col_begin[i] = static_cast<int>(C.size());
    if (g.x(i) >= opt.x_min) column_runs(g, D, i, thr, C);
  }
  col_begin[g.nx] = static_cast<int>(C.size());

  // 7 (first half). Nodes: 8-connected sets of damaged nodes over the whole plate.
  const std::size_t N = g.size();
  UnionFind nodes(N);
  std::vector<int> damaged;
  out.damaged_nodes += connect_damaged(g, D, thr, [](int) {}, [&](int n, int q) { nodes.unite(n, q); }, damaged);
  auto node_of = [&](const Cluster& c) { return static_cast<int>(g.index(c.column, c.j_lo)); };

  // 2. links (c -> later column), 3. pieces; a link also joins the crack systems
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
          nodes.unite(node_of(C[a]), node_of(C[b]));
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
  for (Cluster& c : C) c.system = nodes.find(node_of(c));

  // 7 (second half). The notch's system: the damaged node nearest the notch tip
  // within the notch's box (x <= tip + delta, |y - y_tip| <= notch length + delta).
  const double ytip = std::isfinite(opt.notch_tip_y) ? opt.notch_tip_y : g.y0 + 0.5 * w;
  int main_sys = -1;
  {
    const double reach = std::max(0.0, opt.notch_tip_x - g.x0) + delta;
    double best = std::numeric_limits<double>::infinity();
    for (int j = 0; j < g.ny; ++j) {
      if (std::abs(g.y(j) - ytip) > reach) continue;
      for (int i = 0; i < g.nx && g.x(i) <= opt.notch_tip_x + delta; ++i) {
        const std::size_t n = g.index(i, j);
        if (D[n] < thr) continue;
        const double d = std::hypot(g.x(i) - opt.notch_tip_x, g.y(j) - ytip);
        if (d < best) {
          best = d;
          main_sys = nodes.find(static_cast<int>(n));
        }
      }
    }
  }
  if (main_sys < 0) {
    // No damage at the notch (a deck without a pre-crack): the system with the
    // most kept clusters is the main crack.
    std::vector<int> cnt(N, 0);
    int arg = -1;
    for (const Cluster& c : C)
      if (c.piece >= 0 && ++cnt[c.system] > (arg < 0 ? 0 : cnt[arg])) arg = c.system;
    main_sys = arg;
  }
  auto in_main = [&](int a) { return C[a].piece >= 0 && C[a].system == main_sys; };

  // separate cracks: every other system at least min_piece_horizons * delta long
  {
    struct Box {
      int i_lo = 1 << 30, i_hi = -1, j_lo = 1 << 30, j_hi = -1;
      std::size_t nodes = 0;
      double sx = 0, sy = 0;
      int sn = 0;
    };
    std::vector<int> slot(N, -1);
    std::vector<Box> boxes;
    std::vector<int> roots;
    // f(i, j, root) for every damaged node that is not on the main crack system
    auto each_separate_node = [&](auto&& f) {
      for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i) {
          const int n = static_cast<int>(g.index(i, j));
          if (D[n] < thr) continue;
          const int r = nodes.find(n);
          if (r != main_sys) f(i, j, r);
        }
    };
    each_separate_node([&](int i, int j, int r) {
        if (slot[r] < 0) {
          slot[r] = static_cast<int>(boxes.size());
          boxes.emplace_back();
          roots.push_back(r);
        }
        Box& b = boxes[slot[r]];
        b.i_lo = std::min(b.i_lo, i);
        b.i_hi = std::max(b.i_hi, i);
        b.j_lo = std::min(b.j_lo, j);
        b.j_hi = std::max(b.j_hi, j);
        ++b.nodes;
      });
    std::vector<std::string> origin(boxes.size());
    for (std::size_t k = 0; k < boxes.size(); ++k) {
      const Box& b = boxes[k];
      // a crack reaches an edge when its damage reaches the outermost two node rows/columns
      origin[k] = b.i_lo <= 1 ? "left_end"
                  : b.j_lo <= 1 ? "bottom_edge"
                  : b.j_hi >= g.ny - 2 ? "top_edge"
                  : b.i_hi >= g.nx - 2 ? "right_end"
                                       : "interior";
    }
    // where it starts: the centre of its damaged nodes on that edge row / column
    each_separate_node([&](int i, int j, int r) {
        const int k = slot[r];
        Box& b = boxes[k];
        const std::string& o = origin[k];
        const bool on = (o == "left_end" || o == "interior") ? i == b.i_lo
                        : o == "bottom_edge"                  ? j == b.j_lo
                        : o == "top_edge"                     ? j == b.j_hi
                                                              : i == b.i_hi;
        if (on) {
          b.sx += g.x(i);
          b.sy += g.y(j);
          ++b.sn;
        }
      });
    for (std::size_t k = 0; k < boxes.size(); ++k) {
      const Box& b = boxes[k];
      if ((std::max(b.i_hi - b.i_lo, b.j_hi - b.j_lo) + 1) * dx < opt.min_piece_horizons * delta) continue;
      SeparateCrack s;
      s.origin = origin[k];
      s.x = b.sx / b.sn;
      s.y = b.sy / b.sn;
      s.x_lo = g.x(b.i_lo);
      s.x_hi = g.x(b.i_hi);
      s.nodes = b.nodes;
      out.separate.push_back(s);
      if (s.origin != "interior") ++out.edge_cracks;
    }
    std::sort(out.separate.begin(), out.separate.end(), [](const SeparateCrack& a, const SeparateCrack& b) {
      return a.x_lo != b.x_lo ? a.x_lo < b.x_lo : a.y < b.y;
    });
  }

  // tip and advance (main system)
  int tip_c = -1;
  for (int a = 0; a < nc; ++a)
    if (in_main(a) && (tip_c < 0 || C[a].column > C[tip_c].column ||
                       (C[a].column == C[tip_c].column && C[a].weight > C[tip_c].weight)))
      tip_c = a;
  if (tip_c >= 0) {
    out.tip_x = C[tip_c].x;
    out.tip_y = C[tip_c].y;
    out.tip_advance = out.tip_x - opt.notch_tip_x;
  } else {
    const Tip t = find_tip(g, D, thr);
    out.tip_x = t.x;
    out.tip_y = t.y;
  }

  // 4. chains of the main system: DP over the DAG (clusters are in column order), greedy removal
  std::vector<char> used(nc, 0);
  const double min_len = opt.min_piece_horizons * delta;
  for (int round = 0; round < 64; ++round) {
    std::vector<double> best(nc, -1);
    std::vector<int> from(nc, -1);  // predecessor on the chain; a used one is the junction
    int arg = -1;
    for (int b = 0; b < nc; ++b) {
      if (used[b] || !in_main(b)) continue;
      best[b] = 0;
      for (int a : pred[b]) {
        if (!in_main(a)) continue;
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
  for (std::size_t k = 1; k < out.chains.size(); ++k)
    if (extent(out.chains[k]) >= out.branch_length) out.branch_x.push_back(out.chains[k].x.front());
  std::sort(out.branch_x.begin(), out.branch_x.end());

  // 5. branches: count the main system's kept clusters per column
  std::vector<int> count(g.nx, 0);
  int maxcount = 0;
  for (int a = 0; a < nc; ++a)
    if (in_main(a)) maxcount = std::max(maxcount, ++count[C[a].column]);
  out.branches = maxcount > 0 ? 1 : 0;
  for (int k = maxcount; k >= 2; --k) {
    int run = 0, longest = 0;
    for (int i = 0; i < g.nx; ++i) {
      run = count[i] >= k ? run + 1 : 0;
      longest = std::max(longest, run);
    }
    if (longest * dx >= out.branch_length) {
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

  // 6. oscillation of the main path (and, for branched cracks, of every branch chain)
  const int need = static_cast<int>(std::ceil(2 * opt.min_wavelengths - 1e-9));
  auto oscillates = [&](const Oscillation& o) { return o.half_waves >= need && o.amplitude >= a_thr; };
  Oscillation osc = measure_oscillation(out.main.x, out.main.y, a_thr);
  if (!out.main.x.empty()) {
    out.measured_x_lo = out.main.x.front();
    out.measured_x_hi = out.main.x.back();
  }
  out.mean_y = osc.mean;
  out.deviation = osc.deviation;

  // 8. class
  std::string& cls = out.cls;
  char why[256];
  if (tip_c < 0 || out.main.x.empty() || out.tip_advance < opt.min_advance_horizons * delta) {
    cls = "no_growth";
    std::snprintf(why, sizeof why, "tip advance %s < %g delta = %s", mm(std::max(0.0, out.tip_advance)).c_str(),
                  opt.min_advance_horizons, mm(opt.min_advance_horizons * delta).c_str());
  } else if (out.branches >= 2) {
    // Sections measured for an oscillation: the main path cut at every branch
    // start (the stem and each arm oscillate about their own lines), and every
    // branch chain, each at least a branch length long.
    std::vector<Polyline> sections;
    {
      std::vector<double> cuts = out.branch_x;
      cuts.push_back(std::numeric_limits<double>::infinity());
      double lo = -std::numeric_limits<double>::infinity();
      for (double hi : cuts) {
        Polyline p;
        for (std::size_t k = 0; k < out.main.x.size(); ++k)
          if (out.main.x[k] >= lo && out.main.x[k] <= hi) {
            p.x.push_back(out.main.x[k]);
            p.y.push_back(out.main.y[k]);
          }
        if (extent(p) >= out.branch_length) sections.push_back(std::move(p));
        lo = hi;
      }
      for (std::size_t k = 1; k < out.chains.size(); ++k)
        if (extent(out.chains[k]) >= out.branch_length) sections.push_back(out.chains[k]);
    }
    int best = -1;
    Oscillation best_o;
    for (std::size_t k = 0; k < sections.size(); ++k) {
      Oscillation o = measure_oscillation(sections[k].x, sections[k].y, a_thr);
      if (oscillates(o) && (best < 0 || o.half_waves > best_o.half_waves)) {
        best = static_cast<int>(k);
        best_o = std::move(o);
      }
    }
    if (best >= 0) {
      cls = "hybrid";
      out.measured_x_lo = sections[best].x.front();
      out.measured_x_hi = sections[best].x.back();
      osc = std::move(best_o);
      std::snprintf(why, sizeof why, "%d branches; a section of x %s to %s oscillates: %d half-waves >= a_thr = %s",
                    out.branches, mm(sections[best].x.front()).c_str(), mm(sections[best].x.back()).c_str(),
                    osc.half_waves, mm(a_thr).c_str());
    } else {
      cls = out.branches >= 3 ? "multiple_branching" : "branched";
      std::snprintf(why, sizeof why, "%d cracks side by side over >= %s; no chain oscillates over %g wavelengths",
                    out.branches, mm(out.branch_length).c_str(), opt.min_wavelengths);
    }
  } else if (!(out.deviation >= a_thr)) {
    cls = "straight";
    std::snprintf(why, sizeof why, "deviation %s < a_thr = %s", mm(out.deviation).c_str(), mm(a_thr).c_str());
  } else if (!oscillates(osc)) {
    cls = "irregular";
    std::snprintf(why, sizeof why, "deviation %s >= a_thr = %s but %d half-waves >= a_thr (need %d), amplitude %s",
                  mm(out.deviation).c_str(), mm(a_thr).c_str(), osc.half_waves, need, mm(osc.amplitude).c_str());
  } else if (out.single_fraction < opt.single_branch_fraction) {
    cls = "irregular";
    std::snprintf(why, sizeof why, "oscillates but one crack per column over only %.0f %% of the main path (need %.0f %%)",
                  100 * out.single_fraction, 100 * opt.single_branch_fraction);
  } else if (osc.amplitude_end < a_thr && osc.amplitude_trend <= opt.dying_ratio) {
    cls = "dying_oscillation";
    std::snprintf(why, sizeof why, "amplitude %s -> %s at the tip (ratio %.2f <= %g), below a_thr = %s",
                  mm(osc.amplitude_start).c_str(), mm(osc.amplitude_end).c_str(), osc.amplitude_trend,
                  opt.dying_ratio, mm(a_thr).c_str());
  } else if (osc.amplitude_end >= a_thr && osc.amplitude_trend > opt.dying_ratio) {
    cls = "stable_oscillation";
    std::snprintf(why, sizeof why, "%d half-waves >= a_thr = %s; amplitude %s -> %s at the tip (ratio %.2f > %g)",
                  osc.half_waves, mm(a_thr).c_str(), mm(osc.amplitude_start).c_str(), mm(osc.amplitude_end).c_str(),
                  osc.amplitude_trend, opt.dying_ratio);
  } else {
    cls = "irregular";
    std::snprintf(why, sizeof why,
                  "oscillates, amplitude %s -> %s at the tip (ratio %.2f): neither dying (ratio <= %g and < a_thr = "
                  "%s) nor stable",
                  mm(osc.amplitude_start).c_str(), mm(osc.amplitude_end).c_str(), osc.amplitude_trend,
                  opt.dying_ratio, mm(a_thr).c_str());
  }
  out.reason = why;
  out.type = type_of_class(cls);
  out.half_waves = osc.half_waves;
  out.crossings = osc.crossings;
  out.wavelength = osc.wavelength;
  out.amplitude = osc.amplitude;
  out.oscillation = std::move(osc);
  return out;
}

namespace {

std::string num(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  return format_g(v, 6);
}

}  // namespace

std::string to_yaml(const CrackPath& c) {
  std::string s;
  auto line = [&](const std::string& k, const std::string& v) { s += k + ": " + v + "\n"; };
  const Oscillation& o = c.oscillation;
  line("class", c.cls);
  line("type", c.type);
  line("reason", "\"" + c.reason + "\"");
  line("tip_x", num(c.tip_x));
  line("tip_y", num(c.tip_y));
  line("tip_advance", num(c.tip_advance));
  line("branches", std::to_string(c.branches));
  std::string bx = "[";
  for (std::size_t k = 0; k < c.branch_x.size(); ++k) bx += (k ? ", " : "") + num(c.branch_x[k]);
  line("branch_x", bx + "]");
  line("edge_cracks", std::to_string(c.edge_cracks));
  line("separate_cracks", std::to_string(c.separate.size()));
  if (c.separate.empty()) line("separate", "[]");
  else {
    s += "separate:\n";
    for (const SeparateCrack& e : c.separate)
      s += "  - {origin: " + e.origin + ", x: " + num(e.x) + ", y: " + num(e.y) + ", x_lo: " + num(e.x_lo) +
           ", x_hi: " + num(e.x_hi) + ", nodes: " + std::to_string(e.nodes) + "}\n";
  }
  line("amplitude_threshold", num(c.amplitude_threshold));
  line("branch_length", num(c.branch_length));
  line("deviation", num(c.deviation));
  line("mean_y", num(c.mean_y));
  line("single_fraction", num(c.single_fraction));
  line("measured_x", "[" + num(c.measured_x_lo) + ", " + num(c.measured_x_hi) + "]");
  line("half_waves", std::to_string(c.half_waves));
  line("wavelength", num(c.wavelength));
  line("amplitude", num(c.amplitude));
  line("amplitude_start", num(o.amplitude_start));
  line("amplitude_end", num(o.amplitude_end));
  line("amplitude_trend", num(o.amplitude_trend));
  line("decay_length", num(o.decay_length));
  if (o.waves.empty()) line("extrema", "[]");
  else {
    s += "extrema:  # [x, y - mean] of each half-wave of the measured path\n";
    for (const HalfWave& w : o.waves) s += "  - [" + num(w.x) + ", " + num(w.sign * w.amplitude) + "]\n";
  }
  line("damaged_nodes", std::to_string(c.damaged_nodes));
  line("chains", std::to_string(c.chains.size()));
  return s;
}

}  // namespace peritherm::crack
