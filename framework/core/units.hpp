#pragma once
// Quantities in decks: a plain number is SI (in the parameter's canonical
// unit), or "<number> <unit>" with a unit from the table below, converted
// once while parsing. The table is documented in docs/decks.md.
#include <optional>
#include <string>
#include <vector>

namespace peritherm {

// Physical dimension of a parameter. The canonical unit is what values are
// stored in and what a plain number means.
enum class Dimension {
  None,            // dimensionless
  Length,          // m
  Pressure,        // Pa
  EnergyPerArea,   // J/m^2
  Temperature,     // K (absolute; degC adds 273.15)
  TemperatureDiff, // K (difference; degC is the same size, no offset)
  InvTemperature,  // 1/K
  Velocity,        // m/s
  Time,            // s
  Density,         // kg/m^3
  Conductivity,    // W/(m K)
  HeatCapacity,    // J/(kg K)
  HeatTransfer,    // W/(m^2 K)
  Diffusivity,     // m^2/s
  Angle,           // deg (canonical is degrees, as in the paper)
};

const char* canonical_unit(Dimension d);
const char* dimension_name(Dimension d);

struct UnitEntry {
  const char* name;
  Dimension dim;
  double scale;   // value_SI = value * scale + offset
  double offset;
};
const std::vector<UnitEntry>& unit_table();

// Parse "0.4 mm", "72GPa", "1e-5", "141 degC" for dimension d. On failure
// returns nullopt and sets *why.
std::optional<double> parse_quantity(const std::string& text, Dimension d, std::string* why);

}  // namespace peritherm
