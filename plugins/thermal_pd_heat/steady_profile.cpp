// The steady moving-plate profile of pd_heat's model for any immersion speed,
// in its 1D limit, written in the tabulated format (docs/heat.md, "A computed
// steady field for any speed"), and the `peritherm thermal-profile` command.
#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include <yaml-cpp/yaml.h>

#include "core/format.hpp"
#include "core/error.hpp"
#include "core/registry.hpp"
#include "core/units.hpp"
#include "input/deck.hpp"
#include "pd_heat.hpp"
#include "run/material.hpp"

namespace peritherm::plugins {


// In the frame of the water line the plate moves towards -x at v; with T uniform across
// the width (insulated edges, exchange independent of y) pd_heat's steady state solves
//   k T'' + rho c v T' - (H_r / b) (T - T_env,r) = 0
// up to the PD consistency error (the discrete calibration is exact for quadratic T; the
// next term is (3/80) k delta^2 T'''', docs/heat.md). Dividing by rho c this is the
// moving-fin equation of thermal_fields with D = k/(rho c), e = b and a per-face
// coefficient h_c = H/2 (beta = 2 h_c/(rho c e) = H/(b rho c)). A prescribed bath or oven
// is a Dirichlet end at x = 0 or x = gap; an adiabatic gap has h = 0. Convective ends
// get a far-field Dirichlet value 12 decay lengths away (exp(-12) = 6e-6 of the jump).
thermal::MovingFinParams steady_profile_params(const Params& heat, const Material& mat, double speed, double dx) {
  if (!(speed > 0)) throw InputError(SourceMark{}, "speed", "the steady profile needs a speed v > 0");
  thermal::MovingFinParams f;
  const double rho_c = mat.density * mat.heat_capacity;
  f.speed = speed;
  f.conductivity = mat.conductivity;
  f.diffusivity = mat.conductivity / rho_c;
  f.thickness = heat.real("thickness");
  f.T_bath = heat.real("T_bath");
  f.T_oven = heat.real("T_oven");
  f.T_air = heat.optional_real("T_air").value_or(f.T_bath);  // pd_heat's default
  f.gap = heat.real("gap");
  f.h_water = 0.5 * heat.real("h_water");
  f.h_air = heat.string("gap_mode") == "adiabatic" ? 0.0 : 0.5 * heat.real("h_air");
  f.h_oven = 0.5 * heat.real("h_oven");
  f.dx = dx;
  const double D = f.diffusivity, v = speed;
  auto beta = [&](double H) { return H / (f.thickness * rho_c); };
  if (heat.string("bath") == "prescribed") {
    f.x_min = 0.0;
  } else {
    const double b = beta(heat.real("h_water"));
    if (!(b > 0)) throw InputError(SourceMark{}, "thermal.h_water", "a convective bath needs h_water > 0");
    const double r = (-v + std::sqrt(v * v + 4 * D * b)) / (2 * D);  // T - T_bath ~ exp(r x), x -> -inf
    f.x_min = -std::max(12.0 / r, 2e-3);
  }
  if (heat.string("oven") == "prescribed") {
    f.x_max = f.gap;
  } else {
    const double b = beta(heat.real("h_oven"));
    const double r = (v + std::sqrt(v * v + 4 * D * b)) / (2 * D);  // T - T_oven ~ exp(-r x), x -> +inf
    f.x_max = f.gap + std::max(12.0 / r, 2e-3);
  }
  // The output sampler covers [-20, gap + 10] mm at least (the shipped files' range).
  if (heat.string("bath") != "prescribed") f.x_min = std::min(f.x_min, -20e-3);
  if (heat.string("oven") != "prescribed") f.x_max = std::max(f.x_max, f.gap + 35e-3);
  return f;
}

std::string steady_profile_text(const Params& heat, const Material& mat, double speed, double dx,
                                 const std::string& origin) {
  const thermal::MovingFinParams f = steady_profile_params(heat, mat, speed, dx);
  const thermal::MovingFinSolution sol = thermal::solve_moving_fin(f);
  std::ostringstream out;
  std::vector<std::string> notes = {
      "pd_heat 1D limit (docs/heat.md): k T'' + rho c v T' - (H/b)(T - T_env) = 0, h_c = H/2 per face, e = b",
      "pd_heat: bath " + heat.string("bath") + ", gap_mode " + heat.string("gap_mode") + ", oven " +
          heat.string("oven") + "; H_water = " + format_g(heat.real("h_water"), 6) + ", H_air = " + format_g(heat.real("h_air"), 6) +
          ", H_oven = " + format_g(heat.real("h_oven"), 6) + " W/(m^2 K) (both faces), b = " +
          format_g(heat.real("thickness") * 1e3, 6) + " mm",
      "a prescribed region is a Dirichlet end (x = 0 bath, x = gap oven); beyond the samples the end values hold",
      "no heat transfer coefficient was fitted to any profile: every value comes from the deck"};
  if (!origin.empty()) notes.push_back("deck: " + origin);
  thermal::write_moving_fin_profile(out, f, sol,
                                    "computed by peritherm thermal-profile (steady pd_heat model, 1D limit); "
                                    "NOT measured data",
                                    notes);
  return out.str();
}

namespace {

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

int thermal_profile_body(Registry& reg, int argc, char** argv, const char* usage);

int thermal_profile_command(Registry& reg, int argc, char** argv) {
  const char* usage =
      "usage: peritherm thermal-profile [DECK] [--speed V] [--set key=value ...] [--dx D] [-o FILE]\n";
  try {
    return thermal_profile_body(reg, argc, argv, usage);
  } catch (const UsageError& e) {
    std::cerr << "error: " << e.what() << "\n" << usage;
    return 2;
  }
}

int thermal_profile_body(Registry& reg, int argc, char** argv, const char* usage) {
  std::string deck_path, out, speed_text, dx_text;
  std::vector<std::string> sets;
  for (int a = 1; a < argc; ++a) {
    const std::string s = argv[a];
    auto value = [&]() -> std::string {
      if (a + 1 >= argc) throw UsageError("thermal-profile: " + s + " needs a value");
      return argv[++a];
    };
    if (s == "-h" || s == "--help") {
      std::cout << usage
                << "  the steady temperature profile of the moving plate under pd_heat's model (its 1D limit),\n"
                   "  in the tabulated format (docs/thermal.md) so that 'thermal: {type: tabulated, files: [FILE]}'\n"
                   "  reads it; DECK: a deck with 'thermal: {type: pd_heat, ...}' (material and heat parameters),\n"
                   "  default: pd_heat's and the material's defaults; docs/heat.md\n"
                   "  --speed V   immersion speed with a unit, e.g. 0.2 mm/s (default: the deck's cold_front.speed)\n"
                   "  --set k=v   deck override, as for run\n"
                   "  --dx D      finite-difference spacing (default 5 um)\n"
                   "  -o FILE     output file (default: stdout)\n";
      return 0;
    }
    if (s == "--speed") speed_text = value();
    else if (s == "--set") sets.push_back(value());
    else if (s == "--dx") dx_text = value();
    else if (s == "-o" || s == "--output") out = value();
    else if (!s.empty() && s[0] == '-') throw UsageError("thermal-profile: unknown option " + s);
    else if (deck_path.empty()) deck_path = s;
    else throw UsageError("thermal-profile: more than one DECK");
  }
  Params heat;
  Material mat;
  double speed = 0;
  if (!deck_path.empty()) {
    Deck d = load_deck(deck_path, sets, reg);
    if (d.thermal.type != "pd_heat")
      throw InputError(d.thermal.params.mark("type"), "thermal.type",
                       "thermal-profile computes the steady field of pd_heat's model and needs a deck with "
                       "'thermal: {type: pd_heat, ...}', not '" + d.thermal.type + "'");
    heat = d.thermal.params;
    mat = material_from(d.material);
    speed = d.cold_front.optional_real("speed").value_or(0.0);
  } else {
    if (!sets.empty()) throw UsageError("thermal-profile: --set needs a DECK");
    Diagnostics diag;
    heat = pd_heat_schema().validate(YAML::Node(), "thermal", "<defaults>", diag);
    diag.raise_if_any();
  }
  auto quantity = [](const std::string& opt, const std::string& text, Dimension dim) {
    std::string why;
    auto v = parse_quantity(text, dim, &why);
    if (!v || !(*v > 0) || !std::isfinite(*v))
      throw UsageError("thermal-profile: " + opt + " '" + text + "': " + (why.empty() ? "must be positive" : why));
    return *v;
  };
  if (!speed_text.empty()) speed = quantity("--speed", speed_text, Dimension::Velocity);
  if (!(speed > 0))
    throw UsageError("thermal-profile: no speed (give --speed V, e.g. --speed 0.2mm/s, or cold_front.speed in the deck)");
  const double dx = dx_text.empty() ? 5e-6 : quantity("--dx", dx_text, Dimension::Length);
  const std::string text = steady_profile_text(heat, mat, speed, dx, deck_path);
  if (out.empty()) {
    std::cout << text;
  } else {
    std::ofstream f(out);
    if (!f || !(f << text) || !(f.flush()))
      throw RunError("thermal-profile: cannot write " + out);
    std::cerr << "wrote " << out << " (v = " << format_g(speed * 1e3, 6) << " mm/s)\n";
  }
  return 0;
}

}  // namespace

void register_thermal_profile_command(Registry& reg) {
  reg.add_command("thermal-profile",
                  "thermal-profile [DECK] [--speed V] [-o FILE]  steady moving-plate profile of pd_heat's model "
                  "(tabulated format)",
                  [&reg](int argc, char** argv) { return thermal_profile_command(reg, argc, argv); });
}

}  // namespace peritherm::plugins
