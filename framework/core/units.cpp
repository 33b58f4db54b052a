#include "core/units.hpp"

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>

namespace peritherm {

const char* canonical_unit(Dimension d) {
  switch (d) {
    case Dimension::None: return "";
    case Dimension::Length: return "m";
    case Dimension::Pressure: return "Pa";
    case Dimension::EnergyPerArea: return "J/m^2";
    case Dimension::Temperature: return "K";
    case Dimension::TemperatureDiff: return "K";
    case Dimension::InvTemperature: return "1/K";
    case Dimension::Velocity: return "m/s";
    case Dimension::Time: return "s";
    case Dimension::Density: return "kg/m^3";
    case Dimension::Conductivity: return "W/(m K)";
    case Dimension::HeatCapacity: return "J/(kg K)";
    case Dimension::HeatTransfer: return "W/(m^2 K)";
    case Dimension::Diffusivity: return "m^2/s";
    case Dimension::Angle: return "deg";
  }
  return "";
}

const char* dimension_name(Dimension d) {
  switch (d) {
    case Dimension::None: return "dimensionless";
    case Dimension::Length: return "length";
    case Dimension::Pressure: return "pressure";
    case Dimension::EnergyPerArea: return "energy per area";
    case Dimension::Temperature: return "temperature";
    case Dimension::TemperatureDiff: return "temperature difference";
    case Dimension::InvTemperature: return "inverse temperature";
    case Dimension::Velocity: return "velocity";
    case Dimension::Time: return "time";
    case Dimension::Density: return "density";
    case Dimension::Conductivity: return "thermal conductivity";
    case Dimension::HeatCapacity: return "specific heat capacity";
    case Dimension::HeatTransfer: return "heat transfer coefficient";
    case Dimension::Diffusivity: return "diffusivity";
    case Dimension::Angle: return "angle";
  }
  return "";
}

const std::vector<UnitEntry>& unit_table() {
  using D = Dimension;
  static const std::vector<UnitEntry> t = {
      {"m", D::Length, 1.0, 0},          {"cm", D::Length, 1e-2, 0},
      {"mm", D::Length, 1e-3, 0},        {"um", D::Length, 1e-6, 0},
      {"Pa", D::Pressure, 1.0, 0},       {"kPa", D::Pressure, 1e3, 0},
      {"MPa", D::Pressure, 1e6, 0},      {"GPa", D::Pressure, 1e9, 0},
      {"J/m^2", D::EnergyPerArea, 1, 0}, {"N/m", D::EnergyPerArea, 1, 0},
      {"K", D::Temperature, 1, 0},       {"degC", D::Temperature, 1, 273.15},
      {"K", D::TemperatureDiff, 1, 0},   {"degC", D::TemperatureDiff, 1, 0},
      {"1/K", D::InvTemperature, 1, 0},  {"1/degC", D::InvTemperature, 1, 0},
      {"m/s", D::Velocity, 1, 0},        {"mm/s", D::Velocity, 1e-3, 0},
      {"um/s", D::Velocity, 1e-6, 0},    {"s", D::Time, 1, 0},
      {"ms", D::Time, 1e-3, 0},          {"min", D::Time, 60, 0},
      {"h", D::Time, 3600, 0},           {"kg/m^3", D::Density, 1, 0},
      {"g/cm^3", D::Density, 1e3, 0},    {"W/(m K)", D::Conductivity, 1, 0},
      {"W/m/K", D::Conductivity, 1, 0},  {"J/(kg K)", D::HeatCapacity, 1, 0},
      {"J/kg/K", D::HeatCapacity, 1, 0}, {"W/(m^2 K)", D::HeatTransfer, 1, 0},
      {"W/m^2/K", D::HeatTransfer, 1, 0},{"m^2/s", D::Diffusivity, 1, 0},
      {"mm^2/s", D::Diffusivity, 1e-6, 0},{"deg", D::Angle, 1, 0},
      {"rad", D::Angle, 180.0 / M_PI, 0},
  };
  return t;
}

std::optional<double> parse_quantity(const std::string& text, Dimension d, std::string* why) {
  std::size_t b = 0, e = text.size();
  while (b < e && std::isspace(static_cast<unsigned char>(text[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(text[e - 1]))) --e;
  if (b == e) {
    if (why) *why = "empty value";
    return std::nullopt;
  }
  const char* first = text.data() + b;
  const char* last = text.data() + e;
  double v = 0;
  auto res = std::from_chars(first, last, v);
  if (res.ec != std::errc()) {
    if (why) *why = "'" + text + "' is not a number";
    return std::nullopt;
  }
  if (!std::isfinite(v)) {
    if (why) *why = "'" + text + "' is not finite";
    return std::nullopt;
  }
  std::string unit(res.ptr, last);
  std::size_t ub = 0;
  while (ub < unit.size() && std::isspace(static_cast<unsigned char>(unit[ub]))) ++ub;
  unit = unit.substr(ub);
  if (unit.empty()) return v;
  std::string known;
  for (const auto& u : unit_table()) {
    if (u.dim != d) continue;
    if (unit == u.name) return v * u.scale + u.offset;
    known += std::string(known.empty() ? "" : ", ") + u.name;
  }
  if (why) {
    if (d == Dimension::None)
      *why = "unit '" + unit + "' given for a dimensionless value";
    else
      *why = "unknown unit '" + unit + "' for a " + dimension_name(d) + " (known: " + known + ")";
  }
  return std::nullopt;
}

}  // namespace peritherm
