#pragma once
// Shared set-up for the pd_heat verification tests: a grid, stencil,
// material and cold front that live as long as the PdHeat built on them.
#include <yaml-cpp/yaml.h>

#include <functional>
#include <memory>
#include <string>

#include "core/error.hpp"
#include "core/log.hpp"
#include "core/schema.hpp"
#include "grid/grid.hpp"
#include "pd_heat.hpp"
#include "run/material.hpp"
#include "run/plugin.hpp"

namespace pd_heat_test {
using namespace peritherm;
using peritherm::plugins::PdHeat;

inline Params heat_params(const std::string& yaml) {
  Diagnostics d;
  Params p = plugins::pd_heat_schema().validate(YAML::Load(yaml.empty() ? std::string("{}") : yaml), "thermal",
                                                "test", d);
  d.raise_if_any();
  return p;
}

// A plate [x0, x0 + length] x [-width/2, width/2] with horizon delta and m.
struct HeatCase {
  Grid grid;
  Stencil stencil;
  Material mat;
  ColdFront front;
  Log log{Log::Quiet};
  std::unique_ptr<PdHeat> heat;

  // The mechanical bond state the field sees (Setup::bonds; two-way coupling reads it).
  BondState bonds;

  // `cut` (optional) breaks bonds of `bonds` before the field is built (a prescribed crack).
  HeatCase(double length, double width, double x0, double delta, int m, const std::string& yaml,
           double speed = 1e-3, double front_start = 0.0, double increment = 1e-5,
           const std::function<void(HeatCase&)>& cut = {}) {
    stencil = Stencil::build(delta, m);
    grid = Grid::rectangle(length, width, stencil.dx, x0, -0.5 * width);
    bonds = BondState(grid, stencil);
    if (cut) cut(*this);
    front.start = front_start;
    front.increment = increment;
    front.speed = speed;
    Setup s{grid, stencil, mat, front, "", log};
    s.bonds = &bonds;
    heat = std::make_unique<PdHeat>(heat_params(yaml), s);
  }
  HeatCase(const HeatCase&) = delete;
  double diffusivity() const { return mat.conductivity / (mat.density * mat.heat_capacity); }
};

}  // namespace pd_heat_test
