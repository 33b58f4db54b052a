// peritherm: the command-line front end.
//
//   peritherm run DECK [--set a.b=v ...] [-o DIR] [--resume] [--stop-after K] [-q|-v]
//   peritherm check DECK [--set ...]        validate; print the resolved deck
//   peritherm describe [TYPE]               list plugin types / one type's parameters
//   peritherm field DECK --step K [-o F.csv] temperature along the centre line
//   peritherm plot RESULT.h5 [--step K] [-o DIR] | --panel A.h5 B.h5 ... -o P.png | --phase-diagram CSV
//   peritherm analyze RESULT.h5 [--step K] [--threshold D]   crack class as YAML
//   peritherm sweep DECK --grid key=v1,v2 [--grid ...] [-j N] [-o DIR]
//   peritherm --version
//
// Exit codes: 0 success, 1 run failure (also a failed write), 2 bad input
// (usage or deck; also an output directory in use by another run),
// 3 interrupted (SIGINT/SIGTERM or --stop-after) after a checkpoint (a sweep's table too).
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "app/commands.hpp"
#include "app/stop_signals.hpp"
#include "core/error.hpp"
#include "core/log.hpp"
#include "core/registry.hpp"
#include "core/version.hpp"
#include "input/deck.hpp"
#include "io/atomic_file.hpp"
#include "run/builtin.hpp"
#include "run/simulation.hpp"

using namespace peritherm;

namespace {

const char* kUsage =
    "usage: peritherm <command> [options]\n"
    "  run DECK [--set key.path=value ...] [-o DIR] [--resume] [--stop-after K] [-q|-v]\n"
    "  check DECK [--set ...]            validate the deck, print it with every default filled in\n"
    "  describe [--plugin LIB] [--deck DECK] [TYPE]  list plugin types, or one type's parameters\n"
    "  field DECK --step K [-o FILE.csv] x and T along the plate centre line at step K\n"
    "  plot RESULT.h5 [--step K] [-o DIR] damage map, velocity LIC, crack-tip history (PNG, matplotlib)\n"
    "  plot --panel A.h5 B.h5 ... -o P.png | --phase-diagram sweep.csv [-o P.png]   (plot --help)\n"
    "  analyze RESULT.h5 [--step K] [--threshold D]  re-classify the crack of a results file (YAML)\n"
    "  sweep DECK --grid key=v1,v2,... [--grid ...] [-j N] [-o DIR] [--set ...] [--retry-failed] [--mps]\n"
    "                                    (also under mpirun/srun: the cases spread over the ranks;\n"
    "                                    --mps: N cuda cases at once on one GPU under the sweep's own CUDA MPS daemon)\n"
    "  --version\n"
    "exit codes: 0 success, 1 run failure (also a failed write), 2 bad input or output directory in use,\n"
    "  3 interrupted (SIGINT/SIGTERM, --stop-after): checkpoint and summary written, continue with --resume\n"
    "  (a sweep: run the same command again)\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Args {
  std::string deck;
  std::vector<std::string> sets;
  std::string out;
  bool resume = false;
  int stop_after = -1;
  int step = 0;
  bool step_given = false;
  Log::Level level = Log::Normal;
};

int to_int(const std::string& s, const char* what) {
  try {
    std::size_t pos = 0;
    int v = std::stoi(s, &pos);
    if (pos != s.size()) throw 0;
    return v;
  } catch (...) {
    throw UsageError(std::string(what) + " expects an integer, got '" + s + "'");
  }
}

Args parse(int argc, char** argv, int first) {
  Args a;
  for (int i = first; i < argc; ++i) {
    std::string s = argv[i];
    auto need = [&](const char* opt) {
      if (i + 1 >= argc) throw UsageError(std::string(opt) + " needs a value");
      return std::string(argv[++i]);
    };
    if (s == "--set") a.sets.push_back(need("--set"));
    else if (s.rfind("--set=", 0) == 0) a.sets.push_back(s.substr(6));
    else if (s == "-o" || s == "--output") a.out = need("-o");
    else if (s == "--resume") a.resume = true;
    else if (s == "--stop-after") a.stop_after = to_int(need("--stop-after"), "--stop-after");
    else if (s == "--step") a.step = to_int(need("--step"), "--step"), a.step_given = true;
    else if (s == "-q" || s == "--quiet") a.level = Log::Quiet;
    else if (s == "-v" || s == "--verbose") a.level = Log::Verbose;
    else if (!s.empty() && s[0] == '-') throw UsageError("unknown option '" + s + "'");
    else if (a.deck.empty()) a.deck = s;
    else throw UsageError("unexpected argument '" + s + "'");
  }
  return a;
}

// The first stop request (SIGINT/SIGTERM; app/stop_signals.hpp) asks the run to
// stop after the current step, with a checkpoint and the summary; a second
// request, at least kStopRepeatSeconds later, kills at once (default action).
void on_stop_request(int sig, int requests) {
  if (requests == 1) {
    Simulation::interrupt_requested = true;
    return;
  }
  std::signal(sig, SIG_DFL);  // both async-signal-safe; the signal, blocked in
  std::raise(sig);            // this handler, is delivered when it returns
}

void print_input_error(const InputError& e) {
  for (const auto& d : e.items()) std::fprintf(stderr, "error: %s\n", d.str().c_str());
  std::fprintf(stderr, "%zu error(s); nothing was run\n", e.items().size());
}

int cmd_describe(Registry& reg, int argc_in, char** argv_in) {
  // describe [--plugin LIB ...] [--deck DECK] [TYPE] [--markdown]: --plugin
  // loads a shared-library plugin first, --deck the libraries a deck names,
  // so that their types can be listed and described.
  std::vector<char*> rest = {argv_in[0], argv_in[1]};
  for (int i = 2; i < argc_in; ++i) {
    const std::string s = argv_in[i];
    auto need = [&](const char* opt) {
      if (i + 1 >= argc_in) throw UsageError(std::string(opt) + " needs a value");
      return std::string(argv_in[++i]);
    };
    if (s == "--plugin") {
      const std::string lib = need("--plugin");
      reg.load_library(lib, SourceMark{"--plugin " + lib, -1, -1});
    } else if (s.rfind("--plugin=", 0) == 0) {
      reg.load_library(s.substr(9), SourceMark{s, -1, -1});
    } else if (s == "--deck") {
      load_deck_plugins(need("--deck"), reg);
    } else {
      rest.push_back(argv_in[i]);
    }
  }
  const int argc = static_cast<int>(rest.size());
  char** argv = rest.data();
  if (argc > 4 || (argc == 4 && std::string(argv[3]) != "--markdown"))
    throw UsageError("describe takes at most one TYPE (and --markdown)");
  if (argc == 3 && std::string(argv[2]) == "--markdown") {
    // The whole parameter reference (docs/reference.md is generated from this).
    std::printf("# Parameter reference\n\nGenerated by `peritherm describe --markdown` from the same schemas the deck "
                "parser uses. Plain numbers are in the unit shown (SI; angles in degrees).\n\n## Kernel sections\n\n");
    for (auto& [name, s] : kernel_sections())
      std::printf("### `%s`\n\n%s\n\n%s\n", name.c_str(), s.description().c_str(), s.table(true).c_str());
    std::printf("### `precracks` (a list)\n\n%s\n\n%s\n", precrack_schema().description().c_str(),
                precrack_schema().table(true).c_str());
    for (PluginKind k : {PluginKind::Thermal, PluginKind::Mechanics, PluginKind::Solver, PluginKind::Failure,
                         PluginKind::Analysis}) {
      std::printf("## %s plugins (section `%s`)\n\n", kind_name(k), kind_section(k));
      for (const auto& n : reg.names(k)) {
        const auto* e = reg.find(k, n);
        std::printf("### `%s`\n\n%s\n\n%s\n", n.c_str(), e->schema.description().c_str(), e->schema.table(true).c_str());
      }
    }
    return 0;
  }
  if (argc <= 2) {
    std::printf("Kernel sections:\n");
    for (auto& [name, s] : kernel_sections()) std::printf("  %-16s %s\n", name.c_str(), s.description().c_str());
    std::printf("  %-16s %s\n", "precracks", precrack_schema().description().c_str());
    for (PluginKind k : {PluginKind::Thermal, PluginKind::Mechanics, PluginKind::Solver, PluginKind::Failure,
                         PluginKind::Analysis}) {
      std::printf("\n%s plugins (section '%s'):\n", kind_name(k), kind_section(k));
      for (const auto& n : reg.names(k)) {
        const auto* e = reg.find(k, n);
        std::printf("  %-22s %s%s\n", n.c_str(), e->schema.description().c_str(),
                    e->origin == "builtin" ? "" : (" [" + e->origin + "]").c_str());
      }
    }
    std::printf("\n'peritherm describe TYPE' prints a type's parameters; --markdown for a table.\n");
    return 0;
  }
  std::string name = argv[2];
  bool md = argc > 3 && std::string(argv[3]) == "--markdown";
  bool found = false;
  for (auto& [n, s] : kernel_sections()) {
    if (n != name) continue;
    found = true;
    std::printf("%s (kernel section): %s\n\n%s", n.c_str(), s.description().c_str(), s.table(md).c_str());
  }
  if (name == "precracks" || name == "precrack") {
    found = true;
    auto s = precrack_schema();
    std::printf("precracks (kernel section, a list): %s\n\n%s", s.description().c_str(), s.table(md).c_str());
  }
  for (const auto* e : reg.find_any(name)) {
    found = true;
    std::printf("%s (%s plugin, section '%s'%s): %s\n\n%s", name.c_str(), kind_name(e->kind), kind_section(e->kind),
                e->origin == "builtin" ? "" : (", from " + e->origin).c_str(), e->schema.description().c_str(),
                e->schema.table(md).c_str());
  }
  if (!found) {
    std::vector<std::string> all;
    for (auto* e : reg.all()) all.push_back(e->schema.name());
    for (auto& [n, s] : kernel_sections()) all.push_back(n);
    std::string dym = did_you_mean(name, all);
    std::fprintf(stderr, "error: no plugin type or section named '%s'%s%s\n", name.c_str(),
                 dym.empty() ? "" : ("; did you mean '" + dym + "'?").c_str(),
                 " (a type from a shared library: describe --plugin LIB TYPE, or --deck DECK TYPE)");
    return 2;
  }
  return 0;
}

int cmd_field(Registry& reg, const Args& a, Log& log) {
  if (a.deck.empty()) throw UsageError("field needs a DECK");
  Deck d = load_deck(a.deck, a.sets, reg);
  Simulation sim(std::move(d), reg, log);
  const int steps = static_cast<int>(sim.deck().run.integer("steps"));
  if (a.step < 0 || a.step > steps) throw UsageError("--step must be in [0, " + std::to_string(steps) + "]");
  std::vector<double> T;
  sim.temperature_at(a.step, T);
  const Grid& g = sim.grid();
  const int j = g.ny / 2;  // the row nearest the centre line
  FILE* out = stdout;
  std::string text = "# step " + std::to_string(a.step) + ", cold front at x = " +
                     std::to_string(sim.deck().cold_front.real("start") +
                                    a.step * sim.deck().cold_front.real("increment")) +
                     " m, row y = " + std::to_string(g.y(j)) + " m\nx_m,T_K,T_degC\n";
  for (int i = 0; i < g.nx; ++i) {
    char buf[96];
    const double t = T[g.index(i, j)];
    std::snprintf(buf, sizeof buf, "%.9g,%.9g,%.6g\n", g.x(i), t, t - 273.15);
    text += buf;
  }
  if (!a.out.empty()) {
    // Written to FILE.tmp, synced and renamed: a full disk leaves no empty or
    // half file behind (RunError, exit 1).
    write_text_atomic(a.out, text);
    log.info("wrote " + a.out);
  } else {
    if (std::fputs(text.c_str(), out) < 0 || std::fflush(out) != 0)
      throw RunError(std::string("cannot write to standard output: ") + std::strerror(errno));
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kUsage, stderr);
    return 2;
  }
  const std::string cmd = argv[1];
  if (cmd == "--version" || cmd == "version") {
    std::printf("peritherm %s (plugin ABI %d)\n", PERITHERM_VERSION_STRING, PERITHERM_ABI_VERSION);
    return 0;
  }
  if (cmd == "-h" || cmd == "--help" || cmd == "help") {
    std::fputs(kUsage, stdout);
    return 0;
  }
  // A file-size limit (ulimit -f) then fails a write with EFBIG, reported like
  // a full disk, instead of killing the process with SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  try {
    Registry reg;
    register_builtin_plugins(reg);
    if (cmd == "describe") return cmd_describe(reg, argc, argv);
    if (cmd == "plot") return plot_command(argc - 1, argv + 1);
    if (const Registry::Command* c = reg.command(cmd)) return c->run(argc - 1, argv + 1);  // plugin commands (analyze)
    if (cmd == "sweep") return sweep_command(argc - 1, argv + 1);
    Args a = parse(argc, argv, 2);
    Log log(a.level);
    if (cmd == "check") {
      if (a.deck.empty()) throw UsageError("check needs a DECK");
      Deck d = load_deck(a.deck, a.sets, reg);
      for (const auto& w : d.warnings) log.warn(w);
      // Build the problem too: plugin constructors do cross-parameter checks.
      Simulation sim(d, reg, log);
      std::fputs(d.resolved_yaml().c_str(), stdout);
      log.info("deck OK: " + std::to_string(sim.grid().size()) + " nodes");
      return 0;
    }
    if (cmd == "field") return cmd_field(reg, a, log);
    if (cmd == "run") {
      if (a.deck.empty()) throw UsageError("run needs a DECK");
      Deck d = load_deck(a.deck, a.sets, reg);
      Simulation sim(std::move(d), reg, log);
      install_stop_handlers(on_stop_request, /*restart_syscalls=*/true);
      RunOptions opt;
      opt.output_dir = a.out;
      opt.resume = a.resume;
      if (a.stop_after >= 0) opt.stop_after = a.stop_after;
      return sim.run(opt);
    }
    throw UsageError("unknown command '" + cmd + "'");
  } catch (const UsageError& e) {
    std::fprintf(stderr, "error: %s\n%s", e.what(), kUsage);
    return 2;
  } catch (const InputError& e) {
    print_input_error(e);
    return 2;
  } catch (const ParameterError& e) {
    // A parameter read outside a plugin constructor (those are reported with
    // the plugin's name by Simulation): still a reader's bug, not a run failure.
    std::fprintf(stderr, "error: %s (a parameter read that its schema does not allow)\n", e.what());
    return 2;
  } catch (const RunError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "error: out of memory (reduce the grid: domain.horizon, domain.m, plate size)\n");
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
