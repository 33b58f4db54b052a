// The sweep's pieces, shared by the serial executor (sweep.cpp) and the MPI
// one (sweep_mpi.cpp): the case list and its folders (Plan), the state of a
// case (Outcome), and the local executor that runs cases as child processes.
#pragma once
#include <sys/types.h>

#include <csignal>
#include <cstddef>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace peritherm::sweep {
namespace fs = std::filesystem;

// status: completed | failed | interrupted | running_elsewhere | not_run
struct Outcome {
  std::string status;
  std::string error;
};

struct Axis {
  std::string key;
  std::vector<std::string> values;
};

struct Plan {
  std::string deck, out, exe;
  std::vector<Axis> axes;
  std::vector<std::string> sets;
  std::vector<std::string> grid_specs;  // the --grid arguments as given (validate_sweep_grid)
  std::vector<std::vector<std::string>> cases;
  int jobs = 1;  // cases at once (per rank under MPI)
  bool jobs_given = false;  // -j on the command line (else --mps makes it 8)
  bool retry_failed = false;
  bool mps = false;  // --mps: the sweep's own CUDA MPS daemon (sweep_mps.cpp)
  int folder_lock = -1;

  int parse(int argc, char** argv);  // 0 or an exit code
  int lock_folder();                 // 0 or 2 (busy / cannot create)
  fs::path case_dir(std::size_t i) const;
  fs::path summary_path(std::size_t i) const;
  fs::path checkpoint_path(std::size_t i) const;
  Outcome on_disk(std::size_t i) const;  // what the case folder says
  // Cases to run now (not completed; not failed unless retry_failed), in order.
  std::vector<std::size_t> todo(std::size_t& skipped) const;
  // sweep.csv (and the phase diagram when final); outcome[i] empty: from disk.
  int write_table(const std::vector<std::optional<Outcome>>& outcome, bool final) const;
  // Final table and message; the exit code: 0 all completed, 3 interrupted, 1 otherwise.
  int finish(const std::vector<std::optional<Outcome>>& outcome, std::size_t ran, std::size_t skipped,
             bool interrupted) const;
};

class Executor {
 public:
  Executor(const Plan& p, int slots);
  void set_env(const std::string& key, const std::string& value);  // for every case started after
  // Unless OMP_NUM_THREADS is set already: every case started after gets this machine's cores shared by
  // `sharers` cases at once (at least 1 thread), so that N cases do not each start a thread a core
  // (execution.threads 0 reads OMP_NUM_THREADS). Returns "OMP_NUM_THREADS=T per case (C cores, S cases at once)", or "" when left as set.
  std::string share_cores(unsigned sharers);
  // Starts case i; an Outcome when it could not be started (busy, fork failed).
  std::optional<Outcome> start(std::size_t i);
  std::vector<std::pair<std::size_t, Outcome>> reap();  // finished cases, without blocking
  void forward(int sig);                                  // to every running case, and to any started later
  std::size_t running() const { return running_.size(); }
  bool stopping() const { return forwarded_ != 0; }
  std::string tag = "[sweep]";  // prefix of its messages ("[sweep rank 2]" under MPI)

 private:
  struct Child {
    pid_t pid;
    std::size_t index;
    bool resumed;
  };
  Outcome classify(const Child& c, int status) const;
  const Plan& plan_;
  int slots_;
  int forwarded_ = 0;
  std::vector<std::string> env_;
  std::vector<Child> running_;
};

// peritherm sweep --mps (sweep_mps.cpp): the sweep's own CUDA MPS control daemon, so that its cases'
// kernels share the one GPU at once instead of in time slices (docs/performance.md, session 25).
class MpsDaemon {
 public:
  MpsDaemon() = default;
  MpsDaemon(const MpsDaemon&) = delete;
  MpsDaemon& operator=(const MpsDaemon&) = delete;
  ~MpsDaemon();
  // Starts it (log under out/mps_log) and gives every case started after its folders: 0, or 2 with the
  // reason on stderr (no control program on PATH, no folder, the daemon did not start).
  int start(const fs::path& out, Executor& ex);
  void stop();  // tells it to quit (idempotent)

 private:
  int control(const fs::path& pipe, const std::vector<std::string>& args, const std::string& input) const;
  int quit(const fs::path& pipe) const;  // the daemon of `pipe` told to quit, its folder removed
  std::string exe_;
  fs::path pipe_dir_, log_dir_;
  bool running_ = false;
};

extern volatile std::sig_atomic_t g_signal;        // the last SIGINT/SIGTERM received
extern volatile std::sig_atomic_t g_signal_count;  // how many
void install_signal_handlers();
void sleep_ms(int ms);
std::map<std::string, std::string> read_summary(const fs::path& p);
int run_local(Plan& plan, Executor& ex);
bool uses_cuda(const Plan& plan);  // a case on the cuda backend (the deck with --set, or a grid value)
#ifdef PERITHERM_HAVE_MPI
bool launched_under_mpi();
int run_mpi(Plan& plan);
#endif

}  // namespace peritherm::sweep
