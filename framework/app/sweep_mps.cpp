// peritherm sweep --mps: the sweep's own CUDA MPS control daemon (nvidia-cuda-mps-control, part of
// the NVIDIA driver's utilities) for the cases it runs on one GPU, started before the first case and
// told to quit after the last one.
//
// Why (docs/performance.md, session 25, one H100): N cases of the cuda backend on one GPU without MPS
// share it by time slicing: Fig. 5c (67,500 nodes, the fast solver) ran 276 cases an hour at
// N = 2, 4 and 8 against 397 one at a time. Under MPS the processes' kernels run at once: 951 cases an
// hour at N = 4 and 1,297 at N = 8 (3.3x); at 405,000 nodes (fig13_delta0.2) 188 alone, 286 / 376 /
// 415 at N = 2 / 4 / 8 (2.2x). The results are the same bit for bit (every dataset).
//
// The daemon's pipe folder is a fresh /tmp/peritherm-mps-XXXXXX (a Unix socket's path must stay short),
// its log folder DIR/mps_log; both go to the cases as CUDA_MPS_PIPE_DIRECTORY and
// CUDA_MPS_LOG_DIRECTORY. A sweep killed by SIGKILL cannot stop its daemon: the start message names
// the command that does, and the pipe folder's name stays in DIR/mps_log/pipe_dir, so that the next
// --mps sweep into DIR tells that daemon to quit before it starts its own.
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <system_error>
#include <vector>

#include "app/commands.hpp"
#include "app/process.hpp"
#include "app/sweep.hpp"

namespace peritherm::sweep {

MpsDaemon::~MpsDaemon() { stop(); }

// Runs the control program with `args`, the daemon of pipe folder `pipe` (and the log folder) in its
// environment and `input` on its standard input; its exit status (-1: could not start it).
int MpsDaemon::control(const fs::path& pipe, const std::vector<std::string>& args, const std::string& input) const {
  std::vector<std::string> env = environment_strings();
  set_env_entry(env, "CUDA_MPS_PIPE_DIRECTORY", pipe.string());
  set_env_entry(env, "CUDA_MPS_LOG_DIRECTORY", log_dir_.string());
  std::vector<std::string> argv = {exe_};
  argv.insert(argv.end(), args.begin(), args.end());
  std::vector<char*> cargv = c_pointers(argv), cenv = c_pointers(env);
  int in[2];
  if (::pipe(in) != 0) return -1;
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, in[0], 0);
  posix_spawn_file_actions_addclose(&fa, in[1]);
  pid_t pid = -1;
  const int rc = ::posix_spawn(&pid, exe_.c_str(), &fa, nullptr, cargv.data(), cenv.data());
  posix_spawn_file_actions_destroy(&fa);
  ::close(in[0]);
  if (rc != 0) {
    ::close(in[1]);
    return -1;
  }
  std::size_t done = 0;
  while (done < input.size()) {
    const ssize_t w = ::write(in[1], input.data() + done, input.size() - done);
    if (w <= 0) break;
    done += static_cast<std::size_t>(w);
  }
  ::close(in[1]);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

// Tells the daemon of pipe folder `pipe` to quit and removes the folder once the daemon has emptied it
// (its socket goes as it exits; a daemon still shutting down after 5 s leaves it, a few bytes under
// /tmp); the control program's status.
int MpsDaemon::quit(const fs::path& pipe) const {
  const int rc = control(pipe, {}, "quit\n");
  std::error_code ec;
  for (int i = 0; i < 50 && !fs::is_empty(pipe, ec) && !ec; ++i) sleep_ms(100);
  fs::remove(pipe, ec);
  return rc;
}

int MpsDaemon::start(const fs::path& out, Executor& ex) {
  exe_ = executable_on_path("nvidia-cuda-mps-control");
  if (exe_.empty()) {
    std::fprintf(stderr,
                 "error: --mps: nvidia-cuda-mps-control is not on PATH (the NVIDIA driver's utilities); without "
                 "--mps the cases share the GPU by time slicing; no case was run\n");
    return 2;
  }
  char tmpl[] = "/tmp/peritherm-mps-XXXXXX";
  if (!::mkdtemp(tmpl)) {
    std::fprintf(stderr, "error: --mps: cannot create a folder under /tmp: %s; no case was run\n", std::strerror(errno));
    return 2;
  }
  pipe_dir_ = tmpl;
  log_dir_ = fs::absolute(out) / "mps_log";
  std::error_code ec;
  fs::create_directories(log_dir_, ec);
  if (ec) {
    std::fprintf(stderr, "error: --mps: cannot create %s: %s; no case was run\n", log_dir_.c_str(), ec.message().c_str());
    fs::remove_all(pipe_dir_, ec);
    return 2;
  }
  // a daemon left by a killed sweep into the same folder: told to quit first
  const fs::path record = log_dir_ / "pipe_dir";
  {
    std::ifstream in(record);
    std::string old;
    if (std::getline(in, old) && !old.empty() && old.rfind("/tmp/peritherm-mps-", 0) == 0 && fs::exists(old, ec)) {
      const int q = quit(old);
      std::fprintf(stderr, "[sweep] --mps: the MPS daemon of an earlier sweep into this folder (pipe %s) told to quit "
                   "(status %d)\n", old.c_str(), q);
      fs::remove_all(old, ec);  // what a daemon that had gone without quitting left
    }
  }
  const int rc = control(pipe_dir_, {"-d"}, "");
  if (rc != 0) {
    std::fprintf(stderr, "error: --mps: `%s -d` %s; its log: %s; no case was run\n", exe_.c_str(),
                 rc < 0 ? "could not be started" : ("exited with status " + std::to_string(rc)).c_str(),
                 log_dir_.c_str());
    fs::remove_all(pipe_dir_, ec);
    return 2;
  }
  running_ = true;
  std::ofstream(record) << pipe_dir_.string() << "\n";
  ex.set_env("CUDA_MPS_PIPE_DIRECTORY", pipe_dir_.string());
  ex.set_env("CUDA_MPS_LOG_DIRECTORY", log_dir_.string());
  std::fprintf(stderr,
               "[sweep] CUDA MPS daemon started for the cases (pipe %s, log %s); if the sweep is killed, stop it "
               "with: echo quit | CUDA_MPS_PIPE_DIRECTORY=%s %s\n",
               pipe_dir_.c_str(), log_dir_.c_str(), pipe_dir_.c_str(), exe_.c_str());
  return 0;
}

void MpsDaemon::stop() {
  if (!running_) return;
  running_ = false;
  const int rc = quit(pipe_dir_);
  if (rc != 0)
    std::fprintf(stderr, "warning: --mps: telling the MPS daemon to quit failed (status %d); stop it with: echo quit | "
                 "CUDA_MPS_PIPE_DIRECTORY=%s %s\n", rc, pipe_dir_.c_str(), exe_.c_str());
  else
    std::fprintf(stderr, "[sweep] CUDA MPS daemon told to quit\n");
  std::error_code ec;
  if (rc == 0) fs::remove(log_dir_ / "pipe_dir", ec);  // nothing left for a later sweep to stop
}

}  // namespace peritherm::sweep
