// peritherm sweep DECK --grid key=v1,v2,... [--grid ...] [-j N] [-o DIR] [--set ...] [--retry-failed] [--mps]
//
// Runs the cartesian product of the grids as independent processes of this
// executable (`peritherm run DECK --set key=v ... -o DIR/cases/<case>`), at
// most N at a time. Under mpirun/srun (a build with MPI), rank 0 hands the
// cases out one at a time to every rank (itself included), each rank running
// up to N of them as child processes (sweep_mpi.cpp). At the end rank 0 writes
// DIR/sweep.csv and, for two axes, DIR/phase_diagram.png.
//
// Nothing lost (issue #20):
//  * A case is "completed" only when its summary says run.status: completed.
//    Completed cases are skipped on a restart; failed ones too (their error is
//    in the table) unless --retry-failed; interrupted ones (a checkpoint in
//    their folder) are continued with `peritherm run --resume`.
//  * SIGINT/SIGTERM: no further case starts; the signal goes to the running
//    cases, which checkpoint after their current step and exit 3; the sweep
//    waits for them, writes the table (those cases marked "interrupted") and
//    exits 3. A second signal kills the cases at once (their last periodic
//    checkpoint stays).
//  * The cases die with the sweep, even on SIGKILL of the sweep: each child
//    sets PR_SET_PDEATHSIG (SIGTERM, so it still checkpoints) right after
//    fork, and gives up if its parent is already gone.
//  * DIR/.peritherm-sweep.lock (flock) keeps a second sweep out of the folder;
//    DIR/cases/<case>/.peritherm-case.lock is held by the case's process for
//    its whole life, so a restarted sweep never starts a case whose run from
//    an earlier (killed) sweep is still finishing: it is recorded as
//    "running_elsewhere". So is a case whose `peritherm run` exits 2 because
//    its output folder is locked by a run started by hand (the sweep asks
//    the kernel: flock on DIR/.peritherm.lock, not words in the log).
#include "app/sweep.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>
#include <thread>

#include "app/commands.hpp"
#include "app/process.hpp"
#include "core/error.hpp"
#include "core/log.hpp"
#include "app/sweep_plot.hpp"
#include "app/stop_signals.hpp"
#include "core/registry.hpp"
#include "input/deck.hpp"
#include "io/dir_lock.hpp"
#include "run/builtin.hpp"

namespace peritherm {
namespace sweep {

volatile std::sig_atomic_t g_signal = 0;
volatile std::sig_atomic_t g_signal_count = 0;

namespace {
// Stop requests (app/stop_signals.hpp: timeout(1)'s two copies of one SIGTERM
// are one request): the first stops the cases, a second kills them.
void on_stop_request(int s, int requests) {
  g_signal = s;
  g_signal_count = requests;
}

std::string sanitize(const std::string& s) {
  std::string o;
  for (char c : s) o += (std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-') ? c : '_';
  return o;
}

std::string self_exe() {
  std::error_code ec;
  auto p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("peritherm") : p.string();
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) {
    if (ch == '"') q += "\"\"";
    else if (ch == '\n' || ch == '\r') q += ' ';
    else q += ch;
  }
  return q + "\"";
}

// The first line of the case's log that starts with "error:", without it.
std::string first_error_line(const fs::path& log) {
  std::ifstream in(log);
  for (std::string l; std::getline(in, l);)
    if (l.rfind("error: ", 0) == 0) return l.substr(7);
  return {};
}

// flock(LOCK_EX | LOCK_NB) on path: the descriptor (close-on-exec) or -1 when
// another process holds the lock (-2 when the file cannot be opened).
int try_lock(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return -2;
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

// True when another live process holds the run folder's lock
// (DirLock, DIR/.peritherm.lock) right now: asked of the kernel with the same
// flock a run takes, not read from the case's log.
bool run_folder_locked(const fs::path& dir) {
  const int fd = try_lock(DirLock::lock_file(dir.string()));
  if (fd >= 0) ::close(fd);
  return fd == -1;
}
}  // namespace

void install_signal_handlers() {
  install_stop_handlers(on_stop_request, /*restart_syscalls=*/false);  // a blocking call returns EINTR
}

void sleep_ms(int ms) {
  timespec ts{ms / 1000, (ms % 1000) * 1000000L};
  nanosleep(&ts, nullptr);  // a signal cuts it short: fine
}

std::map<std::string, std::string> read_summary(const fs::path& p) {
  std::map<std::string, std::string> m;
  std::error_code ec;
  if (!fs::exists(p, ec)) return m;
  try {
    YAML::Node n = YAML::LoadFile(p.string());
    for (auto it = n.begin(); it != n.end(); ++it) m[it->first.as<std::string>()] = it->second.as<std::string>("");
  } catch (const YAML::Exception&) {
  }
  return m;
}

// ---------------------------------------------------------------------------
// Plan

// In a case folder: the error of a case that failed without writing a
// summary (bad input, killed by a signal), so a restart knows it failed.
const char* const kFailedMark = "sweep.failed";

fs::path Plan::case_dir(std::size_t i) const {
  const auto& c = cases[i];
  std::string name;
  for (std::size_t a = 0; a < c.size(); ++a)
    name += (a ? "__" : "") + sanitize(axes[a].key.substr(axes[a].key.rfind('.') + 1)) + "=" + sanitize(c[a]);
  return fs::path(out) / "cases" / name;
}
fs::path Plan::summary_path(std::size_t i) const {
  return case_dir(i) / (fs::path(deck).stem().string() + ".summary.yaml");
}
fs::path Plan::checkpoint_path(std::size_t i) const {
  return case_dir(i) / (fs::path(deck).stem().string() + ".checkpoint.h5");
}

Outcome Plan::on_disk(std::size_t i) const {
  auto sum = read_summary(summary_path(i));
  const std::string st = sum.count("run.status") ? sum["run.status"] : std::string();
  if (st == "completed") return {"completed", ""};
  if (st.rfind("failed", 0) == 0) return {"failed", st.rfind("failed: ", 0) == 0 ? st.substr(8) : st};
  std::error_code ec;
  if (fs::exists(case_dir(i) / kFailedMark, ec)) {  // failed without a summary (bad input, a crash)
    std::ifstream in(case_dir(i) / kFailedMark);
    std::string e;
    std::getline(in, e);
    return {"failed", e};
  }
  if (fs::exists(checkpoint_path(i), ec)) return {"interrupted", "stopped; continues from its checkpoint"};
  if (fs::exists(case_dir(i) / "run.log", ec)) return {"interrupted", "stopped before its first checkpoint"};
  if (!st.empty()) return {"failed", "summary says run.status: " + st};
  return {"not_run", ""};
}

int Plan::parse(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    std::string s = argv[i];
    if (i + 1 >= argc && (s == "--grid" || s == "-j" || s == "-o" || s == "--set")) {
      std::fprintf(stderr, "error: %s needs a value\n", s.c_str());
      return 2;
    }
    if (s == "--grid") {
      std::string g = argv[++i];
      grid_specs.push_back(g);
      auto eq = g.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == g.size()) {
        std::fprintf(stderr, "error: --grid expects key.path=v1,v2,... got '%s'\n", g.c_str());
        return 2;
      }
      Axis a;
      a.key = g.substr(0, eq);
      std::stringstream ss(g.substr(eq + 1));
      for (std::string v; std::getline(ss, v, ',');)
        if (!v.empty()) a.values.push_back(v);
      // Two values that name the same case folder would run into one another (and the
      // second would overwrite the first's results): a bad grid, refused up front.
      for (std::size_t x = 0; x < a.values.size(); ++x)
        for (std::size_t y = 0; y < x; ++y)
          if (sanitize(a.values[x]) == sanitize(a.values[y])) {
            std::fprintf(stderr, "error: --grid %s: the values '%s' and '%s' name the same case (%s); no case was run\n",
                         a.key.c_str(), a.values[y].c_str(), a.values[x].c_str(), sanitize(a.values[x]).c_str());
            return 2;
          }
      for (const auto& b : axes)
        if (b.key == a.key) {
          std::fprintf(stderr, "error: --grid %s is given twice; no case was run\n", a.key.c_str());
          return 2;
        }
      axes.push_back(a);
    } else if (s == "-j") {
      try {
        jobs_given = true;
        jobs = std::stoi(argv[++i]);
      } catch (...) {
        jobs = 0;
      }
      if (jobs < 1) {
        std::fprintf(stderr, "error: -j expects a positive integer\n");
        return 2;
      }
    } else if (s == "-o") {
      out = argv[++i];
    } else if (s == "--set") {
      sets.push_back(argv[++i]);
    } else if (s == "--retry-failed") {
      retry_failed = true;
    } else if (s == "--mps") {
      mps = true;
    } else if (!s.empty() && s[0] == '-') {
      std::fprintf(stderr, "error: unknown sweep option '%s'\n", s.c_str());
      return 2;
    } else if (deck.empty()) {
      deck = s;
    } else {
      std::fprintf(stderr, "error: unexpected argument '%s'\n", s.c_str());
      return 2;
    }
  }
  if (deck.empty() || axes.empty()) {
    std::fprintf(stderr,
                 "usage: peritherm sweep DECK --grid key=v1,v2,... [--grid ...] [-j N] [-o DIR] [--set k=v] "
                 "[--retry-failed] [--mps]\n");
    return 2;
  }
  if (!fs::exists(deck)) {
    std::fprintf(stderr, "error: %s: cannot open deck file\n", deck.c_str());
    return 2;
  }
  // Every grid value against the schema before the first case starts (exit 2).
  try {
    Registry reg;
    register_builtin_plugins(reg);
    validate_sweep_grid(deck, sets, grid_specs, reg);
  } catch (const InputError& e) {
    for (const auto& d : e.items()) std::fprintf(stderr, "error: %s\n", d.str().c_str());
    std::fprintf(stderr, "%zu error(s); no case was run\n", e.items().size());
    return 2;
  }
  deck = fs::absolute(deck).string();
  if (out.empty()) out = (fs::path("out") / (fs::path(deck).stem().string() + "_sweep")).string();
  cases = {{}};
  for (const auto& a : axes) {
    std::vector<std::vector<std::string>> next;
    for (const auto& c : cases)
      for (const auto& v : a.values) {
        auto d = c;
        d.push_back(v);
        next.push_back(d);
      }
    cases = next;
  }
  exe = self_exe();
  return 0;
}

int Plan::lock_folder() {
  std::error_code ec;
  fs::create_directories(fs::path(out) / "cases", ec);
  if (ec) {
    std::fprintf(stderr, "error: cannot create %s: %s\n", out.c_str(), ec.message().c_str());
    return 2;
  }
  folder_lock = try_lock(fs::path(out) / ".peritherm-sweep.lock");
  if (folder_lock == -1) {
    std::fprintf(stderr, "error: sweep folder %s is busy: another sweep is running into it\n", out.c_str());
    return 2;
  }
  if (folder_lock < 0) {
    std::fprintf(stderr, "error: cannot create the lock file in %s\n", out.c_str());
    return 2;
  }
  return 0;
}

std::vector<std::size_t> Plan::todo(std::size_t& skipped) const {
  std::vector<std::size_t> q;
  skipped = 0;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    Outcome d = on_disk(i);
    if (d.status == "completed" || (d.status == "failed" && !retry_failed)) {
      ++skipped;
      continue;
    }
    q.push_back(i);
  }
  return q;
}

int Plan::write_table(const std::vector<std::optional<Outcome>>& outcome, bool final) const {
  const fs::path csv = fs::path(out) / "sweep.csv";
  {
    std::ofstream f(csv.string() + ".tmp");
    for (const auto& a : axes) f << csv_field(a.key) << ",";
    f << "crack.type,crack.wavelength,crack.amplitude,crack.tip_x,crack.branches,run.wall_seconds,run.status,"
         "run.error,case,crack.class,crack.edge_cracks\n";
    std::vector<SweepPoint> points;
    for (std::size_t i = 0; i < cases.size(); ++i) {
      auto sum = read_summary(summary_path(i));
      Outcome o = outcome[i] ? *outcome[i] : on_disk(i);
      // Never call a case completed unless its summary says so.
      if (o.status == "completed" && (!sum.count("run.status") || sum["run.status"] != "completed"))
        o = {"failed", "exit 0 but the summary does not say completed"};
      const bool have = o.status == "completed" || o.status == "failed";
      auto g = [&](const char* k) { return have && sum.count(k) ? sum[k] : std::string(); };
      for (const auto& v : cases[i]) f << csv_field(v) << ",";
      f << csv_field(g("crack.type")) << "," << csv_field(g("crack.wavelength")) << ","
        << csv_field(g("crack.amplitude")) << "," << csv_field(g("crack.tip_x")) << ","
        << csv_field(g("crack.branches")) << "," << csv_field(g("run.wall_seconds")) << "," << o.status << ","
        << csv_field(o.error) << "," << csv_field(case_dir(i).filename().string()) << ","
        << csv_field(g("crack.class")) << "," << csv_field(g("crack.edge_cracks")) << "\n";
      SweepPoint p;
      p.values = cases[i];
      p.type = o.status == "completed" ? g("crack.type") : std::string();
      points.push_back(p);
    }
    f.close();
    std::error_code ec;
    fs::rename(csv.string() + ".tmp", csv, ec);
    if (ec) {
      std::fprintf(stderr, "error: cannot write %s: %s\n", csv.c_str(), ec.message().c_str());
      return 1;
    }
    if (final && axes.size() == 2) {
      try {
        write_phase_diagram((fs::path(out) / "phase_diagram.png").string(), axes[0].key, axes[1].key, points);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "warning: no phase diagram: %s\n", e.what());
      }
    }
  }
  return 0;
}

int Plan::finish(const std::vector<std::optional<Outcome>>& outcome, std::size_t ran, std::size_t skipped,
                 bool interrupted) const {
  write_table(outcome, true);
  std::map<std::string, std::size_t> n;
  for (std::size_t i = 0; i < cases.size(); ++i) ++n[outcome[i] ? outcome[i]->status : on_disk(i).status];
  std::string counts;
  for (auto& [k, v] : n) counts += (counts.empty() ? "" : ", ") + std::to_string(v) + " " + k;
  std::fprintf(stderr, "[sweep] %zu cases: %zu run, %zu skipped (already completed or failed); %s; table %s%s\n",
               cases.size(), ran, skipped, counts.c_str(), (fs::path(out) / "sweep.csv").c_str(),
               interrupted ? "; interrupted: run the same command again to continue" : "");
  if (interrupted) return 3;
  return n["completed"] == cases.size() ? 0 : 1;
}

// Does any case run on the cuda backend (the deck with the sweep's --set, or a grid value)?
bool uses_cuda(const Plan& plan) {
  for (const auto& a : plan.axes)
    if (a.key == "execution.backend")
      for (const auto& v : a.values)
        if (v == "cuda") return true;
  try {
    Registry reg;
    register_builtin_plugins(reg);
    return load_deck(plan.deck, plan.sets, reg).execution.string("backend") == "cuda";
  } catch (const std::exception&) {
    return false;  // parse() validated the deck; a failure here only costs the note
  }
}

// ---------------------------------------------------------------------------
// Local executor: cases as child processes of this process.

Executor::Executor(const Plan& p, int slots) : plan_(p), slots_(slots), env_(environment_strings()) {
  // The case is not an MPI program: do not let it (or a library it loads)
  // believe it was launched by mpirun/srun.
  env_.erase(std::remove_if(env_.begin(), env_.end(),
                            [](const std::string& s) {
                              return s.rfind("OMPI_", 0) == 0 || s.rfind("PMI_", 0) == 0 || s.rfind("PMIX_", 0) == 0;
                            }),
             env_.end());
}

void Executor::set_env(const std::string& key, const std::string& value) { set_env_entry(env_, key, value); }

std::string Executor::share_cores(unsigned sharers) {
  const char* v = std::getenv("OMP_NUM_THREADS");
  if (v && *v) return "";
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  const unsigned t = std::max(1u, cores / std::max(1u, sharers));
  set_env("OMP_NUM_THREADS", std::to_string(t));
  return "OMP_NUM_THREADS=" + std::to_string(t) + " per case (" + std::to_string(cores) + " cores, " +
         std::to_string(sharers) + " cases at once)";
}

std::optional<Outcome> Executor::start(std::size_t i) {
  const fs::path dir = plan_.case_dir(i);
  std::error_code ec;
  fs::create_directories(dir, ec);
  const int lock = try_lock(dir / ".peritherm-case.lock");
  if (lock == -1) return Outcome{"running_elsewhere", "its folder is locked by a run that is still going"};
  if (lock < 0) return Outcome{"failed", "cannot create " + dir.string()};
  const bool resume = fs::exists(plan_.checkpoint_path(i), ec);
  // A stale summary or failure mark (an earlier attempt) must not speak for this run.
  fs::remove(plan_.summary_path(i), ec);
  fs::remove(dir / kFailedMark, ec);
  std::vector<std::string> args = {plan_.exe, "run", plan_.deck, "-o", dir.string()};
  if (resume) args.push_back("--resume");
  for (const auto& s : plan_.sets) args.insert(args.end(), {"--set", s});
  for (std::size_t a = 0; a < plan_.cases[i].size(); ++a)
    args.insert(args.end(), {"--set", plan_.axes[a].key + "=" + plan_.cases[i][a]});
  std::vector<char*> cargs = c_pointers(args), cenv = c_pointers(env_);
  const std::string log = (dir / "run.log").string();
  const pid_t parent = ::getpid();
  sigset_t all, old;
  sigfillset(&all);
  sigprocmask(SIG_BLOCK, &all, &old);  // no handler runs in the child between fork and exec
  const pid_t pid = ::fork();
  if (pid == 0) {
    // Child: async-signal-safe calls only.
    ::setpgid(0, 0);  // a terminal's Ctrl-C reaches the sweep, which forwards it (once)
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);  // the sweep died before prctl took effect
    struct sigaction dfl {};
    dfl.sa_handler = SIG_DFL;
    sigemptyset(&dfl.sa_mask);
    ::sigaction(SIGINT, &dfl, nullptr);
    ::sigaction(SIGTERM, &dfl, nullptr);
    ::fcntl(lock, F_SETFD, 0);  // the case's process holds its folder's lock until it ends
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | (resume ? O_APPEND : O_TRUNC), 0644);
    if (fd >= 0) {
      ::dup2(fd, 1);
      ::dup2(fd, 2);
      if (fd > 2) ::close(fd);
    }
    ::sigprocmask(SIG_SETMASK, &old, nullptr);
    ::execve(cargs[0], cargs.data(), cenv.data());
    ::_exit(127);
  }
  const int err = errno;
  sigprocmask(SIG_SETMASK, &old, nullptr);
  ::close(lock);  // the child's copy keeps the lock
  if (pid < 0) return Outcome{"failed", std::string("cannot start a process: ") + std::strerror(err)};
  running_.push_back({pid, i, resume});
  std::fprintf(stderr, "%s case %zu/%zu %s: started%s\n", tag.c_str(), i + 1, plan_.cases.size(),
               dir.filename().c_str(), resume ? " (resuming from its checkpoint)" : "");
  if (forwarded_) ::kill(pid, forwarded_);  // a signal came while it was being started
  return std::nullopt;
}

Outcome Executor::classify(const Child& c, int st) const {
  const fs::path dir = plan_.case_dir(c.index);
  const fs::path log = dir / "run.log";
  auto sum = read_summary(plan_.summary_path(c.index));
  const std::string sst = sum.count("run.status") ? sum["run.status"] : std::string();
  if (WIFEXITED(st)) {
    const int code = WEXITSTATUS(st);
    if (code == 0) {
      if (sst == "completed") return {"completed", ""};
      return {"failed", "exit 0 but the summary says run.status: " + (sst.empty() ? std::string("(none)") : sst)};
    }
    if (code == 3) return {"interrupted", "stopped; continues from its checkpoint"};
    if (code == 2 && run_folder_locked(dir)) return {"running_elsewhere", first_error_line(log)};
    if (code == 127 && forwarded_) return {"interrupted", "the sweep stopped before the case started"};
    std::string e = sst.rfind("failed: ", 0) == 0 ? sst.substr(8) : first_error_line(log);
    if (e.empty()) e = "exit code " + std::to_string(code) + " (see run.log)";
    if (code == 2) e = "bad input: " + e;
    return {"failed", e};
  }
  if (WIFSIGNALED(st)) {
    const int sig = WTERMSIG(st);
    if (forwarded_) return {"interrupted", std::string("killed by signal ") + std::to_string(sig)};
    return {"failed", std::string("killed by signal ") + std::to_string(sig) + " (" + strsignal(sig) +
                          "); see run.log"};
  }
  return {"failed", "unknown end"};
}

std::vector<std::pair<std::size_t, Outcome>> Executor::reap() {
  std::vector<std::pair<std::size_t, Outcome>> done;
  for (auto it = running_.begin(); it != running_.end();) {
    int st = 0;
    const pid_t r = ::waitpid(it->pid, &st, WNOHANG);
    if (r == it->pid) {
      Outcome o = classify(*it, st);
      std::fprintf(stderr, "%s case %zu/%zu %s: %s%s%s\n", tag.c_str(), it->index + 1, plan_.cases.size(),
                   plan_.case_dir(it->index).filename().c_str(), o.status.c_str(), o.error.empty() ? "" : ": ",
                   o.error.c_str());
      if (o.status == "failed") {
        std::ofstream(plan_.case_dir(it->index) / kFailedMark) << o.error << "\n";
      }
      done.push_back({it->index, o});
      it = running_.erase(it);
    } else {
      ++it;
    }
  }
  return done;
}

void Executor::forward(int sig) {
  forwarded_ = sig;
  for (const auto& c : running_) ::kill(c.pid, sig);
}

// ---------------------------------------------------------------------------
// The serial sweep (no MPI at run time).

int run_local(Plan& plan, Executor& ex) {
  std::vector<std::optional<Outcome>> outcome(plan.cases.size());
  std::size_t skipped = 0, ran = 0;
  auto queue = plan.todo(skipped);
  std::size_t next = 0, ended = 0, completed = 0, failed = 0;
  int seen = 0;
  bool interrupted = false;
  const auto t0 = std::chrono::steady_clock::now();
  while (true) {
    if (g_signal_count != seen) {
      seen = g_signal_count;
      interrupted = true;
      const int sig = seen > 1 ? SIGKILL : static_cast<int>(g_signal);
      std::fprintf(stderr, "[sweep] %s: %s %zu running case(s), starting no more\n", strsignal(g_signal),
                   sig == SIGKILL ? "killing" : "stopping", ex.running());
      ex.forward(sig);
      plan.write_table(outcome, false);
    }
    while (!interrupted && next < queue.size() && static_cast<int>(ex.running()) < plan.jobs) {
      const std::size_t i = queue[next++];
      if (auto o = ex.start(i)) {
        outcome[i] = *o;
        std::fprintf(stderr, "[sweep] case %zu/%zu %s: %s: %s\n", i + 1, plan.cases.size(),
                     plan.case_dir(i).filename().c_str(), o->status.c_str(), o->error.c_str());
      } else {
        ++ran;
      }
    }
    const auto reaped = ex.reap();
    for (auto& [i, o] : reaped) {
      outcome[i] = o;
      ++ended;
      completed += o.status == "completed";
      failed += o.status == "failed";
    }
    if (!reaped.empty() && queue.size() > 1)  // progress of a long sweep: what has ended, is running, waits
      std::fprintf(stderr, "[sweep] %zu of %zu ended (%zu completed, %zu failed), %zu running, %zu waiting; %s elapsed\n",
                   ended, queue.size(), completed, failed, ex.running(), interrupted ? 0 : queue.size() - next,
                   format_duration(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()).c_str());
    if (ex.running() == 0 && (interrupted || next >= queue.size())) break;
    sleep_ms(20);
  }
  return plan.finish(outcome, ran, skipped, interrupted);
}

}  // namespace sweep

int sweep_command(int argc, char** argv) {
  sweep::Plan plan;
  if (int rc = plan.parse(argc, argv)) return rc;
#ifdef PERITHERM_HAVE_MPI
  if (sweep::launched_under_mpi()) {
    if (plan.mps) {
      std::fprintf(stderr, "error: --mps starts one MPS daemon for one machine's GPU: not under mpirun/srun (start "
                           "one a node with nvidia-cuda-mps-control -d before the launch); no case was run\n");
      return 2;
    }
    return sweep::run_mpi(plan);
  }
#endif
  sweep::install_signal_handlers();
  if (int rc = plan.lock_folder()) return rc;
  // --mps without -j: 8 cases at once, the best of N = 1, 2, 4, 8 measured on an H100 (session 25:
  // 3.3x the cases an hour of one at a time at 67,500 nodes, 2.2x at 405,000)
  if (plan.mps && !plan.jobs_given) plan.jobs = 8;
  sweep::Executor ex(plan, plan.jobs);
  // N cases at once share the cores (session 26: 8 cuda cases of 16 threads each on one H100 host's 16
  // cores ran 646 of 1600 steps in 451 s: thermal 75 s, prepare 150 s, analysis 76 s of host phases)
  if (plan.jobs > 1)
    if (const std::string t = ex.share_cores(static_cast<unsigned>(plan.jobs)); !t.empty())
      std::fprintf(stderr, "[sweep] %s\n", t.c_str());
  sweep::MpsDaemon mps;
  if (plan.mps) {
    if (int rc = mps.start(plan.out, ex)) return rc;
    std::fprintf(stderr, "[sweep] %d cases at once%s\n", plan.jobs, plan.jobs_given ? "" : " (--mps's default)");
  } else if (plan.jobs > 1 && sweep::uses_cuda(plan)) {
    std::fprintf(stderr, "[sweep] note: %d cases at once on the cuda backend share the GPU by time slicing (0.69x "
                         "the cases an hour of one at a time on an H100); --mps runs their kernels at once (2.2-3.3x "
                         "at N = 8: docs/performance.md)\n", plan.jobs);
  }
  const int rc = sweep::run_local(plan, ex);
  mps.stop();
  return rc;
}

}  // namespace peritherm
