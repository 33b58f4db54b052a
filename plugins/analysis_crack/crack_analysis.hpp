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
//   4. chains: the longest chain (arc length of the centre polyline, DP over
//      the DAG) is the main path; removing it and repeating gives the branch
//      polylines (each starts at the cluster it leaves the previous chain from).
//   5. branches = the largest k such that >= k clusters of kept pieces exist in
//      every column of a contiguous x-range at least branch_length_horizons *
//      delta long.
//   6. main path y(x) - mean: hysteresis zero crossings (band a_thr/2) give
//      half-waves; wavelength from the spacing of crossings of the same
//      direction; amplitude = median |extremum| of complete half-waves.
//   7. type: none | branched | straight | oscillating | irregular.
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
  double x_min = 0;          // columns with x < x_min are ignored (pre-crack region)
  int gap_columns = 1;       // a chain may skip this many columns without clusters
  int link_cells = 1;        // y-interval widening (cells) when linking clusters
  double min_piece_horizons = 1.0;     // pieces shorter than this (in x) are noise
  double min_advance_horizons = 2.0;   // "none" when the tip advanced less past the notch
  double straight_amplitude_horizons = 1.0;  // amplitude threshold a_thr = max(this * delta,
  double straight_amplitude_fraction = 0.02; //   this * plate width)
  double min_wavelengths = 1.5;        // oscillating: at least this many wavelengths
  double single_branch_fraction = 0.9; // oscillating: one cluster per column over this fraction
  double branch_length_horizons = 3.0; // branched: >= 2 clusters over this x-length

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
};

struct Polyline {
  std::vector<double> x, y;  // m
  double length() const;
};

struct CrackPath {
  std::string type = "none";  // none | straight | oscillating | branched | irregular
  // Tip: rightmost column with a kept cluster (x >= x_min); if there is none,
  // the rightmost node with D >= threshold anywhere (the notch tip), else NaN.
  double tip_x = nan, tip_y = nan;
  double tip_advance = 0;      // tip_x - notch_tip_x of the kept pieces (0 if none)
  int branches = 0;            // see step 5
  double amplitude_threshold = 0;  // a_thr (m)
  double mean_y = nan;         // mean of the main path's y (m)
  double deviation = nan;      // half peak-to-peak of y - mean over the main path (m)
  int half_waves = 0;          // half-waves with |extremum| >= a_thr
  int crossings = 0;           // hysteresis zero crossings of the main path
  double wavelength = nan;     // measured wherever >= 2 crossings (m)
  double amplitude = nan;      // median |extremum| of complete half-waves (m)
  double single_fraction = 0;  // fraction of the main path's columns with one kept cluster
  std::size_t damaged_nodes = 0;  // nodes with D >= threshold (whole plate)
  Polyline main;               // the main path
  std::vector<Polyline> chains;  // main first, then branch polylines (>= min piece length)
  std::vector<Cluster> clusters;  // every cluster (x >= x_min)
};

// Validates the options (throws RunError with a message) and analyses.
CrackPath analyse_damage(const Grid& grid, std::span<const double> damage, const CrackOptions& opt);

// The per-step tip: the rightmost node with D >= threshold (over the whole
// plate, the notch included); y is the damage-weighted centre of the run it
// belongs to in that column. found = false when no node qualifies.
struct Tip {
  bool found = false;
  double x = nan, y = nan;
  std::size_t damaged_nodes = 0;
};
Tip find_tip(const Grid& grid, std::span<const double> damage, double threshold);

// Step 6 on its own, for any sampled curve y(x) (x increasing): used by the
// analysis and the tests.
struct Oscillation {
  double mean = nan, deviation = nan;
  int half_waves = 0, crossings = 0;
  double wavelength = nan, amplitude = nan;
};
Oscillation measure_oscillation(std::span<const double> x, std::span<const double> y, double a_thr);

}  // namespace peritherm::crack
