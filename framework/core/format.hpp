#pragma once
// A number as text with `digits` significant digits, printf's %g (what an ostream
// with precision(digits) writes): the one formatter behind the summaries, the
// output files' attributes, the profile files and the analysis' YAML values.
#include <cstdio>
#include <string>

namespace peritherm {

inline std::string format_g(double v, int digits) {
  char b[48];
  std::snprintf(b, sizeof b, "%.*g", digits, v);
  return b;
}

}  // namespace peritherm
