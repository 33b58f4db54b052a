// The out-of-tree plugin (issue 2 item 4, issue 5 item 5):
// plugins/examples/energy_criterion is configured and built as its own CMake
// project against this build tree's exported package (find_package(Peritherm)
// with -DPeritherm_DIR=<build dir>), loaded with Registry::load_library and
// from a deck's `plugins:` list, and used on a hand-made run state. Also the
// load errors: missing file, not a shared object, no entry symbol, ABI mismatch.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "core/error.hpp"
#include "core/registry.hpp"
#include "input/deck.hpp"
#include "run/builtin.hpp"
#include "run/plugin.hpp"
#include "unit/failure_scene.hpp"

#include "support/shell.hpp"

namespace fs = std::filesystem;
using namespace peritherm;
using peritherm::test::Scene;

namespace {

std::string cache_value(const std::string& key) { return peritherm_test::cmake_cache_value(PERITHERM_BINARY_DIR, key); }

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

// Runs a shell command with output to `log`; returns the exit status.
int sh(const std::string& cmd, const fs::path& log) {
  const int rc = std::system((cmd + " >>" + q(log) + " 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

struct TempDir {
  fs::path path;
  TempDir() : path(fs::temp_directory_path() / ("peritherm-oot-" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::string compiler() {
  std::string c = cache_value("CMAKE_CXX_COMPILER");
  return c.empty() ? std::string("c++") : c;
}

// Compiles a one-file shared library.
fs::path tiny_library(const fs::path& dir, const std::string& name, const std::string& source) {
  const fs::path src = dir / (name + ".cpp"), lib = dir / ("lib" + name + ".so"), log = dir / (name + ".log");
  std::ofstream(src) << source;
  const int rc = sh(q(compiler()) + " -shared -fPIC -o " + q(lib) + " " + q(src), log);
  INFO(slurp(log));
  REQUIRE(rc == 0);
  return lib;
}

// A thermal field for the deck test (the deck needs one; the test must not
// depend on which thermal plugins are built in).
class NullThermal final : public ThermalField {
 public:
  void evaluate(const StepInfo&, std::span<double> T) override {
    for (auto& t : T) t = 300;
  }
  double default_reference_temperature() const override { return 300; }
};

void add_test_thermal(Registry& reg) {
  Schema s("oot_test_thermal", "test only: 300 K everywhere");
  reg.add_thermal(s, [](const Params&, const Setup&) { return std::make_unique<NullThermal>(); });
}

std::string message_of(const InputError& e) {
  std::string s;
  for (const auto& d : e.items()) s += d.str() + "\n";
  return s;
}

}  // namespace

TEST_CASE("out-of-tree plugin: builds with find_package(Peritherm), loads, breaks the right bonds",
          "[plugins][out_of_tree]") {
  TempDir tmp;
  const fs::path src = fs::path(PERITHERM_SOURCE_DIR) / "plugins/examples/energy_criterion";
  const fs::path build = tmp.path / "build", log = tmp.path / "build.log";
  std::string cmake = cache_value("CMAKE_COMMAND");
  if (cmake.empty()) cmake = "cmake";
  std::string type = cache_value("CMAKE_BUILD_TYPE");
  if (type.empty()) type = "Release";
  // 1. Configure and build the example exactly as a user would.
  int rc = sh(q(cmake) + " -S " + q(src) + " -B " + q(build) + " -DPeritherm_DIR=" + q(PERITHERM_BINARY_DIR) +
                  " -DCMAKE_CXX_COMPILER=" + q(compiler()) + " -DCMAKE_BUILD_TYPE=" + type,
              log);
  if (rc == 0) rc = sh(q(cmake) + " --build " + q(build) + " -j2", log);
  {
    INFO("cmake log:\n" << slurp(log));
    REQUIRE(rc == 0);
  }
  const fs::path lib = build / "libbond_energy.so";
  REQUIRE(fs::exists(lib));

  // 2. Registry::load_library: the new type is registered, with its origin.
  Registry reg;
  register_builtin_plugins(reg);
  REQUIRE(reg.find(PluginKind::Failure, "bond_energy") == nullptr);
  reg.load_library(lib.string(), SourceMark{"test", 1, 1});
  const Registry::Entry* e = reg.find(PluginKind::Failure, "bond_energy");
  REQUIRE(e != nullptr);
  CHECK(e->origin == lib.string());
  CHECK(e->schema.find("scale") != nullptr);
  CHECK(e->schema.find("tension_only") != nullptr);
  // Loading it again into the same registry is a duplicate-name error.
  try {
    reg.load_library(lib.string(), SourceMark{"deck.yaml", 3, 5});
    FAIL("a second load must fail");
  } catch (const InputError& err) {
    CHECK_THAT(message_of(err), Catch::Contains("duplicate failure criterion plugin name 'bond_energy'"));
  }

  // 3. From a deck: `plugins: [libbond_energy.so]`, relative to the deck directory.
  Registry reg2;
  register_builtin_plugins(reg2);
  add_test_thermal(reg2);
  const std::string deck_text =
      "domain: {length: 2 mm, width: 1 mm, horizon: 0.3 mm, m: 3}\n"
      "plugins: [libbond_energy.so]\n"
      "thermal: {type: oot_test_thermal}\n"
      "active_region: {mode: all}\n"
      "run: {steps: 1}\n"
      "failure:\n"
      "  - type: critical_stretch\n"
      "    enabled: false\n"
      "  - type: bond_energy\n"
      "    scale: 1.0\n";
  Deck deck = load_deck_string(deck_text, "oot", build.string(), {}, reg2);
  REQUIRE(deck.failure.size() == 2);
  CHECK(deck.failure[1].type == "bond_energy");
  REQUIRE(deck.failure[1].entry != nullptr);
  CHECK(deck.failure[1].entry->origin == lib.string());
  REQUIRE(deck.plugin_libs.size() == 1);
  CHECK(deck.plugin_libs[0] == lib.string());
  // The resolved deck names the library and the criterion with its defaults.
  const std::string resolved = deck.resolved_yaml();
  CHECK_THAT(resolved, Catch::Contains("bond_energy"));
  CHECK_THAT(resolved, Catch::Contains("tension_only"));

  // 4. Use it: uniform strain e along x on a 12 x 12 grid, T = T_ref.
  Scene sc(12, 12, 3);
  const Stencil& S = sc.stencil;
  const Material& mat = sc.material;
  const double delta = S.horizon, c = mat.micromodulus_c(delta);
  const double wc = 1.5 * mat.fracture_energy.at(sc.T_ref) / (delta * delta * delta);  // 3 G0 / (2 delta^3)
  // Stretch at which the (1, 0) bond (|xi| = dx, mu = 2/3) reaches w_c; pull 5% beyond it.
  const int k10 = sc.offset(1, 0);
  const double e10 = std::sqrt(2 * wc / (c * S.offsets[k10].micromodulus * S.offsets[k10].length));
  const double eps = 1.05 * e10;
  const std::size_t N = sc.N();
  auto strain = [&](double e) {
    for (std::size_t n = 0; n < N; ++n) sc.fields.u[n] = e * sc.grid.xn(n), sc.fields.u[N + n] = 0;
    sc.bonds = BondState(sc.grid, S);
  };
  strain(eps);
  // The expected set, from w = 1/2 c mu e^2 |xi| >= w_c, written out here.
  std::vector<std::pair<std::size_t, int>> expect;
  std::size_t candidates = 0;
  for (std::size_t n = 0; n < N; ++n)
    for (int k = 0; k < S.force_count; ++k) {
      const auto& o = S.offsets[k];
      if (!(o.dj > 0 || (o.dj == 0 && o.di > 0)) || !sc.bonds.intact(n, k)) continue;
      ++candidates;
      const std::size_t j = sc.bonds.neighbour(n, k);
      const double yx = o.xi_x + sc.fields.u[j] - sc.fields.u[n], yy = o.xi_y;
      const double s = std::hypot(yx, yy) / o.length - 1;
      const double w = 0.5 * c * o.micromodulus * s * s * o.length;
      REQUIRE(std::abs(w - wc) > 1e-6 * wc);  // none at the threshold: rounding cannot flip one
      if (s > 0 && w >= wc) expect.emplace_back(n, k);
    }
  REQUIRE(expect.size() > 20);
  REQUIRE(expect.size() + 20 < candidates);

  auto crit = deck.failure[1].entry->failure(deck.failure[1].params, sc.setup());
  REQUIRE(crit);
  CHECK(crit->name() == "bond_energy");
  RunState st = sc.state();
  CHECK(crit->apply(st) == expect.size());
  for (auto [n, k] : expect) CHECK_FALSE(sc.bonds.intact(n, k));
  CHECK(sc.bonds.count_intact() == BondState(sc.grid, S).count_intact() - 2 * expect.size());
  // Bonds along y carry no stretch and survive everywhere.
  const int k01 = sc.offset(0, 1);
  for (std::size_t n = 0; n + sc.grid.nx < N; ++n) CHECK(sc.bonds.intact(n, k01));
  // Just below the (1, 0) threshold those bonds survive.
  strain(0.95 * e10);
  RunState st_lo = sc.state();
  crit->apply(st_lo);
  for (std::size_t n = 0; n < N; ++n)
    if (n % sc.grid.nx + 1 < static_cast<std::size_t>(sc.grid.nx)) CHECK(sc.bonds.intact(n, k10));

  // 5. Compression: nothing breaks by default; tension_only: false breaks.
  strain(-eps);
  RunState st_c = sc.state();
  CHECK(crit->apply(st_c) == 0);
  Diagnostics diag;
  Params p2 = e->schema.validate(YAML::Load("{tension_only: false}"), "failure[0]", "t", diag, {"type"});
  REQUIRE(diag.empty());
  auto both = e->failure(p2, sc.setup());
  CHECK(both->apply(st_c) > 0);
  // enabled: false does nothing.
  strain(eps);
  Params p3 = e->schema.validate(YAML::Load("{enabled: false}"), "failure[0]", "t", diag, {"type"});
  auto off = e->failure(p3, sc.setup());
  RunState st_off = sc.state();
  CHECK(off->apply(st_off) == 0);
}

TEST_CASE("plugin load errors: missing file, not a library, no entry symbol, ABI mismatch",
          "[plugins][out_of_tree][errors]") {
  TempDir tmp;
  Registry reg;
  register_builtin_plugins(reg);
  const SourceMark mark{"deck.yaml", 2, 11};
  auto load_error = [&](const std::string& path) -> std::string {
    try {
      reg.load_library(path, mark);
    } catch (const InputError& e) {
      REQUIRE(e.items().size() == 1);
      CHECK(e.items()[0].mark.line == 2);
      CHECK(e.items()[0].mark.column == 11);
      CHECK(e.items()[0].path == "plugins");
      return e.items()[0].message;
    }
    FAIL("loading " << path << " should have failed");
    return {};
  };
  SECTION("missing file") {
    const std::string p = (tmp.path / "libnope.so").string();
    CHECK(load_error(p) == "plugin library '" + p + "' not found");
  }
  SECTION("a file that is not a shared library") {
    const fs::path p = tmp.path / "libtext.so";
    std::ofstream(p) << "not an ELF file\n";
    CHECK_THAT(load_error(p.string()), Catch::StartsWith("cannot load plugin library '" + p.string() + "': "));
  }
  SECTION("a shared library without the entry symbol") {
    const fs::path lib = tiny_library(tmp.path, "noentry", "extern \"C\" int something_else() { return 1; }\n");
    CHECK(load_error(lib.string()) == "'" + lib.string() +
                                          "' is not a Peritherm plugin: entry symbol "
                                          "peritherm_plugin_abi_version missing (use PERITHERM_PLUGIN_ENTRY)");
  }
  SECTION("ABI mismatch") {
    const fs::path lib = tiny_library(tmp.path, "abi999",
                                      "extern \"C\" int peritherm_plugin_abi_version() { return 999; }\n"
                                      "extern \"C\" void peritherm_register_plugin(void*) {}\n");
    CHECK(load_error(lib.string()) == "plugin '" + lib.string() +
                                          "' was built for plugin ABI 999 but this Peritherm has ABI " +
                                          std::to_string(PERITHERM_ABI_VERSION) + "; rebuild it against this version");
  }
  SECTION("from a deck: the error points at the list entry") {
    add_test_thermal(reg);
    const std::string text =
        "domain: {length: 2 mm, width: 1 mm, horizon: 0.3 mm, m: 3}\n"
        "thermal: {type: oot_test_thermal}\n"
        "plugins:\n"
        "  - libmissing.so\n";
    try {
      load_deck_string(text, "bad", tmp.path.string(), {}, reg);
      FAIL("the deck must be rejected");
    } catch (const InputError& e) {
      REQUIRE(e.items().size() >= 1);
      CHECK(e.items()[0].mark.line == 4);
      CHECK(e.items()[0].mark.column == 5);
      CHECK_THAT(e.items()[0].message, Catch::Contains("libmissing.so' not found"));
    }
  }
}
