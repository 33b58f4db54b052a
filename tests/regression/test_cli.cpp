// The `peritherm` command as a user runs it: exit codes, check, describe,
// field, sweep (parallel cases, restart skips finished ones), and the quick
// quench deck end to end with its recorded crack type and pictures.
#include <catch2/catch.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <algorithm>

#include <unistd.h>

#include "support/shell.hpp"

namespace fs = std::filesystem;

namespace {

using Result = peritherm_test::ShellResult;

// `peritherm ARGS` (stdout and stderr together) and its exit status.
Result sh(const std::string& args) { return peritherm_test::shell(std::string(PERITHERM_EXE) + " " + args); }

fs::path tmp(const std::string& name) {
  // under the build folder: checkouts testing at once on one machine must not share folders
  fs::path d = fs::path(PERITHERM_BINARY_DIR) / "tests" / "tmp" / ("test_cli_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const std::string src = PERITHERM_SOURCE_DIR;

const char* kTiny = R"(domain: {length: 6 mm, width: 3 mm, horizon: 0.8 mm, m: 3}
precracks:
  - {start: [0 mm, 0.01 mm], length: 1 mm, angle: 45}
cold_front: {start: -2 mm, increment: 0.2 mm}
active_region: {mode: front, inactive_beyond: 4 mm}
thermal: {type: analytical, T0: 20 degC, T_gap: 200 degC, H: 3 mm, L_D: 1 mm}
failure: [{type: critical_stretch}]
analysis: [{type: crack}]
run: {steps: 3, output_every: 1}
)";

}  // namespace

TEST_CASE("exit codes: 0 success, 1 run failure, 2 bad input", "[cli]") {
  CHECK(sh("--version").rc == 0);
  CHECK(sh("").rc == 2);
  CHECK(sh("frobnicate").rc == 2);
  CHECK(sh("run").rc == 2);
  CHECK(sh("run /nonexistent/deck.yaml").rc == 2);
  CHECK(sh("run x.yaml --stop-after zero").rc == 2);
  const fs::path d = tmp("codes");
  std::ofstream(d / "bad.yaml") << "domain:\n  length: 4 mm\n  widht: 2 mm\n  horizon: 0.4 mm\nthermal: {type: uniform, T: 300}\n";
  Result r = sh("check " + (d / "bad.yaml").string());
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("bad.yaml:3:3: domain.widht: unknown key 'widht'; did you mean 'width'?"));
  CHECK_THAT(r.out, Catch::Contains("nothing was run"));
  CHECK_THAT(r.out, !Catch::Contains("terminate"));
}

TEST_CASE("check prints the resolved deck, which checks again", "[cli]") {
  const fs::path d = tmp("check");
  Result r = sh("check " + src + "/inputs/quick/quench_quick.yaml");
  REQUIRE(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("max_rounds: 20"));
  // every shipped deck passes check
  for (const char* sub : {"quick", "paper", "verification", "dynamic"})
    for (const auto& e : fs::directory_iterator(src + "/inputs/" + sub)) {
      if (e.path().extension() != ".yaml") continue;
      Result c = sh("check " + e.path().string() + " -q");
      INFO(e.path());
      CHECK(c.rc == 0);
    }
}

TEST_CASE("describe documents every plugin type", "[cli]") {
  Result r = sh("describe");
  REQUIRE(r.rc == 0);
  for (const char* t : {"analytical", "tabulated", "uniform", "ramp", "pmb", "ncg", "critical_stretch",
                        "bridging_bonds", "crack", "verlet", "adr"}) {
    CHECK_THAT(r.out, Catch::Contains(t));
    Result one = sh(std::string("describe ") + t);
    CHECK(one.rc == 0);
    CHECK_THAT(one.out, Catch::Contains("default:"));
  }
  CHECK(sh("describe no_such_type").rc == 2);
}

TEST_CASE("field prints the centre-line temperature", "[cli]") {
  Result r = sh("field " + src + "/inputs/quick/quench_quick.yaml --step 0");
  REQUIRE(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("x_m,T_K,T_degC"));
  CHECK(sh("field " + src + "/inputs/quick/quench_quick.yaml --step 99999").rc == 2);
}

TEST_CASE("sweep runs cases in parallel and skips finished ones on restart", "[cli][sweep]") {
  const fs::path d = tmp("sweep");
  std::ofstream(d / "tiny.yaml") << kTiny;
  const std::string cmd = "sweep " + (d / "tiny.yaml").string() +
                          " --grid thermal.T_gap=150,250 --grid \"domain.width=3 mm,4 mm\" -j 2 -o " + (d / "s").string();
  // OMP_NUM_THREADS unset: the 2 cases at once share the cores (each case's run.log names its threads)
  Result r = peritherm_test::shell("env -u OMP_NUM_THREADS " + std::string(PERITHERM_EXE) + " " + cmd);
  INFO(r.out);
  REQUIRE(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("4 cases: 4 run, 0 skipped"));
  const unsigned share = std::max(1u, std::thread::hardware_concurrency() / 2);
  CHECK_THAT(r.out, Catch::Contains("[sweep] OMP_NUM_THREADS=" + std::to_string(share) + " per case"));
  int logs = 0;
  for (const auto& e : fs::directory_iterator(d / "s" / "cases")) {
    INFO(e.path());
    CHECK_THAT(read(e.path() / "run.log"), Catch::Contains(" steps, " + std::to_string(share) + " threads;"));
    ++logs;
  }
  CHECK(logs == 4);
  // progress of the sweep: a line as each case ends
  // (two cases that end within one poll share a line, so only the last line's counts are fixed)
  CHECK_THAT(r.out, Catch::Contains("[sweep] 4 of 4 ended (4 completed, 0 failed), 0 running, 0 waiting;"));
  const std::string csv = read(d / "s" / "sweep.csv");
  CHECK_THAT(csv, Catch::StartsWith("thermal.T_gap,domain.width,crack.type"));
  int rows = 0;
  for (char c : csv) rows += c == '\n';
  CHECK(rows == 5);  // header + 4 cases
  CHECK(fs::exists(d / "s" / "phase_diagram.png"));
  Result again = sh(cmd);
  CHECK(again.rc == 0);
  CHECK_THAT(again.out, Catch::Contains("4 cases: 0 run, 4 skipped"));
  // OMP_NUM_THREADS set by the user: left as it is
  Result own = peritherm_test::shell("OMP_NUM_THREADS=1 " + std::string(PERITHERM_EXE) + " sweep " +
                                     (d / "tiny.yaml").string() + " --grid thermal.T_gap=150,250 -j 2 -o " +
                                     (d / "s1").string());
  INFO(own.out);
  REQUIRE(own.rc == 0);
  CHECK_THAT(own.out, !Catch::Contains("OMP_NUM_THREADS="));
  for (const auto& e : fs::directory_iterator(d / "s1" / "cases"))
    CHECK_THAT(read(e.path() / "run.log"), Catch::Contains(" steps, 1 threads;"));
}

// --mps (framework/app/sweep_mps.cpp): the sweep starts its own CUDA MPS control daemon before the
// first case (`nvidia-cuda-mps-control -d` with CUDA_MPS_PIPE_DIRECTORY and CUDA_MPS_LOG_DIRECTORY
// set) and tells it to quit after the last (`quit` on the control program's input, the same folders);
// without the control program on PATH, or when the daemon does not start, it runs no case (exit 2).
// A fake control program records what it was given (no GPU needed).
TEST_CASE("sweep --mps starts its own MPS daemon, stops it after the cases, and runs no case without one",
          "[cli][sweep]") {
  const fs::path d = tmp("sweep_mps");
  std::ofstream(d / "tiny.yaml") << kTiny;
  fs::create_directories(d / "bin");
  const fs::path fake = d / "bin" / "nvidia-cuda-mps-control", calls = d / "calls.txt";
  {
    std::ofstream f(fake);
    f << "#!/bin/sh\n{ echo \"args:$*\"; echo \"pipe:$CUDA_MPS_PIPE_DIRECTORY\"; echo \"log:$CUDA_MPS_LOG_DIRECTORY\";"
         " [ -z \"$1\" ] && echo \"stdin:$(cat)\"; } >> "
      << calls.string() << "\nexit ${FAKE_MPS_RC:-0}\n";
  }
  fs::permissions(fake, fs::perms::owner_all);
  const std::string grid = " --grid thermal.T_gap=150,250 -j 2 --mps -o ";
  auto with_path = [&](const std::string& pre, const std::string& args) {
    return peritherm_test::shell(pre + "PATH=" + (d / "bin").string() + ":/usr/bin:/bin " + PERITHERM_EXE + " " + args);
  };
  Result r = with_path("", "sweep " + (d / "tiny.yaml").string() + grid + (d / "s").string());
  INFO(r.out);
  REQUIRE(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("2 cases: 2 run, 0 skipped"));
  CHECK_THAT(r.out, Catch::Contains("CUDA MPS daemon started"));
  const std::string c = read(calls);
  INFO(c);
  // the start, then the quit, both with the sweep's folders: a fresh pipe folder, the log in the sweep's
  const auto start = c.find("args:-d\n"), quit = c.find("stdin:quit");
  REQUIRE(start != std::string::npos);
  REQUIRE(quit != std::string::npos);
  CHECK(start < quit);
  CHECK_THAT(c, Catch::Contains("pipe:/tmp/peritherm-mps-"));
  CHECK_THAT(c, Catch::Contains("log:" + (d / "s" / "mps_log").string()));
  const auto p0 = c.find("pipe:"), p1 = c.rfind("pipe:");
  CHECK(c.substr(p0, c.find('\n', p0) - p0) == c.substr(p1, c.find('\n', p1) - p1));  // one daemon
  // the pipe folder is gone after the sweep (the fake daemon leaves nothing in it)
  const std::string pipe = c.substr(p0 + 5, c.find('\n', p0) - p0 - 5);
  CHECK_FALSE(fs::exists(pipe));

  CHECK_FALSE(fs::exists(d / "s" / "mps_log" / "pipe_dir"));  // stopped: nothing left for a later sweep

  // a daemon left by a killed sweep into the same folder (its pipe folder named in mps_log/pipe_dir):
  // the next --mps sweep there tells it to quit, then starts its own
  const fs::path stale = "/tmp/peritherm-mps-stale-" + std::to_string(::getpid());
  fs::create_directories(stale);
  std::ofstream(stale / "control") << "";
  std::ofstream(d / "s" / "mps_log" / "pipe_dir") << stale.string() << "\n";
  fs::remove(calls);
  Result again = with_path("", "sweep " + (d / "tiny.yaml").string() + grid + (d / "s").string());
  INFO(again.out);
  CHECK(again.rc == 0);
  CHECK_THAT(again.out, Catch::Contains("the MPS daemon of an earlier sweep into this folder"));
  const std::string c2 = read(calls);
  INFO(c2);
  const auto q_old = c2.find("pipe:" + stale.string()), d_new = c2.find("args:-d\n");
  REQUIRE(q_old != std::string::npos);
  REQUIRE(d_new != std::string::npos);
  CHECK(q_old < d_new);  // the old daemon told to quit before the new one starts
  CHECK_FALSE(fs::exists(stale));

  // --mps without -j: 8 cases at once (the measured best), the same daemon start and quit
  fs::remove(calls);
  Result dflt = with_path("", "sweep " + (d / "tiny.yaml").string() + " --grid thermal.T_gap=150,250 --mps -o " +
                                  (d / "s_default").string());
  INFO(dflt.out);
  CHECK(dflt.rc == 0);
  CHECK_THAT(dflt.out, Catch::Contains("8 cases at once (--mps's default)"));
  CHECK(read(calls).find("stdin:quit") != std::string::npos);

  // the daemon does not start: no case runs
  fs::remove(calls);
  Result bad = with_path("FAKE_MPS_RC=3 ", "sweep " + (d / "tiny.yaml").string() + grid + (d / "s_bad").string());
  CHECK(bad.rc == 2);
  CHECK_THAT(bad.out, Catch::Contains("exited with status 3"));
  CHECK_THAT(bad.out, Catch::Contains("no case was run"));
  CHECK_FALSE(fs::exists(d / "s_bad" / "sweep.csv"));
  CHECK(read(calls).find("stdin:quit") == std::string::npos);  // nothing to stop

  // no control program on PATH: no case runs
  Result none = peritherm_test::shell("PATH=/usr/bin:/bin " + std::string(PERITHERM_EXE) + " sweep " +
                                      (d / "tiny.yaml").string() + grid + (d / "s_none").string());
  CHECK(none.rc == 2);
  CHECK_THAT(none.out, Catch::Contains("nvidia-cuda-mps-control is not on PATH"));
  CHECK_FALSE(fs::exists(d / "s_none" / "sweep.csv"));
}

TEST_CASE("the quick quench deck runs end to end with its recorded crack type", "[cli][quick]") {
  // inputs/quick/quench_quick.yaml (the README's first command): 4256 nodes, 400
  // steps with the fast solver (linear_pcg, AMG, amg_lag 20; about 8 s of CPU).
  // Its result at this coarse horizon is recorded in docs/validation.md (ncg gives
  // the same type and branches, tip x 20.4 mm); a change of it is a change of the
  // physics, the solver or the analysis, and must be looked at.
  const fs::path d = tmp("quick");
  // One thread: ctest runs two tests at once on the 2-core CI machine, and two
  // spinning OpenMP threads beside another test cost several times the wall
  // time (docs/performance.md); the result does not depend on the thread count
  // (fixed-order reductions).
  Result r = sh("run " + src + "/inputs/quick/quench_quick.yaml --set execution.threads=1 -q -o " + d.string());
  INFO(r.out);
  REQUIRE(r.rc == 0);
  const std::string s = read(d / "quench_quick.summary.yaml");
  INFO(s);
  CHECK_THAT(s, Catch::Contains("run.status: \"completed\""));
  CHECK_THAT(s, Catch::Contains("crack.type: \"branched\""));
  CHECK_THAT(s, Catch::Contains("crack.branches: 2\n"));
  CHECK_THAT(s, Catch::Contains("solver.unconverged_steps: 0"));
  // the fast path did the work: no solve fell back to ncg
  CHECK_THAT(s, Catch::Contains("solver.linear_fallbacks: 0"));
  // tip 20.13 mm measured (1 and 2 threads); ncg: 20.4 mm
  const auto at = s.find("crack.tip_x: ");
  REQUIRE(at != std::string::npos);
  const double tip = std::stod(s.substr(at + 13));
  CHECK(tip > 19.5e-3);
  CHECK(tip < 20.8e-3);
  // the README's pictures, beside the results file by default
  Result p = sh("plot " + (d / "quench_quick.h5").string());
  INFO(p.out);
  CHECK(p.rc == 0);
  for (const char* png : {"damage.png", "velocity_lic.png", "tip_history.png"}) {
    INFO(png);
    CHECK(fs::exists(d / png));
    CHECK((fs::exists(d / png) && fs::file_size(d / png) > 10000));
  }
}
