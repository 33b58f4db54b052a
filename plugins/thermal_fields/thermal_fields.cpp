// Thermal field plugins: analytical (Eq. A1), tabulated (Eq. 15 + local cubic),
// uniform, ramp. See docs/thermal.md.
#include "thermal_fields.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>

#include "core/registry.hpp"
#include "core/schema.hpp"
#include "run/plugin.hpp"

namespace peritherm::plugins {
namespace {

using namespace thermal;

std::string fmt(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

// A field that depends on x only: the 1D profile is evaluated once per grid
// column i and copied into every row (the cost per step is nx profile
// evaluations plus one pass of stores over N nodes; serial: the fill is memory
// bound, ~0.2 ms for 405k nodes, and OpenMP only added barrier noise on a busy host).
class ColumnField : public ThermalField {
 public:
  ColumnField(const Setup& s, bool moving) : grid_(s.grid), moving_(moving), col_(s.grid.nx) {}

  void evaluate(const StepInfo& step, std::span<double> T) override {
    PERITHERM_VERIFY(T.size() == grid_.size(), "temperature array size");
    const double shift = moving_ ? step.front : 0.0;
    for (int i = 0; i < grid_.nx; ++i) col_[i] = profile(grid_.x(i) - shift);
    const std::size_t nx = static_cast<std::size_t>(grid_.nx);
    // every row the same column values: the rows' copies on the threads above 50,000 nodes (3.2 MB a
    // step at 405,000 nodes; the same bytes)
    const int ny = grid_.ny;
#pragma omp parallel for schedule(static) if (static_cast<long>(grid_.size()) > 50000)
    for (int j = 0; j < ny; ++j) std::memcpy(T.data() + j * nx, col_.data(), nx * sizeof(double));
  }
  // Temperature at local coordinate xl (x - x_front for moving fields, X otherwise).
  virtual double profile(double xl) const = 0;

 protected:
  Grid grid_;
  bool moving_;
  std::vector<double> col_;
};

// --- analytical ---------------------------------------------------------------
class Analytical final : public ColumnField {
 public:
  Analytical(const Params& p, const Setup& s) : ColumnField(s, true) {
    a_.T0 = p.real("T0");
    a_.T_gap = p.real("T_gap");
    a_.H = p.real("H");
    a_.L_D = p.real("L_D");
  }
  double profile(double xl) const override { return analytical_profile(a_, xl); }
  double default_reference_temperature() const override { return a_.T0 + a_.T_gap; }

 private:
  AnalyticalParams a_;
};

// --- tabulated ----------------------------------------------------------------
class Tabulated final : public ColumnField {
 public:
  Tabulated(const Params& p, const Setup& s) : ColumnField(s, true) {
    const auto& files = p.strings("files");
    if (files.empty()) p.error("files", "give at least one profile file");
    for (std::size_t k = 0; k < files.size(); ++k) {
      std::vector<std::string> tried;
      const std::string path = resolve_data_file(files[k], s.deck_dir, &tried);
      if (path.empty()) {
        std::string msg = "profile file '" + files[k] + "' not found; looked for:";
        for (const auto& t : tried) msg += " " + t;
        msg += " (relative names are looked up beside the deck, then in $PERITHERM_DATA_DIR, then in the source tree's data/)";
        p.error("files", msg);
      }
      tables_.push_back(read_profile_file(path, path, p.path("files")));
    }
    std::sort(tables_.begin(), tables_.end(),
              [](const ProfileTable& a, const ProfileTable& b) { return a.speed < b.speed; });
    for (std::size_t k = 1; k < tables_.size(); ++k)
      if (std::abs(tables_[k].speed - tables_[k - 1].speed) <= 1e-9 * tables_[k].speed)
        p.error("files", "two profile files have the same speed " + fmt(tables_[k].speed * 1e3) +
                             " mm/s: " + tables_[k - 1].file + " and " + tables_[k].file);

    const double v = s.front.speed;
    if (!(v > 0))
      p.error("files", "the tabulated field needs the immersion speed: set cold_front.speed "
                       "(e.g. speed: 0.3 mm/s); the profile files have speeds " + speeds_str());
    const double vmin = tables_.front().speed, vmax = tables_.back().speed;
    const double tol = 1e-9 * v;
    auto pick = [&](double vv) {
      for (std::size_t k = 0; k < tables_.size(); ++k)
        if (std::abs(tables_[k].speed - vv) <= tol) return static_cast<int>(k);
      return -1;
    };
    if (v < vmin - tol || v > vmax + tol) {
      if (!p.boolean("clamp_speed"))
        p.error("files", "cold_front.speed = " + fmt(v * 1e3) + " mm/s is outside the speeds of the profile files (" +
                             speeds_str() + "); add a profile for it, or set clamp_speed: true to use the nearest one");
      i1_ = i2_ = v < vmin ? 0 : static_cast<int>(tables_.size()) - 1;
      s.log.warn("thermal.tabulated: speed " + fmt(v * 1e3) + " mm/s outside the data; clamped to the " +
                 fmt(tables_[i1_].speed * 1e3) + " mm/s profile");
    } else if (int k = pick(v); k >= 0) {
      i1_ = i2_ = k;
    } else {
      // the nearest bracketing speeds v1 < v < v2 (Eq. 15)
      i2_ = static_cast<int>(std::upper_bound(tables_.begin(), tables_.end(), v,
                                              [](double vv, const ProfileTable& t) { return vv < t.speed; }) -
                             tables_.begin());
      i1_ = i2_ - 1;
    }
    v_ = v;
    for (const auto& t : tables_)
      if (t.kind == "computed")
        s.log.debug("thermal.tabulated: " + t.file + " is a computed profile (" + t.source + ")");
  }

  double profile(double xl) const override {
    const ProfileTable& a = tables_[i1_];
    if (i1_ == i2_) return a.at(xl);
    const ProfileTable& b = tables_[i2_];
    return eq15_blend(a.at(xl), a.speed, b.at(xl), b.speed, v_);  // Eq. 15
  }
  // The hot-end value of the (blended) profile.
  double default_reference_temperature() const override { return profile(1e300); }
  std::map<std::string, double> statistics() const override {
    return {{"thermal.speed_low", tables_[i1_].speed}, {"thermal.speed_high", tables_[i2_].speed}};
  }

 private:
  std::string speeds_str() const {
    std::string s;
    for (const auto& t : tables_) s += (s.empty() ? "" : ", ") + fmt(t.speed * 1e3) + " mm/s";
    return s;
  }
  std::vector<ProfileTable> tables_;
  int i1_ = 0, i2_ = 0;
  double v_ = 0;
};

// --- uniform ------------------------------------------------------------------
class Uniform final : public ThermalField {
 public:
  Uniform(const Params& p, const Setup&) : T_(p.real("T")) {}
  void evaluate(const StepInfo&, std::span<double> T) override { std::fill(T.begin(), T.end(), T_); }
  double default_reference_temperature() const override { return T_; }

 private:
  double T_;
};

// --- ramp ---------------------------------------------------------------------
class Ramp final : public ThermalField {
 public:
  Ramp(const Params& p, const Setup& s)
      : grid_(s.grid),
        Ta_(p.real("T_a")),
        g_(p.real("gradient")),
        origin_(p.real("origin")),
        along_y_(p.string("direction") == "y"),
        moving_(p.string("frame") == "front"),
        Tref_(p.optional_real("reference_temperature").value_or(p.real("T_a"))) {
    if (along_y_ && moving_) p.error("frame", "frame: front moves along x; use it with direction: x");
  }
  void evaluate(const StepInfo& step, std::span<double> T) override {
    PERITHERM_VERIFY(T.size() == grid_.size(), "temperature array size");
    const std::size_t nx = grid_.nx;
    const double shift = moving_ ? step.front : 0.0;
    for (int j = 0; j < grid_.ny; ++j) {
      double* row = T.data() + j * nx;
      if (along_y_) {
        std::fill(row, row + nx, Ta_ + g_ * (grid_.y(j) - origin_));
      } else {
        for (std::size_t i = 0; i < nx; ++i) row[i] = Ta_ + g_ * (grid_.x(static_cast<int>(i)) - shift - origin_);
      }
    }
  }
  double default_reference_temperature() const override { return Tref_; }

 private:
  Grid grid_;
  double Ta_, g_, origin_;
  bool along_y_, moving_;
  double Tref_;
};

}  // namespace

void register_thermal_fields(Registry& reg) {
  {
    Schema s("analytical", "Eq. A1 (Appendix A1): bath, transition over +-H, oven; moves with the cold front");
    s.add_real("T0", 293.15, Dimension::Temperature, "bath (cold water) temperature T0 (assumed 20 degC)").positive();
    s.add_real("T_gap", 135.0, Dimension::TemperatureDiff, "oven minus bath temperature T_gap (Sect. 4.3: 135 K)").positive();
    s.add_real("H", 0.010, Dimension::Length, "half-width of the transition, H = 2 h (Appendix A1: 10 mm)").positive();
    s.add_real("L_D", 0.001, Dimension::Length, "diffusion length L_D (Appendix A1: 1 mm)").positive();
    reg.add_thermal(s, [](const Params& p, const Setup& st) { return std::make_unique<Analytical>(p, st); },
                    /*step_only=*/true);
  }
  {
    Schema s("tabulated", "profiles T(x) read from files; Eq. 15 between speeds, local cubic between samples (Sect. 3)");
    s.add_strings("files", {"thermal/profile_v0.05.dat", "thermal/profile_v0.3.dat", "thermal/profile_v0.5.dat"},
                  "profile files (format in docs/thermal.md); relative names: beside the deck, then $PERITHERM_DATA_DIR, then data/");
    s.add_bool("clamp_speed", false,
               "a cold_front.speed outside the files' speeds uses the nearest profile instead of an error");
    reg.add_thermal(s, [](const Params& p, const Setup& st) { return std::make_unique<Tabulated>(p, st); },
                    /*step_only=*/true);
  }
  {
    Schema s("uniform", "the same temperature everywhere (verification)");
    s.add_required_real("T", Dimension::Temperature, "temperature; also the default stress-free reference").positive();
    reg.add_thermal(s, [](const Params& p, const Setup& st) { return std::make_unique<Uniform>(p, st); },
                    /*step_only=*/true);
  }
  {
    Schema s("ramp", "linear field T = T_a + gradient (coordinate - origin), in x or y (verification)");
    s.add_required_real("T_a", Dimension::Temperature, "temperature at coordinate = origin").positive();
    s.add_real("gradient", 0.0, Dimension::None, "dT/dcoordinate in K/m (plain number, K per metre)");
    s.add_choice("direction", "x", {"x", "y"}, "the coordinate the temperature varies along");
    s.add_real("origin", 0.0, Dimension::Length, "coordinate where T = T_a");
    s.add_choice("frame", "plate", {"plate", "front"},
                 "x measured in plate coordinates, or from the cold front (moves with it; direction x only)");
    s.add_optional_real("reference_temperature", Dimension::Temperature,
                        "stress-free temperature this field suggests (default: T_a)").positive();
    reg.add_thermal(s, [](const Params& p, const Setup& st) { return std::make_unique<Ramp>(p, st); },
                    /*step_only=*/true);
  }
}

}  // namespace peritherm::plugins
