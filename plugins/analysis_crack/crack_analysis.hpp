#pragma once
// Crack-path extraction and classification from a nodal damage field (Eq. 11).
// Pure functions: no run, no I/O; tested on synthetic damage fields
// (tests/unit/test_crack_analysis.cpp). The algorithm and every threshold are
// explained in docs/analysis.md.
//
//   1. columns: for every grid column x_i >= x_min, the connected runs of nodes
//      with D >= threshold are "clusters"; a cluster's centre is the
//      damage-weighted mean y of its run.
//   2. links: clusters of columns i and i' (i < i' <= i + 1 + gap_columns) are
//      linked when their y-intervals, widened by link_cells * dx, overlap. The
//      links form a DAG ordered by x.
//   3. pieces: connected components of that graph; pieces shorter in x than
//      min_piece_horizons * delta are noise and dropped.
//   4. crack systems: the 8-connected sets of damaged nodes over the whole
//      plate (notch included), joined where a link of step 2 bridges them. The
//      system holding the notch tip is the main crack; steps 5-7 use only its
//      clusters. Every other system of at least min_piece_horizons * delta is
//      a separate crack (from the left end, an edge, or the interior), counted
//      apart and never as a branch.
//   5. chains: the longest chain (arc length of the centre polyline, DP over
//      the DAG) is the main path; removing it and repeating gives the branch
//      polylines (each starts at the cluster it leaves the previous chain from).
//   6. branches = the largest k such that >= k clusters of kept pieces exist in
//      every column of a contiguous x-range at least a branch length long.
//   7. a path's y(x) - mean: hysteresis zero crossings (band a_thr/2) give
//      half-waves; wavelength from the spacing of crossings of the same
//      direction; amplitude = median |extremum| of complete half-waves; trend
//      = amplitude over the last wavelength / first complete half-wave.
//   8. class: no_growth | straight | dying_oscillation | stable_oscillation |
//      branched | hybrid | multiple_branching | irregular (docs/analysis.md,
//      "Classes"); type is its coarse family none | straight | oscillating |
//      branched | irregular (the values sweeps and older scripts read).
#include <cstddef>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "grid/grid.hpp"

namespace peritherm::crack {

inline constexpr double nan = std::numeric_limits<double>::quiet_NaN();

struct CrackOptions {
  double threshold = 0.35;   // damage of a node on a crack face (see docs/analysis.md)
  double horizon = 0;        // delta (m), required (> 0)
  double notch_tip_x = 0;    // x of the pre-crack tip (m), absolute plate coordinate
  double notch_tip_y = nan;  // y of the pre-crack tip (m); NaN: the plate's centre line
  double x_min = 0;          // columns with x < x_min are ignored (pre-crack region)
  int gap_columns = 1;       // a chain may skip this many columns without clusters
  int link_cells = 1;        // y-interval widening (cells) when linking clusters
  // Resolution of the damage field itself (it scales with delta, so these do too):
  double min_piece_horizons = 1.0;     // pieces / separate cracks shorter than this are noise
  double min_advance_horizons = 2.0;   // no_growth when the tip advanced less past the notch
  // Shape thresholds: a fraction of the plate width w, floored at a few grid cells
  // (never in horizons, so that a delta-convergence study keeps the same classes):
  double straight_amplitude_fraction = 0.02;  // a_thr = max(this * w,
  double straight_amplitude_cells = 3.0;      //   this * dx)
  double branch_length_fraction = 0.1;  // branch: >= 2 cracks side by side over
  double branch_length_cells = 18.0;    //   max(this * w, this * dx) of x
  double min_wavelengths = 1.5;        // oscillation: at least this many wavelengths above a_thr
  double single_branch_fraction = 0.9; // oscillation: one cluster per column over this fraction
  double dying_ratio = 0.5;            // dying: A_end / A_start <= this (and A_end < a_thr);
                                       // stable: A_end / A_start > this and A_end >= a_thr

  // Defaults for a plate whose notch starts at the left edge: notch tip at
  // x0 + notch_length, ignore x < x0 + notch_length + delta.
  static CrackOptions for_plate(const Grid& g, double horizon, double notch_length = 1e-3);
};

struct Cluster {
  int column = 0;  // grid column i
  int j_lo = 0, j_hi = 0;  // rows of the run (inclusive)
  double x = 0, y = 0;     // node x, damage-weighted centre y (m)
  double weight = 0;       // sum of D over the run
  int piece = -1;          // connected component (-1: dropped as noise)
  int system = -1;         // crack system (step 7)
};

struct Polyline {
  std::vector<double> x, y;  // m
  double length() const;
};

// One half-wave of a path about its mean line (step 6).
struct HalfWave {
  int sign = 0;        // +1 above the mean line, -1 below
  double x = nan;      // x of the extremum (m)
  double amplitude = 0;  // |extremum| (m)
  bool complete = false;  // a crossing on both sides
};

// Step 6 on its own, for any sampled curve y(x) (x increasing): used by the
// analysis and the tests.
struct Oscillation {
  double mean = nan, deviation = nan;
  int half_waves = 0, crossings = 0;  // half_waves: |extremum| >= a_thr
  double wavelength = nan, amplitude = nan;
  std::vector<HalfWave> waves;  // every hysteresis half-wave, in x order
  // Trend along x:
  double amplitude_start = nan;  // |extremum| of the first complete half-wave (else the first)
  double amplitude_end = nan;    // half peak-to-peak over the last wavelength before the end
  double amplitude_trend = nan;  // amplitude_end / amplitude_start
  double decay_length = nan;     // l in A ~ exp(-x / l), least squares over the half-waves
                                 // (m; < 0: growing; NaN: fewer than 3 half-waves)
};

// A crack that does not belong to the notch's crack system (step 7).
struct SeparateCrack {
  std::string origin;   // left_end | right_end | top_edge | bottom_edge | interior
  double x = nan, y = nan;  // where it starts: its node on that edge (interior: its leftmost node)
  double x_lo = nan, x_hi = nan;  // x-extent (m)
  std::size_t nodes = 0;  // damaged nodes
};

struct CrackPath {
  std::string cls = "no_growth";  // the class (step 8)
  std::string type = "none";      // none | straight | oscillating | branched | irregular
  std::string reason;             // one line: why this class (thresholds met or missed)
  // Tip: rightmost column with a kept cluster of the main system (x >= x_min); if
  // there is none, the rightmost node with D >= threshold anywhere (the notch tip), else NaN.
  double tip_x = nan, tip_y = nan;
  double tip_advance = 0;      // tip_x - notch_tip_x of the kept pieces (0 if none)
  int branches = 0;            // see step 5 (main system only)
  std::vector<double> branch_x;  // x where each branch chain (>= branch length) leaves an earlier chain (m)
  double amplitude_threshold = 0;  // a_thr (m)
  double branch_length = 0;        // minimum side-by-side length of a branch (m)
  double mean_y = nan;         // mean of the main path's y (m)
  double deviation = nan;      // half peak-to-peak of y - mean over the main path (m)
  int half_waves = 0;          // half-waves with |extremum| >= a_thr (of the measured chain)
  int crossings = 0;           // hysteresis zero crossings (of the measured chain)
  double wavelength = nan;     // measured wherever >= 2 crossings (m)
  double amplitude = nan;      // median |extremum| of complete half-waves (m)
  Oscillation oscillation;     // of the measured path: the main path, or for a hybrid the
                               //   oscillating section with the most half-waves
  double measured_x_lo = nan, measured_x_hi = nan;  // x-range of the measured path (m)
  double single_fraction = 0;  // fraction of the main path's columns with one kept cluster
  std::size_t damaged_nodes = 0;  // nodes with D >= threshold (whole plate)
  Polyline main;               // the main path
  std::vector<Polyline> chains;  // main first, then branch polylines of the main system
  std::vector<Cluster> clusters;  // every cluster (x >= x_min)
  std::vector<SeparateCrack> separate;  // cracks not of the notch's system, by x_lo
  int edge_cracks = 0;         // separate cracks that touch a plate edge
};

// The coarse family of a class: none | straight | oscillating | branched | irregular.
std::string type_of_class(const std::string& cls);

// The analysis as YAML (one "key: value" per line, SI units, keys without the
// "crack." prefix): what `peritherm analyze` prints.
std::string to_yaml(const CrackPath& c);

// Validates the options (throws RunError with a message) and analyses.
CrackPath analyse_damage(const Grid& grid, std::span<const double> damage, const CrackOptions& opt);

// The per-step tip: the rightmost column of the largest 8-connected set of
// nodes with D >= threshold (over the whole plate, the notch included); y is
// the damage-weighted centre of that set's run in that column. found = false
// when no node qualifies; damaged_nodes counts every node with D >= threshold.
struct Tip {
  bool found = false;
  double x = nan, y = nan;
  std::size_t damaged_nodes = 0;
};
Tip find_tip(const Grid& grid, std::span<const double> damage, double threshold);

// find_tip with its work buffers kept between calls (CrackAnalysis's per-step
// search): the same result, bit for bit; one pass over the plate, the rest over
// the damaged nodes only (docs/performance.md, session 12).
class TipFinder {
 public:
  Tip operator()(const Grid& grid, std::span<const double> damage, double threshold);

 private:
  std::vector<int> id_;  // number of each damaged node in index order (stale elsewhere, never read there)
  std::vector<int> node_, parent_, count_;  // per damaged node: its index, union-find parent, set size
  std::vector<int> damaged_;                // the damaged nodes in index order (the walk's list)
};

Oscillation measure_oscillation(std::span<const double> x, std::span<const double> y, double a_thr);

}  // namespace peritherm::crack
