// Issue 20 item 2, at the command line: what `run` would reject, `check`
// rejects first, with exit status 2 and the deck position (not exit 1 with a
// "warning:" from inside the run); sweep refuses bad grid values before the
// first case; /dev/zero is refused at once.
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "support/shell.hpp"

namespace fs = std::filesystem;

namespace {

using Result = peritherm_test::ShellResult;

// `peritherm ARGS` (stdout and stderr together) and its exit status.
Result sh(const std::string& args) { return peritherm_test::shell(std::string(PERITHERM_EXE) + " " + args); }

struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& tag)
      : path(fs::temp_directory_path() / ("peritherm-cli-strict-" + tag + "-" + std::to_string(::getpid()))) {
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

const char* kTiny = R"(domain: {length: 6 mm, width: 3 mm, horizon: 0.8 mm, m: 3}
cold_front: {start: -2 mm, increment: 0.2 mm}
active_region: {mode: front, inactive_beyond: 4 mm}
thermal: {type: analytical, T0: 20 degC, T_gap: 200 degC, H: 3 mm, L_D: 1 mm}
failure: [{type: critical_stretch}]
run: {steps: 2, output_every: 1}
)";

}  // namespace

TEST_CASE("check and run reject an unknown output field with exit 2 and its position", "[cli][strict]") {
  TempDir tmp("fields");
  const fs::path deck = tmp.path / "deck.yaml";
  std::ofstream(deck) << kTiny << "output: {fields: [damage, temprature]}\n";
  for (const char* cmd : {"check", "run"}) {
    const Result r = sh(std::string(cmd) + " " + q(deck) + " -o " + q(tmp.path / "out"));
    INFO(cmd << ": " << r.out);
    CHECK(r.rc == 2);
    CHECK_THAT(r.out, Catch::Contains(deck.string() + ":7:27: output.fields[1]: unknown output field 'temprature'"));
    CHECK(r.out.find("warning:") == std::string::npos);
  }
  CHECK_FALSE(fs::exists(tmp.path / "out"));  // nothing ran
}

TEST_CASE("check rejects an inactive region covering the whole plate (not blamed on freeze_behind)",
          "[cli][strict]") {
  TempDir tmp("region");
  const fs::path deck = tmp.path / "deck.yaml";
  std::string t = kTiny;
  t.replace(t.find("start: -2 mm"), 12, "start: -9 mm");
  std::ofstream(deck) << t;
  const Result r = sh("check " + q(deck));
  INFO(r.out);
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains(deck.string() + ":2:21: cold_front.start: nothing to solve at step 0"));
  CHECK(r.out.find("freeze_behind") == std::string::npos);
}

TEST_CASE("check refuses /dev/zero at once and an override index overflow is a bad path (exit 2)", "[cli][strict]") {
  Result r = sh("check /dev/zero");
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("/dev/zero: is not a regular file"));
  TempDir tmp("set");
  const fs::path deck = tmp.path / "deck.yaml";
  std::ofstream(deck) << kTiny;
  r = sh("check " + q(deck) + " --set failure.99999999999999999999.d_min=1");
  INFO(r.out);
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("is not a valid list index"));
  CHECK(r.out.find("stoul") == std::string::npos);
  r = sh("check " + q(deck) + " --set thermal.T_gap=hot");
  INFO(r.out);
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("error: --set thermal.T_gap=hot: thermal.T_gap: "));
}

TEST_CASE("sweep refuses bad grid values before any case starts", "[cli][strict][sweep]") {
  TempDir tmp("sweep");
  const fs::path deck = tmp.path / "deck.yaml";
  std::ofstream(deck) << kTiny;
  const fs::path out = tmp.path / "sweep";
  const Result r = sh("sweep " + q(deck) + " --grid thermal.T_gap=150,warm,180 -o " + q(out));
  INFO(r.out);
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("--grid thermal.T_gap=150,warm,180: thermal.T_gap: value 'warm': "));
  CHECK_FALSE(fs::exists(out / "cases"));
}

TEST_CASE("sweep refuses grid values that name the same case, and an axis given twice", "[cli][strict][sweep]") {
  // Before: `--grid solver.max_iterations=100000,1,100000` ran two cases into one folder; the
  // table then called one of them failed ("the summary says run.status: (none)").
  TempDir tmp("sweep_dup");
  const fs::path deck = tmp.path / "deck.yaml";
  std::ofstream(deck) << kTiny;
  const fs::path out = tmp.path / "sweep";
  Result r = sh("sweep " + q(deck) + " --grid thermal.T_gap=150,180,150 -o " + q(out));
  INFO(r.out);
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("the values '150' and '150' name the same case"));
  CHECK_FALSE(fs::exists(out / "cases"));
  r = sh("sweep " + q(deck) + " --grid thermal.T_gap=150,180 --grid thermal.T_gap=200 -o " + q(out));
  INFO(r.out);
  CHECK(r.rc == 2);
  CHECK_THAT(r.out, Catch::Contains("--grid thermal.T_gap is given twice"));
  CHECK_FALSE(fs::exists(out / "cases"));
}
