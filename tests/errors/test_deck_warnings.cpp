// Deck warnings of "model only what a scene needs" (issue 9, framework/input/deck.cpp,
// end of load_tree): resolution or physics more or less than the scene needs.
// Warnings never stop a run; each case checks that the warning appears when, and
// only when, its condition holds.
#include <catch2/catch.hpp>

#include "input/deck.hpp"
#include "run/builtin.hpp"

using namespace peritherm;

namespace {

// A deck that needs no warning: w/delta = 25, m = 6, delta = 0.4 mm = 0.4 L_D,
// inactive_beyond = H (the paper's Fig. 5 set-up, narrower grid irrelevant here).
const char* kPaperLike = R"(domain:
  length: 30 mm
  width: 10 mm
  horizon: 0.4 mm
  m: 6
cold_front:
  start: -4.5 mm
  increment: 0.015 mm
active_region:
  mode: front
  inactive_beyond: 10 mm
thermal:
  type: analytical
  T_gap: 181 degC
  L_D: 1 mm
  H: 10 mm
failure:
  - type: critical_stretch
run:
  steps: 1600
)";

std::vector<std::string> warnings_of(std::vector<std::string> sets = {}) {
  Registry reg;
  register_builtin_plugins(reg);
  Deck d = load_deck_string(kPaperLike, "deck.yaml", ".", sets, reg);
  return d.warnings;
}

bool has(const std::vector<std::string>& w, const std::string& needle) {
  for (const auto& x : w)
    if (x.find(needle) != std::string::npos) return true;
  return false;
}

}  // namespace

TEST_CASE("the paper's Fig. 5 resolution raises no scene warning", "[deck][warnings]") {
  const auto w = warnings_of();
  INFO((w.empty() ? std::string("(none)") : w.front()));
  CHECK(w.empty());
}

TEST_CASE("a horizon above L_D/2 of the analytical field warns", "[deck][warnings]") {
  // quench_quick's horizon: 0.8 mm > 0.5 mm
  auto w = warnings_of({"domain.horizon=0.8e-3", "domain.m=3"});
  CHECK(has(w, "larger than L_D/2 = 0.5 mm"));
  // exactly at the threshold: no warning (the test is strict, delta > L_D/2)
  w = warnings_of({"domain.horizon=0.5e-3", "domain.width=12e-3"});
  CHECK_FALSE(has(w, "L_D/2"));
  // the same horizon with a wider thermal length: no warning
  w = warnings_of({"domain.horizon=0.8e-3", "domain.width=20e-3", "thermal.L_D=2e-3"});
  CHECK_FALSE(has(w, "L_D/2"));
}

TEST_CASE("a horizon far below the thermal length warns as more than needed", "[deck][warnings]") {
  auto w = warnings_of({"domain.horizon=0.05e-3", "domain.width=2e-3"});
  CHECK(has(w, "below L_D/10"));
  CHECK(has(w, "finer than the scene needs"));
}

TEST_CASE("w/delta below 20 warns (paper Sect. 4.3)", "[deck][warnings]") {
  auto w = warnings_of({"domain.width=7e-3"});  // 7 / 0.4 = 17.5
  CHECK(has(w, "w/delta = 17.5"));
  w = warnings_of({"domain.width=8e-3"});  // exactly 20: fine
  CHECK_FALSE(has(w, "w/delta"));
}

TEST_CASE("m below 4 and above 8 warn", "[deck][warnings]") {
  CHECK(has(warnings_of({"domain.m=3"}), "domain.m = 3 is below 4"));
  CHECK(has(warnings_of({"domain.m=2"}), "domain.m = 2 is below 4"));
  CHECK_FALSE(has(warnings_of({"domain.m=4"}), "domain.m"));
  CHECK_FALSE(has(warnings_of({"domain.m=8"}), "domain.m"));
  CHECK(has(warnings_of({"domain.m=10"}), "more than the scene needs"));
}

TEST_CASE("an inactive region inside the thermal transition warns", "[deck][warnings]") {
  CHECK(has(warnings_of({"active_region.inactive_beyond=5e-3"}), "shorter than the analytical field's transition"));
  CHECK_FALSE(has(warnings_of({"active_region.inactive_beyond=10e-3"}), "transition"));
}

TEST_CASE("active_region all warns about the unneeded solve and rigid-body modes", "[deck][warnings]") {
  CHECK(has(warnings_of({"active_region.mode=all"}), "rigid-body"));
}

TEST_CASE("gmg on a plate with no fixed node does not warn about ncg fallbacks, on either backend",
          "[deck][warnings]") {
  // Session 7 warned on the cuda backend: the GPU multigrid did not yet project the floating
  // plate's rigid-body modes out and most solves fell back to ncg. Both backends project them
  // now (linear_pcg.cpp's deflate, cuda/pcg_cuda.cu's RigidModes): no such warning on either.
  const std::vector<std::string> pcg{"solver.type=linear_pcg", "execution.backend=cuda"};
  auto with = [&](std::vector<std::string> o) { o.insert(o.begin(), pcg.begin(), pcg.end()); return o; };
  CHECK_FALSE(has(warnings_of(with({"active_region.mode=all", "solver.preconditioner=gmg"})), "fall back"));
  CHECK_FALSE(has(warnings_of({"solver.type=linear_pcg", "active_region.mode=all", "solver.preconditioner=gmg"}),
                  "fall back"));
  // the mode-all warning itself (the unneeded solve, the rigid-body modes) stays
  CHECK(has(warnings_of(with({"active_region.mode=all", "solver.preconditioner=gmg"})), "rigid-body"));
}

TEST_CASE("the existing increment warning still fires", "[deck][warnings]") {
  // dx = 0.4/6 mm = 0.0667 mm; 0.1 mm per step exceeds it (steps shortened so the
  // inactive region survives: -4.5 + 0.1 * 200 + 10 < 30 mm)
  CHECK(has(warnings_of({"cold_front.increment=0.1e-3", "run.steps=200"}), "exceeds the grid spacing"));
}

TEST_CASE("freeze_behind warns only when the frozen nodes stay held (freeze_release: none)", "[deck][warnings]") {
  CHECK(has(warnings_of({"active_region.freeze_behind=5 mm", "active_region.freeze_release=none"}),
            "spurious transverse cracks"));
  CHECK_FALSE(has(warnings_of({"active_region.freeze_behind=5 mm"}), "spurious transverse cracks"));
}
