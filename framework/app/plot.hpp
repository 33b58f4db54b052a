#pragma once
// `peritherm plot`: pictures with matplotlib. The drawing is done by
// peritherm_plot.py (framework/app/, copied next to the executable by the build
// and installed to share/peritherm/); this file finds the script and a Python 3
// that has numpy, h5py and matplotlib, runs it and passes its exit code on.
//
//   peritherm plot RESULT.h5 [--step K] [-o DIR]      damage.png, velocity_lic.png, tip_history.png
//   peritherm plot --panel A.h5 B.h5 ... -o panel.png  damage maps of several runs side by side
//   peritherm plot --phase-diagram sweep.csv [-o phase_diagram.png]
//   peritherm plot --check                             which interpreter and module versions
//
// The script: $PERITHERM_PLOT_SCRIPT, else <exe dir>/peritherm_plot.py, else
// <exe dir>/../share/peritherm/peritherm_plot.py. The interpreter:
// $PERITHERM_PYTHON alone when set, else `python3` on the PATH, then
// /usr/bin/python3 (where Debian's python3-matplotlib and python3-h5py live); an
// interpreter without the modules is passed over. Exit codes: 0 done, 1 failure
// (no usable Python or script, a file that cannot be read, a picture that cannot be
// written), 2 usage error. docs/output.md, "Pictures".
#include <string>
#include <vector>

namespace peritherm {

// argv[0] is the subcommand name ("plot"); main calls plot_command(argc - 1, argv + 1).
int plot_command(int argc, char** argv);

// Runs the script with `args` (its own arguments, no program name); its output goes
// to this process's stdout/stderr. Returns the exit code (0, 1 or 2). When no script
// or no Python 3 with the modules is found, returns 1 and puts the reason, which
// names the Debian packages, in *why (nothing is printed).
int run_plot_tool(const std::vector<std::string>& args, std::string* why);

// The script's path, or "" (and the places looked at in *tried).
std::string plot_script_path(std::string* tried = nullptr);

}  // namespace peritherm
