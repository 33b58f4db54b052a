// Fault tests of `peritherm` as a user meets them (issue #20, "Nothing lost,
// ever"): a second run into an output folder in use, a full disk during the
// results write, the checkpoint and `--resume` afterwards, SIGTERM/SIGINT,
// `field -o` and `plot` to a full disk.
//
// A full disk is a child process with a file-size limit (setrlimit
// RLIMIT_FSIZE, soft = hard, as `ulimit -f` sets it) and SIGXFSZ ignored, so
// that a write past the limit fails with EFBIG as one on a full disk fails
// with ENOSPC: the same error path, on any machine, without root. A test that
// cannot set this up exits 77, which CTest reports as SKIP (tests/CMakeLists.txt).
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "io/h5.hpp"
#include "support/shell.hpp"
#include "support/small_quench.hpp"

using namespace peritherm;
namespace fs = std::filesystem;

namespace {

constexpr int kSkip = 77;  // SKIP_RETURN_CODE of this executable

// A 12 x 4 mm plate, delta 0.8 mm, m 3: 45 x 15 = 675 nodes (test_driver's
// quench). One output step (displacement, velocity, temperature, damage,
// fixed) is 675 * (16 + 16 + 8 + 8 + 1) B = 33 kB of raw data.
const int kNodes = 45 * 15;
// `calm`: the front moves 1e-5 mm a step, so no bond breaks and a step after
// the first is one cheap warm-started solve (tests that need many steps).
std::string quench_deck(const std::string& run, bool calm = false) {
  // the tests' small quench deck (support/small_quench.hpp) with this test's run line
  auto swap = [](std::string d, const std::string& from, const std::string& to) {
    const auto at = d.find(from);
    REQUIRE(at != std::string::npos);
    return d.replace(at, from.size(), to);
  };
  std::string d = swap(peritherm_test::kSmallQuench, "run: {steps: 16, output_every: 4, checkpoint_every: 0}",
                       "run: " + run);
  return calm ? swap(d, "increment: 0.12 mm", "increment: 0.00001 mm") : d;
}

// A run that is still going when the test signals it: the front barely
// moves, so 200000 steps take minutes; the test stops it long before. One
// output step (253 nodes) is 12 kB: the .partial file grows at every step.
const char* kLong = R"(domain: {length: 6 mm, width: 3 mm, horizon: 0.8 mm, m: 3}
cold_front: {start: -2 mm, increment: 0.00001 mm}
active_region: {mode: front, inactive_beyond: 4 mm}
thermal: {type: analytical, T0: 20 degC, T_gap: 100 degC, H: 3 mm, L_D: 1 mm}
failure: [{type: critical_stretch}]
run: {steps: 200000, output_every: 1, checkpoint_every: 0}
)";

// Per-process folders (/tmp may be shared with other checkouts running the suite).
fs::path fresh(const std::string& name) { return peritherm_test::fresh_dir("faults_" + name); }
using peritherm_test::read_text;

void write_text(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }

// Starts `peritherm args...` with stdout and stderr into `log`; with
// fsize_limit >= 0 under RLIMIT_FSIZE = fsize_limit bytes and SIGXFSZ ignored.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log, long long fsize_limit = -1) {
  std::vector<std::string> all = {PERITHERM_EXE};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string logs = log.string();
  const pid_t pid = fork();
  if (pid < 0) {
    std::fprintf(stderr, "SKIP: fork failed\n");
    std::exit(kSkip);
  }
  if (pid == 0) {
    const int fd = ::open(logs.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) ::dup2(fd, 1), ::dup2(fd, 2), ::close(fd);
    if (fsize_limit >= 0) {
      ::signal(SIGXFSZ, SIG_IGN);
      rlimit r{static_cast<rlim_t>(fsize_limit), static_cast<rlim_t>(fsize_limit)};
      if (::setrlimit(RLIMIT_FSIZE, &r) != 0) ::_exit(kSkip + 100);
    }
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Kills a child that a failed REQUIRE would leave running (the long deck
// runs for minutes); disarmed once the test has waited for it.
struct KillOnExit {
  pid_t pid;
  bool armed = true;
  ~KillOnExit() {
    if (!armed) return;
    ::kill(pid, SIGKILL);
    ::kill(pid, SIGCONT);
    int st;
    ::waitpid(pid, &st, 0);
  }
};

struct Outcome {
  bool exited = false;  // false: killed by a signal (e.g. SIGSEGV)
  int rc = -1;          // exit code, or the signal number when !exited
  std::string out;      // stdout + stderr
};

Outcome wait_for(pid_t pid, const fs::path& log) {
  int st = 0;
  while (::waitpid(pid, &st, 0) < 0 && errno == EINTR) {
  }
  Outcome o;
  o.exited = WIFEXITED(st);
  o.rc = o.exited ? WEXITSTATUS(st) : (WIFSIGNALED(st) ? WTERMSIG(st) : -1);
  o.out = read_text(log);
  if (o.exited && o.rc == kSkip + 100) {
    std::fprintf(stderr, "SKIP: cannot set RLIMIT_FSIZE in the child\n");
    std::exit(kSkip);
  }
  return o;
}

Outcome run(const std::vector<std::string>& args, const fs::path& log, long long fsize_limit = -1) {
  return wait_for(spawn(args, log, fsize_limit), log);
}

// Polls `cond` every millisecond for up to `seconds`; false if `pid` exits first.
bool wait_until(const std::function<bool()>& cond, pid_t pid, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    int st;
    if (::waitpid(pid, &st, WNOHANG) == pid) return cond();
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

// name -> (size, mtime ns, inode) of every entry of `dir`.
std::map<std::string, std::tuple<long long, long long, long long>> snapshot(const fs::path& dir) {
  std::map<std::string, std::tuple<long long, long long, long long>> m;
  for (const auto& e : fs::directory_iterator(dir)) {
    struct stat s {};
    if (::stat(e.path().c_str(), &s) != 0) continue;
    m[e.path().filename().string()] = {static_cast<long long>(s.st_size),
                                       static_cast<long long>(s.st_mtim.tv_sec) * 1000000000LL + s.st_mtim.tv_nsec,
                                       static_cast<long long>(s.st_ino)};
  }
  return m;
}

// Every step group of a results file opens and its fields read back whole.
std::vector<std::string> check_steps_readable(const H5File& f) {
  const auto steps = f.children("/steps");
  for (const auto& s : steps) {
    INFO("step " << s);
    CHECK(f.read_doubles("/steps/" + s + "/damage").size() == static_cast<std::size_t>(kNodes));
    CHECK(f.read_doubles("/steps/" + s + "/displacement").size() == static_cast<std::size_t>(2 * kNodes));
  }
  return steps;
}

std::vector<std::string> leftover_tmp(const fs::path& dir) {
  std::vector<std::string> t;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".tmp") t.push_back(e.path().filename().string());
  return t;
}

std::string steps_list(int first, int last, int every) {
  std::string s;
  for (int k = first; k <= last; k += every) {
    char b[16];
    std::snprintf(b, sizeof b, "%06d", k);
    s += std::string(s.empty() ? "" : ",") + b;
  }
  return s;
}
std::string joined(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ",") + x;
  return s;
}

}  // namespace

TEST_CASE("a second run into an output folder in use exits 2 and touches nothing of the first", "[faults][lock]") {
  const fs::path d = fresh("lock");
  const fs::path deck = d / "q.yaml", out = d / "out";
  // The user's case: checkpoints on. 30 steps, an output every 2.
  write_text(deck, quench_deck("{steps: 30, output_every: 2, checkpoint_every: 10}", true));
  const pid_t first = spawn({"run", deck.string(), "-o", out.string(), "-q"}, d / "first.log");
  KillOnExit guard_first{first};
  // Pause the first run as soon as its results file exists: the second run
  // then meets it mid-run, deterministically.
  const bool started = wait_until([&] { return fs::exists(out / "q.h5.partial"); }, first, 60);
  ::kill(first, SIGSTOP);
  int st;
  const bool first_alive = started && ::waitpid(first, &st, WNOHANG) == 0;
  if (!first_alive) ::kill(first, SIGCONT);
  REQUIRE(first_alive);  // else the deck is too short to test anything
  const auto before = snapshot(out);

  const Outcome second = run({"run", deck.string(), "-o", out.string()}, d / "second.log");
  const Outcome resume = run({"run", deck.string(), "-o", out.string(), "--resume"}, d / "resume.log");
  const auto after = snapshot(out);
  ::kill(first, SIGCONT);
  const Outcome one = wait_for(first, d / "first.log");
  guard_first.armed = false;

  INFO("second: " << second.out);
  CHECK(second.exited);
  CHECK(second.rc == 2);
  CHECK_THAT(second.out, Catch::Contains(out.string()) && Catch::Contains("in use by another peritherm run") &&
                             Catch::Contains("pid " + std::to_string(first)));
  INFO("--resume: " << resume.out);
  CHECK(resume.rc == 2);
  CHECK_THAT(resume.out, Catch::Contains("in use by another peritherm run"));
  CHECK(after == before);  // no file of the first run created, changed or replaced

  INFO("first: " << one.out);
  REQUIRE(one.exited);
  CHECK(one.rc == 0);
  H5File f = H5File::open_read((out / "q.h5").string());
  CHECK(f.attr_string("/", "status") == "completed");
  CHECK(joined(check_steps_readable(f)) == steps_list(0, 30, 2));
  CHECK_THAT(read_text(out / "q.summary.yaml"), Catch::Contains("run.status: \"completed\""));

  SECTION("the lock goes with the process: after it ends, or is killed, the folder is free") {
    const Outcome again = run({"run", deck.string(), "-o", out.string(), "-q", "--stop-after", "3"}, d / "again.log");
    INFO(again.out);
    CHECK(again.rc == 3);
    write_text(d / "long.yaml", kLong);
    const fs::path out2 = d / "out2";
    const pid_t k = spawn({"run", (d / "long.yaml").string(), "-o", out2.string(), "-q"}, d / "killed.log");
    KillOnExit guard_k{k};
    REQUIRE(wait_until([&] { return fs::exists(out2 / "long.h5.partial"); }, k, 60));
    ::kill(k, SIGKILL);
    const Outcome killed = wait_for(k, d / "killed.log");
    guard_k.armed = false;
    CHECK_FALSE(killed.exited);
    const Outcome next = run({"run", (d / "long.yaml").string(), "-o", out2.string(), "-q", "--stop-after", "2"},
                             d / "next.log");
    INFO(next.out);
    CHECK(next.rc == 3);  // not 2: no stale lock after SIGKILL
  }
}

TEST_CASE("a full disk during the results write: exit 1, a message, the written steps stay readable",
          "[faults][enospc]") {
  const fs::path d = fresh("enospc");
  const fs::path deck = d / "q.yaml", out = d / "out";
  // The default deck's checkpoint_every: 0, an output at every step. 160 kB
  // holds the grid, the deck and about four output steps (33 kB each), so
  // the limit is met by the write of a step in the middle of the run.
  write_text(deck, quench_deck("{steps: 12, output_every: 1, checkpoint_every: 0}"));
  const Outcome r = run({"run", deck.string(), "-o", out.string()}, d / "run.log", 160000);
  INFO(r.out);
  REQUIRE(r.exited);  // the old code: SIGSEGV in HDF5's close at exit
  CHECK(r.rc == 1);
  CHECK_THAT(r.out, Catch::Contains("File too large"));  // EFBIG, named
  CHECK_THAT(r.out, Catch::Contains("q.h5.partial' is readable and holds the output steps up to"));
  CHECK_THAT(r.out, Catch::Contains("no checkpoint"));
  CHECK_FALSE(fs::exists(out / "q.h5"));  // no final file that is not whole
  REQUIRE(fs::exists(out / "q.h5.partial"));
  H5File f = H5File::open_read((out / "q.h5.partial").string());
  const auto steps = check_steps_readable(f);
  REQUIRE_FALSE(steps.empty());
  CHECK(steps.size() < 13);  // the limit was met before the end
  // Every step before the one whose write failed is there (flushed per step).
  CHECK(joined(steps) == steps_list(0, static_cast<int>(steps.size()) - 1, 1));
  CHECK_THAT(r.out, Catch::Contains("up to " + std::to_string(steps.size() - 1)));
  const std::string summary = read_text(out / "q.summary.yaml");
  CHECK_THAT(summary, Catch::Contains("run.status: \"failed: ") && Catch::Contains("File too large"));
  CHECK(leftover_tmp(out).empty());
}

TEST_CASE("a full disk with checkpoints on: the checkpoint is the restart point and --resume loses nothing",
          "[faults][enospc][resume]") {
  const fs::path d = fresh("enospc_resume");
  const fs::path deck = d / "q.yaml", out = d / "out", ref = d / "ref";
  write_text(deck, quench_deck("{steps: 12, output_every: 1, checkpoint_every: 1}", true));
  const Outcome full = run({"run", deck.string(), "-o", ref.string(), "-q"}, d / "ref.log");
  REQUIRE(full.rc == 0);

  const Outcome r = run({"run", deck.string(), "-o", out.string()}, d / "run.log", 160000);
  INFO(r.out);
  REQUIRE(r.exited);
  CHECK(r.rc == 1);
  CHECK_THAT(r.out, Catch::Contains("File too large") && Catch::Contains("restart point"));
  H5File ck = H5File::open_read((out / "q.checkpoint.h5").string());
  const long long ck_step = ck.read_i64("/meta").at(0);
  {
    H5File f = H5File::open_read((out / "q.h5.partial").string());
    const auto steps = check_steps_readable(f);
    REQUIRE_FALSE(steps.empty());
    CHECK(std::atoi(steps.back().c_str()) >= ck_step);  // the results reach the checkpoint
    CHECK(steps.size() < 13);
  }
  CHECK_THAT(read_text(out / "q.summary.yaml"), Catch::Contains("run.checkpoint_step: " + std::to_string(ck_step)));
  CHECK(leftover_tmp(out).empty());

  // Space freed: the run goes on from the checkpoint and ends as the
  // uninterrupted one, bit for bit (same arithmetic, same thread count).
  const Outcome res = run({"run", deck.string(), "-o", out.string(), "--resume", "-q"}, d / "resume.log");
  INFO(res.out);
  REQUIRE(res.rc == 0);
  H5File a = H5File::open_read((ref / "q.h5").string()), b = H5File::open_read((out / "q.h5").string());
  CHECK(b.attr_string("/", "status") == "completed");
  CHECK(joined(check_steps_readable(b)) == steps_list(0, 12, 1));
  CHECK(b.read_doubles("/steps/000012/displacement") == a.read_doubles("/steps/000012/displacement"));
  CHECK(b.read_doubles("/steps/000012/damage") == a.read_doubles("/steps/000012/damage"));
}

TEST_CASE("a checkpoint that cannot be written fails the run cleanly and leaves no temporary", "[faults][enospc]") {
  const fs::path d = fresh("enospc_checkpoint");
  const fs::path deck = d / "q.yaml", out = d / "out";
  // The checkpoint of step 0 (u, u_prev, velocity, guess_prev: 4 x 10.8 kB,
  // bonds, plugin state: 63 kB) does not fit in 40 kB; the results file's
  // grid and deck (a few kB, flushed when it is created) do.
  write_text(deck, quench_deck("{steps: 6, output_every: 0, checkpoint_every: 1}"));
  const Outcome r = run({"run", deck.string(), "-o", out.string()}, d / "run.log", 40000);
  INFO(r.out);
  REQUIRE(r.exited);
  CHECK(r.rc == 1);
  CHECK_THAT(r.out, Catch::Contains("q.checkpoint.h5.tmp") && Catch::Contains("File too large"));
  CHECK_FALSE(fs::exists(out / "q.checkpoint.h5"));
  CHECK(leftover_tmp(out).empty());
  // The results file's statistics (chunked series) do not fit either when it
  // is finished: it stays .partial, readable, as its last flush left it.
  CHECK_THAT(r.out, Catch::Contains("q.h5.partial' is readable but holds no output step") &&
                        Catch::Contains("no checkpoint was written"));
  H5File f = H5File::open_read((out / "q.h5.partial").string());
  CHECK(f.attr_int("/grid", "nx") == 45);
  CHECK(f.read_doubles("/grid/x").size() == 45);
  CHECK_THAT(read_text(out / "q.summary.yaml"), Catch::Contains("run.status: \"failed: ") &&
                                                    Catch::Contains("q.checkpoint.h5.tmp"));
}

TEST_CASE("SIGTERM and SIGINT: exit 3, checkpoint and summary (status interrupted), --resume goes on",
          "[faults][signal]") {
  for (int sig : {SIGTERM, SIGINT}) {
    const std::string name = sig == SIGTERM ? "term" : "int";
    INFO("signal " << name);
    const fs::path d = fresh("signal_" + name);
    const fs::path deck = d / "long.yaml", out = d / "out";
    write_text(deck, kLong);
    const pid_t p = spawn({"run", deck.string(), "-o", out.string()}, d / "run.log");
    KillOnExit guard{p};
    // Signalled mid-run: once the .partial holds a few output steps (the
    // file is flushed after each; 12 kB a step beyond about 10 kB of set-up).
    const fs::path partial = out / "long.h5.partial";
    REQUIRE(wait_until([&] { std::error_code ec; return fs::file_size(partial, ec) > 60000 && !ec; }, p, 120));
    ::kill(p, sig);
    const Outcome r = wait_for(p, d / "run.log");
    guard.armed = false;
    INFO(r.out);
    REQUIRE(r.exited);
    CHECK(r.rc == 3);
    CHECK_THAT(r.out, Catch::Contains("interrupted"));
    const std::string summary = read_text(out / "long.summary.yaml");
    INFO(summary);
    CHECK_THAT(summary, Catch::Contains("run.status: \"interrupted\""));
    REQUIRE(fs::exists(out / "long.checkpoint.h5"));
    H5File ck = H5File::open_read((out / "long.checkpoint.h5").string());
    const long long k = ck.read_i64("/meta").at(0);
    CHECK(k > 0);
    CHECK(k < 200000);
    CHECK_THAT(summary, Catch::Contains("run.steps: " + std::to_string(k) + "\n"));
    CHECK_THAT(summary, Catch::Contains("run.checkpoint_step: " + std::to_string(k) + "\n"));
    CHECK_FALSE(fs::exists(out / "long.h5"));
    {
      H5File f = H5File::open_read((out / "long.h5.partial").string());
      CHECK(f.attr_string("/", "status") == "running");
    }
    // It goes on from there (stopped again 3 steps later: the deck is long).
    const Outcome res = run({"run", deck.string(), "-o", out.string(), "--resume", "--stop-after",
                             std::to_string(k + 3), "-q"},
                            d / "resume.log");
    INFO(res.out);
    CHECK(res.rc == 3);
    CHECK_THAT(read_text(out / "long.summary.yaml"), Catch::Contains("run.status: \"stopped\"") &&
                                                         Catch::Contains("run.steps: " + std::to_string(k + 3) + "\n"));
  }
}

TEST_CASE("field -o and plot to a full disk: exit 1, a message, no empty or partial file", "[faults][enospc]") {
  const fs::path d = fresh("field_plot");
  const fs::path deck = d / "q.yaml";
  write_text(deck, quench_deck("{steps: 2, output_every: 1, checkpoint_every: 0}"));
  // The centre-line CSV of 45 nodes is about 1.5 kB; 512 B cannot hold it.
  const Outcome f = run({"field", deck.string(), "--step", "1", "-o", (d / "T.csv").string()}, d / "field.log", 512);
  INFO(f.out);
  REQUIRE(f.exited);
  CHECK(f.rc == 1);
  CHECK_THAT(f.out, Catch::Contains("T.csv") && Catch::Contains("File too large"));
  CHECK_THAT(f.out, !Catch::Contains("wrote"));
  CHECK_FALSE(fs::exists(d / "T.csv"));
  CHECK(leftover_tmp(d).empty());
  // The same command with room writes the whole file.
  const Outcome ok = run({"field", deck.string(), "--step", "1", "-o", (d / "T.csv").string()}, d / "field2.log");
  CHECK(ok.rc == 0);
  CHECK_THAT(read_text(d / "T.csv"), Catch::Contains("x_m,T_K,T_degC"));

  const Outcome r = run({"run", deck.string(), "-o", (d / "out").string(), "-q"}, d / "run.log");
  REQUIRE(r.rc == 0);
  const fs::path pics = d / "pics";
  fs::create_directories(pics);
  // The damage picture of this plate is several kB of PNG; 1 kB cannot hold it.
  const Outcome p = run({"plot", (d / "out" / "q.h5").string(), "-o", pics.string()}, d / "plot.log", 1024);
  INFO(p.out);
  REQUIRE(p.exited);
  CHECK(p.rc == 1);
  CHECK_THAT(p.out, Catch::Contains("damage.png"));
  CHECK(fs::is_empty(pics));  // no 0-byte or truncated PNG, no temporary
  const Outcome p2 = run({"plot", (d / "out" / "q.h5").string(), "-o", pics.string()}, d / "plot2.log");
  CHECK(p2.rc == 0);
  CHECK(fs::file_size(pics / "damage.png") > 1024);
}
