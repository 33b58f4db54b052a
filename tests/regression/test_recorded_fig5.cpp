// The evidence of the Eq. 10 decision (docs/validation.md, "Fig. 5 scan: the Eq. 10
// decision"): the 14 recorded GPU runs of session 5 (data/device/session5/fig5_scan_results.tgz,
// damage at step 1600, H100, commit 4de17b1) must keep the classes the decision was scored on.
// A change of the classifier that changes one of them changes the decision's evidence: the
// change must then say so in docs/validation.md (the decision itself stays frozen).
#include <catch2/catch.hpp>
#include <filesystem>
#include <string>

#include "analysis_crack.hpp"
#include "support/shell.hpp"

namespace fs = std::filesystem;

namespace {

std::string field(const std::string& yaml, const std::string& key) {
  const auto p = yaml.find("\n" + key + ": ");
  if (p == std::string::npos) return {};
  const auto b = p + key.size() + 3, e = yaml.find('\n', b);
  return yaml.substr(b, e - b);
}

}  // namespace

TEST_CASE("the recorded Fig. 5 scan keeps the classes the Eq. 10 decision was scored on", "[crack][recorded]") {
  const fs::path tgz = fs::path(PERITHERM_SOURCE_DIR) / "data/device/session5/fig5_scan_results.tgz";
  REQUIRE(fs::exists(tgz));
  const fs::path dir = fs::path(PERITHERM_BINARY_DIR) / "tests" / "tmp" / "recorded_fig5";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto r = peritherm_test::shell("tar xzf " + peritherm_test::shq(tgz.string()) + " -C " +
                                       peritherm_test::shq(dir.string()));
  INFO(r.out);
  REQUIRE(r.rc == 0);
  struct Row {
    const char* file;
    const char* cls;
  };
  // R1: k = E; R2: k = 3E/4 (bulk_2d), both alpha_T = 9e-6 (the decision's table)
  const Row rows[] = {
      {"R1_5a/fig5a_tgap141.h5", "dying_oscillation"}, {"R1_5b/fig5b_tgap163.h5", "stable_oscillation"},
      {"R1_5c/fig5c_tgap181.h5", "branched"},          {"R1_5d/fig5d_tgap221.h5", "hybrid"},
      {"R1_5e/fig5e_tgap281.h5", "branched"},          {"R1_5f/fig5f_tgap381.h5", "irregular"},
      {"R1_5g/fig5g_notch0.h5", "branched"},           {"R2_5a/fig5a_tgap141.h5", "irregular"},
      {"R2_5b/fig5b_tgap163.h5", "irregular"},         {"R2_5c/fig5c_tgap181.h5", "stable_oscillation"},
      {"R2_5d/fig5d_tgap221.h5", "branched"},          {"R2_5e/fig5e_tgap281.h5", "branched"},
      {"R2_5f/fig5f_tgap381.h5", "irregular"},         {"R2_5g/fig5g_notch0.h5", "straight"},
  };
  for (const auto& row : rows) {
    INFO(row.file);
    const std::string y = "\n" + peritherm::analyze_result((dir / row.file).string(), std::nullopt, std::nullopt);
    CHECK(field(y, "class") == row.cls);
  }
  // R2 5c, the panel that decided: wavelength 3.10 mm (within one cell, dx = 0.0667 mm) and an
  // amplitude kept to the tip (end/start ratio above the 0.5 of a dying oscillation)
  const std::string c = "\n" + peritherm::analyze_result((dir / "R2_5c/fig5c_tgap181.h5").string(), std::nullopt,
                                                         std::nullopt);
  CHECK(std::stod(field(c, "wavelength")) == Approx(3.10e-3).margin(0.0667e-3));
  CHECK(std::stod(field(c, "amplitude_trend")) > 0.5);
  // the edge cracks of 5f, both readings: two cracks from the plate's left end, not branches
  const std::string f = "\n" + peritherm::analyze_result((dir / "R2_5f/fig5f_tgap381.h5").string(), std::nullopt,
                                                         std::nullopt);
  CHECK(field(f, "edge_cracks") == "2");
}
