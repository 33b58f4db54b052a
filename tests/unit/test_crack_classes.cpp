// The crack classes of docs/analysis.md ("Classes"), on synthetic damage
// fields: the real Eq. 11 damage of bonds cut along a prescribed curve on the
// paper's grid ratio m = 6 (crack_test_util.hpp), with one-cell grid noise
// where the brief asks for it, and one recorded run (Fig. 5c, alpha 8e-6).
//
// Tolerances. Wavelength: within dx + 5 % of the curve's. The same-direction
// crossing spacing is exact for a clean sine (test_crack_analysis: < 1e-6);
// a one-cell step near a crossing moves it by at most dx / slope, which the
// averaging over several crossings reduces below dx, and 5 % covers the
// decaying wave's crossings (a damped sine's crossings are not equally spaced
// once sampled at the band edges). Amplitude: within dx + 5 %: the damage-
// weighted centre at an extremum is pulled up to 3 % towards the concave side
// (docs/analysis.md, "Measured"), and a one-cell step at an extremum adds up to
// one cell.
#include <catch2/catch.hpp>
#include <cmath>
#include <iomanip>
#include <random>

#include "analysis_crack.hpp"
#include "crack_analysis.hpp"
#include "crack_test_util.hpp"

using namespace peritherm;
using namespace peritherm::crack;
using crack_test::Plate;

namespace {
constexpr double mm = 1e-3;
constexpr double delta = 0.4 * mm;  // the paper's qualitative horizon (Sect. 4.1)

using crack_test::notch;

// One-cell grid noise: y + dx * s(x), s in {-1, 0, +1} piecewise constant over
// stretches of 0.3-1.0 mm (fixed seed), so the cut path has one-cell steps as
// a simulated crack that changes node rows does.
struct Noise {
  std::vector<double> at, val;
  Noise(double x0, double x1, double dx, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> len(0.3 * mm, 1.0 * mm);
    std::uniform_int_distribution<int> step(-1, 1);
    for (double x = x0; x < x1; x += len(rng)) {
      at.push_back(x);
      val.push_back(step(rng) * dx);
    }
  }
  double operator()(double x) const {
    double v = 0;
    for (std::size_t k = 0; k < at.size() && at[k] <= x; ++k) v = val[k];
    return v;
  }
};

// Cut y = f(x) + noise(x) for x in [x0, x1], sampled every h (the noise's
// jumps become one-cell vertical steps of the cut).
template <class F>
void cut_curve(Plate& p, double x0, double x1, F f, const Noise* noise, double h = 0.05 * mm) {
  std::vector<double> x, y;
  for (double xx = x0; xx <= x1 + 1e-12; xx += h) {
    x.push_back(xx);
    y.push_back(f(xx) + (noise ? (*noise)(xx) : 0.0));
  }
  crack_test::cut_polyline(p, x, y);
}

// How far past a fork the branch start is reported (see the Y-branch test).
double branch_lag(double slope_difference, double dx) { return delta / slope_difference + dx; }

CrackPath analyse(const Plate& p) { return analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm)); }

std::string describe(const CrackPath& c) {
  std::ostringstream s;
  s << std::setprecision(5) << "class " << c.cls << " (" << c.reason << "), wavelength " << c.wavelength / mm
    << " mm, amplitude " << c.amplitude / mm << " mm, start " << c.oscillation.amplitude_start / mm << " end "
    << c.oscillation.amplitude_end / mm << " trend " << c.oscillation.amplitude_trend << " decay "
    << c.oscillation.decay_length / mm << " mm, branches " << c.branches << ", separate " << c.separate.size()
    << ", half-waves " << c.half_waves << ", a_thr " << c.amplitude_threshold / mm << "; extrema (mm):";
  for (const HalfWave& w : c.oscillation.waves) s << " (" << w.x / mm << ", " << w.sign * w.amplitude / mm << ")";
  return s.str();
}
}  // namespace

TEST_CASE("classes: thresholds are a fraction of w with a floor in cells, not horizons", "[crack][class]") {
  Plate p;
  p.init(30 * mm, 10 * mm, delta);
  const CrackPath c = analyse(p);
  CHECK(c.amplitude_threshold == Approx(0.2 * mm));  // max(0.02 w, 3 dx) = max(0.2, 0.2) mm
  CHECK(c.branch_length == Approx(18 * p.g.dx));     // max(0.1 w, 18 dx) = max(1.0, 1.2) mm
  Plate q;                                           // the paper's quantitative horizon 0.2 mm, w 15 mm
  q.init(6 * mm, 15 * mm, 0.2 * mm);
  const CrackPath d = analyse_damage(q.g, q.damage, CrackOptions::for_plate(q.g, 0.2 * mm, 1 * mm));
  CHECK(d.amplitude_threshold == Approx(0.3 * mm));  // 0.02 w; the same at delta 0.1 mm (Fig. 13)
  CHECK(d.branch_length == Approx(1.5 * mm));        // 0.1 w
  CHECK(c.cls == "no_growth");
  CHECK(type_of_class("stable_oscillation") == "oscillating");
  CHECK(type_of_class("hybrid") == "branched");
  CHECK_THROWS(type_of_class("wavy"));
}

TEST_CASE("classes: a crack that never leaves the notch is no_growth", "[crack][class]") {
  Plate p;
  p.init(20 * mm, 8 * mm, delta);
  notch(p, 0.3 * p.g.dx);
  crack_test::cut_segment(p, 1 * mm, 0.3 * p.g.dx, 1 * mm + 1.5 * delta, 0.3 * p.g.dx);  // < 2 delta advance
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "no_growth");
  CHECK(c.type == "none");
  CHECK(c.branches <= 1);
  CHECK(c.separate.empty());
  CHECK(std::isnan(c.wavelength));
}

TEST_CASE("classes: a straight crack with one-cell steps is straight", "[crack][class]") {
  Plate p;
  p.init(24 * mm, 8 * mm, delta);
  notch(p, 0.01 * mm);
  const Noise noise(1 * mm, 20 * mm, p.g.dx, 7);
  cut_curve(p, 1 * mm, 20 * mm, [](double) { return 0.01 * mm; }, &noise);
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "straight");
  CHECK(c.type == "straight");
  CHECK(c.branches == 1);
  // one-cell steps: the centre line wanders by at most one cell plus the band's own half-cell jitter
  CHECK(c.deviation <= 1.5 * p.g.dx);
  CHECK(c.deviation < c.amplitude_threshold);
  CHECK(std::abs(c.mean_y - 0.01 * mm) < p.g.dx);
  CHECK(c.tip_x == Approx(20 * mm).margin(delta));
  CHECK(c.separate.empty());
}

TEST_CASE("classes: a sine of constant amplitude with one-cell steps is a stable oscillation", "[crack][class]") {
  // Fig. 5c scale: w 10 mm, lambda 3.2 mm, A 0.4 mm (2 a_thr)
  const double lambda = 3.2 * mm, A = 0.4 * mm;
  Plate p;
  p.init(30 * mm, 10 * mm, delta);
  notch(p, 0.0);
  const Noise noise(1 * mm, 24 * mm, p.g.dx, 11);
  cut_curve(p, 1 * mm, 24 * mm, [&](double x) { return A * std::sin(2 * M_PI * (x - 1 * mm) / lambda); }, &noise);
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "stable_oscillation");
  CHECK(c.type == "oscillating");
  CHECK(c.branches == 1);
  CHECK(c.wavelength == Approx(lambda).margin(p.g.dx + 0.05 * lambda));
  CHECK(c.amplitude == Approx(A).margin(p.g.dx + 0.05 * A));
  CHECK(c.oscillation.amplitude_end == Approx(A).margin(p.g.dx + 0.05 * A));
  // constant amplitude: the end/start ratio is 1 within the two amplitudes' errors
  CHECK(c.oscillation.amplitude_trend == Approx(1.0).margin(2 * (p.g.dx + 0.05 * A) / A));
  // and no decay length shorter than ten times the crack (|1/l| < 1 / (10 L))
  CHECK(std::abs(c.oscillation.decay_length) > 10 * 23 * mm);
}

TEST_CASE("classes: a sine of decaying amplitude with one-cell steps is a dying oscillation", "[crack][class]") {
  // A(x) = 1.2 mm exp(-(x - 1 mm) / 5 mm), lambda 4 mm, w 12 mm (a_thr 0.24 mm):
  // four half-waves above a_thr, then below a cell from x = 20 mm on
  const double lambda = 4 * mm, A0 = 1.2 * mm, l = 5 * mm;
  Plate p;
  p.init(30 * mm, 12 * mm, delta);
  notch(p, 0.0);
  const Noise noise(1 * mm, 26 * mm, p.g.dx, 5);
  cut_curve(
      p, 1 * mm, 26 * mm,
      [&](double x) { return A0 * std::exp(-(x - 1 * mm) / l) * std::sin(2 * M_PI * (x - 1 * mm) / lambda); },
      &noise);
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "dying_oscillation");
  CHECK(c.type == "oscillating");
  CHECK(c.wavelength == Approx(lambda).margin(p.g.dx + 0.05 * lambda));
  // the first complete half-wave is the trough at x = 4 mm: A0 exp(-3/5) = 0.66 mm
  CHECK(c.oscillation.amplitude_start == Approx(A0 * std::exp(-3.0 / 5)).margin(p.g.dx + 0.05 * A0));
  CHECK(c.oscillation.amplitude_end < c.amplitude_threshold);
  CHECK(c.oscillation.amplitude_trend <= 0.5);
  // Decay length: a least-squares fit of ln A over the half-waves between a
  // quarter wavelength past x_min and the band h = a_thr / 2 = 0.12 mm (here
  // five, 0.66 down to 0.13 mm, over x = 4-12 mm). The one-cell steps put an
  // error of up to dx = 0.067 mm on each: ln errors of 0.1 (first) to 0.5 (last),
  // a slope error of up to about 0.07 /mm against the true 0.2 /mm over 8 mm:
  // l within 40 %.
  CHECK(c.oscillation.decay_length == Approx(l).epsilon(0.4));
}

TEST_CASE("classes: a Y-branch is branched, with the branch start", "[crack][class]") {
  Plate p;
  p.init(28 * mm, 12 * mm, delta);
  notch(p, 0.0);
  crack_test::cut_segment(p, 1 * mm, 0.0, 8 * mm, 0.0);
  crack_test::cut_polyline(p, {8 * mm, 12 * mm, 24 * mm}, {0.0, 2 * mm, 2 * mm});
  crack_test::cut_polyline(p, {8 * mm, 12 * mm, 22 * mm}, {0.0, -2 * mm, -2 * mm});
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "branched");
  CHECK(c.type == "branched");
  CHECK(c.branches == 2);
  REQUIRE(c.branch_x.size() == 1);
  // The two cracks' damage stays one run of D >= 0.35 until they are about a
  // horizon apart (a node in the wedge between them loses bonds across both),
  // so the reported start lags the fork by up to delta / (slope difference) + dx.
  CHECK(c.branch_x[0] >= 8 * mm - p.g.dx);
  CHECK(c.branch_x[0] <= 8 * mm + branch_lag(1.0, p.g.dx));
  CHECK(c.separate.empty());
  CHECK(c.edge_cracks == 0);
}

TEST_CASE("classes: a branch whose arms oscillate is a hybrid", "[crack][class]") {
  // stem to 6 mm, arms to y = +-2.5 mm by 8 mm, then sines of A 0.5 mm, lambda 3.5 mm
  const double lambda = 3.5 * mm, A = 0.5 * mm;
  Plate p;
  p.init(30 * mm, 14 * mm, delta);
  notch(p, 0.0);
  crack_test::cut_segment(p, 1 * mm, 0.0, 6 * mm, 0.0);
  for (double s : {1.0, -1.0}) {
    crack_test::cut_segment(p, 6 * mm, 0.0, 8 * mm, s * 2.5 * mm);
    cut_curve(p, 8 * mm, 26 * mm, [&](double x) { return s * (2.5 * mm + A * std::sin(2 * M_PI * (x - 8 * mm) / lambda)); },
              nullptr);
  }
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "hybrid");
  CHECK(c.type == "branched");
  CHECK(c.branches == 2);
  REQUIRE(c.branch_x.size() == 1);
  CHECK(c.branch_x[0] >= 6 * mm - p.g.dx);
  CHECK(c.branch_x[0] <= 6 * mm + branch_lag(2.5, p.g.dx));  // slopes +-1.25
  // measured on one arm beyond the fork; the arm's lead-in from the fork (2 mm of
  // 20) shifts its mean line by about 0.14 mm, which the crossing spacing cancels
  // for the wavelength but not fully for the amplitude: median over crests and
  // troughs, within dx + 5 %
  CHECK(c.wavelength == Approx(lambda).margin(p.g.dx + 0.05 * lambda));
  CHECK(c.amplitude == Approx(A).margin(p.g.dx + 0.05 * A));
}

TEST_CASE("classes: a main crack with two side branches is multiple branching", "[crack][class]") {
  Plate p;
  p.init(28 * mm, 14 * mm, delta);
  notch(p, 0.0);
  crack_test::cut_segment(p, 1 * mm, 0.0, 24 * mm, 0.0);
  crack_test::cut_polyline(p, {8 * mm, 12 * mm, 22 * mm}, {0.0, 3 * mm, 3 * mm});
  crack_test::cut_polyline(p, {14 * mm, 18 * mm, 24 * mm}, {0.0, -3.5 * mm, -3.5 * mm});
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "multiple_branching");
  CHECK(c.branches == 3);
  REQUIRE(c.branch_x.size() == 2);
  CHECK(c.branch_x[0] >= 8 * mm - p.g.dx);
  CHECK(c.branch_x[0] <= 8 * mm + branch_lag(0.75, p.g.dx));
  CHECK(c.branch_x[1] >= 14 * mm - p.g.dx);
  CHECK(c.branch_x[1] <= 14 * mm + branch_lag(0.875, p.g.dx));
  CHECK(c.edge_cracks == 0);
}

TEST_CASE("classes: three parallel cracks, two from the plate's left end, are edge cracks, not branches",
          "[crack][class]") {
  // Figs. 5e/5f of our scan (docs/validation.md): the main crack from the notch
  // and two cracks from the left end at y = +-3.7 mm
  Plate p;
  p.init(30 * mm, 10 * mm, delta);
  notch(p, 0.0);
  crack_test::cut_segment(p, 1 * mm, 0.0, 24 * mm, 0.0);
  crack_test::cut_segment(p, 0.0, 3.7 * mm, 20 * mm, 3.7 * mm);
  crack_test::cut_segment(p, 0.0, -3.7 * mm, 18 * mm, -3.7 * mm);
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "straight");  // the main crack, unbranched
  CHECK(c.branches == 1);
  CHECK(c.branch_x.empty());
  CHECK(c.tip_x == Approx(24 * mm).margin(delta));  // the main crack's tip, not an edge crack's
  CHECK(c.edge_cracks == 2);
  REQUIRE(c.separate.size() == 2);
  for (const SeparateCrack& s : c.separate) {
    CHECK(s.origin == "left_end");
    CHECK(s.x < 2 * p.g.dx);
    CHECK(std::abs(std::abs(s.y) - 3.7 * mm) < p.g.dx);
  }
  CHECK(c.separate[0].x_hi == Approx(18 * mm).margin(delta));  // sorted by x_lo, then y: the lower one first
  CHECK(c.separate[1].x_hi == Approx(20 * mm).margin(delta));
  // a crack from the lower edge (Fig. 13's corner cracks) is one more, not a branch
  crack_test::cut_segment(p, 6 * mm, -5 * mm, 6.3 * mm, -4.3 * mm);  // 0.6 mm clear of the y = -3.7 mm crack
  p.update_damage();
  const CrackPath d = analyse(p);
  INFO(describe(d));
  CHECK(d.edge_cracks == 3);
  CHECK(d.branches == 1);
  bool bottom = false;
  for (const SeparateCrack& s : d.separate)
    if (s.origin == "bottom_edge") bottom = std::abs(s.x - 6 * mm) < delta;
  CHECK(bottom);
}

TEST_CASE("classes: the recorded Fig. 5c alpha 8e-6 run is a stable oscillation", "[crack][class]") {
  // docs/validation.md: extrema of its /crack/path/main after the notch at x = 4.7 mm, then every
  // ~1.57 mm to 20.4 mm; w 10 mm, L 30 mm, delta 0.4 mm, dx 0.0667 mm. Today's one-horizon threshold
  // (0.4 mm) called it irregular.
  const std::vector<double> ext = {+0.38, -0.50, +0.37, -0.43, +0.43, -0.37, +0.37, -0.37, +0.37, -0.37, +0.44};
  std::vector<double> ex, ey;
  ex.push_back(1.4 * mm);  // x_min: the path starts one horizon past the notch
  ey.push_back(0.0);
  ex.push_back(4.7 * mm - 0.785 * mm);
  ey.push_back(0.0);
  for (std::size_t k = 0; k < ext.size(); ++k) {
    ex.push_back((4.7 + 1.57 * k) * mm);
    ey.push_back(ext[k] * mm);
  }
  ex.push_back(ex.back() + 0.785 * mm);
  ey.push_back(0.0);
  // half-cosines between consecutive points (a smooth path through the extrema)
  std::vector<double> x, y;
  for (std::size_t k = 1; k < ex.size(); ++k)
    for (double t = 0; t < 1; t += 0.02) {
      x.push_back(ex[k - 1] + t * (ex[k] - ex[k - 1]));
      y.push_back(0.5 * (ey[k - 1] + ey[k]) + 0.5 * (ey[k - 1] - ey[k]) * std::cos(M_PI * t));
    }
  x.push_back(ex.back());
  y.push_back(ey.back());

  // the path itself (what compare_results --path printed)
  const Oscillation o = measure_oscillation(x, y, 0.2 * mm);
  CHECK(o.wavelength >= 3.0 * mm);
  CHECK(o.wavelength <= 3.2 * mm);
  CHECK(o.amplitude >= 0.37 * mm);
  CHECK(o.amplitude <= 0.45 * mm);

  // as a damage field on the run's grid
  Plate p;
  p.init(30 * mm, 10 * mm, delta);
  crack_test::cut_segment(p, 0.0, 0.0, 1 * mm / std::sqrt(2.0), 1 * mm / std::sqrt(2.0));  // the 45-degree notch
  crack_test::cut_polyline(p, {1 * mm / std::sqrt(2.0), 1.4 * mm}, {1 * mm / std::sqrt(2.0), 0.0});
  crack_test::cut_polyline(p, x, y);
  p.update_damage();
  const CrackPath c = analyse(p);
  INFO(describe(c));
  CHECK(c.cls == "stable_oscillation");
  CHECK(c.wavelength >= 3.0 * mm);
  CHECK(c.wavelength <= 3.2 * mm);
  // the recorded extrema are already damage-weighted centres; cutting bonds along them and
  // measuring the centre again pulls each extremum once more towards the concave side, by
  // up to half a cell (docs/analysis.md, "Measured": 0.033 mm = dx / 2 for A = 1.2 and 2 mm)
  CHECK(c.amplitude >= 0.37 * mm - 0.5 * p.g.dx);
  CHECK(c.amplitude <= 0.45 * mm);
  CHECK(c.branches == 1);
  CHECK(c.separate.empty());
}
