#pragma once
// The phase-diagram picture of a two-parameter sweep (paper Fig. 6): one marker
// per case at (axis 0, axis 1), the paper's marker for its crack type. Drawn by
// `peritherm plot --phase-diagram CSV` (peritherm_plot.py, matplotlib); these
// are the C++ entries that `peritherm sweep` calls.
#include <string>
#include <vector>

namespace peritherm {

struct SweepPoint {
  std::vector<std::string> values;  // one value per axis, as given on the command line
  std::string type;                 // crack.type ("none", "straight", "oscillating", "branched", "" = missing)
};

// Writes the points to a temporary CSV beside png_path and draws it. Throws
// RunError (with the reason: e.g. no Python with matplotlib) when no picture was written.
void write_phase_diagram(const std::string& png_path, const std::string& x_key, const std::string& y_key,
                         const std::vector<SweepPoint>& points);

// Draws a CSV with a header `KEY_X,KEY_Y,...,crack.type,...` (sweep.csv) into png_path
// (`peritherm plot --phase-diagram csv -o png`). Throws RunError on failure.
void plot_phase_diagram(const std::string& csv_path, const std::string& png_path);

}  // namespace peritherm
