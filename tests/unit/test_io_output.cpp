// OutputWriter: .partial during the run, atomic rename at finalize, layout and
// SoA -> interleaved conversion, statistics series, XDMF sidecar consistency
// with the HDF5 file, resume truncation.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <numeric>
#include <regex>

#include "core/error.hpp"
#include "core/log.hpp"
#include "grid/grid.hpp"
#include "io/output.hpp"
#include "run/material.hpp"
#include "run/plugin.hpp"
#include "unit/io_test_util.hpp"

using namespace peritherm;
using io_test::TempDir;

namespace {

// A small run: 2 mm x 1 mm plate, dx = 0.25 mm (8 x 4 nodes), m = 3.
struct MiniRun {
  Grid grid = Grid::rectangle(2e-3, 1e-3, 0.25e-3, -1e-3, -0.5e-3);
  Stencil stencil = Stencil::build(0.75e-3, 3);
  BondState bonds{grid, stencil};
  Fields fields;
  Material material;
  Log log{Log::Quiet};
  MiniRun() { fields.resize(grid.size()); }
  // Fields that encode (step, node, component) so that any mix-up shows.
  RunState at(int step) {
    const std::size_t N = grid.size();
    for (std::size_t n = 0; n < N; ++n) {
      fields.u[n] = 1000.0 * step + n;
      fields.u[N + n] = -(1000.0 * step + n);
      fields.velocity[n] = 0.5 * n;
      fields.velocity[N + n] = 0.25 * n + step;
      fields.T[n] = 300.0 + step + 0.01 * n;
      fields.damage[n] = n == 3 ? 0.5 : 0.0;
      fields.fixed[n] = grid.xn(n) < -0.6e-3 ? 1 : 0;
    }
    return RunState{grid, stencil, material, bonds, fields, StepInfo{step, 10, 1e-4 * step, 0.1 * step}, 350.0,
                    log};
  }
};

const std::vector<std::string> kAll = {"displacement", "velocity", "temperature", "damage", "fixed"};

// Every "<file>:<path>" HDF5 reference of an XDMF text, with its Dimensions.
struct Ref {
  std::string file, path;
  std::size_t count = 1;
};
std::vector<Ref> xdmf_refs(const std::string& xmf) {
  std::vector<Ref> refs;
  const std::regex item(R"re(<DataItem\s+Dimensions="([0-9 ]+)"[^>]*Format="HDF">\s*([^<]+?)\s*</DataItem>)re");
  for (auto it = std::sregex_iterator(xmf.begin(), xmf.end(), item); it != std::sregex_iterator(); ++it) {
    Ref r;
    std::istringstream d((*it)[1].str());
    for (std::size_t v; d >> v;) r.count *= v;
    const std::string ref = (*it)[2].str();
    const auto colon = ref.find(":/");
    REQUIRE(colon != std::string::npos);
    r.file = ref.substr(0, colon);
    r.path = ref.substr(colon + 1);
    refs.push_back(r);
  }
  return refs;
}

std::size_t h5_count(const H5File& f, const std::string& p) {
  const auto d = f.dims(p);
  return std::accumulate(d.begin(), d.end(), std::size_t{1}, std::multiplies<>());
}

// Checks that every XDMF reference names `h5_name` and an existing dataset
// whose size equals the declared Dimensions; returns the number of references.
std::size_t check_xdmf_against(const std::string& xmf_path, const std::string& h5_path) {
  const std::string xmf = io_test::slurp(xmf_path);
  const auto refs = xdmf_refs(xmf);
  H5File f = H5File::open_read(h5_path);
  for (const auto& r : refs) {
    INFO("reference " << r.file << ":" << r.path);
    CHECK(r.file == std::filesystem::path(h5_path).filename().string());
    REQUIRE(f.exists(r.path));
    CHECK(h5_count(f, r.path) == r.count);
  }
  // Balanced Grid elements: one collection plus one per step.
  const auto count = [&](const std::string& s) {
    std::size_t c = 0;
    for (auto p = xmf.find(s); p != std::string::npos; p = xmf.find(s, p + 1)) ++c;
    return c;
  };
  CHECK(count("<Grid ") == count("</Grid>"));
  CHECK(count("<Grid ") == 1 + f.children("/steps").size());
  return refs.size();
}

}  // namespace

TEST_CASE("OutputWriter keeps .partial during the run and renames at finalize", "[io][output]") {
  TempDir dir("out");
  const std::string final_path = dir / "results.h5";
  MiniRun run;
  const std::size_t N = run.grid.size();
  {
    OutputWriter w(final_path, run.grid, "deck: {a: 1}\n", "0.1.0-test", OutputWriter::Options{0, 1e9});
    CHECK(std::filesystem::exists(final_path + ".partial"));
    CHECK_FALSE(std::filesystem::exists(final_path));
    CHECK(w.xdmf_path() == dir / "results.xmf");
    for (int s = 0; s <= 3; ++s) {
      w.write_step(run.at(s), s == 0 ? std::vector<std::string>{"temperature"} : kAll, s == 3);
      w.add_step_statistics(s, {{"ncg.iterations", 10.0 * s}, {"bonds.broken", double(s)}});
    }
    w.add_step_statistics(2, {{"ncg.iterations", 21.0}});  // replaces step 2's row
    w.file().write("/crack/tip_history", std::vector<double>{0.1, 0.2, 0.3, 0.4}, {2, 2});  // a plugin's dataset
    w.flush();
    // Mid-run: the sidecar points at the .partial file, which holds every reference.
    CHECK(std::filesystem::exists(w.xdmf_path()));
    CHECK_FALSE(std::filesystem::exists(final_path));
    CHECK(check_xdmf_against(w.xdmf_path(), final_path + ".partial") == 1 + 3 * 5);
    w.finalize("completed");
    CHECK(w.finalized());
    CHECK_THROWS_AS(w.file(), RunError);
    w.finalize("completed");  // idempotent
  }
  CHECK(std::filesystem::exists(final_path));
  CHECK_FALSE(std::filesystem::exists(final_path + ".partial"));
  // Step 0 has temperature only; steps 1-3 have all five fields.
  CHECK(check_xdmf_against(dir / "results.xmf", final_path) == 1 + 3 * 5);

  H5File f = H5File::open_read(final_path);
  CHECK(f.attr_string("/", "status") == "completed");
  CHECK(f.attr_string("/", "version") == "0.1.0-test");
  CHECK(f.read_string("/deck") == "deck: {a: 1}\n");
  CHECK(f.attr_int("/grid", "nx") == 8);
  CHECK(f.attr_int("/grid", "ny") == 4);
  CHECK(f.attr_double("/grid", "dx") == run.grid.dx);
  CHECK(f.attr_double("/grid", "x0") == run.grid.x0);
  CHECK(f.attr_double("/grid", "y0") == run.grid.y0);
  const auto x = f.read_doubles("/grid/x"), y = f.read_doubles("/grid/y");
  REQUIRE(x.size() == 8);
  REQUIRE(y.size() == 4);
  CHECK(x[0] == run.grid.x(0));  // same expression, exact
  CHECK(y[3] == run.grid.y(3));
  CHECK(f.children("/steps") == std::vector<std::string>{"000000", "000001", "000002", "000003"});
  CHECK(f.attr_int("/steps/000002", "step") == 2);
  CHECK(f.attr_double("/steps/000002", "front") == 2e-4);
  CHECK(f.attr_double("/steps/000002", "time") == 0.2);
  CHECK_FALSE(f.exists("/steps/000000/displacement"));
  // SoA [x of all | y of all] -> rows [ux, uy]: exact copies.
  const auto u = f.read_doubles("/steps/000002/displacement");
  CHECK(f.dims("/steps/000002/displacement") == std::vector<std::size_t>{N, 2});
  for (std::size_t n = 0; n < N; ++n) {
    CHECK(u[2 * n] == 2000.0 + n);
    CHECK(u[2 * n + 1] == -(2000.0 + n));
  }
  const auto v = f.read_doubles("/steps/000003/velocity");
  CHECK(v[2 * 5] == 2.5);
  CHECK(v[2 * 5 + 1] == 0.25 * 5 + 3);
  CHECK(f.read_doubles("/steps/000001/temperature")[4] == 301.0 + 0.01 * 4);
  CHECK(f.read_doubles("/steps/000001/damage")[3] == 0.5);
  CHECK(f.read_u8("/steps/000001/fixed")[0] == 1);
  // Bonds only where asked; with the stencil that decodes them.
  CHECK_FALSE(f.exists("/steps/000002/bonds"));
  REQUIRE(f.exists("/steps/000003/bonds"));
  const std::size_t W = run.bonds.words_per_node();
  CHECK(f.dims("/steps/000003/bonds") == std::vector<std::size_t>{N, W});
  const auto words = f.read_u32("/steps/000003/bonds");
  CHECK(std::equal(words.begin(), words.end(), run.bonds.words().begin()));
  CHECK(f.attr_int("/steps/000003/bonds", "offsets") == run.stencil.size());
  CHECK(f.read_i64("/stencil/di").size() == static_cast<std::size_t>(run.stencil.size()));
  CHECK(f.attr_int("/stencil", "force_count") == run.stencil.force_count);
  // Statistics: aligned series.
  CHECK(f.read_i64("/statistics/step") == std::vector<std::int64_t>{0, 1, 2, 3});
  const auto it = f.read_doubles("/statistics/ncg.iterations");
  CHECK(it == std::vector<double>{0, 10, 21, 30});
  const auto br = f.read_doubles("/statistics/bonds.broken");
  CHECK(br[1] == 1.0);
  CHECK(std::isnan(br[2]));  // step 2's replacement row did not report it
  CHECK(f.read_doubles("/crack/tip_history").size() == 4);
}

TEST_CASE("A failed run finalizes with its status and stays readable", "[io][output]") {
  TempDir dir("outfail");
  const std::string final_path = dir / "failed.h5";
  MiniRun run;
  OutputWriter w(final_path, run.grid, "d: 1\n", "v");
  w.write_step(run.at(1), kAll, false);
  w.finalize("failed: NCG diverged at step 2");
  H5File f = H5File::open_read(final_path);
  CHECK(f.attr_string("/", "status") == "failed: NCG diverged at step 2");
  CHECK(f.read_doubles("/steps/000001/temperature").size() == run.grid.size());
  CHECK(check_xdmf_against(dir / "failed.xmf", final_path) == 5);
}

TEST_CASE("OutputWriter rejects bad input with clear errors", "[io][output][errors]") {
  TempDir dir("outbad");
  MiniRun run;
  OutputWriter w(dir / "bad.h5", run.grid, "d: 1\n", "v");
  try {
    w.write_step(run.at(1), {"temprature"}, false);
    FAIL("expected RunError");
  } catch (const RunError& e) {
    CHECK(std::string(e.what()).find("unknown output field 'temprature'") != std::string::npos);
  }
  run.fields.T.resize(3);
  RunState s{run.grid, run.stencil, run.material, run.bonds, run.fields, StepInfo{1, 1, 0, 0}, 0, run.log};
  CHECK_THROWS_AS(w.write_step(s, {"temperature"}, false), RunError);
  CHECK_THROWS_AS(w.add_step_statistics(1, {{"a/b", 1.0}}), RunError);
  CHECK_THROWS_AS(w.add_step_statistics(1, {{"step", 1.0}}), RunError);
  // Output into a directory that does not exist: the path is named.
  try {
    OutputWriter bad(dir / "no/dir/x.h5", run.grid, "", "v");
    FAIL("expected RunError");
  } catch (const RunError& e) {
    CHECK(std::string(e.what()).find("x.h5.partial") != std::string::npos);
  }
  CHECK_THROWS_AS(OutputWriter::resume(dir / "never.h5", 3), RunError);
}

TEST_CASE("Resume truncates later steps and statistics", "[io][output][resume]") {
  TempDir dir("outres");
  const std::string final_path = dir / "res.h5";
  MiniRun run;
  {
    OutputWriter w(final_path, run.grid, "d: 1\n", "v", OutputWriter::Options{0, 0.0});  // flush every step
    for (int s = 0; s <= 6; ++s) {
      w.add_step_statistics(s, {{"it", double(s)}});
      w.write_step(run.at(s), kAll, s % 2 == 0);
    }
    // Interrupted: destroyed without finalize. Only the .partial file exists.
  }
  CHECK(std::filesystem::exists(final_path + ".partial"));
  CHECK_FALSE(std::filesystem::exists(final_path));
  {
    OutputWriter w = OutputWriter::resume(final_path, 3);
    CHECK(w.steps() == std::vector<int>{0, 1, 2, 3});
    CHECK(w.file().read_i64("/statistics/step") == std::vector<std::int64_t>{0, 1, 2, 3});
    CHECK(w.file().read_doubles("/statistics/it") == std::vector<double>{0, 1, 2, 3});
    // The run goes on from step 4, with a different value to tell it apart.
    for (int s = 4; s <= 5; ++s) {
      w.add_step_statistics(s, {{"it", 100.0 + s}});
      w.write_step(run.at(s), {"temperature"}, false);
    }
    w.finalize("completed");
  }
  {
    H5File f = H5File::open_read(final_path);
    CHECK(f.children("/steps") ==
          std::vector<std::string>{"000000", "000001", "000002", "000003", "000004", "000005"});
    CHECK_FALSE(f.exists("/steps/000004/displacement"));  // rewritten by the resumed run
    CHECK(f.read_doubles("/statistics/it") == std::vector<double>{0, 1, 2, 3, 104, 105});
  }
  CHECK(check_xdmf_against(dir / "res.xmf", final_path) == 4 * 5 + 2);

  // A finalized (failed) file can be resumed too: it moves back to .partial.
  {
    OutputWriter w = OutputWriter::resume(final_path, 1);
    CHECK(std::filesystem::exists(final_path + ".partial"));
    CHECK_FALSE(std::filesystem::exists(final_path));
    CHECK(w.steps() == std::vector<int>{0, 1});
    CHECK(w.file().attr_string("/", "status") == "running");
    w.finalize("completed");
  }
  CHECK(H5File::open_read(final_path).children("/steps").size() == 2);
}
