// Issue 20 item 3: a shared-library plugin's faults are reported as the
// plugin's, with the library path and the deck position (exit 2): a
// registration that throws, crashes or calls exit(); a constructor that reads
// a parameter its schema does not declare. `describe --plugin LIB TYPE` and
// `describe --deck DECK TYPE` show a library's types; the resolved deck names
// the library by its absolute path and checks again from anywhere.
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "core/version.hpp"

#include "support/shell.hpp"

namespace fs = std::filesystem;

namespace {

struct Result {
  int rc;
  std::string out;
};

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

// Runs a shell command; stdout and stderr together (or stdout alone into `out_file`).
Result shell(const std::string& cmd) {
  Result r{0, ""};
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  REQUIRE(p != nullptr);
  char buf[4096];
  while (std::size_t n = fread(buf, 1, sizeof buf, p)) r.out.append(buf, n);
  const int st = pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : (WIFSIGNALED(st) ? 128 + WTERMSIG(st) : -1);
  return r;
}

Result pt(const std::string& args) { return shell(std::string(PERITHERM_EXE) + " " + args); }

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string cache_value(const std::string& key) { return peritherm_test::cmake_cache_value(PERITHERM_BINARY_DIR, key); }

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& tag)
      : path(fs::temp_directory_path() / ("peritherm-guard-" + tag + "-" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

// A one-file plugin against the kernel headers (symbols resolve at load time).
fs::path plugin(const fs::path& dir, const std::string& name, const std::string& body) {
  std::string cxx = cache_value("CMAKE_CXX_COMPILER");
  if (cxx.empty()) cxx = "c++";
  const fs::path src = dir / (name + ".cpp"), lib = dir / ("lib" + name + ".so");
  std::ofstream(src) << "#include <cstdlib>\n#include <stdexcept>\n#include \"core/registry.hpp\"\n"
                        "#include \"run/plugin.hpp\"\nusing namespace peritherm;\n"
                     << body;
  const Result r = shell(q(cxx) + " -std=c++20 -O0 -shared -fPIC -I" + q(fs::path(PERITHERM_SOURCE_DIR) / "framework") +
                         " -I" + q(fs::path(PERITHERM_BINARY_DIR) / "framework" / "configured") +
                         " -o " + q(lib) + " " + q(src));
  INFO(r.out);
  REQUIRE(r.rc == 0);
  return lib;
}

const char* kCriterion = R"(
namespace {
class Nothing final : public FailureCriterion {
 public:
  explicit Nothing(double v) : v_(v) {}
  using FailureCriterion::apply;
  std::size_t apply(const FailureView&, BondBreaker&) override { return 0; }
  std::string name() const override { return "guard_test"; }
  double v_;
};
Schema schema(const char* name) {
  Schema s(name, "test plugin: breaks nothing");
  s.add_real("floor", 0.5, Dimension::None, "a declared parameter").range(0, 1);
  return s;
}
}  // namespace
)";

// The deck names the library on line 2, column 12.
std::string deck_with(const fs::path& lib, const std::string& failure_type) {
  return "domain: {length: 3 mm, width: 2 mm, horizon: 0.4 mm, m: 3}\n"
         "plugins: [" + lib.filename().string() + "]\n"
         "thermal: {type: uniform, T: 300 K}\n"
         "active_region: {mode: all}\n"
         "run: {steps: 1}\n"
         "failure:\n"
         "  - type: " + failure_type + "\n";
}

}  // namespace

TEST_CASE("plugin registration that throws, crashes or exits is reported with library and position",
          "[plugins][errors][guard]") {
  TempDir tmp("reg");
  struct Case {
    const char* name;
    const char* body;
    const char* expect;
  };
  const Case cases[] = {
      {"throws", "PERITHERM_PLUGIN_ENTRY(reg) { (void)reg; throw std::runtime_error(\"no licence file\"); }\n",
       "registration failed: no licence file"},
      {"segv", "PERITHERM_PLUGIN_ENTRY(reg) { (void)reg; *(volatile int*)nullptr = 1; }\n",
       "the registration crashed (signal 11"},
      {"exits", "PERITHERM_PLUGIN_ENTRY(reg) { (void)reg; std::exit(0); }\n",
       "the plugin's registration called exit(); nothing was run"},
  };
  for (const auto& c : cases) {
    SECTION(c.name) {
      const fs::path lib = plugin(tmp.path, c.name, c.body);
      const fs::path deck = tmp.path / (std::string(c.name) + ".yaml");
      std::ofstream(deck) << deck_with(lib, "critical_stretch");
      const Result r = pt("check " + q(deck));
      INFO(r.out);
      CHECK(r.rc == 2);
      CHECK_THAT(r.out, Catch::Contains(c.expect));
      CHECK_THAT(r.out, Catch::Contains("plugin library '" + lib.string() + "'"));
      CHECK_THAT(r.out, Catch::Contains(deck.string() + ":2:11"));
    }
  }
}

TEST_CASE("a parameter misread by a plugin is the plugin's error (exit 2, plugin and library named)",
          "[plugins][errors][guard]") {
  TempDir tmp("misread");
  const fs::path lib = plugin(tmp.path, "misread", std::string(kCriterion) + R"(
PERITHERM_PLUGIN_ENTRY(reg) {
  reg.add_failure(schema("misread"), [](const Params& p, const Setup&) {
    return std::make_unique<Nothing>(p.real("flor"));  // the bug: "flor" for "floor"
  });
}
)");
  const fs::path deck = tmp.path / "deck.yaml";
  std::ofstream(deck) << deck_with(lib, "misread");
  const Result r = pt("check " + q(deck));
  INFO(r.out);
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains(deck.string() + ":7:11: failure[0]: failure criterion plugin 'misread' (library " +
                                    lib.string() + "): parameter 'failure[0].flor' read but not present"));
  CHECK_THAT(r.out, Catch::Contains("this is a bug in the plugin, not in the deck (declared: floor)"));
  CHECK(r.out.find("internal check failed") == std::string::npos);
}

TEST_CASE("describe with a plugin library or a deck shows the library's types", "[plugins][describe]") {
  TempDir tmp("describe");
  const fs::path lib = plugin(tmp.path, "guardok", std::string(kCriterion) + R"(
PERITHERM_PLUGIN_ENTRY(reg) {
  reg.add_failure(schema("guard_ok"), [](const Params& p, const Setup&) { return std::make_unique<Nothing>(p.real("floor")); });
}
)");
  Result r = pt("describe guard_ok");
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("describe --plugin LIB TYPE"));
  r = pt("describe --plugin " + q(lib) + " guard_ok");
  INFO(r.out);
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("guard_ok (failure criterion plugin, section 'failure', from " + lib.string() + ")"));
  CHECK_THAT(r.out, Catch::Contains("floor"));
  r = pt("describe --plugin " + q(lib));
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("guard_ok"));
  CHECK_THAT(r.out, Catch::Contains("[" + lib.string() + "]"));
  const fs::path deck = tmp.path / "deck.yaml";
  std::ofstream(deck) << deck_with(lib, "guard_ok");
  r = pt("describe --deck " + q(deck) + " guard_ok");
  INFO(r.out);
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("from " + lib.string()));
  r = pt("describe --plugin " + q(tmp.path / "libnone.so") + " guard_ok");
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("libnone.so' not found"));
}

TEST_CASE("the resolved deck names plugins by absolute path and checks again from elsewhere",
          "[plugins][resolved]") {
  TempDir tmp("resolved");
  const fs::path libdir = tmp.path / "deckdir";
  fs::create_directories(libdir);
  const fs::path lib = plugin(libdir, "guardres", std::string(kCriterion) + R"(
PERITHERM_PLUGIN_ENTRY(reg) {
  reg.add_failure(schema("guard_res"), [](const Params& p, const Setup&) { return std::make_unique<Nothing>(p.real("floor")); });
}
)");
  std::ofstream(libdir / "deck.yaml") << deck_with(lib, "guard_res");
  // Checked from the deck's folder with a relative deck path: the plugin path is
  // relative to the deck, and the resolved deck must not depend on the cwd.
  Result r = shell("cd " + q(libdir) + " && (" + PERITHERM_EXE + " check deck.yaml -q > resolved.yaml)");
  INFO(r.out);
  REQUIRE(r.rc == 0);
  const std::string resolved = slurp(libdir / "resolved.yaml");
  CHECK_THAT(resolved, Catch::Contains("plugins:\n  - " + lib.string() + "\n"));
  const fs::path other = tmp.path / "elsewhere";
  fs::create_directories(other);
  fs::copy_file(libdir / "resolved.yaml", other / "resolved.yaml");
  r = shell("cd " + q(other) + " && (" + PERITHERM_EXE + " check resolved.yaml -q > again.yaml)");
  INFO(r.out);
  REQUIRE(r.rc == 0);
  CHECK(slurp(other / "again.yaml") == resolved);
}
