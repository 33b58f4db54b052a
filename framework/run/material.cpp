#include "run/material.hpp"

#include "core/schema.hpp"

namespace peritherm {

Schema material_schema() {
  Schema fe("fracture_energy", "fracture energy G0: constant, or G0(T) of Eq. A2");
  fe.add_choice("model", "constant", {"constant", "temperature_dependent"},
                "constant G0, or Eq. A2 G0_min + (G0_max - G0_min) exp(-beta (T - T0))");
  fe.add_real("G0", 3.8, Dimension::EnergyPerArea, "G0 of the constant model (Table 1: 3.8 at 30 degC)").positive();
  fe.add_real("G0_max", 3.8, Dimension::EnergyPerArea, "Eq. A2: G0 at T0").positive();
  fe.add_real("G0_min", 1.6, Dimension::EnergyPerArea, "Eq. A2: high-temperature limit").positive();
  fe.add_real("beta", 1.0 / 14.0, Dimension::InvTemperature, "Eq. A2 fitting parameter").positive();
  fe.add_real("T0", 303.15, Dimension::Temperature, "Eq. A2 lower temperature limit (30 degC)").positive();
  fe.add_choice("below_T0", "clamp", {"clamp", "extrapolate"},
                "Eq. A2 below T0: clamp (G0 = G0_max, the fit's range ends at T0) or extrapolate "
                "(the formula as printed: G0 > G0_max in the cold bath)");

  Schema s("material", "material properties (Table 1; soda-lime glass by default)");
  s.add_real("youngs_modulus", 72e9, Dimension::Pressure, "Young's modulus E (Table 1)").positive();
  s.add_real("density", 2440, Dimension::Density, "mass density rho (Table 1)").positive();
  s.add_real("thermal_expansion", 9e-6, Dimension::InvTemperature,
             "linear thermal expansion alpha_T (not in Table 1; soda-lime ~9e-6)")
      .range(0, 1e-3);
  s.add_optional_real("reference_temperature", Dimension::Temperature,
                      "stress-free temperature; default: the thermal field's (oven) temperature")
      .positive();
  s.add_real("conductivity", 1.0, Dimension::Conductivity, "thermal conductivity (heat module)").positive();
  s.add_real("heat_capacity", 840, Dimension::HeatCapacity, "specific heat capacity (heat module)").positive();
  s.add_choice("eq10_modulus", "youngs", {"youngs", "bulk_2d"},
               "k in Eq. 10: youngs (k = E, makes the fracture energy exactly G0 with Eq. 8) or "
               "bulk_2d (k = 3E/4, the 2D bulk modulus: 4/3 G0)");
  s.add_section("fracture_energy", fe, "fracture energy model");
  return s;
}

Material material_from(const Params& p) {
  Material m;
  m.youngs_modulus = p.real("youngs_modulus");
  m.density = p.real("density");
  m.thermal_expansion = p.real("thermal_expansion");
  m.reference_temperature = p.optional_real("reference_temperature");
  m.conductivity = p.real("conductivity");
  m.heat_capacity = p.real("heat_capacity");
  m.eq10_bulk_2d = p.string("eq10_modulus") == "bulk_2d";
  const Params& fe = p.section("fracture_energy");
  m.fracture_energy.temperature_dependent = fe.string("model") == "temperature_dependent";
  m.fracture_energy.G0 = fe.real("G0");
  m.fracture_energy.G0_max = fe.real("G0_max");
  m.fracture_energy.G0_min = fe.real("G0_min");
  m.fracture_energy.beta = fe.real("beta");
  m.fracture_energy.T0 = fe.real("T0");
  m.fracture_energy.clamp_below_T0 = fe.string("below_T0") == "clamp";
  if (m.fracture_energy.G0_min > m.fracture_energy.G0_max)
    fe.error("G0_min", "G0_min must not exceed G0_max");
  return m;
}

}  // namespace peritherm
