#pragma once
// The phase-diagram picture of a two-parameter sweep (paper Fig. 6): one cell
// per case on the (axis 0, axis 1) grid, coloured by crack type.
#include <string>
#include <vector>

namespace peritherm {

struct SweepPoint {
  std::vector<std::string> values;  // one value per axis, as given on the command line
  std::string type;                 // crack.type ("none", "straight", "oscillating", "branched", "" = missing)
};

void write_phase_diagram(const std::string& png_path, const std::string& x_key, const std::string& y_key,
                         const std::vector<SweepPoint>& points);

}  // namespace peritherm
