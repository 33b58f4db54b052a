#pragma once
// The one HDF5 results file of a run, and its XDMF sidecar (docs/output.md).
//
// Life cycle: the constructor creates `final_path + ".partial"`; write_step /
// add_step_statistics / flush fill it; finalize(status) writes the status,
// closes the file and renames it to final_path. An interrupted run leaves
// only the .partial file (never a corrupt final file); a failed run calls
// finalize("failed: ...") so what was computed is kept, readable, and marked.
//
// Layout (all SI):
//   /                     attributes version, status ("running" | "completed" | "failed: ...")
//   /grid                 attributes nx, ny, dx, x0, y0 (x0, y0: lower-left corner of
//                         the plate; nodes at cell centres); datasets x (nx), y (ny)
//   /deck                 string: the resolved deck (YAML, every default filled in)
//   /stencil              (with the first bonds output) di, dj (int64), attrs horizon, m, force_count
//   /steps/NNNNNN         attributes step, front, time; datasets
//                         displacement (N x 2, rows [ux, uy]), velocity (N x 2),
//                         temperature (N), damage (N), fixed (N, uint8), bonds (N x W uint32)
//   /statistics/step      int64 series; /statistics/<name> double series, one value per
//                         recorded step (NaN where a step did not report that name)
// Node n = j*nx + i.
#include <chrono>
#include <map>
#include <string>
#include <vector>

#include "grid/grid.hpp"
#include "io/h5.hpp"

namespace peritherm {

struct RunState;

struct OutputOptions {
  // Deflate level (0 = off) for fields of at least 65536 values; see docs/output.md
  // for the measured cost. Bonds and damage compress well, displacements hardly.
  int compression = 0;
  // write_step also flushes (statistics + XDMF + H5Fflush) when the last
  // flush is older than this (seconds); <= 0: flush at every step.
  double flush_every_seconds = 30.0;
};

class OutputWriter {
 public:
  using Options = OutputOptions;

  // Field names write_step knows.
  static const std::vector<std::string>& known_fields();

  OutputWriter(std::string final_path, const Grid& grid, const std::string& resolved_deck_yaml,
               const std::string& version);
  OutputWriter(std::string final_path, const Grid& grid, const std::string& resolved_deck_yaml,
               const std::string& version, Options options);
  // Reopens `final_path + ".partial"` (or, when only the final file exists, a
  // run that was finalized as failed: moves it back to .partial), removes the
  // /steps groups after `last_step` and truncates the statistics to steps <= last_step.
  static OutputWriter resume(const std::string& final_path, int last_step, Options options = {});

  OutputWriter(OutputWriter&&) noexcept = default;
  OutputWriter& operator=(OutputWriter&&) noexcept = default;
  // Without finalize: closes the .partial file (it stays .partial).
  ~OutputWriter();

  // Writes /steps/NNNNNN for state.step.step with the named fields (subset of
  // known_fields(); unknown names throw RunError) and, if `bonds`, the bond words.
  // Rewriting an existing step replaces it.
  void write_step(const RunState& state, const std::vector<std::string>& fields, bool bonds);
  // One row of solver/run statistics for `step` (a later call for the same step replaces it).
  void add_step_statistics(int step, const std::map<std::string, double>& stats);
  // Rewrites /statistics, the XDMF sidecar (pointing at the .partial file) and flushes HDF5.
  void flush();
  // Writes /status, closes, renames .partial -> final, writes the XDMF sidecar
  // (pointing at the final file). Idempotent: a second call does nothing.
  void finalize(const std::string& status);

  // The open file, for analysis plugins (e.g. /crack/tip_history). Throws after finalize.
  H5File& file();

  const std::string& final_path() const { return final_path_; }
  std::string partial_path() const { return final_path_ + ".partial"; }
  std::string xdmf_path() const;
  bool finalized() const { return finalized_; }
  // True after a write into the file failed (a full disk): nothing more is
  // written; finalize() then leaves the .partial file as the last flush left it.
  bool broken() const { return file_.broken(); }
  // What is left of the .partial file, for the message of a failed write:
  // reopens it read-only and names the last output step it holds.
  std::string describe_partial() const;
  // Steps present in /steps, ascending.
  std::vector<int> steps() const;

  // The XDMF text for the current file contents, referencing `h5_name`.
  std::string xdmf_text(const std::string& h5_name) const;
  static std::string step_group(int step);  // "/steps/000042"

 private:
  OutputWriter() = default;
  void write_statistics();
  void write_xdmf(const std::string& h5_path);
  void check_open() const;

  std::string final_path_;
  H5File file_;
  Options options_;
  int nx_ = 0, ny_ = 0;
  double dx_ = 0, x0_ = 0, y0_ = 0;
  bool finalized_ = false;
  bool stencil_written_ = false;
  std::map<int, std::map<std::string, double>> stats_;  // step -> name -> value
  std::string xdmf_written_;  // the sidecar's text as flush() last wrote it (unchanged: not written again)
  std::chrono::steady_clock::time_point last_flush_{};
};

}  // namespace peritherm
