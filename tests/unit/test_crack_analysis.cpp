// Crack analysis on synthetic damage fields (issue 6, Tests): the damage is
// the real Eq. 11 damage of bonds cut along a prescribed curve on the paper's
// grid ratio m = 6 (crack_test_util.hpp), so the thresholds are exercised on
// the field shape a simulation produces.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <iomanip>

#include "analysis_crack.hpp"
#include "crack_analysis.hpp"
#include "crack_test_util.hpp"
#include "io/h5.hpp"
#include "run/plugin.hpp"

using namespace peritherm;
using namespace peritherm::crack;
using crack_test::Plate;

namespace {
constexpr double mm = 1e-3;
constexpr double delta = 0.4 * mm;  // the paper's qualitative horizon (Sect. 4.1)

using crack_test::notch;
}  // namespace

TEST_CASE("measure_oscillation on a sampled sine with an offset mean", "[crack]") {
  // 4.3 wavelengths: the sample mean is offset from the sine's midline, which
  // the same-direction crossing spacing cancels.
  std::vector<double> x, y;
  const double lambda = 5 * mm, A = 1.2 * mm;
  for (double xx = 0; xx <= 4.3 * lambda; xx += 0.02 * mm) {
    x.push_back(xx);
    y.push_back(0.3 * mm + A * std::sin(2 * M_PI * xx / lambda));
  }
  const Oscillation o = measure_oscillation(x, y, 0.4 * mm);
  // sampling at lambda/250 with linear interpolation of crossings: error << 0.1 %
  CHECK(o.wavelength == Approx(lambda).epsilon(1e-3));
  // extrema are sampled within 0.02 mm / 2 of the peak: |error| <= A (1 - cos(pi/250)) ~ 1e-4 A; the
  // mean offset (~A/(2 pi 4.3) (1 - cos 0.3*2pi)) shifts extrema by up to ~0.05 A, the median halves it
  CHECK(o.amplitude == Approx(A).epsilon(0.05));
  CHECK(o.half_waves >= 8);
}

TEST_CASE("crack analysis: only the notch -> none", "[crack]") {
  Plate p;
  p.init(20 * mm, 8 * mm, delta);
  notch(p, 0.3 * p.g.dx);
  p.update_damage();
  const CrackPath c = analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm));
  CHECK(c.type == "none");
  CHECK(c.branches == 0);
  // the tip reported is the notch tip: the last D >= 0.35 column lies within one horizon of it
  CHECK(std::abs(c.tip_x - 1 * mm) < delta);
  CHECK(std::isnan(measure_oscillation({}, {}, 1).wavelength));
}

TEST_CASE("crack analysis: a short advance (< 2 horizons) is still none", "[crack]") {
  Plate p;
  p.init(20 * mm, 8 * mm, delta);
  crack_test::cut_segment(p, 0.0, 0.01 * mm, 1 * mm + 1.5 * delta, 0.01 * mm);
  p.update_damage();
  const CrackPath c = analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm));
  CHECK(c.type == "none");
}

TEST_CASE("crack analysis: straight crack", "[crack]") {
  Plate p;
  p.init(24 * mm, 8 * mm, delta);
  crack_test::cut_segment(p, 0.0, 0.01 * mm, 18 * mm, 0.01 * mm);
  p.update_damage();
  const CrackPath c = analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm));
  CHECK(c.type == "straight");
  CHECK(c.branches == 1);
  // The D >= 0.35 region ends within a horizon of the geometric tip (a node ahead of the tip on the
  // line has lost about a quarter of its bonds).
  CHECK(std::abs(c.tip_x - 18 * mm) < delta);
  // the damage-weighted centre of a straight crack sits within one grid cell of the line
  CHECK(std::abs(c.mean_y - 0.01 * mm) < p.g.dx);
  CHECK(c.deviation < p.g.dx);
  CHECK(c.single_fraction == Approx(1.0));
  REQUIRE(!c.main.x.empty());
  CHECK(c.main.length() == Approx(18 * mm - (1 * mm + delta)).margin(2 * delta));
}

TEST_CASE("find_tip: an isolated damaged node or a separate crack ahead does not move the tip", "[crack]") {
  Plate p;
  p.init(24 * mm, 8 * mm, delta);
  crack_test::cut_segment(p, 0.0, 0.01 * mm, 10 * mm, 0.01 * mm);  // the crack: 10 mm from the edge
  p.update_damage();
  const Tip t0 = find_tip(p.g, p.damage, 0.35);
  REQUIRE(t0.found);
  CHECK(std::abs(t0.x - 10 * mm) < delta);  // as in "straight crack": within a horizon
  // a node with every bond broken far ahead (hard deck isolated_node) and a short
  // separate crack near the oven end, both right of the crack tip
  std::vector<double> D = p.damage;
  D[p.g.index(p.g.nx - 20, p.g.ny / 2 + 30)] = 1.0;
  Plate q;
  q.init(24 * mm, 8 * mm, delta);
  crack_test::cut_segment(q, 18 * mm, 2 * mm, 19 * mm, 2 * mm);  // shorter than the crack
  q.update_damage();
  for (std::size_t n = 0; n < D.size(); ++n) D[n] = std::max(D[n], q.damage[n]);
  const Tip t = find_tip(p.g, D, 0.35);
  CHECK(t.x == t0.x);
  CHECK(t.y == t0.y);
  CHECK(t.damaged_nodes > t0.damaged_nodes);  // they are still counted as damaged
}

// TipFinder keeps its buffers between calls (CrackAnalysis's per-step search):
// one finder fed a sequence of fields (growing cracks, a field without damage,
// another grid, a tie) must give what a fresh find_tip gives on each, bit for
// bit; a buffer not reset between calls would join sets of an earlier field.
// The tie: two separate cracks of the same node count, side by side; the set
// found first in index order (j, then i: the lower crack) is the crack, as the
// comment in find_tip states, so its right end is the tip.
TEST_CASE("TipFinder: buffers kept between calls give find_tip's result; ties go to the first set in index order",
          "[crack]") {
  Plate p;
  p.init(24 * mm, 8 * mm, delta);
  notch(p, 0.3 * p.g.dx);
  std::vector<std::vector<double>> fields;
  for (double x_tip : {3 * mm, 7 * mm, 12 * mm}) {
    crack_test::cut_segment(p, 1 * mm, 0.3 * p.g.dx, x_tip, 0.3 * p.g.dx + 0.05 * (x_tip - 1 * mm));
    p.update_damage();
    fields.push_back(p.damage);
  }
  fields.push_back(std::vector<double>(p.g.size(), 0.0));  // no damage at all
  fields.push_back(fields[1]);
  TipFinder finder;
  for (std::size_t k = 0; k < fields.size(); ++k) {
    INFO("field " << k);
    const Tip a = finder(p.g, fields[k], 0.35), b = find_tip(p.g, fields[k], 0.35);
    CHECK(a.found == b.found);
    CHECK(a.damaged_nodes == b.damaged_nodes);
    if (b.found) {
      CHECK(a.x == b.x);
      CHECK(a.y == b.y);
    }
  }
  CHECK_FALSE(finder(p.g, fields[3], 0.35).found);
  CHECK(finder(p.g, fields[2], 0.35).x > finder(p.g, fields[0], 0.35).x);
  // another grid through the same finder, with a tie: two bands of damaged
  // nodes of the same size (3 rows x 60 columns, D = 0.5), 40 rows apart (not
  // 8-connected); the lower band ends at column 89, the upper one at column 149
  Plate q;
  q.init(16 * mm, 6 * mm, delta);
  std::vector<double> D(q.g.size(), 0.0);
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 60; ++i) {
      D[q.g.index(30 + i, 10 + j)] = 0.5;   // lower band: columns 30..89, rows 10..12
      D[q.g.index(90 + i, 50 + j)] = 0.5;   // upper band: columns 90..149, rows 50..52
    }
  const Tip fresh = find_tip(q.g, D, 0.35), reused = finder(q.g, D, 0.35);
  REQUIRE(fresh.found);
  CHECK(reused.x == fresh.x);
  CHECK(reused.y == fresh.y);
  CHECK(reused.damaged_nodes == fresh.damaged_nodes);
  CHECK(fresh.damaged_nodes == 360);
  CHECK(fresh.x == q.g.x(89));  // the lower band's end: its set comes first in index order
  CHECK(fresh.y == Approx(q.g.y(11)).margin(1e-15));
  // and back to the first grid: the finder's buffers follow the grid
  const Tip again = finder(p.g, fields[2], 0.35), ref = find_tip(p.g, fields[2], 0.35);
  CHECK(again.x == ref.x);
  CHECK(again.y == ref.y);
}

TEST_CASE("crack analysis: a straight crack tilted by 5 degrees is not oscillating", "[crack]") {
  Plate p;
  p.init(24 * mm, 8 * mm, delta);
  notch(p, 0.3 * p.g.dx);
  const double t = std::tan(5 * M_PI / 180);
  crack_test::cut_segment(p, 1 * mm, 0.3 * p.g.dx, 15 * mm, 0.3 * p.g.dx + 14 * mm * t);
  p.update_damage();
  const CrackPath c = analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm));
  // deviation ~ 0.6 mm > a_thr = 0.4 mm but only one "half-wave": irregular (a curved/tilted path)
  CHECK(c.type != "oscillating");
  CHECK(c.branches == 1);
}

TEST_CASE("crack analysis: sine paths of known wavelength and amplitude", "[crack]") {
  struct Case {
    double lambda, A, w, L;
  };
  for (const Case& k : {Case{5 * mm, 1.2 * mm, 12 * mm, 30 * mm}, Case{7 * mm, 2.0 * mm, 14 * mm, 32 * mm},
                        Case{3.5 * mm, 0.8 * mm, 10 * mm, 24 * mm}}) {
    Plate p;
    p.init(k.L, k.w, delta);
    notch(p, 0.0);
    crack_test::cut_sine(p, 1 * mm, k.L - 4 * mm, k.A, k.lambda, 0.0, 0.05 * mm);
    p.update_damage();
    const CrackPath c = analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm));
    INFO(std::setprecision(8) << "lambda " << k.lambda << " A " << k.A << ": type " << c.type << " wavelength " << c.wavelength
                   << " amplitude " << c.amplitude << " half-waves " << c.half_waves << " single "
                   << c.single_fraction << " branches " << c.branches);
    CHECK(c.type == "oscillating");
    CHECK(c.branches == 1);
    // the bound: wavelength within 2 %
    CHECK(c.wavelength == Approx(k.lambda).epsilon(0.02));
    // amplitude: the damage-weighted centre at an extremum is pulled towards the concave side
    // (the damage band of a curved crack is asymmetric), and the column run at the steep flanks
    // is long; 5 % of A (<= 0.1 mm = 1.5 dx) covers both
    CHECK(c.amplitude == Approx(k.A).epsilon(0.05));
    CHECK(c.tip_x == Approx(k.L - 4 * mm).margin(delta));
  }
}

TEST_CASE("crack analysis: two branches", "[crack]") {
  Plate p;
  p.init(28 * mm, 12 * mm, delta);
  notch(p, 0.0);
  crack_test::cut_segment(p, 1 * mm, 0.0, 24 * mm, 0.0);
  // side branch leaving the main crack at x = 10 mm (as in Fig. 11: "a secondary branch starts from
  // a point along the main crack"), 3 mm above it from x = 14 mm on
  crack_test::cut_polyline(p, {10 * mm, 14 * mm, 22 * mm}, {0.0, 3 * mm, 3 * mm});
  p.update_damage();
  const CrackPath c = analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm));
  CHECK(c.type == "branched");
  CHECK(c.branches == 2);
  REQUIRE(c.chains.size() >= 2);
  // main path = the longest chain (the straight one to 24 mm), the branch reaches 22 mm
  CHECK(c.main.x.back() == Approx(24 * mm).margin(delta));
  CHECK(c.chains[1].x.back() == Approx(22 * mm).margin(delta));
  CHECK(c.chains[1].y.back() == Approx(3 * mm).margin(p.g.dx));
}

TEST_CASE("crack analysis: three parallel branches", "[crack]") {
  Plate p;
  p.init(28 * mm, 14 * mm, delta);
  notch(p, 0.0);
  crack_test::cut_segment(p, 1 * mm, 0.0, 24 * mm, 0.0);
  crack_test::cut_polyline(p, {8 * mm, 12 * mm, 22 * mm}, {0.0, 3 * mm, 3 * mm});
  crack_test::cut_polyline(p, {9 * mm, 13 * mm, 20 * mm}, {0.0, -3.5 * mm, -3.5 * mm});
  p.update_damage();
  const CrackPath c = analyse_damage(p.g, p.damage, CrackOptions::for_plate(p.g, delta, 1 * mm));
  CHECK(c.type == "branched");
  CHECK(c.branches == 3);
}

TEST_CASE("crack analysis: bad input is reported, not crashed on", "[crack]") {
  Plate p;
  p.init(10 * mm, 4 * mm, delta);
  CrackOptions o = CrackOptions::for_plate(p.g, delta, 1 * mm);
  std::vector<double> short_field(10, 0.0);
  CHECK_THROWS_WITH(analyse_damage(p.g, short_field, o), Catch::Contains("damage field has 10 values"));
  p.damage[5] = std::nan("");
  CHECK_THROWS_WITH(analyse_damage(p.g, p.damage, o), Catch::Contains("non-finite damage at node 5"));
  p.damage[5] = 0;
  o.threshold = 1.5;
  CHECK_THROWS_WITH(analyse_damage(p.g, p.damage, o), Catch::Contains("threshold"));
}

// A 20 x 8 mm notched plate and what a crack analysis needs to see its steps:
// the fields, and a cold front from 2 mm in steps of 0.5 mm.
struct NotchedRun {
  Plate p;
  Material mat;
  Log log{Log::Quiet};
  Fields f;
  ColdFront front;
  NotchedRun() {
    p.init(20 * mm, 8 * mm, delta);
    notch(p, 0.0);
    f.resize(p.g.size());
    front.start = 2 * mm;
    front.increment = 0.5 * mm;
  }
  RunState state(int k, int steps) { return {p.g, p.s, mat, *p.b, f, StepInfo{k, steps, front.at(k), 0}, 300, log}; }
};

TEST_CASE("crack plugin: a step with the last step's damage reuses its tip, any change searches again", "[crack]") {
  // find_tip is a function of the damage alone, so the reuse is exact: every
  // record must equal find_tip on that step's damage, bit for bit.
  NotchedRun run;
  Plate& p = run.p;
  Fields& f = run.f;
  const ColdFront& front = run.front;
  CrackAnalysis a(CrackOptions::for_plate(p.g, delta, 1 * mm));
  std::vector<Tip> direct;
  // steps 0-11: a cut every third step (k = 3, 6, 9); in between nothing changes
  for (int k = 0; k <= 11; ++k) {
    if (k > 0 && k % 3 == 0) crack_test::cut_segment(p, (k / 3) * mm, 0.0, (k / 3 + 1) * mm, 0.0);
    compute_damage(p.g, p.s, *p.b, f.damage);
    if (k == 10) f.damage[p.g.index(0, 0)] += 1e-12;  // one node, one ulp-scale change: searched again
    a.on_step(run.state(k, 11));
    direct.push_back(find_tip(p.g, f.damage, a.options().threshold));
  }
  // searches: step 0, the cuts at 3, 6, 9, the perturbed step 10 and step 11 (back to the unperturbed damage)
  CHECK(a.tip_searches() == 6);
  CHECK(a.tip_reuses() == 6);
  REQUIRE(a.history().size() == direct.size());
  for (std::size_t k = 0; k < direct.size(); ++k) {
    INFO("step " << k);
    CHECK(std::memcmp(&a.history()[k].tip_x, &direct[k].x, sizeof(double)) == 0);
    CHECK(std::memcmp(&a.history()[k].tip_y, &direct[k].y, sizeof(double)) == 0);
    CHECK(a.history()[k].damaged_nodes == static_cast<std::int64_t>(direct[k].damaged_nodes));
  }
  CHECK(a.history()[5].tip_x < a.history()[6].tip_x);  // the cut of step 6 moved the tip
}

TEST_CASE("crack plugin: tip history, summary keys, checkpoint round trip, HDF5 output", "[crack]") {
  NotchedRun run;
  Plate& p = run.p;
  Fields& f = run.f;
  const ColdFront& front = run.front;
  CrackAnalysis a(CrackOptions::for_plate(p.g, delta, 1 * mm));
  // grow a straight crack 1 mm per step for 10 steps
  for (int k = 0; k <= 10; ++k) {
    if (k > 0) crack_test::cut_segment(p, (k) * mm, 0.0, (k + 1) * mm, 0.0);
    compute_damage(p.g, p.s, *p.b, f.damage);
    a.on_step(run.state(k, 10));
  }
  REQUIRE(a.history().size() == 11);
  for (const TipRecord& r : a.history()) {
    // tip = last D >= 0.35 column: within one horizon behind the cut's end
    CHECK(r.tip_x == Approx((r.step + 1) * mm).margin(delta));
    CHECK(r.tip_z == Approx(r.tip_x - front.at(static_cast<int>(r.step))).margin(1e-15));
  }
  RunState st = run.state(10, 10);
  Summary s;
  a.finish(st, s);
  CHECK(s.text("crack.type") == "\"straight\"");  // Summary::text is the YAML text
  CHECK(s.number("crack.branches") == 1);
  CHECK(s.number("crack.tip_x") == Approx(11 * mm).margin(delta));
  CHECK(std::isnan(s.number("crack.wavelength")));  // not oscillating -> .nan
  CHECK(s.yaml().find("crack.wavelength: .nan") != std::string::npos);

  const std::string dir = PERITHERM_BINARY_DIR "/tests/tmp_crack";
  std::filesystem::create_directories(dir);
  {
    H5File ck = H5File::create(dir + "/ck.h5");
    CheckpointWriter w(ck, "/analysis0");
    a.save(w);
  }
  CrackAnalysis b(CrackOptions::for_plate(p.g, delta, 1 * mm));
  {
    const H5File ck = H5File::open_read(dir + "/ck.h5");
    CheckpointReader r(ck, "/analysis0");
    b.load(r);
  }
  REQUIRE(b.history().size() == a.history().size());
  for (std::size_t k = 0; k < a.history().size(); ++k) {
    // bit-identical after the round trip (resume must reproduce the uninterrupted run)
    CHECK(b.history()[k].tip_x == a.history()[k].tip_x);
    CHECK(b.history()[k].tip_z == a.history()[k].tip_z);
    CHECK(b.history()[k].damaged_nodes == a.history()[k].damaged_nodes);
  }
  CHECK(b.equilibrium_tip_z() == a.equilibrium_tip_z());
  {
    H5File out = H5File::create(dir + "/out.h5");
    a.write(out);
  }
  const H5File in = H5File::open_read(dir + "/out.h5");
  CHECK(in.read_doubles("/crack/tip_history/tip_x").size() == 11);
  CHECK(in.read_i64("/crack/tip_history/step").back() == 10);
  CHECK(in.attr_string("/crack", "type") == "straight");
  const auto dims = in.dims("/crack/path/main");
  REQUIRE(dims.size() == 2);
  CHECK(dims[1] == 2);
  CHECK(dims[0] == a.path()->main.x.size());
}
