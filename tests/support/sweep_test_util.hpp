// Helpers of the sweep tests (tests/regression/test_sweep_signals.cpp,
// tests/mpi/sweep_mpi_check.cpp): start peritherm in its own process group,
// wait with a timeout, find left-over processes, read sweep.csv.
#pragma once
#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;

namespace sweep_test {

inline std::string read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline fs::path tmp(const std::string& name) {
  // Under the build folder, not /tmp: several checkouts on one machine run
  // these tests at the same time, and the process scans key on the path.
  fs::path d = fs::path(PERITHERM_BINARY_DIR) / "test_tmp" / ("sweep_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// A slow-enough case: a few seconds on one core, a checkpoint at every step.
inline std::string deck(int steps, const std::string& increment = "0.02 mm") {
  return "domain: {length: 6 mm, width: 3 mm, horizon: 0.8 mm, m: 3}\n"
         "precracks:\n  - {start: [0 mm, 0.01 mm], length: 1 mm, angle: 45}\n"
         "cold_front: {start: -2 mm, increment: " + increment + "}\n"
         "active_region: {mode: front, inactive_beyond: 4 mm}\n"
         "thermal: {type: analytical, T0: 20 degC, T_gap: 200 degC, H: 3 mm, L_D: 1 mm}\n"
         "failure: [{type: critical_stretch}]\n"
         "analysis: [{type: crack}]\n"
         "execution: {threads: 1}\n"
         "run: {steps: " +
         std::to_string(steps) + ", output_every: 10, checkpoint_every: 1}\n";
}

// Starts `peritherm ARGS` in its own process group, output to LOG.
inline pid_t spawn(const std::vector<std::string>& args, const fs::path& log, const std::string& program = PERITHERM_EXE) {
  std::vector<std::string> a = {program};
  a.insert(a.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : a) argv.push_back(s.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    execvp(argv[0], argv.data());
    _exit(127);
  }
  setpgid(pid, pid);
  return pid;
}

// Exit code, 128+signal when killed, -1 on timeout.
inline int wait_for(pid_t pid, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    int st = 0;
    if (waitpid(pid, &st, WNOHANG) == pid) return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return -1;
}

inline int run_sync(const std::vector<std::string>& args, const fs::path& log, double seconds = 120) {
  return wait_for(spawn(args, log), seconds);
}

// Live processes (not zombies) whose command line mentions `marker`.
inline int processes_mentioning(const std::string& marker) {
  int n = 0;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string name = e.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    if (std::stoi(name) == getpid()) continue;
    std::string cmd = read(e.path() / "cmdline");
    for (auto& c : cmd)
      if (c == '\0') c = ' ';
    if (cmd.find(marker) == std::string::npos) continue;
    const std::string stat = read(e.path() / "stat");
    const auto rp = stat.rfind(')');
    if (rp != std::string::npos && rp + 2 < stat.size() && stat[rp + 2] == 'Z') continue;
    ++n;
  }
  return n;
}

inline bool wait_until(const std::function<bool()>& f, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    if (f()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return false;
}

inline int count_checkpoints(const fs::path& cases) {
  int n = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(cases, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec))
    n += it->path().filename().string().find(".checkpoint.h5") != std::string::npos &&
         it->path().extension() == ".h5";
  return n;
}

struct Row {
  std::vector<std::string> cells;
  std::string status, error, name;
};

// sweep.csv rows (simple CSV: quoted fields may hold commas).
inline std::vector<Row> table(const fs::path& csv) {
  std::vector<Row> rows;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::string> head;
  {
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) head.push_back(c);
  }
  while (std::getline(in, line)) {
    Row r;
    std::string cur;
    bool q = false;
    for (std::size_t i = 0; i < line.size(); ++i) {
      const char c = line[i];
      if (q) {
        if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') cur += '"', ++i;
        else if (c == '"') q = false;
        else cur += c;
      } else if (c == '"') {
        q = true;
      } else if (c == ',') {
        r.cells.push_back(cur), cur.clear();
      } else {
        cur += c;
      }
    }
    r.cells.push_back(cur);
    for (std::size_t k = 0; k < head.size() && k < r.cells.size(); ++k) {
      if (head[k] == "run.status") r.status = r.cells[k];
      if (head[k] == "run.error") r.error = r.cells[k];
      if (head[k] == "case") r.name = r.cells[k];
    }
    rows.push_back(r);
  }
  return rows;
}

inline std::vector<std::string> sweep_args(const fs::path& d, const std::string& grid, int j) {
  return {"sweep", (d / "slow.yaml").string(), "--grid", grid, "-j", std::to_string(j), "-o", (d / "s").string()};
}

}  // namespace sweep_test
