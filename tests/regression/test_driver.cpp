// The step driver end to end on tiny decks: kill-and-resume equals an
// uninterrupted run; a NaN from a plugin stops the run cleanly with valid
// files; solver statistics and the summary keys are written.
#include <catch2/catch.hpp>

#include <map>
#include <memory>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.hpp"
#include "input/deck.hpp"
#include "io/h5.hpp"
#include "run/builtin.hpp"
#include "run/simulation.hpp"
#include "linear_pcg.hpp"
#include "support/small_quench.hpp"
#include "support/test_plugins.hpp"

using namespace peritherm;
namespace fs = std::filesystem;

namespace {

// The small quench of tests/support/small_quench.hpp.
const char* kQuench = peritherm_test::kSmallQuench;

fs::path fresh_dir(const std::string& name) {
  // under the build folder: checkouts testing at once on one machine must not share folders
  fs::path d = fs::path(PERITHERM_BINARY_DIR) / "tests" / "tmp" / ("test_driver_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A summary's "key: value" lines as a map (values as written, quotes kept).
std::map<std::string, std::string> read_summary_map(const fs::path& p) {
  std::map<std::string, std::string> m;
  std::stringstream in(read_text(p));
  for (std::string l; std::getline(in, l);) {
    const auto c = l.find(": ");
    if (c != std::string::npos && !l.empty() && l[0] != '#' && l[0] != ' ') m[l.substr(0, c)] = l.substr(c + 2);
  }
  return m;
}

// The summary less its wall times (run.wall_seconds and the time.* phases).
std::string without_wall_time(const std::string& summary) {
  std::stringstream in(summary), out;
  for (std::string l; std::getline(in, l);)
    if (l.rfind("run.wall_seconds", 0) != 0 && l.rfind("time.", 0) != 0) out << l << "\n";
  return out.str();
}

// The small quench into folder d (with --set options): stopped after stop_after steps
// (0: to the end), or resumed from d's checkpoint. Returns run()'s exit code.
int quench_run(Registry& reg, Log& log, const fs::path& d, int stop_after, bool resume = false,
               const std::vector<std::string>& sets = {}) {
  Simulation s(load_deck_string(kQuench, "q.yaml", ".", sets, reg), reg, log);
  RunOptions o;
  o.output_dir = d.string();
  if (stop_after > 0) o.stop_after = stop_after;
  o.resume = resume;
  return s.run(o);
}

// The small quench run to its end in folder d (or resumed there from its checkpoint), kept for
// its fields, bonds and records.
std::unique_ptr<Simulation> quench_to_end(Registry& reg, Log& log, const fs::path& d,
                                          const std::vector<std::string>& sets = {}, bool resume = false) {
  auto s = std::make_unique<Simulation>(load_deck_string(kQuench, "q.yaml", ".", sets, reg), reg, log);
  RunOptions o;
  o.output_dir = d.string();
  o.resume = resume;
  REQUIRE(s->run(o) == 0);
  return s;
}

// Replaces the first `from` in the resolved deck stored in checkpoint ck by `to`
// (a checkpoint as another build, or another deck, would have written it).
void replace_in_stored_deck(const std::string& ck, const std::string& from, const std::string& to) {
  H5File f = H5File::open_rw(ck);
  std::string deck = f.read_string("/deck");
  const auto at = deck.find(from);
  REQUIRE(at != std::string::npos);
  deck.replace(at, from.size(), to);
  f.write_string("/deck", deck);
}

}  // namespace

TEST_CASE("kill and resume gives the same result as an uninterrupted run", "[driver][resume]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path a = fresh_dir("full"), b = fresh_dir("resumed");

  const auto full_run = quench_to_end(reg, quiet, a);
  const Simulation& full = *full_run;

  {
    Simulation first(load_deck_string(kQuench, "q.yaml", ".", {}, reg), reg, quiet);
    RunOptions ob;
    ob.output_dir = b.string();
    ob.stop_after = 7;
    REQUIRE(first.run(ob) == 3);  // stopped as if killed: checkpoint written, no final file
    CHECK(fs::exists(b / "q.checkpoint.h5"));
    CHECK_FALSE(fs::exists(b / "q.h5"));
  }
  const auto second_run = quench_to_end(reg, quiet, b, {}, true);
  const Simulation& second = *second_run;

  // Bit-for-bit: same arithmetic in the same order for a fixed thread count.
  CHECK(second.fields().u == full.fields().u);
  CHECK(std::equal(second.bonds().words().begin(), second.bonds().words().end(), full.bonds().words().begin()));
  CHECK(second.fields().damage == full.fields().damage);
  REQUIRE(second.records().size() == full.records().size());
  for (std::size_t i = 0; i < full.records().size(); ++i) {
    CHECK(second.records()[i].iterations == full.records()[i].iterations);
    CHECK(second.records()[i].bonds_broken == full.records()[i].bonds_broken);
  }
  CHECK(without_wall_time(read_text(b / "q.summary.yaml")) == without_wall_time(read_text(a / "q.summary.yaml")));
  // The resumed output file holds every output step once.
  H5File fa = H5File::open_read((a / "q.h5").string()), fb = H5File::open_read((b / "q.h5").string());
  CHECK(fb.children("/steps") == fa.children("/steps"));
  CHECK(fb.read_doubles("/steps/000016/displacement") == fa.read_doubles("/steps/000016/displacement"));
}

// The summary of a resumed run counts the whole run: the solver's counters
// (linear_pcg's PCG iterations, solves, corrections ...) and the phase times go
// into the checkpoint and go on from there. Before session 13 they counted the
// resumed process only (a GPU run resumed at step 1500 of 1600 reported a
// fifth of its PCG iterations beside the whole run's wall time).
TEST_CASE("a resumed linear_pcg run's summary counts the whole run (solver counters, phase times)",
          "[driver][resume][linear_pcg]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const std::vector<std::string> pcg = {"solver={type: linear_pcg, preconditioner: block_jacobi}"};
  const fs::path a = fresh_dir("pcg_full"), b = fresh_dir("pcg_resumed");
  REQUIRE(quench_run(reg, quiet, a, 0, false, pcg) == 0);
  REQUIRE(quench_run(reg, quiet, b, 7, false, pcg) == 3);
  const auto before = read_summary_map(b / "q.summary.yaml");
  REQUIRE(quench_run(reg, quiet, b, 0, true, pcg) == 0);
  const auto full = read_summary_map(a / "q.summary.yaml");
  const auto resumed = read_summary_map(b / "q.summary.yaml");
  // block_jacobi holds no state between steps, so the resumed run is the same run: every
  // counter is equal, not only the ones the kernel keeps itself.
  for (const char* key : {"solver.linear_pcg_solves", "solver.linear_pcg_iterations", "solver.linear_corrections",
                          "solver.linear_setups", "solver.linear_fallbacks", "solver.ncg_iterations",
                          "solver.force_evaluations"}) {
    INFO(key);
    REQUIRE(full.count(key));
    REQUIRE(resumed.count(key));
    CHECK(resumed.at(key) == full.at(key));
  }
  CHECK(std::stod(full.at("solver.linear_pcg_solves")) > std::stod(before.at("solver.linear_pcg_solves")));
  CHECK_FALSE(resumed.count("run.resumed_solver_rebuilds"));  // nothing rebuilt: the same run
  // The phase times: the resumed total is at least the first segment's.
  for (const char* key : {"time.solve_seconds", "time.prepare_seconds", "time.failure_seconds"}) {
    INFO(key);
    CHECK(std::stod(resumed.at(key)) >= std::stod(before.at(key)));
  }
  // Their parts (time.detail.*) likewise, cut after 13 of the 16 steps: the resumed segment
  // (3 steps) is shorter than the first, so parts that counted from the resume only would come
  // out below the first segment's (they are positive: every step calls them). (Not the counters
  // above: after a resume at step 13 the solver assembles K once more than the uninterrupted run.)
  const fs::path c = fresh_dir("pcg_resumed_late");
  REQUIRE(quench_run(reg, quiet, c, 13, false, pcg) == 3);
  const auto first = read_summary_map(c / "q.summary.yaml");
  REQUIRE(quench_run(reg, quiet, c, 0, true, pcg) == 0);
  const auto late = read_summary_map(c / "q.summary.yaml");
  for (const char* key : {"time.detail.model_prepare_seconds", "time.detail.thermal_evaluate_seconds",
                          "time.detail.failure_criteria_seconds", "time.detail.analysis_plugins_seconds",
                          "time.detail.u_prev_copy_seconds"}) {
    INFO(key);
    REQUIRE(first.count(key));
    CHECK(std::stod(first.at(key)) > 0);
    CHECK(std::stod(late.at(key)) >= std::stod(first.at(key)));
  }
  CHECK_FALSE(late.count("time.detail_scope"));  // the checkpoint kept the parts
}

// run.warm_start: extrapolate starts step n+1 from 2 u_n - u_(n-1). The front moves by a fixed
// increment a step, so the load (and, before bonds break, the solution) moves smoothly: the guess
// is off by O(increment^2) instead of the previous solution's O(increment), and the solver needs
// fewer iterations to the same Eq. 13b tolerance. u_(n-1) is kept in the checkpoint (guess_prev),
// so that a resumed run is the uninterrupted one bit for bit.
TEST_CASE("warm_start extrapolate: fewer iterations than previous on a smooth load; a resume is bit-identical",
          "[driver][resume][warm_start]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  auto total_iterations = [](const Simulation& s) {
    long it = 0;
    for (const auto& r : s.records()) it += r.iterations;
    return it;
  };
  auto all_converged = [](const Simulation& s) {
    for (const auto& r : s.records())
      if (!r.converged) return false;
    return true;
  };
  for (const char* solver : {"solver={type: linear_pcg, preconditioner: block_jacobi}", "solver={type: ncg}"}) {
    INFO(solver);
    long its[2] = {0, 0};
    int w = 0;
    for (const char* warm : {"run.warm_start=previous", "run.warm_start=extrapolate"}) {
      // no failure criterion: every step's K is the same and the load moves smoothly
      const auto s = quench_to_end(reg, quiet, fresh_dir("warm_" + std::to_string(w)), {solver, warm, "failure=[]"});
      CHECK(all_converged(*s));
      its[w++] = total_iterations(*s);
    }
    CHECK(its[1] < its[0]);
  }
  // The kill-and-resume of the case above with extrapolate, bonds breaking.
  const std::vector<std::string> ex = {"run.warm_start=extrapolate", "run.steps=32"};
  const fs::path a = fresh_dir("extrap_full"), b = fresh_dir("extrap_resumed");
  const auto full = quench_to_end(reg, quiet, a, ex);
  REQUIRE(quench_run(reg, quiet, b, 20, false, ex) == 3);
  const auto second = quench_to_end(reg, quiet, b, ex, true);
  CHECK(second->fields().u == full->fields().u);
  CHECK(std::equal(second->bonds().words().begin(), second->bonds().words().end(), full->bonds().words().begin()));
  long broken_after = 0;
  for (const auto& r : full->records()) broken_after += r.step > 20 ? r.bonds_broken : 0;
  CHECK(broken_after > 0);  // the resumed part breaks bonds (the guess then holds a jump)
  CHECK(without_wall_time(read_text(b / "q.summary.yaml")) == without_wall_time(read_text(a / "q.summary.yaml")));
}

// A lagged preconditioner (amg_lag, gmg_lag) keeps a hierarchy built from an earlier K, which the
// checkpoint does not hold: the resumed run rebuilds it from the current K and goes on on other
// iterates (session 19: Fig. 5c resumed at step 1300 broke 49,189 bonds against 48,974, paths
// 0.010 mm apart). It must say so and record it in the summary, once per resume, kept over
// later resumes; a run without a lag records nothing (the case above).
TEST_CASE("a resumed run with a lagged amg hierarchy says that it rebuilt it and records it in the summary",
          "[driver][resume][linear_pcg]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const std::vector<std::string> amg = {"solver={type: linear_pcg, preconditioner: amg, amg_lag: 20}"};
  const fs::path b = fresh_dir("amg_lag_resumed");
  REQUIRE(quench_run(reg, quiet, b, 5, false, amg) == 3);
  CHECK_FALSE(read_summary_map(b / "q.summary.yaml").count("run.resumed_solver_rebuilds"));
  REQUIRE(quench_run(reg, quiet, b, 10, true, amg) == 3);  // the first resume, stopped again
  REQUIRE(quench_run(reg, quiet, b, 0, true, amg) == 0);   // the second
  const auto m = read_summary_map(b / "q.summary.yaml");
  REQUIRE(m.count("run.resumed_solver_rebuilds"));
  const std::string& v = m.at("run.resumed_solver_rebuilds");
  INFO(v);
  CHECK(v.find("at step 5: solver.amg_lag: the lagged amg hierarchy is not in the checkpoint") != std::string::npos);
  CHECK(v.find("; at step 10: solver.amg_lag") != std::string::npos);
}

// Where and how the same model runs may change across a resume (a GPU run cut by its limit
// finished on a CPU, another thread count): the run goes on, says so once and records it in
// the summary. Any other difference is another deck, refused with the keys that differ.
TEST_CASE("resume with other execution settings goes on and records it; another deck is refused, naming the key",
          "[driver][resume][errors]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path d = fresh_dir("resume_exec");
  REQUIRE(quench_run(reg, quiet, d, 7, false, {"execution.threads=1"}) == 3);
  // another deck: refused, the key named, nothing touched (the run can still resume)
  try {
    quench_run(reg, quiet, d, 0, true, {"execution.threads=1", "run.steps=20"});
    FAIL("a checkpoint of another deck was taken");
  } catch (const InputError& e) {
    CHECK_THAT(e.what(), Catch::Contains("run.steps: 16 -> 20"));
    CHECK_THAT(e.what(), Catch::Contains("only execution.* may differ"));
  }
  // resumed with 2 threads, stopped again, resumed again with 2: the first change stays recorded
  REQUIRE(quench_run(reg, quiet, d, 12, true, {"execution.threads=2"}) == 3);
  REQUIRE(quench_run(reg, quiet, d, 0, true, {"execution.threads=2"}) == 0);
  const auto summary = read_summary_map(d / "q.summary.yaml");
  REQUIRE(summary.count("run.resumed_execution_changes"));
  CHECK(summary.at("run.resumed_execution_changes") == "\"at step 7: execution.threads: 1 -> 2\"");
  CHECK(summary.at("run.status") == "\"completed\"");
  CHECK(summary.at("run.steps") == "16");
}

TEST_CASE("resolved_deck_differences names the differing leaves, sequence items by index", "[driver][resume]") {
  const auto d = resolved_deck_differences("a: {b: 1, c: [x, y]}\nexecution: {threads: 0}\n",
                                           "a: {b: 2, c: [x, z], e: 3}\nexecution: {threads: 0}\n");
  REQUIRE(d.size() == 3);
  CHECK(d[0] == "a.b: 1 -> 2");
  CHECK(d[1] == "a.c.1: y -> z");
  CHECK(d[2] == "a.e: (absent) -> 3");
  CHECK(resolved_deck_differences("a: 1\n", "a: 1\n").empty());
}

// The CUDA linear_pcg keeps other counters than the CPU one; a checkpoint names them, and a
// solver takes the names it knows (a run resumed on the other backend), the rest from 0.
TEST_CASE("linear_pcg reads its counters by name from a checkpoint of the other backend", "[driver][resume][linear_pcg]") {
  const fs::path d = fresh_dir("counters");
  const std::string path = (d / "c.h5").string();
  {
    H5File f = H5File::create(path);
    CheckpointWriter w(f, "/solver");
    write_counters(w, {{"linear_solves", 7}, {"linear_pcg_solves", 9}, {"linear_pcg_iterations", 4321},
                       {"linear_corrections", 11}, {"linear_fallbacks", 2}, {"linear_solve_seconds", 1.5}});
  }
  H5File f = H5File::open_read(path);
  CheckpointReader r(f, "/solver");
  const auto c = read_counters(r);
  CHECK(c.size() == 6);
  CHECK(c.at("linear_pcg_iterations") == 4321);
  linear::LinearPcgOptions o;
  o.preconditioner = linear::Precond::BlockJacobi;
  linear::LinearPcgSolver s{o};
  s.load(r);
  const auto st = s.statistics();
  CHECK(st.at("linear_pcg_solves") == 9);
  CHECK(st.at("linear_pcg_iterations") == 4321);
  CHECK(st.at("linear_corrections") == 11);
  CHECK(st.at("linear_fallbacks") == 2);
  CHECK(st.at("linear_setups") == 0);  // not kept by the other backend: from 0
  // a group without counters (an older build's checkpoint): nothing read, no error
  CheckpointReader none(f, "/other");
  CHECK(read_counters(none).empty());
}

TEST_CASE("resume refuses a checkpoint written for another deck", "[driver][resume][errors]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path d = fresh_dir("otherdeck");
  REQUIRE(quench_run(reg, quiet, d, 2) == 3);
  CHECK_THROWS_WITH(quench_run(reg, quiet, d, 0, true, {"thermal.T_gap=250"}),
                    Catch::Contains("written for a different deck"));
}

TEST_CASE("resume takes a checkpoint of an older build whose deck lacks a key added since (at its default)",
          "[driver][resume]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path d = fresh_dir("olderdeck");
  REQUIRE(quench_run(reg, quiet, d, 2) == 3);
  // The checkpoint as an older build wrote it: its resolved deck without the
  // run section's warm_start line (a key with a default, as keys added later are).
  const std::string ck = (d / "q.checkpoint.h5").string();
  replace_in_stored_deck(ck, "  warm_start: previous\n", "");
  CHECK(quench_run(reg, quiet, d, 0, true) == 0);
  // A value that differs is still refused (the older deck said warm_start: previous_plus_thermal).
  fs::remove(d / "q.h5");
  REQUIRE(quench_run(reg, quiet, d, 2) == 3);
  replace_in_stored_deck(ck, "warm_start: previous", "warm_start: previous_plus_thermal");
  CHECK_THROWS_WITH(quench_run(reg, quiet, d, 0, true), Catch::Contains("written for a different deck"));
}

TEST_CASE("resume says why when this build cannot read the checkpoint's deck", "[driver][resume][errors]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path d = fresh_dir("unreadabledeck");
  REQUIRE(quench_run(reg, quiet, d, 2) == 3);
  // The stored deck names a failure plugin this build does not have (as a deck of
  // a shared-library plugin does when the library is not loaded): not "another deck".
  const std::string ck = (d / "q.checkpoint.h5").string();
  replace_in_stored_deck(ck, "type: critical_stretch", "type: not_in_this_build");
  CHECK_THROWS_WITH(quench_run(reg, quiet, d, 0, true),
                    Catch::Contains("cannot read the deck stored in the checkpoint") &&
                        Catch::Contains("not_in_this_build"));
}

TEST_CASE("a NaN injected by a plugin stops the run cleanly with valid files", "[driver][errors]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  testing::register_test_plugins(reg);
  const fs::path d = fresh_dir("nan");
  const std::string deck = R"(domain: {length: 4 mm, width: 2 mm, horizon: 0.4 mm, m: 3}
thermal: {type: test_constant, value: 300 K, nan_at_step: 3}
active_region: {mode: all}
failure: [{type: critical_stretch}]
run: {steps: 6, output_every: 1, checkpoint_every: 1}
)";
  Simulation s(load_deck_string(deck, "nan.yaml", ".", {}, reg), reg, quiet);
  RunOptions o;
  o.output_dir = d.string();
  CHECK(s.run(o) == 1);
  // The final file exists, is valid HDF5, holds the steps before the failure
  // and says why it stopped; the summary says so too; the checkpoint is step 2's.
  REQUIRE(fs::exists(d / "nan.h5"));
  CHECK_FALSE(fs::exists(d / "nan.h5.partial"));
  H5File f = H5File::open_read((d / "nan.h5").string());
  CHECK(f.children("/steps") == std::vector<std::string>{"000000", "000001", "000002"});
  CHECK_THAT(f.attr_string("/", "status"), Catch::Contains("step 3") && Catch::Contains("non-finite temperature"));
  const std::string summary = read_text(d / "nan.summary.yaml");
  CHECK_THAT(summary, Catch::Contains("run.status: \"failed: step 3"));
  H5File ck = H5File::open_read((d / "nan.checkpoint.h5").string());
  CHECK(ck.read_i64("/meta").at(0) == 2);
}

TEST_CASE("the summary has the documented keys", "[driver]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path d = fresh_dir("summary");
  Simulation s(load_deck_string(kQuench, "q.yaml", ".", {"run.steps=4"}, reg), reg, quiet);
  RunOptions o;
  o.output_dir = d.string();
  REQUIRE(s.run(o) == 0);
  for (const char* key : {"crack.type", "crack.wavelength", "crack.amplitude", "crack.tip_x", "crack.branches",
                          "solver.ncg_iterations", "solver.force_evaluations", "run.steps", "run.wall_seconds"})
    CHECK(s.summary().has(key));
  CHECK(s.summary().number("run.steps") == 4);
  CHECK(s.summary().number("solver.force_evaluations") > 0);
  // nodes on nearly collinear bonds at the end (weak_nodes' test at 0.01): a count of nodes
  REQUIRE(s.summary().has("bonds.weak_nodes"));
  CHECK(s.summary().number("bonds.weak_nodes") >= 0);
  CHECK(s.summary().number("bonds.weak_nodes") <= s.summary().number("grid.nodes"));
  // the phase times: each >= 0, the solve's > 0, and together no more than the
  // run's wall time (they are disjoint laps of the same clock inside it)
  double sum = 0;
  for (const char* ph : {"thermal", "prepare", "solve", "failure", "analysis", "output", "checkpoint"}) {
    const std::string key = std::string("time.") + ph + "_seconds";
    REQUIRE(s.summary().has(key));
    CHECK(s.summary().number(key) >= 0);
    sum += s.summary().number(key);
  }
  CHECK(s.summary().number("time.solve_seconds") > 0);
  CHECK(sum <= s.summary().number("run.wall_seconds"));
  // the parts of the phases (time.detail.*) lie inside their phases: timed on the same clock
  // between the phases' laps. Tolerance 1e-6 s: each difference of two steady_clock readings
  // (about 1e6 s since boot) is rounded to 1.2e-10 s; this run takes fewer than 100 of them.
  auto t = [&](const char* k) {
    INFO(k);
    REQUIRE(s.summary().has(k));
    CHECK(s.summary().number(k) >= 0);
    return s.summary().number(k);
  };
  const double eps = 1e-6;
  CHECK(t("time.detail.thermal_evaluate_seconds") <= t("time.thermal_seconds") + eps);
  // the model's prepare before each solve (prepare phase); none inside this deck's ncg solves
  CHECK(t("time.detail.model_prepare_seconds") <= t("time.prepare_seconds") + eps);
  CHECK(t("time.detail.model_prepare_seconds") > 0);
  CHECK(t("time.detail.failure_criteria_seconds") + t("time.detail.failure_to_host_seconds") <=
        t("time.failure_seconds") + eps);
  CHECK(t("time.detail.failure_to_host_seconds") == 0);  // the CPU backend copies nothing
  CHECK(t("time.detail.analysis_plugins_seconds") + t("time.detail.u_prev_copy_seconds") <=
        t("time.analysis_seconds") + eps);
  // outside the steps: the set-up before the first and the analysis at the end, both before the
  // summary, and the set-up outside run.wall_seconds (which starts at the first step)
  CHECK(t("time.setup_seconds") > 0);
  CHECK(t("time.final_analysis_seconds") > 0);  // this deck has the crack analysis
  // self-describing: a kept summary alone says what it measured and with what
  CHECK(s.summary().text("solver.type") == "\"ncg\"");
  CHECK(s.summary().text("execution.backend") == "\"cpu\"");
  CHECK(s.summary().text("execution.device") == "\"cpu\"");
  CHECK(s.summary().text("run.warm_start") == "\"previous\"");
  CHECK(s.summary().text("material.eq10_modulus") == "\"youngs\"");
  CHECK(s.summary().number("domain.horizon") == Approx(0.8e-3).epsilon(1e-12));
  CHECK(s.summary().number("domain.width") == Approx(4e-3).epsilon(1e-12));
  CHECK(s.summary().number("thermal.T_gap") == Approx(300).epsilon(1e-12));
  CHECK(s.summary().has("deck.file"));
  REQUIRE(s.summary().has("build.commit"));
  CHECK(s.summary().text("build.commit").size() > 2);
}


TEST_CASE("active_region.freeze_release: verify ends each step in the whole-plate equilibrium", "[driver]") {
  // The restricted solve (nodes 1 mm behind the front frozen) is followed by
  // the same NCG on the whole active plate, so every step ends in the same
  // Eq. 13b test as the unfrozen run. Bound: both runs stop where
  // |r| <= eps_CG F_bmax; from there NCG's iterates agree to the tolerance
  // the CUDA parity test uses for eps_CG 5e-5 (max|du| <= 1e-3 max|u|), and
  // the same bonds break.
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  auto run = [&](const std::string& name, std::vector<std::string> sets) {
    const fs::path d = fresh_dir(name);
    sets.insert(sets.end(), {"cold_front.start=1e-3", "run.steps=16"});
    Simulation s(load_deck_string(kQuench, "q.yaml", ".", sets, reg), reg, quiet);
    RunOptions o;
    o.output_dir = d.string();
    REQUIRE(s.run(o) == 0);
    H5File f = H5File::open_read((d / "q.h5").string());
    return std::make_pair(f.read_doubles("/steps/000016/displacement"), s.summary());
  };
  const auto [u_ref, sum_ref] = run("freeze_ref", {});
  const auto [u_v, sum_v] = run("freeze_verify", {"active_region.freeze_behind=1e-3"});
  const auto [u_n, sum_n] = run("freeze_none", {"active_region.freeze_behind=1e-3", "active_region.freeze_release=none"});
  double umax = 0, dv = 0, dn = 0;
  for (std::size_t i = 0; i < u_ref.size(); ++i) {
    umax = std::max(umax, std::abs(u_ref[i]));
    dv = std::max(dv, std::abs(u_v[i] - u_ref[i]));
    dn = std::max(dn, std::abs(u_n[i] - u_ref[i]));
  }
  INFO("max|du|/max|u|: verify " << dv / umax << ", none " << dn / umax << "; broken ref "
                                 << sum_ref.number("bonds.broken") << ", verify " << sum_v.number("bonds.broken")
                                 << ", none " << sum_n.number("bonds.broken"));
  CHECK(sum_v.number("solver.unconverged_steps") == 0);
  CHECK(dv <= 1e-3 * umax);
  CHECK(sum_v.number("bonds.broken") == sum_ref.number("bonds.broken"));
  CHECK(dn > dv);  // held nodes are what verify repairs
}

TEST_CASE("active_region.freeze_behind holds nodes far behind the front at their displacement", "[driver]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path d = fresh_dir("freeze");
  // The front starts 1 mm into the plate (1 + 0.12 k mm); nodes more than
  // 1 mm behind it freeze.
  Simulation s(load_deck_string(kQuench, "q.yaml", ".",
                                {"cold_front.start=1e-3", "active_region.freeze_behind=1e-3",
                                 "active_region.freeze_release=none", "run.steps=16"},
                                reg),
               reg, quiet);
  RunOptions o;
  o.output_dir = d.string();
  REQUIRE(s.run(o) == 0);
  H5File f = H5File::open_read((d / "q.h5").string());
  const auto u12 = f.read_doubles("/steps/000012/displacement");  // N x 2 rows
  const auto u16 = f.read_doubles("/steps/000016/displacement");
  const Grid& g = s.grid();
  const double front12 = 1e-3 + 12 * 0.12e-3;
  int frozen = 0, moved = 0;
  for (std::size_t n = 0; n < g.size(); ++n) {
    if (g.xn(n) < front12 - 1e-3) {
      ++frozen;
      CHECK(u16[2 * n] == u12[2 * n]);  // held exactly: the solver never moves a fixed node
      CHECK(u16[2 * n + 1] == u12[2 * n + 1]);
    } else if (u16[2 * n] != u12[2 * n]) {
      ++moved;
    }
  }
  CHECK(frozen > 0);
  CHECK(moved > 0);
  // Freezing everything the inactive region does not hold is a deck error now
  // (issue 20: `check` rejects what the run would, with the position); the
  // run's own test in set_active_region stays as a guard.
  try {
    load_deck_string(kQuench, "q.yaml", ".",
                     {"active_region.mode=all", "cold_front.start=50e-3", "active_region.freeze_behind=1e-3",
                      "run.steps=0"},
                     reg);
    FAIL("a deck that freezes every node must be refused");
  } catch (const InputError& e) {
    REQUIRE(e.items().size() == 1);
    CHECK(e.items()[0].path == "cold_front.start");
    CHECK_THAT(e.items()[0].message, Catch::Contains("the frozen region covers the whole plate"));
  }
}

TEST_CASE("active_region.release_step frees the oven's nodes in bands: never fewer free nodes, fewer full setups",
          "[driver]") {
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  // The small quench: front from -3 mm by 0.12 mm a step, inactive beyond front + 7 mm; dx = 0.267 mm,
  // so the paper's rule frees a column every 2.2 steps.
  const std::vector<std::string> base = {"run.steps=20", "solver={type: linear_pcg, preconditioner: block_jacobi}"};
  std::vector<std::string> banded = base;
  banded.push_back("active_region.release_step=1mm");
  const Deck d0 = load_deck_string(kQuench, "q.yaml", ".", base, reg);
  const Deck d1 = load_deck_string(kQuench, "q.yaml", ".", banded, reg);
  // The rule: the paper's limit at release_step 0; with 1 mm the next multiple of 1 mm from the first
  // limit (-3 + 7 = 4 mm), never below the paper's and less than 1 mm above it.
  int changes = 0;
  double last = inactive_limit(d1, -3e-3);
  CHECK(last == Approx(4e-3).margin(1e-15));
  for (int k = 0; k <= 20; ++k) {
    const double f = -3e-3 + 0.12e-3 * k;
    INFO("step " << k);
    CHECK(inactive_limit(d0, f) == f + 7e-3);
    const double l = inactive_limit(d1, f);
    CHECK(l >= f + 7e-3 - 1e-15);
    CHECK(l < f + 7e-3 + 1e-3);
    const double bands = (l - 4e-3) / 1e-3;
    CHECK(std::abs(bands - std::round(bands)) < 1e-9);  // a whole number of bands from the first limit
    if (l != last) ++changes, last = l;
  }
  CHECK(changes == 3);  // the limit of step 20 (6.4 mm) is 7 mm: bands 5, 6 and 7 mm
  // Whole runs: the banded run's free nodes change 3 times, the paper's rule's at every freed column,
  // so linear_pcg assembles K from scratch far less often (the other setups are incremental updates).
  auto full_setups = [&](const std::vector<std::string>& sets, const std::string& name) {
    const fs::path dir = fresh_dir(name);
    REQUIRE(quench_run(reg, quiet, dir, 0, false, sets) == 0);
    const auto m = read_summary_map(dir / "q.summary.yaml");
    return std::stol(m.at("solver.linear_setups")) - std::stol(m.at("solver.linear_incremental_updates"));
  };
  const long paper = full_setups(base, "release0"), in_bands = full_setups(banded, "release1mm");
  INFO("full setups: paper's rule " << paper << ", bands of 1 mm " << in_bands);
  CHECK(paper >= 9);           // 20 steps x 0.12 mm / 0.267 mm: 9 columns freed, plus the first setup
  CHECK(in_bands <= 4);        // the first setup and the 3 band changes
  // A deck whose last band would reach the plate end is refused, naming the band
  try {
    load_deck_string(kQuench, "q.yaml", ".", {"run.steps=20", "active_region.release_step=7.9mm"}, reg);  // 4 + 7.9 mm: past 12 mm less dx
    FAIL("a band past the plate end must be refused");
  } catch (const InputError& e) {
    REQUIRE(!e.items().empty());
    CHECK(e.items()[0].path == "cold_front.start");
    CHECK_THAT(e.items()[0].message, Catch::Contains("by release_step"));
  }
}

TEST_CASE("linear_pcg backtracking leaves a run whose corrections all reduce |F| bit for bit unchanged",
          "[driver][linear_pcg]") {
  // solver.backtrack halves a modified-Newton correction only where the full one does not
  // reduce |F|; where none fails it must not touch a bit. The small quench with linear_pcg
  // (amg): backtrack 3 (the default) against 0 (no backtracking, before session 9).
  Log quiet(Log::Quiet);
  Registry reg;
  register_builtin_plugins(reg);
  const fs::path a = fresh_dir("backtrack3"), b = fresh_dir("backtrack0");
  const std::vector<std::string> pcg = {"solver={type: linear_pcg, preconditioner: amg}"};
  std::vector<std::string> off = pcg;
  off.push_back("solver.backtrack=0");
  Simulation on(load_deck_string(kQuench, "q.yaml", ".", pcg, reg), reg, quiet);
  Simulation none(load_deck_string(kQuench, "q.yaml", ".", off, reg), reg, quiet);
  RunOptions oa, ob;
  oa.output_dir = a.string();
  ob.output_dir = b.string();
  REQUIRE(on.run(oa) == 0);
  REQUIRE(none.run(ob) == 0);
  const std::string sa = read_text(a / "q.summary.yaml");
  CHECK_THAT(sa, Catch::Contains("solver.linear_backtracks: 0"));
  CHECK_THAT(sa, Catch::Contains("solver.linear_corrections:"));
  CHECK(on.fields().u == none.fields().u);
  CHECK(std::equal(on.bonds().words().begin(), on.bonds().words().end(), none.bonds().words().begin()));
  REQUIRE(on.records().size() == none.records().size());
  for (std::size_t i = 0; i < on.records().size(); ++i) CHECK(on.records()[i].iterations == none.records()[i].iterations);
}
