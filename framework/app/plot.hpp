#pragma once
// `peritherm plot RESULT.h5 [--step K] [-o DIR]`: pictures from a results file
// (docs/analysis.md, "Pictures"):
//   DIR/damage.png        damage map (Eq. 11) of step K with the extracted crack path
//   DIR/velocity_lic.png  the "velocity" u(K) - u(K-1) as line integral convolution
//                         coloured by |v| (Sect. 4.6, Cabral & Leedom 1993)
//   DIR/tip_history.png   crack-tip x and cold-front position against step
//                         (from /crack/tip_history, when the run had the crack analysis)
// K defaults to the last output step, DIR to the directory of RESULT.h5.
#include <optional>
#include <string>
#include <vector>

namespace peritherm {

// argv[0] is the subcommand name ("plot"); main calls plot_command(argc - 1, argv + 1).
// Returns 0 on success, 2 for a usage error, 1 when the file cannot be read or
// a picture cannot be written (message on stderr).
int plot_command(int argc, char** argv);

// The work of plot_command; throws RunError. Returns the files written.
std::vector<std::string> plot_result(const std::string& result_h5, std::optional<int> step, const std::string& dir);

}  // namespace peritherm
