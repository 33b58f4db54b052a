// `peritherm plot`: finds peritherm_plot.py and a Python 3 with numpy, h5py and
// matplotlib, and runs it (plot.hpp).
#include "app/plot.hpp"

#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>

#include "app/commands.hpp"
#include "app/process.hpp"


namespace peritherm {

namespace fs = std::filesystem;

namespace {

constexpr int kMissingModules = 3;  // peritherm_plot.py: numpy, h5py or matplotlib cannot be imported
const char* kPackages = "python3-numpy python3-h5py python3-matplotlib";

fs::path exe_dir() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : p.parent_path();
}

bool is_file(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

std::string canonical_or(const std::string& p) {
  std::error_code ec;
  const fs::path c = fs::canonical(p, ec);
  return ec ? p : c.string();
}

}  // namespace

std::string executable_on_path(const std::string& name) {
  if (name.find('/') != std::string::npos) return ::access(name.c_str(), X_OK) == 0 && is_file(name) ? name : "";
  const char* path = std::getenv("PATH");
  std::string s = path ? path : "/usr/local/bin:/usr/bin:/bin";
  std::size_t a = 0;
  while (a <= s.size()) {
    std::size_t b = s.find(':', a);
    if (b == std::string::npos) b = s.size();
    const std::string dir = b > a ? s.substr(a, b - a) : ".";
    const std::string cand = dir + "/" + name;
    if (::access(cand.c_str(), X_OK) == 0 && is_file(cand)) return cand;
    a = b + 1;
  }
  return "";
}

std::string plot_script_path(std::string* tried) {
  std::vector<fs::path> cands;
  if (const char* e = std::getenv("PERITHERM_PLOT_SCRIPT"); e && *e) {
    cands.push_back(e);
  } else {
    const fs::path d = exe_dir();
    cands.push_back(d / "peritherm_plot.py");
    cands.push_back(d / ".." / "share" / "peritherm" / "peritherm_plot.py");
  }
  std::string t;
  for (const fs::path& c : cands) {
    if (is_file(c)) return c.lexically_normal().string();
    t += (t.empty() ? "" : ", ") + c.lexically_normal().string();
  }
  if (tried) *tried = t;
  return "";
}

int run_plot_tool(const std::vector<std::string>& args, std::string* why) {
  std::string tried_scripts;
  const std::string script = plot_script_path(&tried_scripts);
  if (script.empty()) {
    if (why) *why = "the plotting script peritherm_plot.py is not installed (looked at " + tried_scripts + ")";
    return 1;
  }
  std::vector<std::string> interps;
  const char* forced = std::getenv("PERITHERM_PYTHON");
  if (forced && *forced) {
    interps.push_back(forced);
  } else {
    interps = {"python3", "/usr/bin/python3"};
  }
  // The environment of the child: ours, plus the switch that keeps the script from
  // printing its own "missing module" message (we print one for all interpreters).
  std::vector<std::string> env_s = environment_strings();
  set_env_entry(env_s, "PERITHERM_PLOT_QUIET_MISSING", "1");
  std::vector<char*> envp = c_pointers(env_s);

  std::string report;
  std::vector<std::string> seen;
  for (const std::string& interp : interps) {
    const std::string found = executable_on_path(interp);
    std::string label = interp;
    if (found.empty()) {
      report += (report.empty() ? "" : "; ") + label + ": not found";
      continue;
    }
    if (found != interp) label += " (" + found + ")";
    const std::string canon = canonical_or(found);
    bool dup = false;
    for (const auto& s : seen) dup = dup || s == canon;
    if (dup) continue;
    seen.push_back(canon);
    std::vector<std::string> argv_s = {found, script};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char*> argv = c_pointers(argv_s);
    pid_t pid = 0;
    const int rc = posix_spawn(&pid, found.c_str(), nullptr, nullptr, argv.data(), envp.data());
    if (rc != 0) {
      report += (report.empty() ? "" : "; ") + label + ": cannot start (" + std::strerror(rc) + ")";
      continue;
    }
    int st = 0;
    while (waitpid(pid, &st, 0) < 0)
      if (errno != EINTR) {
        if (why) *why = std::string("waitpid: ") + std::strerror(errno);
        return 1;
      }
    if (WIFEXITED(st)) {
      const int code = WEXITSTATUS(st);
      if (code == kMissingModules) {
        report += (report.empty() ? "" : "; ") + label + ": cannot import numpy, h5py or matplotlib";
        continue;
      }
      if (code == 0 || code == 1 || code == 2) return code;
      if (why) *why = label + " " + script + " exited with status " + std::to_string(code);
      return 1;
    }
    if (why)
      *why = label + " " + script + " was killed by signal " + std::to_string(WIFSIGNALED(st) ? WTERMSIG(st) : -1);
    return 1;
  }
  if (why)
    *why = std::string("no Python 3 with numpy, h5py and matplotlib (") + report +
           "); install the Debian packages " + kPackages + " (apt-get install " + kPackages +
           "; ./setup.sh does), or set PERITHERM_PYTHON to an interpreter that has them";
  return 1;
}

int plot_command(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  std::string why;
  const int rc = run_plot_tool(args, &why);
  if (!why.empty()) std::cerr << "plot: " << why << "\n";
  return rc;
}

}  // namespace peritherm
