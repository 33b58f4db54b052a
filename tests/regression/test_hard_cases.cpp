// Hard cases (issue 9 item 4; docs/hard_cases.md): the small versions of the decks in
// inputs/hard/, run through the `peritherm` command. Each must end cleanly: the exit
// status and the message the deck's header records, every displacement finite, and
// for the degenerate topologies (a detached fragment, a node with no bond) the
// behaviour docs/hard_cases.md explains.
//
// Small version = the deck with --set overrides: a plate of 15 mm instead of 30 mm,
// the cold front starting at the notch (x = 0) so the crack starts at once, and
// 40 steps (2.4 mm of front travel), one thread (OpenMP threads spinning on a shared
// 2-core machine cost 10-30x in wall time). Each takes a few seconds.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "io/h5.hpp"

using namespace peritherm;
namespace fs = std::filesystem;

namespace {

struct Result {
  int rc = -1;
  std::string log;      // stdout + stderr
  std::string summary;  // the summary YAML ("" when none)
  std::string h5;       // results file path
};

std::string q(const std::string& s) { return "'" + s + "'"; }

const std::vector<std::string> kSmall = {"domain.length=15e-3", "cold_front.start=0", "run.steps=40",
                                         "run.output_every=40", "execution.threads=1"};

// `label` names the output folder (default: the deck): two test cases of the
// same deck need their own, since ctest runs them in parallel (-j2 in CI).
Result run_deck(const std::string& name, std::vector<std::string> sets, const std::string& label = "") {
  const std::string deck = std::string(PERITHERM_SOURCE_DIR) + "/inputs/hard/" + name + ".yaml";
  const fs::path out = fs::path(PERITHERM_BINARY_DIR) / "test_out" / "hard" / (label.empty() ? name : label);
  fs::remove_all(out);
  fs::create_directories(out);
  std::string cmd = q(PERITHERM_EXE) + " run " + q(deck) + " -o " + q(out.string());
  for (const auto& s : sets) cmd += " --set " + q(s);
  const std::string log = (out / "log.txt").string();
  Result r;
  const int st = std::system((cmd + " >" + q(log) + " 2>&1").c_str());
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  std::ifstream lf(log);
  std::stringstream ls;
  ls << lf.rdbuf();
  r.log = ls.str();
  std::ifstream sf(out / (name + ".summary.yaml"));
  if (sf) {
    std::stringstream ss;
    ss << sf.rdbuf();
    r.summary = ss.str();
  }
  r.h5 = (out / (name + ".h5")).string();
  return r;
}

std::vector<std::string> with_small(std::vector<std::string> extra = {}) {
  std::vector<std::string> s = kSmall;
  s.insert(s.end(), extra.begin(), extra.end());
  return s;
}

// Every displacement and damage value of every output step is finite.
void require_finite(const std::string& h5) {
  H5File f = H5File::open_read(h5);
  REQUIRE(f.attr_string("/", "status") == "completed");
  const auto steps = f.children("/steps");
  REQUIRE(!steps.empty());
  for (const auto& s : steps) {
    for (const char* field : {"displacement", "damage", "velocity"}) {
      const auto v = f.read_doubles("/steps/" + s + "/" + field);
      std::size_t bad = 0;
      for (double x : v) bad += std::isfinite(x) ? 0 : 1;
      INFO("step " << s << " field " << field);
      CHECK(bad == 0);
    }
  }
}

void require_completed(const Result& r) {
  INFO(r.log);
  REQUIRE(r.rc == 0);
  REQUIRE(r.summary.find("run.status: \"completed\"") != std::string::npos);
  require_finite(r.h5);
}

}  // namespace

TEST_CASE("hard: T_gap 381 degC multi-branching runs to the end", "[hard]") {
  require_completed(run_deck("tgap381_multibranch", with_small()));
}

TEST_CASE("hard: w = 18 mm branching runs to the end", "[hard]") {
  require_completed(run_deck("w18_branching", with_small()));
}

TEST_CASE("hard: a fragment cut loose by two pre-cracks neither hangs nor NaNs", "[hard]") {
  // Cuts A (y = 2.5 mm, x 0..3 mm) and B (x = 3 mm, y 2.5..5 mm) leave the corner
  // [0, 3] x [2.5, 5] mm without a bond to the rest: a free body with rigid-body modes.
  const Result r = run_deck("detached_fragment", with_small());
  require_completed(r);
  // the solver converged at every step (no cap, no diverging line search)
  CHECK(r.summary.find("solver.unconverged_steps: 0") != std::string::npos);
}

TEST_CASE("hard: the detached fragment with linear_pcg amg (singular K) completes, every step converged",
          "[hard][amg]") {
  // The free corner makes K singular (its rigid-body modes): PCG cannot converge on
  // the part of the residual outside K's range and the solve must end through
  // the fallback (ncg), not with a failed coarse factorisation or a NaN.
  const Result r = run_deck("detached_fragment",
                            with_small({"solver.type=linear_pcg", "solver.preconditioner=amg", "solver.amg_lag=20"}),
                            "detached_fragment_amg");
  require_completed(r);
  CHECK(r.summary.find("solver.unconverged_steps: 0") != std::string::npos);
}

TEST_CASE("hard: a node with every bond broken is a free node with zero force", "[hard]") {
  const Result r = run_deck("isolated_node", with_small());
  require_completed(r);
  H5File f = H5File::open_read(r.h5);
  const auto nx = static_cast<std::size_t>(f.attr_int("/grid", "nx"));
  const auto x = f.read_doubles("/grid/x");
  const auto y = f.read_doubles("/grid/y");
  // the boxed node: (i, j) = (37, 9), x = 10 mm, y = -2.467 mm (deck header)
  const std::size_t i = 37, j = 9, n = j * nx + i;
  REQUIRE(std::abs(x[i] - 10e-3) < 1e-9);    // grid coordinates to round-off (1e-9 m << dx)
  REQUIRE(std::abs(y[j] + 2.4667e-3) < 1e-6);  // printed to 4 digits in the header
  const auto D0 = f.read_doubles("/steps/000000/damage");
  CHECK(D0[n] == Approx(1.0).margin(1e-12));  // Eq. 11: no intact bond left, D = 1 exactly
  // Its force is zero, so its residual and every NCG direction component are zero:
  // it stays exactly where the step-0 initial guess (unrestricted thermal expansion)
  // put it. Exact comparison: no arithmetic touches it (u += alpha * 0).
  const auto u0 = f.read_doubles("/steps/000000/displacement");
  const auto u1 = f.read_doubles("/steps/000040/displacement");
  CHECK(u1[2 * n] == u0[2 * n]);
  CHECK(u1[2 * n + 1] == u0[2 * n + 1]);
  CHECK(std::isfinite(u0[2 * n]));
}

TEST_CASE("hard: near the straight/oscillating transition (v 0.05 mm/s, w 15 mm)", "[hard]") {
  require_completed(run_deck("transition_v0.05_w15", with_small()));
}

TEST_CASE("hard: the 0-degree notch", "[hard]") { require_completed(run_deck("notch0", with_small())); }

TEST_CASE("hard: the smallest allowed m = 2", "[hard]") {
  const Result r = run_deck("smallest_m", with_small());
  require_completed(r);
  CHECK(r.log.find("domain.m = 2 is below 4") != std::string::npos);
  // m = 1 is outside the schema's range [2, 24]: a clear input error, nothing run
  const Result bad = run_deck("smallest_m", with_small({"domain.m=1"}));
  CHECK(bad.rc == 2);
  CHECK(bad.log.find("domain.m") != std::string::npos);
}

TEST_CASE("hard: a front increment larger than dx warns and runs", "[hard]") {
  // small version: 6 steps of 0.4 mm (dx = 0.267 mm)
  const Result r = run_deck("large_increment", with_small({"run.steps=6", "run.output_every=6"}));
  require_completed(r);
  CHECK(r.log.find("cold_front.increment exceeds the grid spacing") != std::string::npos);
}

TEST_CASE("hard: a run whose fixed region would vanish is rejected before it starts", "[hard]") {
  const Result r = run_deck("vanishing_fixed_region", {});
  INFO(r.log);
  CHECK(r.rc == 2);
  CHECK(r.log.find("the inactive region would vanish before the last step") != std::string::npos);
  CHECK(r.log.find("vanishing_fixed_region.yaml:") != std::string::npos);  // file:line:col
  CHECK(!fs::exists(r.h5));
}
