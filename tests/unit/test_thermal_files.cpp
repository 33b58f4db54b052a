// Bad profile files: each gives a clear InputError naming the file and the line.
#include <catch2/catch.hpp>

#include "thermal_fields.hpp"
#include "unit/thermal_test_util.hpp"

using namespace peritherm::plugins::thermal;

namespace {
const std::string kHeader =
    "# source: test\n# kind: measured\n# speed: 0.3 mm/s\n# x_unit: mm\n# T_unit: degC\n";
const std::string kData = "-1 20\n0 40\n1 80\n2 120\n";

// Reads `text` as a profile file; returns the single diagnostic it throws.
peritherm::Diagnostic bad(const std::string& name, const std::string& text) {
  thermal_test::TempDir tmp;
  const std::string path = tmp.write(name, text);
  try {
    read_profile_file(path, path, "thermal.files");
  } catch (const peritherm::InputError& e) {
    REQUIRE(e.items().size() == 1);
    const auto& d = e.items().front();
    CHECK(d.mark.file == path);       // names the file
    CHECK(d.path == "thermal.files"); // and the deck key
    return d;
  }
  FAIL("no InputError for " << name);
  return {};
}
}  // namespace

TEST_CASE("a good file reads, with units converted to SI", "[thermal][files]") {
  thermal_test::TempDir tmp;
  const std::string path = tmp.write("good.dat", kHeader + "# a free comment\n\n" + kData);
  auto t = read_profile_file(path, path, "thermal.files");
  REQUIRE(t.x.size() == 4);
  CHECK(t.x[0] == Approx(-1e-3).epsilon(1e-15));
  CHECK(t.T[1] == Approx(313.15).epsilon(1e-15));
  CHECK(t.speed == Approx(0.3e-3).epsilon(1e-15));
  CHECK(t.kind == "measured");
  CHECK(t.source == "test");
  // commas and K / m units
  const std::string p2 = tmp.write("good2.dat",
      "# source: t\n# kind: computed\n# speed: 3e-4 m/s\n# x_unit: m\n# T_unit: K\n"
      "-0.001, 300\n0, 310\n0.001, 320 # end\n0.002, 330\n");
  auto t2 = read_profile_file(p2, p2, "thermal.files");
  CHECK(t2.T[3] == Approx(330).epsilon(1e-15));
}

TEST_CASE("missing file", "[thermal][files]") {
  try {
    read_profile_file("/nonexistent/p.dat", "/nonexistent/p.dat", "thermal.files");
    FAIL("no error");
  } catch (const peritherm::InputError& e) {
    CHECK_THAT(std::string(e.what()), Catch::Contains("/nonexistent/p.dat") && Catch::Contains("cannot open"));
  }
}

TEST_CASE("unsorted x names the line", "[thermal][files]") {
  auto d = bad("unsorted.dat", kHeader + "-1 20\n0 40\n2 80\n1 120\n3 140\n");
  CHECK(d.mark.line == 9);  // 5 header lines, then the 4th data line
  CHECK_THAT(d.message, Catch::Contains("does not increase"));
  auto d2 = bad("repeat.dat", kHeader + "-1 20\n0 40\n0 80\n1 120\n");
  CHECK(d2.mark.line == 8);
}

TEST_CASE("NaN and junk", "[thermal][files]") {
  auto d = bad("nan.dat", kHeader + "-1 20\n0 nan\n1 80\n2 120\n");
  CHECK(d.mark.line == 7);
  CHECK(d.mark.column == 3);
  CHECK_THAT(d.message, Catch::Contains("not a finite number"));
  auto d2 = bad("inf.dat", kHeader + "-1 20\ninf 40\n1 80\n2 120\n");
  CHECK_THAT(d2.message, Catch::Contains("not a finite number"));
  auto d3 = bad("junk.dat", kHeader + "-1 20\n0 4o\n1 80\n2 120\n");
  CHECK_THAT(d3.message, Catch::Contains("'4o' is not a number"));
  auto d4 = bad("cols.dat", kHeader + "-1 20\n0 40 5\n1 80\n2 120\n");
  CHECK_THAT(d4.message, Catch::Contains("two columns"));
}

TEST_CASE("fewer than four samples", "[thermal][files]") {
  auto d = bad("three.dat", kHeader + "-1 20\n0 40\n1 80\n");
  CHECK(d.mark.line == 8);
  CHECK_THAT(d.message, Catch::Contains("only 3 samples") && Catch::Contains("at least four"));
  auto d0 = bad("empty.dat", kHeader);
  CHECK_THAT(d0.message, Catch::Contains("only 0 samples"));
}

TEST_CASE("unknown units", "[thermal][files]") {
  auto d = bad("xunit.dat", "# source: t\n# kind: measured\n# speed: 0.3 mm/s\n# x_unit: inch\n# T_unit: K\n" + kData);
  CHECK(d.mark.line == 4);
  CHECK_THAT(d.message, Catch::Contains("unknown x_unit 'inch'"));
  auto d2 = bad("tunit.dat", "# source: t\n# kind: measured\n# speed: 0.3 mm/s\n# x_unit: mm\n# T_unit: F\n" + kData);
  CHECK(d2.mark.line == 5);
  CHECK_THAT(d2.message, Catch::Contains("unknown T_unit 'F'"));
  auto d3 = bad("sunit.dat", "# source: t\n# kind: measured\n# speed: 0.3 furlong\n# x_unit: mm\n# T_unit: K\n" + kData);
  CHECK(d3.mark.line == 3);
  CHECK_THAT(d3.message, Catch::Contains("bad speed"));
  auto d4 = bad("kind.dat", "# source: t\n# kind: guessed\n# speed: 0.3 mm/s\n# x_unit: mm\n# T_unit: K\n" + kData);
  CHECK_THAT(d4.message, Catch::Contains("unknown kind 'guessed'"));
}

TEST_CASE("missing header lines", "[thermal][files]") {
  auto d = bad("nospeed.dat", "# source: t\n# kind: measured\n# x_unit: mm\n# T_unit: K\n" + kData);
  CHECK(d.mark.line == 5);  // the first data line
  CHECK_THAT(d.message, Catch::Contains("speed"));
  auto d2 = bad("nounit.dat", "# source: t\n# kind: measured\n# speed: 0.3 mm/s\n# T_unit: K\n" + kData);
  CHECK_THAT(d2.message, Catch::Contains("x_unit"));
  auto d3 = bad("nosource.dat", "# kind: measured\n# speed: 0.3 mm/s\n# x_unit: mm\n# T_unit: K\n" + kData);
  CHECK_THAT(d3.message, Catch::Contains("source"));
  auto d4 = bad("negT.dat", "# source: t\n# kind: measured\n# speed: 0.3 mm/s\n# x_unit: mm\n# T_unit: degC\n-1 20\n0 -300\n1 3\n2 4\n");
  CHECK_THAT(d4.message, Catch::Contains("absolute zero"));
}

TEST_CASE("a bad file reached through the registry keeps its file:line", "[thermal][files][registry]") {
  thermal_test::TempDir tmp;
  const std::string path = tmp.write("reg_bad.dat", kHeader + "-1 20\n0 nan\n1 80\n2 120\n");
  thermal_test::Env env;
  env.front.speed = 0.3e-3;
  CHECK_THROWS_WITH(env.make("{type: tabulated, files: [" + path + "]}"),
                    Catch::Contains(path + ":7:3") && Catch::Contains("not a finite number"));
}
