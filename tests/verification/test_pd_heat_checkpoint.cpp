// pd_heat: checkpoint round trip (bit-identical resume), CVODE statistics,
// error reporting, and the linear-solver benchmark (hidden: "[.bench]").
#include <catch2/catch.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "io/h5.hpp"
#include "pd_heat_fixture.hpp"

using namespace pd_heat_test;

namespace {
const char* kQuench =
    "{bath: convective, gap_mode: convective, oven: prescribed, h_water: 2000, thickness: 1.0e-3, gap: 2.0e-3}";

void run_steps(HeatCase& c, int from, int to, std::vector<double>& T) {
  for (int k = from; k <= to; ++k) {
    StepInfo st;
    st.step = k, st.front = c.front.at(k), st.time = c.front.time_at(k);
    c.heat->evaluate(st, T);
  }
}
}  // namespace

TEST_CASE("pd_heat checkpoint resumes bit for bit", "[pd_heat][checkpoint]") {
  // 6 mm plate, front from 1 mm advancing 0.05 mm a step at 0.5 mm/s.
  auto make = [] { return std::make_unique<HeatCase>(6e-3, 1e-3, 0.0, 0.2e-3, 3, kQuench, 0.5e-3, 1e-3, 0.05e-3); };
  auto a = make();
  std::vector<double> Ta(a->grid.size()), Tb(a->grid.size());
  run_steps(*a, 0, 20, Ta);

  auto b = make();
  run_steps(*b, 0, 10, Tb);
  const auto path = (std::filesystem::temp_directory_path() / "pd_heat_checkpoint_test.h5").string();
  {
    H5File f = H5File::create(path);
    CheckpointWriter w(f, "/thermal");
    b->heat->save(w);
  }
  auto c = make();
  {
    H5File f = H5File::open_read(path);
    CheckpointReader r(f, "/thermal");
    c->heat->load(r);
  }
  std::vector<double> Tc(c->grid.size());
  run_steps(*c, 11, 20, Tc);
  std::filesystem::remove(path);
  // Re-initialising CVODE at every step (restart: every_step, the default)
  // makes the resumed run the same computation: exact equality.
  CHECK(Tc == Ta);
  CHECK(c->heat->time() == a->heat->time());
  const auto sa = a->heat->statistics(), sc = c->heat->statistics();
  CHECK(sa.at("cvode.steps") == sc.at("cvode.steps"));
  CHECK(sa.at("cvode.steps") > 0);
  for (const char* key : {"cvode.steps", "cvode.rhs_evals", "cvode.linear_iterations", "cvode.error_test_failures",
                          "cvode.reinits"})
    CHECK(sa.count(key) == 1);
}

TEST_CASE("pd_heat linear solvers agree", "[pd_heat][solvers]") {
  // The three Newton linear solvers solve the same ODE to the same tolerance;
  // rtol 1e-8 on ~400 K: the results agree to well under 1e-3 K.
  std::vector<std::vector<double>> out;
  for (const char* ls : {"spgmr_jacobi", "spgmr_band", "band"}) {
    HeatCase c(6e-3, 1e-3, 0.0, 0.2e-3, 3,
               std::string("{bath: convective, h_water: 2000, gap: 2.0e-3, rtol: 1.0e-8, atol: 1.0e-6, linear_solver: ") +
                   ls + "}",
               0.5e-3, 1e-3, 0.05e-3);
    std::vector<double> T(c.grid.size());
    run_steps(c, 0, 10, T);
    out.push_back(T);
  }
  for (std::size_t q = 1; q < out.size(); ++q)
    for (std::size_t n = 0; n < out[0].size(); ++n) REQUIRE(std::abs(out[q][n] - out[0][n]) < 1e-3);
}

TEST_CASE("pd_heat errors are clear", "[pd_heat][errors]") {
  HeatCase c(4e-3, 1e-3, 0.0, 0.2e-3, 3, "{}");
  std::vector<double> T(c.grid.size());
  StepInfo st;
  st.time = 1.0;
  c.heat->evaluate(st, T);
  st.time = 0.5;
  CHECK_THROWS_AS(c.heat->evaluate(st, T), RunError);
  try {
    c.heat->evaluate(st, T);
  } catch (const RunError& e) {
    CHECK(std::string(e.what()).find("backwards") != std::string::npos);
  }
  // No immersion speed: an input error naming cold_front.speed.
  try {
    HeatCase bad(4e-3, 1e-3, 0.0, 0.2e-3, 3, "{}", 0.0);
    FAIL("expected an InputError");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()).find("cold_front.speed") != std::string::npos);
  }
  // Every parameter documented in the schema table (describe pd_heat).
  const Schema schema = plugins::pd_heat_schema();
  const std::string table = schema.table(true);
  for (const auto& p : schema.params()) {
    CHECK(table.find(p.name) != std::string::npos);
    CHECK(!p.doc.empty());
  }
}

// Linear-solver benchmark on the docs/heat.md plate: delta = 0.4 mm, m = 6,
// w = 10 mm, length L (env PD_HEAT_BENCH_LENGTH, mm; 30 by default: 67,500
// nodes; 22.5: 50,625), front advancing 0.015 mm a step at v (env
// PD_HEAT_BENCH_SPEED, mm/s, 0.1), PD_HEAT_BENCH_STEPS steps (60), solver
// PD_HEAT_BENCH_SOLVER (all three by default).
TEST_CASE("pd_heat benchmark", "[.bench]") {
  auto env = [](const char* k, double d) {
    const char* v = std::getenv(k);
    return v ? std::atof(v) : d;
  };
  const double L = env("PD_HEAT_BENCH_LENGTH", 30) * 1e-3, v = env("PD_HEAT_BENCH_SPEED", 0.1) * 1e-3;
  const int steps = static_cast<int>(env("PD_HEAT_BENCH_STEPS", 60));
  std::vector<std::string> solvers{"spgmr_jacobi", "spgmr_band", "band"};
  if (const char* s = std::getenv("PD_HEAT_BENCH_SOLVER")) solvers = {s};
  const char* restart = std::getenv("PD_HEAT_BENCH_RESTART");
  for (const auto& ls : solvers) {
    HeatCase c(L, 10e-3, 0.0, 0.4e-3, 6,
               "{bath: convective, gap_mode: convective, oven: prescribed, h_water: 1000, h_air: 20, linear_solver: " +
                   ls + ", restart: " + (restart ? restart : "every_step") + "}",
               v, 5e-3, 0.015e-3);
    std::vector<double> T(c.grid.size());
    const auto t0 = std::chrono::steady_clock::now();
    run_steps(c, 0, steps, T);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto s = c.heat->statistics();
    std::printf("bench: %s, %zu nodes, %d steps: %.4f s/step; CVODE steps %.0f, rhs %.0f, lin iters %.0f, "
                "jac %.0f, prec %.0f, err fails %.0f, reinits %.0f\n",
                ls.c_str(), c.grid.size(), steps, sec / steps, s.at("cvode.steps"), s.at("cvode.rhs_evals"),
                s.at("cvode.linear_iterations"), s.at("cvode.jacobian_evals"), s.at("cvode.preconditioner_evals"),
                s.at("cvode.error_test_failures"), s.at("cvode.reinits"));
    std::fflush(stdout);
  }
}

// Prints the parameter table for docs/heat.md (hidden).
TEST_CASE("pd_heat parameter table", "[.table]") { std::printf("%s", plugins::pd_heat_schema().table(true).c_str()); }
