#pragma once
// Helpers shared by tests/unit/test_thermal_*.cpp: build a thermal field
// through the registry exactly as a deck would (schema validation, then the
// factory), and write temporary profile files.
#include <yaml-cpp/yaml.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include "core/registry.hpp"
#include "core/schema.hpp"
#include "run/builtin.hpp"
#include "run/plugin.hpp"

namespace thermal_test {

struct Env {
  peritherm::Grid grid;
  peritherm::Stencil stencil;
  peritherm::Material material;
  peritherm::ColdFront front;
  peritherm::Log log{peritherm::Log::Quiet};
  peritherm::Registry reg;
  std::string deck_dir = ".";
  // plate [x0, x0 + length] x [-width/2, width/2], spacing dx
  Env(double length = 30e-3, double width = 2e-3, double dx = 0.1e-3, double x0 = -10e-3)
      : grid(peritherm::Grid::rectangle(length, width, dx, x0, -0.5 * width)),
        stencil(peritherm::Stencil::build(3 * dx, 3)) {
    peritherm::register_builtin_plugins(reg);
  }
  // Validate `yaml` (a map with a 'type' key) against the type's schema and build it.
  // Schema errors are thrown as InputError, like the deck parser does.
  std::unique_ptr<peritherm::ThermalField> make(const std::string& yaml) {
    YAML::Node node = YAML::Load(yaml);
    const std::string type = node["type"].as<std::string>();
    const auto* entry = reg.find(peritherm::PluginKind::Thermal, type);
    if (!entry) throw std::runtime_error("no thermal type " + type);
    peritherm::Diagnostics diag;
    peritherm::Params p = entry->schema.validate(node, "thermal", "deck.yaml", diag, {"type"});
    diag.raise_if_any();
    peritherm::Setup setup{grid, stencil, material, front, deck_dir, log};
    return entry->thermal(p, setup);
  }
};

// A temporary directory for one test case, removed when it goes out of scope.
// (Function-local statics are not destroyed in these test programs: the process
// ends without running static destructors, so cleanup must be scoped.)
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    static int counter = 0;
    path = std::filesystem::temp_directory_path() /
           ("peritherm_thermal_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string write(const std::string& name, const std::string& text) const {
    auto p = path / name;
    std::ofstream(p) << text;
    return p.string();
  }
};

}  // namespace thermal_test
