#pragma once
// Thermal field plugins of Peritherm (docs/thermal.md):
//   analytical  Eq. A1 (Appendix A1), continuous form
//   tabulated   profiles T(x) read from files (data/thermal/*.dat), Eq. 15 between speeds,
//               local cubic between samples (Sect. 3)
//   uniform     T constant
//   ramp        T = T_a + gradient * (coordinate - origin), in x or y
// plus the 1D moving-fin model that generates the shipped profiles
// (data/thermal/generator/make_profiles).
//
// The 1D building blocks (analytical_profile, local_cubic, eq15_blend,
// read_profile_file, solve_moving_fin) are public so tests, tools and other
// plugins (the heat module's verification) can use them directly.
#include <ostream>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace peritherm {
class Registry;
}

namespace peritherm::plugins {

void register_thermal_fields(Registry& reg);

namespace thermal {

// --- Eq. A1 ----------------------------------------------------------------
// x: local coordinate, origin at the water-gap interface, x < 0 in the bath.
// T0: bath temperature (K), T_gap: oven minus bath (K), H, L_D (m).
// The 0 < x <= H branch uses the continuous form
//   T0 + T_gap/2 (1 + (1 - exp(-x/L_D)) / (1 - exp(-H/L_D)))
// (the printed branch has 1 - (...), which falls back to T0 at x = H).
struct AnalyticalParams {
  double T0 = 293.15, T_gap = 135.0, H = 0.010, L_D = 0.001;
};
double analytical_profile(const AnalyticalParams& a, double x);

// --- local cubic (Sect. 3) ----------------------------------------------------
// The cubic through the two samples left and the two right of x (Lagrange form on
// 4 points; near the ends the 4 nearest samples). Outside [xs.front(), xs.back()]
// the end values. xs strictly increasing, at least 4 samples.
double local_cubic(const std::vector<double>& xs, const std::vector<double>& Ts, double x);

// --- Eq. 15 -----------------------------------------------------------------
// T_v = (T1 ln(v2/v) + T2 ln(v/v1)) / ln(v2/v1), v1 < v2.
double eq15_blend(double T1, double v1, double T2, double v2, double v);

// --- profile files -------------------------------------------------------------
struct ProfileTable {
  std::string file;      // as resolved
  std::string source;    // header "source:"
  std::string kind;      // "computed" or "measured"
  double speed = 0;      // m/s
  std::vector<double> x; // m, strictly increasing
  std::vector<double> T; // K
  std::vector<std::string> header;  // every header line, without the leading '#'
  double at(double xl) const { return local_cubic(x, T, xl); }
};
// Reads a profile file (format in docs/thermal.md). Every problem throws an
// InputError whose SourceMark is {display_name, line, column}; `path` is the
// deck key path given to the diagnostic (e.g. "thermal.files").
ProfileTable read_profile_file(const std::string& resolved, const std::string& display_name,
                               const std::string& path);

// Where a profile file named in a deck is looked for, in order: as given when
// absolute; relative to the deck directory; relative to $PERITHERM_DATA_DIR;
// relative to the source tree's data/ (compiled in). Returns the first that
// exists, or "" (and the list tried in *tried).
std::string resolve_data_file(const std::string& name, const std::string& deck_dir,
                              std::vector<std::string>* tried);
std::string default_data_dir();

// --- 1D moving-fin model (data/thermal/generator/make_profiles) ---------------------------
// Steady profile in the front frame (plate moving towards -x at speed v):
//   D T'' + v T' - beta(x) (T - T_env(x)) = 0,
// beta = 2 h_c / (rho c_p e) (both faces exchange with the surroundings).
// Regions: bath x < 0 (water, T_bath), gap 0 <= x < gap (air, T_air), oven x >= gap
// (oven air, T_oven). Far-field Dirichlet: T(x_min) = T_bath, T(x_max) = T_oven.
// Finite differences (central, second order) on a uniform grid, tridiagonal solve.
struct MovingFinParams {
  double speed = 0.3e-3;          // v (m/s)
  double diffusivity = 0.5e-6;    // D = k / (rho c_p) (m^2/s)
  double conductivity = 1.0;      // k (W/(m K)), for rho c_p = k / D
  double thickness = 0.15e-3;     // e (m)
  double h_water = 1000;          // W/(m^2 K), bath
  double h_air = 10;              // W/(m^2 K), gap
  double h_oven = 10;             // W/(m^2 K), oven
  double T_bath = 293.15;         // K
  double T_oven = 428.15;         // K
  double T_air = -1;              // K; < 0: mean of bath and oven
  double gap = 5e-3;              // h (m), Table 1
  double x_min = -20e-3, x_max = 40e-3;  // domain (m)
  double dx = 5e-6;               // FD spacing (m)
  double beta(double x) const;    // 1/s
  double T_env(double x) const;   // K
};
struct MovingFinSolution {
  std::vector<double> x, T;
};
MovingFinSolution solve_moving_fin(const MovingFinParams& p);
// Writes a solution in the tabulated format (docs/thermal.md, "File format"):
// header (source, kind: computed, speed, units, model, `notes` as comment lines,
// every parameter), then x (mm) T (degC) at moving_fin_sample_points(p).
std::vector<double> moving_fin_sample_points(const MovingFinParams& p);
void write_moving_fin_profile(std::ostream& out, const MovingFinParams& p, const MovingFinSolution& sol,
                              const std::string& source, const std::vector<std::string>& notes = {});

}  // namespace thermal
}  // namespace peritherm::plugins
