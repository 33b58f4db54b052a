#pragma once
// Analysis `crack`: the crack-tip history (every step) and, at the end, the
// crack path, type, wavelength, amplitude and branch count from the final
// damage field (crack_analysis.hpp). See docs/analysis.md.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "crack_analysis.hpp"
#include "run/plugin.hpp"

namespace peritherm {
class Schema;
class Params;
}  // namespace peritherm

namespace peritherm {
// `peritherm analyze RESULT.h5 [--step K] [--threshold D]` (analyze_command.cpp): the crack
// class of one output step of a results file, as YAML; registered as a command by the plugin.
std::string analyze_result(const std::string& path, std::optional<int> step, std::optional<double> threshold);
int analyze_command(int argc, char** argv);
}  // namespace peritherm

namespace peritherm::crack {

Schema crack_schema();

// One row of the tip history.
struct TipRecord {
  std::int64_t step = 0;
  double front = 0;     // cold-front (water-gap interface) position x_front (m)
  double tip_x = nan;   // rightmost node with D >= threshold (m); NaN if none
  double tip_y = nan;
  double tip_z = nan;   // tip_x - front (Fig. 8's z_tip; > 0: ahead of the interface, towards the oven)
  std::int64_t damaged_nodes = 0;
};

class CrackAnalysis : public Analysis {
 public:
  CrackAnalysis(const Params& p, const Setup& s);
  // For tests / tools: options given directly.
  explicit CrackAnalysis(const CrackOptions& opt) : opt_(opt) {}

  void on_step(const RunState& state) override;
  void finish(const RunState& state, Summary& summary) override;
  // /crack/tip_history/{step,front,tip_x,tip_y,tip_z,damaged_nodes} and, after
  // finish, /crack/path/{main,branch_NNN} (M x 2 rows [x, y], m) with the
  // options and results as attributes of /crack.
  void write_output(H5File& file) const override;
  void write(H5File& file) const { write_output(file); }
  void save(CheckpointWriter& w) const override;
  void load(CheckpointReader& r) override;

  const std::vector<TipRecord>& history() const { return history_; }
  const std::optional<CrackPath>& path() const { return path_; }
  const CrackOptions& options() const { return opt_; }
  // Steps whose tip was found by the union-find of find_tip, and steps that
  // reused the last one because the damage was bit for bit the same (no bond
  // broke): find_tip is a function of the damage alone (for tests, statistics).
  long tip_searches() const { return tip_searches_; }
  long tip_reuses() const { return tip_reuses_; }
  // Median z_tip over the second half of the recorded steps whose tip advanced
  // at least min_advance_horizons past the notch (Fig. 8's "equilibrium"
  // location); NaN if no such step.
  double equilibrium_tip_z() const;
  void finish_summary(Summary& summary) const;

 private:
  CrackOptions opt_;
  std::vector<TipRecord> history_;
  std::optional<CrackPath> path_;
  // The damage of the last find_tip and its result (not checkpointed: a
  // resumed run starts with an empty cache and searches at its first step).
  std::vector<double> last_damage_;
  Tip last_tip_;
  TipFinder tip_finder_;  // find_tip with buffers kept between steps
  long tip_searches_ = 0, tip_reuses_ = 0;
};

}  // namespace peritherm::crack
