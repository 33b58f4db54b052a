// peritherm sweep DECK --grid key=v1,v2,... [--grid ...] [-j N] [-o DIR] [--set ...]
//
// Runs the cartesian product of the grids as independent processes of this
// executable (`peritherm run DECK --set key=v ... -o DIR/cases/<case>`), at
// most N at a time. A case whose summary says `run.status: "completed"` is
// skipped, so a stopped sweep resumes where it was. At the end it writes
// DIR/sweep.csv (parameters, crack type, wavelength, amplitude, tip
// position, branches, wall time, status). The case list, the results table
// and the restart logic do not depend on how a case is executed: the
// executor here is local processes.
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "app/commands.hpp"
#include "core/error.hpp"
#include "input/deck.hpp"
#include "run/builtin.hpp"
#include "app/sweep_plot.hpp"

extern char** environ;

namespace peritherm {
namespace fs = std::filesystem;

namespace {
struct Axis {
  std::string key;
  std::vector<std::string> values;
};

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

std::map<std::string, std::string> read_summary(const fs::path& p) {
  std::map<std::string, std::string> m;
  if (!fs::exists(p)) return m;
  try {
    YAML::Node n = YAML::LoadFile(p.string());
    for (auto it = n.begin(); it != n.end(); ++it) m[it->first.as<std::string>()] = it->second.as<std::string>("");
  } catch (const YAML::Exception&) {
  }
  return m;
}
}  // namespace

int sweep_command(int argc, char** argv) {
  std::string deck, out;
  std::vector<Axis> axes;
  std::vector<std::string> sets;
  std::vector<std::string> grid_specs;  // as given, for validate_sweep_grid
  int jobs = 1;
  for (int i = 1; i < argc; ++i) {
    std::string s = argv[i];
    auto need = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", s.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (s == "--grid") {
      std::string g = need();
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
      axes.push_back(a);
    } else if (s == "-j") {
      try {
        jobs = std::stoi(need());
      } catch (...) {
        jobs = 0;
      }
      if (jobs < 1) {
        std::fprintf(stderr, "error: -j expects a positive integer\n");
        return 2;
      }
    } else if (s == "-o") {
      out = need();
    } else if (s == "--set") {
      sets.push_back(need());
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
    std::fprintf(stderr, "usage: peritherm sweep DECK --grid key=v1,v2,... [--grid ...] [-j N] [-o DIR]\n");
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
  if (out.empty()) out = (fs::path("out") / (fs::path(deck).stem().string() + "_sweep")).string();
  fs::create_directories(fs::path(out) / "cases");

  // Cartesian product.
  std::vector<std::vector<std::string>> cases{{}};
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
  const std::string exe = self_exe();
  auto case_dir = [&](const std::vector<std::string>& c) {
    std::string name;
    for (std::size_t i = 0; i < c.size(); ++i)
      name += (i ? "__" : "") + sanitize(axes[i].key.substr(axes[i].key.rfind('.') + 1)) + "=" + sanitize(c[i]);
    return fs::path(out) / "cases" / name;
  };
  auto summary_path = [&](const fs::path& dir) {
    return dir / (fs::path(deck).stem().string() + ".summary.yaml");
  };

  std::size_t skipped = 0, launched = 0, failed = 0;
  std::map<pid_t, std::size_t> running;
  std::size_t next = 0;
  auto reap_one = [&]() {
    int st = 0;
    pid_t p = ::wait(&st);
    if (p <= 0) return;
    auto it = running.find(p);
    if (it == running.end()) return;
    const bool ok = WIFEXITED(st) && WEXITSTATUS(st) == 0;
    if (!ok) ++failed;
    std::fprintf(stderr, "[sweep] case %zu/%zu %s: %s\n", it->second + 1, cases.size(),
                 case_dir(cases[it->second]).filename().c_str(), ok ? "done" : "FAILED (see its log)");
    running.erase(it);
  };
  while (next < cases.size() || !running.empty()) {
    while (next < cases.size() && static_cast<int>(running.size()) < jobs) {
      const auto& c = cases[next];
      const fs::path dir = case_dir(c);
      auto sum = read_summary(summary_path(dir));
      if (sum.count("run.status") && sum["run.status"] == "completed") {
        ++skipped;
        ++next;
        continue;
      }
      fs::create_directories(dir);
      std::vector<std::string> args = {exe, "run", deck, "-o", dir.string(), "-q"};
      for (const auto& s : sets) args.insert(args.end(), {"--set", s});
      for (std::size_t i = 0; i < c.size(); ++i) args.insert(args.end(), {"--set", axes[i].key + "=" + c[i]});
      std::vector<char*> cargs;
      for (auto& s : args) cargs.push_back(s.data());
      cargs.push_back(nullptr);
      posix_spawn_file_actions_t fa;
      posix_spawn_file_actions_init(&fa);
      const std::string log = (dir / "run.log").string();
      posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      posix_spawn_file_actions_adddup2(&fa, 1, 2);
      pid_t pid = 0;
      const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, cargs.data(), environ);
      posix_spawn_file_actions_destroy(&fa);
      if (rc != 0) {
        std::fprintf(stderr, "error: cannot start %s: %s\n", exe.c_str(), std::strerror(rc));
        ++failed;
      } else {
        running[pid] = next;
        ++launched;
      }
      ++next;
    }
    if (!running.empty()) reap_one();
  }

  // Results table.
  const fs::path csv = fs::path(out) / "sweep.csv";
  std::ofstream f(csv.string() + ".tmp");
  for (const auto& a : axes) f << a.key << ",";
  // crack.class and crack.edge_cracks last, so the earlier columns keep their places
  f << "crack.type,crack.wavelength,crack.amplitude,crack.tip_x,crack.branches,run.wall_seconds,run.status,"
       "crack.class,crack.edge_cracks\n";
  std::vector<SweepPoint> points;
  for (const auto& c : cases) {
    auto sum = read_summary(summary_path(case_dir(c)));
    for (const auto& v : c) f << v << ",";
    auto g = [&](const char* k) { return sum.count(k) ? sum[k] : std::string(); };
    std::string status = g("run.status");
    if (status.find(',') != std::string::npos || status.find('"') != std::string::npos) {
      std::string q = "\"";
      for (char ch : status) q += (ch == '"') ? std::string("\"\"") : std::string(1, ch);
      status = q + "\"";
    }
    f << g("crack.type") << "," << g("crack.wavelength") << "," << g("crack.amplitude") << "," << g("crack.tip_x")
      << "," << g("crack.branches") << "," << g("run.wall_seconds") << "," << (status.empty() ? "missing" : status)
      << "," << g("crack.class") << "," << g("crack.edge_cracks") << "\n";
    SweepPoint p;
    p.values = c;
    p.type = g("crack.type");
    points.push_back(p);
  }
  f.close();
  fs::rename(csv.string() + ".tmp", csv);
  if (axes.size() == 2) {
    try {
      write_phase_diagram((fs::path(out) / "phase_diagram.png").string(), axes[0].key, axes[1].key, points);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "warning: no phase diagram: %s\n", e.what());
    }
  }
  std::fprintf(stderr, "[sweep] %zu cases: %zu run, %zu skipped (already completed), %zu failed; table %s\n",
               cases.size(), launched, skipped, failed, csv.c_str());
  return failed ? 1 : 0;
}

}  // namespace peritherm
