#pragma once
// Subcommands implemented in their own files.
#include <optional>
#include <string>

namespace peritherm {
// peritherm plot RESULT.h5 [--step K] [-o DIR], --panel, --phase-diagram   (plot.cpp, peritherm_plot.py)
int plot_command(int argc, char** argv);
// peritherm sweep DECK --grid key=v1,v2,... [-j N] [-o DIR]   (sweep.cpp)
int sweep_command(int argc, char** argv);
// peritherm analyze RESULT.h5 [--step K] [--threshold D]   (analyze.cpp)
// Its work: the classification YAML; throws RunError.
std::string analyze_result(const std::string& result_h5, std::optional<int> step, std::optional<double> threshold);
// The first executable `name` on the PATH, as execvp would find it (a name with a '/' as it is), or ""
// (plot.cpp: the Python interpreter; sweep_mps.cpp: nvidia-cuda-mps-control).
std::string executable_on_path(const std::string& name);
}  // namespace peritherm
