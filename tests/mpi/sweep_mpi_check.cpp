// `mpirun -n R peritherm sweep ...` (issue #17): the same table as the serial
// sweep, case for case; Ctrl-C on the launcher and a restart; a failing case
// recorded. Its own executable (not test_*.cpp): it exits 77, which CTest
// reports as SKIP, when the build has no MPI or there is no mpirun.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>
#include <cstdlib>
#include <set>

#include "support/sweep_test_util.hpp"

using namespace sweep_test;

namespace {

std::vector<std::string> mpirun(int n, const std::vector<std::string>& args) {
  std::vector<std::string> a = {"--oversubscribe"};
  if (geteuid() == 0) a.push_back("--allow-run-as-root");
  a.insert(a.end(), {"-n", std::to_string(n), PERITHERM_EXE});
  a.insert(a.end(), args.begin(), args.end());
  return a;
}

int mpirun_sync(int n, const std::vector<std::string>& args, const fs::path& log, double seconds = 300) {
  return wait_for(spawn(mpirun(n, args), log, "mpirun"), seconds);
}

// The table without the wall-time column (the only one that may differ).
std::vector<std::string> comparable(const fs::path& csv) {
  std::vector<std::string> out;
  std::ifstream in(csv);
  std::string header;
  std::getline(in, header);
  std::stringstream hs(header);
  int k = 0, wall = -1;
  for (std::string c; std::getline(hs, c, ','); ++k)
    if (c == "run.wall_seconds") wall = k;
  REQUIRE(wall >= 0);
  for (const auto& r : table(csv)) {
    std::string s;
    for (std::size_t i = 0; i < r.cells.size(); ++i)
      if (static_cast<int>(i) != wall) s += r.cells[i] + "|";
    out.push_back(s);
  }
  return out;
}

}  // namespace

TEST_CASE("mpirun -n 3 sweep gives the serial sweep's table, case for case", "[mpi][same]") {
  const fs::path d = tmp("mpi_same");
  std::ofstream(d / "slow.yaml") << deck(12, "0.2 mm");  // cracks grow: the cases differ
  const std::vector<std::string> grid = {"--grid", "thermal.T_gap=250,600", "--grid", "domain.width=3 mm,4 mm"};
  std::vector<std::string> serial = {"sweep", (d / "slow.yaml").string(), "-j", "2", "-o", (d / "serial").string()};
  serial.insert(serial.begin() + 2, grid.begin(), grid.end());
  std::vector<std::string> par = {"sweep", (d / "slow.yaml").string(), "-o", (d / "mpi").string()};
  par.insert(par.begin() + 2, grid.begin(), grid.end());
  REQUIRE(run_sync(serial, d / "serial.log") == 0);
  const int rc = mpirun_sync(3, par, d / "mpi.log");
  const std::string log = read(d / "mpi.log");
  INFO(log);
  REQUIRE(rc == 0);
  CHECK_THAT(log, Catch::Contains("MPI: 3 ranks"));
  // Cases were handed out to more than one rank.
  std::set<std::string> ranks;
  std::stringstream ls(log);
  for (std::string l; std::getline(ls, l);) {
    const auto p = l.find("[sweep rank ");
    if (p != std::string::npos && l.find(": started") != std::string::npos)
      ranks.insert(l.substr(p, l.find(']', p) - p));
  }
  CHECK(ranks.size() >= 2);
  const auto a = comparable(d / "serial" / "sweep.csv");
  const auto b = comparable(d / "mpi" / "sweep.csv");
  REQUIRE(a.size() == 4);
  CHECK(a == b);
  for (const auto& r : table(d / "mpi" / "sweep.csv")) CHECK(r.status == "completed");
  CHECK(fs::exists(d / "mpi" / "phase_diagram.png"));
  // A restart finds everything done.
  const int rc2 = mpirun_sync(3, par, d / "mpi2.log");
  INFO(read(d / "mpi2.log"));
  CHECK(rc2 == 0);
  CHECK_THAT(read(d / "mpi2.log"), Catch::Contains("4 cases: 0 run, 4 skipped"));
}

TEST_CASE("mpirun sweep: Ctrl-C on the launcher keeps every result and a restart resumes the rest", "[mpi][restart]") {
  const fs::path d = tmp("mpi_restart");
  // 400 steps of 0.005 mm (the front stays clear of the plate end; about 2 s a case on an idle
  // core): long enough that the Ctrl-C sent after the
  // first checkpoints finds the cases running (with 80 steps they had all finished on an idle
  // machine before it arrived, and nothing was left to resume)
  std::ofstream(d / "slow.yaml") << deck(400, "0.005 mm");
  const std::vector<std::string> args = {"sweep", (d / "slow.yaml").string(), "--grid", "thermal.T_gap=150,200,250",
                                         "-o", (d / "s").string()};
  const pid_t pid = spawn(mpirun(2, args), d / "mpi1.log", "mpirun");
  REQUIRE(wait_until([&] { return count_checkpoints(d / "s" / "cases") >= 2; }, 120));
  REQUIRE(kill(-pid, SIGINT) == 0);  // a terminal's Ctrl-C: mpirun and everything in its group
  const int rc = wait_for(pid, 120);
  INFO(read(d / "mpi1.log"));
  CHECK(rc != 0);
  CHECK(rc != -1);
  // No case outlives the launcher.
  CHECK(wait_until([&] { return processes_mentioning((d / "s").string()) == 0; }, 30));
  // Whatever the table says is true: completed only with a completed summary.
  REQUIRE(fs::exists(d / "s" / "sweep.csv"));
  for (const auto& r : table(d / "s" / "sweep.csv")) {
    INFO(r.name);
    if (r.status == "completed")
      CHECK_THAT(read(d / "s" / "cases" / r.name / "slow.summary.yaml"), Catch::Contains("run.status: \"completed\""));
    else
      CHECK((r.status == "interrupted" || r.status == "not_run"));
  }
  const int rc2 = mpirun_sync(2, args, d / "mpi2.log");
  const std::string log2 = read(d / "mpi2.log");
  INFO(log2);
  CHECK(rc2 == 0);
  CHECK_THAT(log2, Catch::Contains("resuming from its checkpoint"));
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 3);
  for (const auto& r : rows) CHECK(r.status == "completed");
}

TEST_CASE("mpirun sweep: a failing case is recorded and the others run", "[mpi][faults]") {
  const fs::path d = tmp("mpi_fail");
  std::ofstream(d / "slow.yaml") << deck(3);
  const std::vector<std::string> args = {"sweep", (d / "slow.yaml").string(), "--grid",
                                         "solver.max_iterations=100000,1,99999,99998", "-o", (d / "s").string()};
  const int rc = mpirun_sync(3, args, d / "mpi.log");
  INFO(read(d / "mpi.log"));
  CHECK(rc == 1);
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 4);
  CHECK(rows[0].status == "completed");
  CHECK(rows[1].status == "failed");
  CHECK_THAT(rows[1].error, Catch::Contains("did not converge"));
  CHECK(rows[2].status == "completed");
  CHECK(rows[3].status == "completed");
}

// --mps starts one daemon for one machine's GPU (sweep_mps.cpp): under mpirun it is refused before
// any case runs (one daemon a node is the user's to start before the launch).
TEST_CASE("mpirun sweep: --mps is refused before any case runs", "[mpi][faults]") {
  const fs::path d = tmp("mpi_mps");
  std::ofstream(d / "slow.yaml") << deck(3);
  const std::vector<std::string> args = {"sweep", (d / "slow.yaml").string(), "--grid", "solver.max_iterations=100,200",
                                         "--mps", "-o", (d / "s").string()};
  const int rc = mpirun_sync(2, args, d / "mpi.log");
  const std::string log = read(d / "mpi.log");
  INFO(log);
  CHECK(rc == 2);
  CHECK_THAT(log, Catch::Contains("--mps starts one MPS daemon"));
  CHECK_FALSE(fs::exists(d / "s" / "sweep.csv"));
}

int main(int argc, char** argv) {
#if !PERITHERM_HAVE_MPI
  std::puts("SKIP: this build has no MPI (find_package(MPI) found none at configure time)");
  return 77;
#endif
  if (std::system("command -v mpirun >/dev/null 2>&1") != 0) {
    std::puts("SKIP: no mpirun on the PATH");
    return 77;
  }
  return Catch::Session().run(argc, argv);
}
