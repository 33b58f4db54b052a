// `peritherm analyze RESULT.h5 [--step K]`: re-classification of a results
// file's damage field, on a synthetic results file with two output steps.
#include <catch2/catch.hpp>
#include <cmath>
#include <filesystem>

#include "analysis_crack.hpp"
#include "crack_test_util.hpp"
#include "io/h5.hpp"
// analyze_result / analyze_command live in the crack plugin (analyze_command.cpp), which
// registers them as the `analyze` command: tested here without spawning the executable.
#include "core/registry.hpp"
#include "run/builtin.hpp"

using namespace peritherm;
namespace fs = std::filesystem;

TEST_CASE("analyze: classifies the last or a given output step of a results file", "[crack][analyze]") {
  using namespace crack_test;
  constexpr double mm = 1e-3, delta = 0.4e-3;
  const std::string dir = PERITHERM_BINARY_DIR "/tests/tmp_crack_analyze";
  fs::create_directories(dir);
  const std::string file = dir + "/result.h5";
  Plate p;
  p.init(30 * mm, 10 * mm, delta);
  cut_segment(p, 0, 0, 1 * mm, 0);
  cut_segment(p, 1 * mm, 0, 5 * mm, 0);
  p.update_damage();
  const std::vector<double> early = p.damage;  // step 10: 4 mm of straight crack
  // step 20: a stable oscillation (lambda 3.2 mm, A 0.4 mm) and a crack from the left end
  cut_sine(p, 5 * mm, 24 * mm, 0.4 * mm, 3.2 * mm, 0, 0.05 * mm);
  cut_segment(p, 0, 3.7 * mm, 12 * mm, 3.7 * mm);
  p.update_damage();
  {
    H5File f = H5File::create(file);
    f.attr("/grid", "nx", static_cast<long long>(p.g.nx));
    f.attr("/grid", "ny", static_cast<long long>(p.g.ny));
    f.attr("/grid", "dx", p.g.dx);
    f.attr("/grid", "x0", p.g.x0);
    f.attr("/grid", "y0", p.g.y0);
    f.write("/steps/000010/damage", early);
    f.write("/steps/000020/damage", p.damage);
    crack::CrackAnalysis a(crack::CrackOptions::for_plate(p.g, delta, 1 * mm));
    a.write(f);  // the /crack attributes the run used
  }
  const std::string last = analyze_result(file, std::nullopt, std::nullopt);
  INFO(last);
  CHECK_THAT(last, Catch::Contains("step: 20\n"));
  CHECK_THAT(last, Catch::Contains("source: \"/crack attributes\""));
  CHECK_THAT(last, Catch::Contains("\nclass: stable_oscillation\n"));
  CHECK_THAT(last, Catch::Contains("\ntype: oscillating\n"));
  CHECK_THAT(last, Catch::Contains("\nedge_cracks: 1\n"));
  CHECK_THAT(last, Catch::Contains("  - {origin: left_end,"));
  CHECK_THAT(last, Catch::Contains("\nbranches: 1\n"));
  // the printed wavelength is the analysis's (the same function on the same field)
  const crack::CrackPath c =
      crack::analyse_damage(p.g, p.damage, crack::CrackOptions::for_plate(p.g, delta, 1 * mm));
  char wl[64];
  std::snprintf(wl, sizeof wl, "\nwavelength: %.6g\n", c.wavelength);
  CHECK_THAT(last, Catch::Contains(wl));
  CHECK(c.wavelength == Approx(3.2 * mm).margin(p.g.dx + 0.05 * 3.2 * mm));

  const std::string first = analyze_result(file, 10, std::nullopt);
  INFO(first);
  CHECK_THAT(first, Catch::Contains("step: 10\n"));
  CHECK_THAT(first, Catch::Contains("\nclass: straight\n"));
  CHECK_THAT(first, Catch::Contains("\nedge_cracks: 0\n"));

  CHECK_THROWS_WITH(analyze_result(file, 7, std::nullopt),
                    Catch::Contains("no output step 7") && Catch::Contains("000010, 000020"));
  CHECK_THROWS_WITH(analyze_result(dir + "/nope.h5", std::nullopt, std::nullopt),
                    Catch::Contains("no such results file"));
  // usage errors return 2, a read failure 1
  std::string a0 = "analyze", a1 = "--step", a2 = "x", a3 = file, a4 = "--threshold", a5 = "1.5";
  char* bad_step[] = {a0.data(), a3.data(), a1.data(), a2.data()};
  CHECK(analyze_command(4, bad_step) == 2);
  char* bad_thr[] = {a0.data(), a3.data(), a4.data(), a5.data()};
  CHECK(analyze_command(4, bad_thr) == 2);
  char* none[] = {a0.data()};
  CHECK(analyze_command(1, none) == 2);
  std::string missing = dir + "/nope.h5";
  char* unreadable[] = {a0.data(), missing.data()};
  CHECK(analyze_command(2, unreadable) == 1);
  char* ok[] = {a0.data(), a3.data()};
  CHECK(analyze_command(2, ok) == 0);
}

TEST_CASE("analyze is a command the crack plugin registers", "[crack][analyze]") {
  Registry reg;
  register_builtin_plugins(reg);
  const Registry::Command* c = reg.command("analyze");
  REQUIRE(c != nullptr);
  CHECK(c->origin == "builtin");
  char a0[] = "analyze";
  char* none[] = {a0};
  CHECK(c->run(1, none) == 2);  // usage error: no file
  CHECK(reg.command("no_such_command") == nullptr);
  CHECK_THROWS_AS(reg.add_command("analyze", "", [](int, char**) { return 0; }), InputError);
}
