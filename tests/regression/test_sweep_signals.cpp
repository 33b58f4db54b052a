// `peritherm sweep` and signals, restarts and collisions (issue #20, "nothing
// lost"): the test sends the signals itself to a sweep it started.
//  * SIGTERM / Ctrl-C (SIGINT to the sweep's process group): no further case
//    starts, the running ones are stopped and waited for, the table is
//    written with them marked interrupted, exit 3; a restart resumes them
//    from their checkpoints and completes the sweep.
//  * SIGKILL of the sweep: its cases do not outlive it.
//  * a second sweep into a busy folder is refused; a case whose folder is
//    locked by a live process is not run and not called completed.
//  * a failing case is recorded with its error; a case whose summary does not
//    say completed is never "completed".
#include <catch2/catch.hpp>

#include "support/sweep_test_util.hpp"

using namespace sweep_test;

TEST_CASE("sweep: SIGTERM stops and waits for the cases, keeps the table and a restart resumes them", "[sweep][signals]") {
  const fs::path d = tmp("term");
  std::ofstream(d / "slow.yaml") << deck(80);
  const auto args = sweep_args(d, "thermal.T_gap=150,200,250", 2);
  const pid_t pid = spawn(args, d / "sweep1.log");
  // Both running cases past their first checkpoint (a case signalled before
  // it has one is killed outright and starts again from step 0, correctly,
  // but this test is about resuming).
  REQUIRE(wait_until([&] { return count_checkpoints(d / "s" / "cases") >= 2; }, 60));
  REQUIRE(kill(pid, SIGTERM) == 0);
  const int rc = wait_for(pid, 60);
  INFO(read(d / "sweep1.log"));
  CHECK(rc == 3);
  // The sweep waited for its cases: none left behind.
  CHECK(processes_mentioning((d / "s").string()) == 0);
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 3);
  CHECK(rows[0].status == "interrupted");
  CHECK(rows[1].status == "interrupted");
  CHECK(rows[2].status == "not_run");  // -j 2: the third case never started
  CHECK_FALSE(fs::exists(d / "s" / "cases" / "T_gap=250" / "run.log"));

  const int rc2 = run_sync(args, d / "sweep2.log");
  INFO(read(d / "sweep2.log"));
  CHECK(rc2 == 0);
  rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 3);
  for (const auto& r : rows) CHECK(r.status == "completed");
  CHECK_THAT(read(d / "sweep2.log"), Catch::Contains("resuming from its checkpoint"));
  CHECK_THAT(read(d / "s" / "cases" / "T_gap=150" / "run.log"), Catch::Contains("resuming"));
}

TEST_CASE("sweep: Ctrl-C (SIGINT to its process group) starts no further case", "[sweep][signals]") {
  const fs::path d = tmp("int");
  std::ofstream(d / "slow.yaml") << deck(80);
  const auto args = sweep_args(d, "thermal.T_gap=150,200,250", 1);
  const pid_t pid = spawn(args, d / "sweep.log");
  REQUIRE(wait_until([&] { return count_checkpoints(d / "s" / "cases") >= 1; }, 60));
  REQUIRE(kill(-pid, SIGINT) == 0);  // what a terminal does
  const int rc = wait_for(pid, 60);
  INFO(read(d / "sweep.log"));
  CHECK(rc == 3);
  CHECK(processes_mentioning((d / "s").string()) == 0);
  // Give a wrongly started case time to show up.
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  CHECK_FALSE(fs::exists(d / "s" / "cases" / "T_gap=200" / "run.log"));
  CHECK_FALSE(fs::exists(d / "s" / "cases" / "T_gap=250" / "run.log"));
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 3);
  CHECK(rows[0].status == "interrupted");
  CHECK(rows[1].status == "not_run");
  CHECK(rows[2].status == "not_run");
}

// timeout(1) sends its SIGTERM to the child and then to its own process group,
// which holds the child: one stop request arrives twice, microseconds apart.
// Before app/stop_signals.hpp the second copy killed the run at once (no
// summary): 1 in 8 quick runs under `timeout 3`. The 20 ms gap makes sure the
// first copy's handler has run when the second arrives (the case that lost
// results); both within kStopRepeatSeconds (1 s), so one request.
TEST_CASE("run: one SIGTERM delivered twice (as timeout(1) does) stops with checkpoint and summary, then resumes",
          "[run][signals]") {
  const fs::path d = tmp("run_twice");
  // m = 10 (about 3,000 nodes of 300 bonds): steps of a few tenths of a second,
  // so that the run is still in its step when the second copy comes.
  std::string text = deck(40);
  text.replace(text.find("m: 3}"), 5, "m: 10}");
  std::ofstream(d / "slow.yaml") << text;
  const std::vector<std::string> args = {"run", (d / "slow.yaml").string(), "-o", (d / "r").string()};
  const pid_t pid = spawn(args, d / "run1.log");
  REQUIRE(wait_until([&] { return fs::exists(d / "r" / "slow.checkpoint.h5"); }, 60));
  REQUIRE(kill(pid, SIGTERM) == 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  REQUIRE(kill(pid, SIGTERM) == 0);
  const int rc = wait_for(pid, 60);
  INFO(read(d / "run1.log"));
  CHECK(rc == 3);  // interrupted with a checkpoint, not 128 + SIGTERM
  CHECK_THAT(read(d / "r" / "slow.summary.yaml"), Catch::Contains("run.status: \"interrupted\""));
  CHECK_THAT(read(d / "run1.log"), Catch::Contains("checkpoint written; continue with --resume"));
  auto resume = args;
  resume.push_back("--resume");
  const int rc2 = run_sync(resume, d / "run2.log");
  INFO(read(d / "run2.log"));
  CHECK(rc2 == 0);
  CHECK_THAT(read(d / "r" / "slow.summary.yaml"), Catch::Contains("run.status: \"completed\""));
}

TEST_CASE("sweep: one SIGTERM delivered twice stops its cases (interrupted), it does not kill them", "[sweep][signals]") {
  const fs::path d = tmp("term_twice");
  std::ofstream(d / "slow.yaml") << deck(80);
  const auto args = sweep_args(d, "thermal.T_gap=150,200", 2);
  const pid_t pid = spawn(args, d / "sweep.log");
  REQUIRE(wait_until([&] { return count_checkpoints(d / "s" / "cases") >= 2; }, 60));
  REQUIRE(kill(pid, SIGTERM) == 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  REQUIRE(kill(pid, SIGTERM) == 0);
  const int rc = wait_for(pid, 60);
  INFO(read(d / "sweep.log"));
  CHECK(rc == 3);
  CHECK_THAT(read(d / "sweep.log"), !Catch::Contains("killing"));
  CHECK(processes_mentioning((d / "s").string()) == 0);
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 2);
  CHECK(rows[0].status == "interrupted");
  CHECK(rows[1].status == "interrupted");
}

TEST_CASE("sweep: its cases die with it on SIGKILL and a restart completes the sweep", "[sweep][signals]") {
  const fs::path d = tmp("kill");
  std::ofstream(d / "slow.yaml") << deck(80);
  const auto args = sweep_args(d, "thermal.T_gap=150,250", 2);
  const pid_t pid = spawn(args, d / "sweep1.log");
  REQUIRE(wait_until([&] { return count_checkpoints(d / "s" / "cases") >= 2; }, 60));
  REQUIRE(processes_mentioning((d / "s").string()) == 3);  // the sweep and its two cases
  REQUIRE(kill(pid, SIGKILL) == 0);
  CHECK(wait_for(pid, 10) == 128 + SIGKILL);
  // The cases get SIGTERM from the kernel (PR_SET_PDEATHSIG), checkpoint and end.
  CHECK(wait_until([&] { return processes_mentioning((d / "s").string()) == 0; }, 30));
  // They stopped (checkpoint; a summary, if any, says interrupted), not ran on to the end as orphans.
  for (const char* c : {"T_gap=150", "T_gap=250"}) {
    INFO(c);
    const fs::path sum = d / "s" / "cases" / c / "slow.summary.yaml";
    if (fs::exists(sum)) CHECK_THAT(read(sum), Catch::Contains("run.status: \"interrupted\""));
    CHECK(fs::exists(d / "s" / "cases" / c / "slow.checkpoint.h5"));
    CHECK_THAT(read(d / "s" / "cases" / c / "run.log"), Catch::Contains("checkpoint written"));
  }
  const int rc2 = run_sync(args, d / "sweep2.log");
  INFO(read(d / "sweep2.log"));
  CHECK(rc2 == 0);
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 2);
  for (const auto& r : rows) CHECK(r.status == "completed");
}

TEST_CASE("sweep: a busy folder or case is never run twice", "[sweep][lock]") {
  const fs::path d = tmp("busy");
  std::ofstream(d / "slow.yaml") << deck(80);
  const auto args = sweep_args(d, "thermal.T_gap=150,250", 1);
  const pid_t pid = spawn(args, d / "sweep1.log");
  REQUIRE(wait_until([&] { return count_checkpoints(d / "s" / "cases") >= 1; }, 60));
  // A second sweep into the same folder is refused with exit 2.
  const int rc2 = run_sync(args, d / "sweep2.log", 60);
  CHECK(rc2 == 2);
  CHECK_THAT(read(d / "sweep2.log"), Catch::Contains("busy"));
  kill(pid, SIGTERM);
  CHECK(wait_for(pid, 60) == 3);

  // A case whose folder lock is held by a live process (a run left from a
  // killed sweep, still finishing its step) is reported, not run.
  const fs::path lockfile = d / "s" / "cases" / "T_gap=150" / ".peritherm-case.lock";
  const int fd = open(lockfile.c_str(), O_RDWR | O_CREAT, 0644);
  REQUIRE(fd >= 0);
  REQUIRE(flock(fd, LOCK_EX | LOCK_NB) == 0);
  const std::string before = read(d / "s" / "cases" / "T_gap=150" / "run.log");
  const int rc3 = run_sync(args, d / "sweep3.log");
  INFO(read(d / "sweep3.log"));
  CHECK(rc3 == 1);
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 2);
  CHECK(rows[0].status == "running_elsewhere");
  CHECK(rows[1].status == "completed");
  CHECK(read(d / "s" / "cases" / "T_gap=150" / "run.log") == before);  // not touched
  close(fd);
  CHECK(run_sync(args, d / "sweep4.log") == 0);
  rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 2);
  CHECK(rows[0].status == "completed");
}

TEST_CASE("sweep: a failing case is recorded with its error and only a completed summary is completed",
          "[sweep][faults]") {
  const fs::path d = tmp("fail");
  std::ofstream(d / "slow.yaml") << deck(3);
  // a grid value the deck check accepts but whose run fails (its first solve cannot converge in
  // one iteration; on_failure: stop); a value the check rejects stops the sweep before any case
  const auto args = sweep_args(d, "solver.max_iterations=100000,1,99999", 2);
  const int rc = run_sync(args, d / "sweep1.log");
  INFO(read(d / "sweep1.log"));
  CHECK(rc == 1);
  auto rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 3);
  CHECK(rows[0].status == "completed");
  CHECK(rows[1].status == "failed");
  CHECK_THAT(rows[1].error, Catch::Contains("did not converge"));
  CHECK(rows[2].status == "completed");
  CHECK_FALSE(rows[0].cells[1].empty());  // crack.type of a completed case

  // A summary that does not say completed (a zero-filled or unfinished case):
  // not completed, and run again.
  const fs::path sum = d / "s" / "cases" / "max_iterations=99999" / "slow.summary.yaml";
  REQUIRE(fs::exists(sum));
  std::ofstream(sum) << "run.status: \"running\"\n";
  const int rc2 = run_sync(args, d / "sweep2.log");
  INFO(read(d / "sweep2.log"));
  CHECK(rc2 == 1);  // the failed case stays failed (not retried without --retry-failed)
  CHECK_THAT(read(d / "sweep2.log"), Catch::Contains("3 cases: 1 run, 2 skipped"));
  rows = table(d / "s" / "sweep.csv");
  REQUIRE(rows.size() == 3);
  CHECK(rows[1].status == "failed");
  CHECK(rows[2].status == "completed");
  CHECK_THAT(read(sum), Catch::Contains("run.status: \"completed\""));
}
