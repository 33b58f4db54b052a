// 1D building blocks of the thermal fields: Eq. A1, the local cubic, Eq. 15,
// profile files and the moving-fin model. See docs/thermal.md.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "core/format.hpp"
#include "core/units.hpp"
#include "thermal_fields.hpp"

#ifndef PERITHERM_DATA_DIR_DEFAULT
#define PERITHERM_DATA_DIR_DEFAULT ""
#endif

namespace peritherm::plugins::thermal {

// Eq. A1 (Appendix A1). Branches: bath plateau, bath transition, gap/oven
// transition (continuous form, see the header), oven plateau. Values at the
// branch points: x = -H -> T0, x = 0 -> T0 + T_gap/2, x = H -> T0 + T_gap.
double analytical_profile(const AnalyticalParams& a, double x) {
  const double den = 1.0 - std::exp(-a.H / a.L_D);
  if (x <= -a.H) return a.T0;
  if (x <= 0.0) return a.T0 + 0.5 * a.T_gap * (1.0 - (1.0 - std::exp(x / a.L_D)) / den);
  if (x <= a.H) return a.T0 + 0.5 * a.T_gap * (1.0 + (1.0 - std::exp(-x / a.L_D)) / den);
  return a.T0 + a.T_gap;
}

double local_cubic(const std::vector<double>& xs, const std::vector<double>& Ts, double x) {
  const std::size_t n = xs.size();
  if (n == 0) return 0.0;
  if (x <= xs.front()) return Ts.front();
  if (x >= xs.back()) return Ts.back();
  if (n < 4) {  // not reachable from read_profile_file (>= 4 samples); linear fallback
    std::size_t k = std::upper_bound(xs.begin(), xs.end(), x) - xs.begin() - 1;
    const double t = (x - xs[k]) / (xs[k + 1] - xs[k]);
    return Ts[k] + t * (Ts[k + 1] - Ts[k]);
  }
  // xs[k] <= x < xs[k+1]; points k-1, k, k+1, k+2 (shifted inside near the ends)
  const std::ptrdiff_t k = std::upper_bound(xs.begin(), xs.end(), x) - xs.begin() - 1;
  const std::ptrdiff_t s = std::clamp<std::ptrdiff_t>(k - 1, 0, static_cast<std::ptrdiff_t>(n) - 4);
  double sum = 0.0;
  for (int a = 0; a < 4; ++a) {
    double num = 1.0, den = 1.0;
    for (int b = 0; b < 4; ++b) {
      if (b == a) continue;
      num *= x - xs[s + b];
      den *= xs[s + a] - xs[s + b];
    }
    sum += Ts[s + a] * (num / den);
  }
  return sum;
}

double eq15_blend(double T1, double v1, double T2, double v2, double v) {
  // Eq. 15
  return (T1 * std::log(v2 / v) + T2 * std::log(v / v1)) / std::log(v2 / v1);
}

// --- files ----------------------------------------------------------------------
namespace {

std::string num(double v) { return format_g(v, 10); }

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

}  // namespace

std::string default_data_dir() {
  if (const char* env = std::getenv("PERITHERM_DATA_DIR"); env && *env) return env;
  return PERITHERM_DATA_DIR_DEFAULT;
}

std::string resolve_data_file(const std::string& name, const std::string& deck_dir,
                              std::vector<std::string>* tried) {
  namespace fs = std::filesystem;
  std::vector<std::string> cands;
  if (fs::path(name).is_absolute()) {
    cands.push_back(name);
  } else {
    cands.push_back((fs::path(deck_dir.empty() ? "." : deck_dir) / name).string());
    if (const char* env = std::getenv("PERITHERM_DATA_DIR"); env && *env)
      cands.push_back((fs::path(env) / name).string());
    if (std::string(PERITHERM_DATA_DIR_DEFAULT).size())
      cands.push_back((fs::path(PERITHERM_DATA_DIR_DEFAULT) / name).string());
  }
  for (const auto& c : cands) {
    std::error_code ec;
    if (fs::is_regular_file(c, ec)) return c;
  }
  if (tried) *tried = cands;
  return "";
}

ProfileTable read_profile_file(const std::string& resolved, const std::string& display,
                               const std::string& path) {
  auto fail = [&](int line, int col, const std::string& msg) {
    throw InputError(SourceMark{display, line, col}, path, msg);
  };
  std::ifstream in(resolved);
  if (!in) fail(-1, -1, "cannot open profile file '" + resolved + "'");

  ProfileTable t;
  t.file = resolved;
  std::string x_unit, T_unit, speed_text;
  int speed_line = -1;
  double xs = 1.0, Toff = 0.0;
  bool units_done = false;
  std::string line;
  int ln = 0, last_data_line = 0;
  while (std::getline(in, line)) {
    ++ln;
    std::string s = trim(line);
    if (s.empty()) continue;
    if (s[0] == '#') {
      std::string body = trim(s.substr(1));
      t.header.push_back(body);
      const auto colon = body.find(':');
      if (colon == std::string::npos) continue;  // free comment
      const std::string key = trim(body.substr(0, colon));
      const std::string val = trim(body.substr(colon + 1));
      const int vcol = static_cast<int>(line.find(val.empty() ? ":" : val)) + 1;
      if (key == "source") {
        t.source = val;
      } else if (key == "kind") {
        if (val != "computed" && val != "measured")
          fail(ln, vcol, "unknown kind '" + val + "' (expected computed or measured)");
        t.kind = val;
      } else if (key == "x_unit") {
        if (val == "m") xs = 1.0;
        else if (val == "mm") xs = 1e-3;
        else fail(ln, vcol, "unknown x_unit '" + val + "' (expected m or mm)");
        x_unit = val;
      } else if (key == "T_unit") {
        if (val == "K") Toff = 0.0;
        else if (val == "degC") Toff = 273.15;
        else fail(ln, vcol, "unknown T_unit '" + val + "' (expected K or degC)");
        T_unit = val;
      } else if (key == "speed") {
        std::string why;
        auto v = parse_quantity(val, Dimension::Velocity, &why);
        if (!v) fail(ln, vcol, "bad speed '" + val + "': " + why + " (write e.g. 0.3 mm/s)");
        if (!(*v > 0) || !std::isfinite(*v)) fail(ln, vcol, "speed must be positive, got '" + val + "'");
        t.speed = *v;
        speed_text = val;
        speed_line = ln;
      }
      continue;  // other "key: value" comments are kept in header only
    }
    // a data line: x T (whitespace or comma separated; '#' starts a comment)
    if (!units_done) {
      if (x_unit.empty()) fail(ln, 1, "data before the header line '# x_unit: m|mm'");
      if (T_unit.empty()) fail(ln, 1, "data before the header line '# T_unit: K|degC'");
      if (speed_line < 0) fail(ln, 1, "data before the header line '# speed: <value> <unit>' (e.g. 0.3 mm/s)");
      if (t.source.empty()) fail(ln, 1, "data before the header line '# source: ...' (where the numbers come from)");
      if (t.kind.empty()) fail(ln, 1, "data before the header line '# kind: computed|measured'");
      units_done = true;
    }
    if (auto h = s.find('#'); h != std::string::npos) s = trim(s.substr(0, h));
    std::replace(s.begin(), s.end(), ',', ' ');
    std::istringstream ss(s);
    std::vector<std::string> tok;
    for (std::string w; ss >> w;) tok.push_back(w);
    if (tok.size() != 2)
      fail(ln, 1, "expected two columns 'x T', got " + std::to_string(tok.size()));
    double val[2];
    for (int c = 0; c < 2; ++c) {
      const char* b = tok[c].c_str();
      char* e = nullptr;
      errno = 0;
      val[c] = std::strtod(b, &e);
      const int col = static_cast<int>(line.find(tok[c])) + 1;
      if (e == b || *e != '\0') fail(ln, col, "'" + tok[c] + "' is not a number");
      if (!std::isfinite(val[c]))
        fail(ln, col, std::string(c == 0 ? "x" : "T") + " = '" + tok[c] + "' is not a finite number");
    }
    const double x = val[0] * xs, T = val[1] + Toff;
    if (T <= 0) fail(ln, static_cast<int>(line.find(tok[1])) + 1,
                     "T = " + tok[1] + " " + T_unit + " is not above absolute zero");
    if (!t.x.empty() && !(x > t.x.back()))
      fail(ln, 1, "x = " + tok[0] + " " + x_unit + " does not increase (previous x = " +
                      num(t.x.back() / xs) + " " + x_unit +
                      "): samples must be sorted by strictly increasing x");
    t.x.push_back(x);
    t.T.push_back(T);
    last_data_line = ln;
  }
  if (!units_done) {
    if (x_unit.empty()) fail(std::max(ln, 1), 1, "missing header line '# x_unit: m|mm'");
    if (T_unit.empty()) fail(std::max(ln, 1), 1, "missing header line '# T_unit: K|degC'");
    if (speed_line < 0) fail(std::max(ln, 1), 1, "missing header line '# speed: <value> <unit>'");
    if (t.source.empty()) fail(std::max(ln, 1), 1, "missing header line '# source: ...'");
    if (t.kind.empty()) fail(std::max(ln, 1), 1, "missing header line '# kind: computed|measured'");
  }
  if (t.x.size() < 4)
    fail(std::max(last_data_line, std::max(ln, 1)), 1,
         "only " + std::to_string(t.x.size()) +
             " samples; the local cubic needs at least four (x T lines)");
  (void)speed_text;
  return t;
}

// --- moving fin ------------------------------------------------------------------
double MovingFinParams::beta(double x) const {
  const double rho_c = conductivity / diffusivity;  // J/(m^3 K)
  const double hc = x < 0 ? h_water : (x < gap ? h_air : h_oven);
  return 2.0 * hc / (rho_c * thickness);
}

double MovingFinParams::T_env(double x) const {
  if (x < 0) return T_bath;
  if (x < gap) return T_air >= 0 ? T_air : 0.5 * (T_bath + T_oven);
  return T_oven;
}

MovingFinSolution solve_moving_fin(const MovingFinParams& p) {
  const long n = std::lround((p.x_max - p.x_min) / p.dx);
  PERITHERM_VERIFY(n >= 4 && n < 100000000, "moving-fin grid size");
  const double h = (p.x_max - p.x_min) / n;
  MovingFinSolution sol;
  sol.x.resize(n + 1);
  sol.T.resize(n + 1);
  for (long i = 0; i <= n; ++i) sol.x[i] = p.x_min + h * i;
  // Interior rows: D (T[i-1] - 2T[i] + T[i+1])/h^2 + v (T[i+1] - T[i-1])/(2h) - b_i T[i] = -b_i Te_i
  const long m = n - 1;  // unknowns 1..n-1
  std::vector<double> lo(m), di(m), up(m), rhs(m);
  const double D = p.diffusivity, v = p.speed;
  if (!(D > 0) || !(v >= 0) || !(v * h < 2 * D))
    throw RunError("moving-fin model: need D > 0, v >= 0 and cell Peclet number v dx / (2 D) < 1 (got D = " +
                   num(D) + " m^2/s, v = " + num(v) + " m/s, dx = " + num(h) + " m); refine dx");
  for (long k = 0; k < m; ++k) {
    const double x = sol.x[k + 1];
    const double b = p.beta(x);
    lo[k] = D / (h * h) - v / (2 * h);
    up[k] = D / (h * h) + v / (2 * h);
    di[k] = -2 * D / (h * h) - b;
    rhs[k] = -b * p.T_env(x);
  }
  rhs[0] -= lo[0] * p.T_bath;
  rhs[m - 1] -= up[m - 1] * p.T_oven;
  // Thomas algorithm (diagonally dominant: |di| >= |lo| + |up| when v h < 2 D)
  for (long k = 1; k < m; ++k) {
    const double w = lo[k] / di[k - 1];
    di[k] -= w * up[k - 1];
    rhs[k] -= w * rhs[k - 1];
  }
  sol.T[0] = p.T_bath;
  sol.T[n] = p.T_oven;
  sol.T[m] = rhs[m - 1] / di[m - 1];
  for (long k = m - 2; k >= 0; --k) sol.T[k + 1] = (rhs[k] - up[k] * sol.T[k + 2]) / di[k];
  return sol;
}

// Output sampling of a moving-fin profile: 0.05 mm from 3 mm into the bath to
// 10 mm past the gap, 0.5 mm elsewhere, within [x_min, x_max].
std::vector<double> moving_fin_sample_points(const MovingFinParams& p) {
  std::vector<double> xs;
  const double lo = p.x_min - 1e-12, hi = p.x_max + 1e-12;
  auto add = [&](double x) {
    if (x >= lo && x <= hi) xs.push_back(x);
  };
  const double fine_lo = -3e-3, fine_hi = p.gap + 10e-3;
  for (double x = p.x_min; x < fine_lo - 1e-12; x += 0.5e-3) add(x);
  for (long k = 0;; ++k) {
    const double x = fine_lo + 0.05e-3 * k;
    if (x > fine_hi + 1e-12) break;
    add(x);
  }
  for (double x = fine_hi + 0.5e-3; x <= p.x_max + 1e-12; x += 0.5e-3) add(x);
  if (xs.empty() || xs.front() > p.x_min + 1e-9) xs.insert(xs.begin(), p.x_min);
  if (xs.back() < p.x_max - 1e-9) xs.push_back(p.x_max);
  return xs;
}

void write_moving_fin_profile(std::ostream& f, const MovingFinParams& p, const MovingFinSolution& sol,
                              const std::string& source, const std::vector<std::string>& notes) {
  auto g = [](double v) {
    std::ostringstream o;
    o.precision(6);
    o << v;
    return o.str();
  };
  const double vmm = p.speed * 1e3;
  const double Tair = p.T_env(0.5 * p.gap);
  f << "# source: " << source << "\n"
    << "# kind: computed\n"
    << "# speed: " << g(vmm) << " mm/s\n"
    << "# x_unit: mm\n"
    << "# T_unit: degC\n"
    << "# model: D T'' + v T' - beta(x) (T - T_env(x)) = 0 in the front frame, beta = 2 h_c / (rho c_p e)\n"
    << "# regions: bath x < 0 (water), gap 0 <= x < h (air), oven x >= h (oven air); docs/thermal.md\n";
  for (const auto& n : notes) f << "# " << n << "\n";
  f << "# parameter diffusivity D = " << g(p.diffusivity * 1e6) << " mm^2/s\n"
    << "# parameter conductivity k = " << g(p.conductivity) << " W/(m K)  (rho c_p = k / D = "
    << g(p.conductivity / p.diffusivity) << " J/(m^3 K))\n"
    << "# parameter thickness e = " << g(p.thickness * 1e3) << " mm\n"
    << "# parameter h_water = " << g(p.h_water) << " W/(m^2 K), beta = " << g(p.beta(-1)) << " 1/s\n"
    << "# parameter h_air = " << g(p.h_air) << " W/(m^2 K), beta = " << g(p.beta(0.5 * p.gap)) << " 1/s\n"
    << "# parameter h_oven = " << g(p.h_oven) << " W/(m^2 K), beta = " << g(p.beta(p.gap + 1)) << " 1/s\n"
    << "# parameter T_bath = " << g(p.T_bath - 273.15) << " degC, T_air = " << g(Tair - 273.15)
    << " degC, T_oven = " << g(p.T_oven - 273.15) << " degC\n"
    << "# parameter gap h = " << g(p.gap * 1e3) << " mm\n"
    << "# parameter domain = [" << g(p.x_min * 1e3) << ", " << g(p.x_max * 1e3)
    << "] mm with T(x_min) = T_bath, T(x_max) = T_oven; FD spacing " << g(p.dx * 1e3) << " mm\n"
    << "# columns x T\n";
  const double hfd = sol.x[1] - sol.x[0];
  const long last = static_cast<long>(sol.x.size()) - 1;
  for (double x : moving_fin_sample_points(p)) {
    const long i = std::clamp<long>(std::lround((x - p.x_min) / hfd), 0, last);
    char line[64];
    std::snprintf(line, sizeof line, "%.3f %.4f\n", x * 1e3, sol.T[i] - 273.15);
    f << line;
  }
}

}  // namespace peritherm::plugins::thermal
