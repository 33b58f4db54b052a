// make_profiles: the project's generator of data/thermal/profile_v*.dat
// (1D moving-fin model, docs/thermal.md), plus two helpers for the docs.
//
//   make_profiles [--out DIR] [--speeds 0.05,0.3,0.5] [--T_bath 20] [--T_oven 155]
//                 [--thickness 0.15] [--h_water 1000] [--h_air 10] [--h_oven 10]
//                 [--D 0.5] [--k 1.0] [--gap 5]
//       writes DIR/profile_v<speed>.dat (speeds in mm/s, temperatures in degC,
//       lengths in mm, h in W/(m^2 K), D in mm^2/s, k in W/(m K))
//   make_profiles --csv FILE [--data DIR]
//       samples the analytical field (T0 = 20 degC, T_gap = 135 K) and the tabulated
//       field at 0.05, 0.1, 0.2, 0.3, 0.4, 0.5 mm/s through the registry's
//       ThermalField interface along x (for docs/scripts/plot_profiles.py)
//   make_profiles --schema
//       prints the Markdown parameter tables of the thermal field types
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "core/registry.hpp"
#include "core/schema.hpp"
#include "run/builtin.hpp"
#include "run/plugin.hpp"
#include "thermal_fields.hpp"
#include <yaml-cpp/yaml.h>

using namespace peritherm;
using namespace peritherm::plugins::thermal;

namespace {

std::string g(double v, int prec = 6) {
  std::ostringstream o;
  o.precision(prec);
  o << v;
  return o.str();
}

int usage() {
  std::cerr << "usage: make_profiles [--out DIR] [--speeds a,b,c] [--T_bath degC] [--T_oven degC]\n"
               "                     [--thickness mm] [--h_water W/m2K] [--h_air W/m2K] [--h_oven W/m2K]\n"
               "                     [--D mm2/s] [--k W/mK] [--gap mm]\n"
               "       make_profiles --csv FILE [--data DIR]\n"
               "       make_profiles --schema\n";
  return 2;
}

int write_profiles(const std::string& out_dir, const std::vector<double>& speeds_mm, MovingFinParams base) {
  std::filesystem::create_directories(out_dir);
  for (double vmm : speeds_mm) {
    MovingFinParams p = base;
    p.speed = vmm * 1e-3;
    const MovingFinSolution sol = solve_moving_fin(p);
    const std::string name = out_dir + "/profile_v" + g(vmm) + ".dat";
    std::ofstream f(name);
    if (!f) {
      std::cerr << "make_profiles: cannot write " << name << "\n";
      return 1;
    }
    write_moving_fin_profile(
        f, p, sol, "computed by data/thermal/generator/make_profiles (Peritherm), 1D moving-fin model; NOT measured data");
    std::cout << "wrote " << name << "\n";
  }
  return 0;
}

int write_csv(const std::string& file, const std::string& data_dir) {
  Registry reg;
  register_builtin_plugins(reg);
  // a one-row plate from -15 to +25 mm around the front at 0
  const double dx = 0.02e-3;
  Grid grid = Grid::rectangle(40e-3, dx, dx, -15e-3, -0.5 * dx);
  Stencil st = Stencil::build(3 * dx, 3);
  Material mat;
  Log log(Log::Quiet);
  auto field_at = [&](const std::string& yaml, double speed) {
    ColdFront front;
    front.speed = speed;
    Setup setup{grid, st, mat, front, data_dir, log};
    YAML::Node node = YAML::Load(yaml);
    const std::string type = node["type"].as<std::string>();
    const Registry::Entry* e = reg.find(PluginKind::Thermal, type);
    Diagnostics diag;
    Params p = e->schema.validate(node, "thermal", "<csv>", diag, {"type"});
    diag.raise_if_any();
    auto f = e->thermal(p, setup);
    std::vector<double> T(grid.size());
    f->evaluate(StepInfo{}, T);
    return T;
  };
  std::vector<std::string> names = {"analytical"};
  std::vector<std::vector<double>> cols = {field_at("{type: analytical, T0: 20 degC, T_gap: 135 K}", 0)};
  for (double v : {0.05, 0.1, 0.2, 0.3, 0.4, 0.5}) {
    names.push_back("tabulated_v" + g(v));
    cols.push_back(field_at("{type: tabulated}", v * 1e-3));
  }
  std::ofstream f(file);
  if (!f) {
    std::cerr << "make_profiles: cannot write " << file << "\n";
    return 1;
  }
  f << "x_mm";
  for (auto& n : names) f << "," << n << "_degC";
  f << "\n";
  for (int i = 0; i < grid.nx; ++i) {
    f << g(grid.x(i) * 1e3, 8);
    for (auto& c : cols) f << "," << g(c[i] - 273.15, 8);
    f << "\n";
  }
  std::cout << "wrote " << file << "\n";
  return 0;
}

int print_schema() {
  Registry reg;
  register_builtin_plugins(reg);
  for (const char* t : {"analytical", "tabulated", "uniform", "ramp"}) {
    const Registry::Entry* e = reg.find(PluginKind::Thermal, t);
    if (!e) continue;
    std::cout << "### `" << t << "`\n\n" << e->schema.description() << "\n\n" << e->schema.table(true) << "\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) try {
  std::vector<std::string> a(argv + 1, argv + argc);
  std::string out = "data/thermal", csv, data_dir;
  std::vector<double> speeds = {0.05, 0.3, 0.5};
  MovingFinParams p;
  for (std::size_t i = 0; i < a.size(); ++i) {
    auto next = [&]() -> std::string {
      if (i + 1 >= a.size()) throw std::runtime_error("missing value after " + a[i]);
      return a[++i];
    };
    auto num = [&]() { return std::stod(next()); };
    if (a[i] == "--schema") return print_schema();
    else if (a[i] == "--csv") csv = next();
    else if (a[i] == "--data") data_dir = next();
    else if (a[i] == "--out") out = next();
    else if (a[i] == "--speeds") {
      speeds.clear();
      std::stringstream ss(next());
      for (std::string t; std::getline(ss, t, ',');) speeds.push_back(std::stod(t));
    } else if (a[i] == "--T_bath") p.T_bath = num() + 273.15;
    else if (a[i] == "--T_oven") p.T_oven = num() + 273.15;
    else if (a[i] == "--thickness") p.thickness = num() * 1e-3;
    else if (a[i] == "--h_water") p.h_water = num();
    else if (a[i] == "--h_air") p.h_air = num();
    else if (a[i] == "--h_oven") p.h_oven = num();
    else if (a[i] == "--D") p.diffusivity = num() * 1e-6;
    else if (a[i] == "--k") p.conductivity = num();
    else if (a[i] == "--gap") p.gap = num() * 1e-3;
    else return usage();
  }
  if (!csv.empty()) return write_csv(csv, data_dir);
  return write_profiles(out, speeds, p);
} catch (const std::exception& e) {
  std::cerr << "make_profiles: " << e.what() << "\n";
  return 1;
}
