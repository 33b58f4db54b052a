#pragma once
// Subcommands implemented in their own files.
namespace peritherm {
// peritherm plot RESULT.h5 [--step K] [-o DIR], --panel, --phase-diagram   (plot.cpp, peritherm_plot.py)
int plot_command(int argc, char** argv);
// peritherm sweep DECK --grid key=v1,v2,... [-j N] [-o DIR]   (sweep.cpp)
int sweep_command(int argc, char** argv);
}  // namespace peritherm
