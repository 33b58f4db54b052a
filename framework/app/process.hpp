// The strings of a child process (posix_spawn / execve): its environment and its argument vector.
// One place for what plot (the Python interpreter), sweep (its cases) and sweep --mps (the MPS control
// program) each did before.
#pragma once
#include <algorithm>
#include <string>
#include <vector>

extern char** environ;

namespace peritherm {

// This process's environment, as KEY=VALUE strings.
inline std::vector<std::string> environment_strings() {
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) env.emplace_back(*e);
  return env;
}

// env with KEY=value in place of every KEY=... it had (at its end).
inline void set_env_entry(std::vector<std::string>& env, const std::string& key, const std::string& value) {
  const std::string prefix = key + "=";
  env.erase(std::remove_if(env.begin(), env.end(), [&](const std::string& s) { return s.rfind(prefix, 0) == 0; }),
            env.end());
  env.push_back(prefix + value);
}

// Each string's data, then a nullptr: the argv / envp of posix_spawn and execve (valid while `v` lives
// unchanged).
inline std::vector<char*> c_pointers(std::vector<std::string>& v) {
  std::vector<char*> p;
  p.reserve(v.size() + 1);
  for (auto& s : v) p.push_back(s.data());
  p.push_back(nullptr);
  return p;
}

}  // namespace peritherm
