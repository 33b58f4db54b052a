#pragma once
// Running commands from tests (header only): the output (stdout and stderr
// together) and the exit status of `sh -c CMD`, and small file helpers.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace peritherm_test {

struct ShellResult {
  int rc = -1;  // exit status; -1 when killed by a signal
  std::string out;
};

inline ShellResult shell(const std::string& cmd) {
  ShellResult r;
  std::FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) r.out.append(buf, n);
  const int st = ::pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

// 'text' quoted for sh.
inline std::string shq(const std::string& text) {
  std::string q = "'";
  for (char c : text) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A fresh directory under the system temp dir, named after the test and this process
// (tests of other checkouts may run at the same time); left in place for inspection.
inline std::filesystem::path fresh_dir(const std::string& name) {
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / ("peritherm_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

// A value of the build's CMakeCache.txt (KEY:TYPE=VALUE), empty when absent.
inline std::string cmake_cache_value(const std::filesystem::path& build_dir, const std::string& key) {
  std::ifstream in(build_dir / "CMakeCache.txt");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind(key + ":", 0) != 0) continue;
    const auto eq = line.find('=');
    if (eq != std::string::npos) return line.substr(eq + 1);
  }
  return {};
}

}  // namespace peritherm_test
