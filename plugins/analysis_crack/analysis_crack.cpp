#include "analysis_crack.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

#include "core/copy_threads.hpp"
#include "core/error.hpp"
#include "core/registry.hpp"
#include "core/schema.hpp"
#include "io/h5.hpp"

namespace peritherm::crack {

Schema crack_schema() {
  Schema s("crack",
           "crack-tip history every step; at the end the crack path, class (no_growth | straight | "
           "dying_oscillation | stable_oscillation | branched | hybrid | multiple_branching | irregular), "
           "wavelength, amplitude and its trend, branches and separate (edge) cracks from the damage field "
           "(docs/analysis.md)");
  s.add_real("threshold", 0.35, Dimension::None,
             "damage D (Eq. 11) at or above which a node is on the crack: a node on a clean crack face has lost "
             "about half its bonds by weight (D ~ 0.4-0.5), a node a horizon away far fewer")
      .range(0, 1, true, false);
  s.add_real("notch_length", 1e-3, Dimension::Length,
             "x-extent of the pre-crack from the left edge; the notch tip is at x0 + notch_length")
      .range(0, std::nullopt);
  s.add_optional_real("ignore_length", Dimension::Length,
                      "columns with x < x0 + ignore_length are not analysed (default notch_length + horizon)");
  s.add_optional_real("notch_tip_y", Dimension::Length,
                      "y of the pre-crack tip: the crack system holding the damaged node nearest (notch tip x, this) "
                      "is the main crack (default the plate's centre line)");
  s.add_real("min_advance_horizons", 2.0, Dimension::None,
             "class no_growth when the tip advanced less than this many horizons past the notch tip (the notch's own "
             "damage zone reaches about one horizon ahead of it)")
      .range(0, std::nullopt);
  s.add_real("straight_amplitude_fraction", 0.02, Dimension::None,
             "amplitude threshold a_thr = max(this * w, straight_amplitude_cells * dx): a main path whose half "
             "peak-to-peak deviation is below a_thr is straight; an oscillation's half-waves must reach a_thr")
      .range(0, 1);
  s.add_real("straight_amplitude_cells", 3.0, Dimension::None,
             "floor of a_thr in grid cells (the damage band is 2-4 nodes thick; its centre wanders by about one cell)")
      .range(0, std::nullopt);
  s.add_real("min_wavelengths", 1.5, Dimension::None,
             "an oscillation needs at least 2 * this half-waves with |extremum| >= a_thr")
      .range(0.5, std::nullopt);
  s.add_real("single_branch_fraction", 0.9, Dimension::None,
             "an unbranched oscillation needs one crack cluster per column over this fraction of the main path")
      .range(0, 1);
  s.add_real("dying_ratio", 0.5, Dimension::None,
             "dying_oscillation: amplitude over the last wavelength / first complete half-wave <= this and below "
             "a_thr; stable_oscillation: > this and >= a_thr")
      .range(0, 1);
  s.add_real("branch_length_fraction", 0.1, Dimension::None,
             "branched when >= 2 separate crack clusters of the main crack exist in every column over "
             "max(this * w, branch_length_cells * dx) of x")
      .range(0, 1);
  s.add_real("branch_length_cells", 18.0, Dimension::None,
             "floor of the branch length in grid cells (the two-cluster stretch at a kink or junction is shorter)")
      .range(0, std::nullopt);
  s.add_real("min_piece_horizons", 1.0, Dimension::None,
             "connected damage pieces (and separate cracks) shorter than this many horizons are ignored as noise: "
             "one broken bond damages nodes over about a horizon")
      .range(0, std::nullopt);
  s.add_int("gap_columns", 1, "a crack path may skip this many grid columns without damage").range(0, 8);
  s.add_int("link_cells", 1, "clusters of neighbouring columns link when their rows overlap within this many cells")
      .range(0, 8);
  return s;
}

CrackAnalysis::CrackAnalysis(const Params& p, const Setup& s) {
  const double notch = p.real("notch_length");
  opt_ = CrackOptions::for_plate(s.grid, s.stencil.horizon, notch);
  opt_.threshold = p.real("threshold");
  if (auto ig = p.optional_real("ignore_length")) {
    if (*ig < 0) p.error("ignore_length", "must be >= 0");
    opt_.x_min = s.grid.x0 + *ig;
  }
  if (auto ny = p.optional_real("notch_tip_y")) opt_.notch_tip_y = *ny;
  opt_.min_advance_horizons = p.real("min_advance_horizons");
  opt_.straight_amplitude_fraction = p.real("straight_amplitude_fraction");
  opt_.straight_amplitude_cells = p.real("straight_amplitude_cells");
  opt_.min_wavelengths = p.real("min_wavelengths");
  opt_.single_branch_fraction = p.real("single_branch_fraction");
  opt_.dying_ratio = p.real("dying_ratio");
  opt_.branch_length_fraction = p.real("branch_length_fraction");
  opt_.branch_length_cells = p.real("branch_length_cells");
  opt_.min_piece_horizons = p.real("min_piece_horizons");
  opt_.gap_columns = static_cast<int>(p.integer("gap_columns"));
  opt_.link_cells = static_cast<int>(p.integer("link_cells"));
  if (!(opt_.horizon > 0)) p.error("threshold", "crack analysis needs a horizon > 0");
  if (notch >= s.grid.length()) p.error("notch_length", "is not shorter than the plate");
}

void CrackAnalysis::on_step(const RunState& state) {
  const int k = state.step.step;
  // A step done again (after a resume) replaces what was recorded for it.
  while (!history_.empty() && history_.back().step >= k) history_.pop_back();
  // A step in which no bond broke has the damage of the last one, bit for bit,
  // and so its tip: a memcmp of N doubles instead of the tip search (TipFinder:
  // 0.45 ms at 405k nodes since session 12; the plate-wide union-find before it
  // took 7-9 ms).
  const std::span<const double> D = state.fields.damage;
  // (the comparison and the copy on the host's threads: 3.2 MB each at 405k nodes)
  const bool same = !last_damage_.empty() && last_damage_.size() == D.size() &&
                    equal_on_threads(last_damage_.data(), D.data(), sizeof(double) * D.size());
  if (same) {
    ++tip_reuses_;
  } else {
    last_tip_ = tip_finder_(state.grid, D, opt_.threshold);
    last_damage_.resize(D.size());
    copy_on_threads(last_damage_.data(), D.data(), sizeof(double) * D.size());
    ++tip_searches_;
  }
  const Tip& t = last_tip_;
  TipRecord r;
  r.step = k;
  r.front = state.step.front;
  r.tip_x = t.x;
  r.tip_y = t.y;
  r.tip_z = t.found ? t.x - state.step.front : nan;
  r.damaged_nodes = static_cast<std::int64_t>(t.damaged_nodes);
  history_.push_back(r);
}

double CrackAnalysis::equilibrium_tip_z() const {
  if (history_.empty()) return nan;
  const std::int64_t half = history_.back().step / 2;
  std::vector<double> z;
  for (const TipRecord& r : history_)
    if (r.step >= half && std::isfinite(r.tip_z) &&
        r.tip_x - opt_.notch_tip_x >= opt_.min_advance_horizons * opt_.horizon)
      z.push_back(r.tip_z);
  if (z.empty()) return nan;
  std::sort(z.begin(), z.end());
  const std::size_t n = z.size();
  return n % 2 ? z[n / 2] : 0.5 * (z[n / 2 - 1] + z[n / 2]);
}

void CrackAnalysis::finish(const RunState& state, Summary& summary) {
  path_ = analyse_damage(state.grid, state.fields.damage, opt_);
  finish_summary(summary);
}

void CrackAnalysis::finish_summary(Summary& summary) const {
  if (!path_) return;
  const CrackPath& c = *path_;
  // wavelength and amplitude are those of an oscillation the class names
  const bool osc = c.cls == "dying_oscillation" || c.cls == "stable_oscillation" || c.cls == "hybrid";
  summary.set("crack.type", c.type);
  summary.set("crack.wavelength", osc ? c.wavelength : nan);
  summary.set("crack.amplitude", osc ? c.amplitude : nan);
  summary.set("crack.tip_x", c.tip_x);
  summary.set("crack.branches", static_cast<long long>(c.branches));
  summary.set("crack.tip_y", c.tip_y);
  summary.set("crack.tip_z", history_.empty() ? nan : history_.back().tip_z);
  summary.set("crack.tip_z_equilibrium", equilibrium_tip_z());
  summary.set("crack.class", c.cls);
  summary.set("crack.class_reason", c.reason);
  summary.set("crack.amplitude_threshold", c.amplitude_threshold);
  summary.set("crack.half_waves", static_cast<long long>(c.half_waves));
  summary.set("crack.amplitude_start", c.oscillation.amplitude_start);
  summary.set("crack.amplitude_end", c.oscillation.amplitude_end);
  summary.set("crack.amplitude_trend", c.oscillation.amplitude_trend);
  summary.set("crack.decay_length", c.oscillation.decay_length);
  summary.set("crack.branch_x", c.branch_x);
  summary.set("crack.edge_cracks", static_cast<long long>(c.edge_cracks));
  summary.set("crack.separate_cracks", static_cast<long long>(c.separate.size()));
  std::string origins;
  std::vector<double> sx, sy;
  for (const SeparateCrack& e : c.separate) {
    origins += (origins.empty() ? "" : ",") + e.origin;
    sx.push_back(e.x);
    sy.push_back(e.y);
  }
  summary.set("crack.separate_origin", origins);
  summary.set("crack.separate_x", sx);
  summary.set("crack.separate_y", sy);
}

namespace {
template <class F>
std::vector<double> column(const std::vector<TipRecord>& h, F f) {
  std::vector<double> v;
  v.reserve(h.size());
  for (const TipRecord& r : h) v.push_back(f(r));
  return v;
}
std::vector<double> rows(const Polyline& p) {
  std::vector<double> v;
  for (std::size_t k = 0; k < p.x.size(); ++k) {
    v.push_back(p.x[k]);
    v.push_back(p.y[k]);
  }
  return v;
}
}  // namespace

void CrackAnalysis::write_output(H5File& f) const {
  const std::string g = "/crack/tip_history";
  std::vector<std::int64_t> steps, counts;
  for (const TipRecord& r : history_) {
    steps.push_back(r.step);
    counts.push_back(r.damaged_nodes);
  }
  f.write(g + "/step", std::span<const std::int64_t>(steps));
  f.write(g + "/front", column(history_, [](const TipRecord& r) { return r.front; }));
  f.write(g + "/tip_x", column(history_, [](const TipRecord& r) { return r.tip_x; }));
  f.write(g + "/tip_y", column(history_, [](const TipRecord& r) { return r.tip_y; }));
  f.write(g + "/tip_z", column(history_, [](const TipRecord& r) { return r.tip_z; }));
  f.write(g + "/damaged_nodes", std::span<const std::int64_t>(counts));
  f.attr(g, "units", std::string("m"));
  f.attr("/crack", "threshold", opt_.threshold);
  f.attr("/crack", "horizon", opt_.horizon);
  f.attr("/crack", "notch_tip_x", opt_.notch_tip_x);
  f.attr("/crack", "x_min", opt_.x_min);
  f.attr("/crack", "notch_tip_y", opt_.notch_tip_y);
  if (!path_) return;
  const CrackPath& c = *path_;
  f.attr("/crack", "type", c.type);
  f.attr("/crack", "class", c.cls);
  f.attr("/crack", "edge_cracks", static_cast<long long>(c.edge_cracks));
  f.attr("/crack", "branches", static_cast<long long>(c.branches));
  f.attr("/crack", "wavelength", c.wavelength);
  f.attr("/crack", "amplitude", c.amplitude);
  f.attr("/crack", "tip_x", c.tip_x);
  f.attr("/crack", "tip_y", c.tip_y);
  for (std::size_t b = 0; b < c.chains.size(); ++b) {
    char name[32];
    if (b == 0)
      std::snprintf(name, sizeof name, "main");
    else
      std::snprintf(name, sizeof name, "branch_%03zu", b);
    const std::vector<double> v = rows(c.chains[b]);
    f.write("/crack/path/" + std::string(name), std::span<const double>(v), {c.chains[b].x.size(), 2});
  }
}

void CrackAnalysis::save(CheckpointWriter& w) const {
  std::vector<std::int64_t> steps, counts;
  for (const TipRecord& r : history_) {
    steps.push_back(r.step);
    counts.push_back(r.damaged_nodes);
  }
  w.write("step", std::span<const std::int64_t>(steps));
  w.write("damaged_nodes", std::span<const std::int64_t>(counts));
  // Doubles are stored bit-exactly by HDF5, so a resumed run's history (and
  // therefore its summary) equals the uninterrupted one.
  const auto f = column(history_, [](const TipRecord& r) { return r.front; });
  const auto x = column(history_, [](const TipRecord& r) { return r.tip_x; });
  const auto y = column(history_, [](const TipRecord& r) { return r.tip_y; });
  const auto z = column(history_, [](const TipRecord& r) { return r.tip_z; });
  w.write("front", std::span<const double>(f));
  w.write("tip_x", std::span<const double>(x));
  w.write("tip_y", std::span<const double>(y));
  w.write("tip_z", std::span<const double>(z));
}

void CrackAnalysis::load(CheckpointReader& r) {
  history_.clear();
  path_.reset();
  if (!r.has("step")) return;  // checkpoint written before any step
  const auto steps = r.i64("step");
  const auto counts = r.i64("damaged_nodes");
  const auto f = r.doubles("front"), x = r.doubles("tip_x"), y = r.doubles("tip_y"), z = r.doubles("tip_z");
  const std::size_t n = steps.size();
  if (counts.size() != n || f.size() != n || x.size() != n || y.size() != n || z.size() != n)
    throw RunError("crack analysis: checkpoint tip history has inconsistent lengths");
  history_.resize(n);
  for (std::size_t k = 0; k < n; ++k) history_[k] = {steps[k], f[k], x[k], y[k], z[k], counts[k]};
}

}  // namespace peritherm::crack

namespace peritherm::plugins {

void register_analysis_crack(Registry& reg) {
  reg.add_analysis(crack::crack_schema(), [](const Params& p, const Setup& s) -> std::unique_ptr<Analysis> {
    return std::make_unique<crack::CrackAnalysis>(p, s);
  });
  reg.add_command("analyze", "analyze RESULT.h5 [--step K] [--threshold D]  re-classify the crack of a results file (YAML)",
                  analyze_command);
}

}  // namespace peritherm::plugins
