#pragma once
// pd_heat: bond-based peridynamic transient heat conduction (Bobaru &
// Duangpanya 2010, 2012) of the moving plate, integrated with SUNDIALS CVODE
// (BDF). A ThermalField: the mechanics reads T one-way at each step's time.
//
// Model (docs/heat.md):
//   rho c dT_i/dt = sum_k kappa (T_j - T_i) / |xi_k| vf_k dV          (PD conduction)
//                 - (H_r / b) (T_i - T_env,r)                          (face exchange, convective regions)
//                 + s(x_i, y_i, t)                                     (optional source, C++ API only)
// with the constant kernel kappa = 6 k / (pi delta^3) (2D calibration,
// "continuum"), or the discrete calibration that makes the stencil sum exact
// for quadratic fields (default). Prescribed regions hold T fixed.
// Plate frame: the regions (bath x < x_front, gap x_front <= x < x_front + h,
// oven x >= x_front + h) move with the immersion speed; nodes stay fixed to
// the material, so there is no advection term.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/schema.hpp"
#include "run/plugin.hpp"
#include "thermal_fields.hpp"

namespace peritherm {
class Registry;
}

namespace peritherm::plugins {

Schema pd_heat_schema();

class PdHeat : public ThermalField {
 public:
  enum class Mode { Prescribed, Convective, Adiabatic };
  enum class Region { Bath = 0, Gap = 1, Oven = 2 };
  // Heat source per unit volume (W/m^3) at (x, y, t); tests set it through the C++ API.
  using Source = std::function<double(double x, double y, double t)>;

  PdHeat(const Params& p, const Setup& s);
  ~PdHeat() override;
  PdHeat(const PdHeat&) = delete;
  PdHeat& operator=(const PdHeat&) = delete;

  // ThermalField
  void evaluate(const StepInfo& step, std::span<double> T) override;
  double default_reference_temperature() const override { return T_oven_; }
  void save(CheckpointWriter& w) const override;
  void load(CheckpointReader& r) override;
  std::map<std::string, double> statistics() const override;

  // --- C++ API (tests, tools) ---
  void set_source(Source s) { source_ = std::move(s); }
  // PD conduction term sum_k kappa (T_j - T_i)/|xi| vf dV (W/m^3) of a nodal
  // field in node order (n = j nx + i); no exchange, no source, all nodes.
  void apply_conduction(std::span<const double> T, std::span<double> out) const;
  double micro_conductivity() const { return kappa_; }  // kappa (W/(m^4 K))
  // sum_k vf dV xi_x^2 / (2 |xi|) times kappa: the conductivity the stencil
  // reproduces for a quadratic field (equals k for the discrete calibration).
  double discrete_conductivity() const { return kappa_ * moment_; }
  // kappa_continuum * moment / k: how far the continuum calibration is off on this stencil.
  double continuum_calibration_ratio() const;
  double time() const { return t_; }
  double front() const { return front_; }
  const std::string& linear_solver() const { return solver_name_; }
  Region region_of(double x, double front) const;
  double heat_seconds() const { return seconds_; }
  bool two_way() const { return two_way_; }
  // Heat bonds (pairs) that do not conduct because their mechanical bond is broken (two-way).
  long heat_bonds_cut() const { return heat_bonds_cut_; }
  std::size_t bonds_per_node() const { return bonds_.size(); }

 private:
  struct Cv;  // SUNDIALS objects
  struct Bond {
    int k;       // stencil offset index (the bit in BondState)
    int di, dj;
    long doff;   // state-index offset
    double w;    // kappa vf dV / (|xi| rho c)  (1/s)
  };

  friend struct PdHeatCallbacks;

  void init_cvode(double t0);
  void reinit(double t0);
  void harvest();
  void classify(double front, std::vector<std::uint8_t>& reg) const;
  void apply_prescribed();
  void rhs(double t, const double* y, double* ydot) const;
  void rhs_linear(const double* v, double* out) const;  // J v (the T-linear part)
  void rhs_impl(double t, const double* y, double* ydot, bool affine) const;
  double jac_diag(long p, int i) const;
  bool conducts(int i, int j, const Bond& b) const;
  void rebuild_weights();
  bool refresh_bonds();  // two-way: re-read the bond state; true if it changed
  void jacobi_setup(double gamma);
  void band_jacobian(void* A) const;
  int to_state(int i, int j) const { return i * si_ + j * sj_; }

  const Grid& grid_;
  const Stencil& stencil_;
  Log& log_;
  double rho_c_ = 0, k_ = 0, kappa_ = 0, moment_ = 0, kappa_continuum_ = 0;
  double T_bath_ = 0, T_oven_ = 0, T_air_ = 0, T_init_ = 0;
  double gap_ = 0, thickness_ = 0, H_water_ = 0, H_air_ = 0, H_oven_ = 0;
  double beta_[3] = {0, 0, 0}, Tenv_[3] = {0, 0, 0};  // per region: H/(b rho c) (1/s), T_env
  Mode mode_[3] = {Mode::Convective, Mode::Convective, Mode::Prescribed};
  double rtol_ = 0, atol_ = 0;
  long max_steps_ = 0;
  int krylov_dim_ = 0, band_width_ = 0;
  bool restart_every_step_ = true;
  std::string solver_name_;
  bool chunked_sums_ = false;  // vector_sums: chunked (nvector_threads.hpp)
  std::string calibration_;
  double speed_ = 0;
  int threads_ = 0;  // execution.threads (0 = OpenMP default)

  // State-vector layout: p = i * si_ + j * sj_ (the shorter grid direction is fastest).
  int si_ = 1, sj_ = 1, reach_ = 0;
  std::vector<Bond> bonds_;
  std::vector<double> wsum_;  // per state index: sum of w over the conducting bonds
  std::vector<std::uint8_t> simple_;  // per state index: interior and every bond conducts (fast path)
  // Two-way coupling: the mechanics' bond state, and the snapshot of its words
  // the conduction uses (taken at the start of each evaluate).
  bool two_way_ = false, force_only_ = false;
  const BondState* mech_ = nullptr;
  std::vector<std::uint32_t> bond_words_;
  std::vector<std::uint32_t> heat_mask_;  // per word of a node: the bits of the heat offsets
  std::vector<double> w_of_;              // by offset k: the heat bond's w (0 if it does not conduct)
  std::vector<long> doff_of_;             // by offset k: its state-index offset
  std::size_t words_ = 0;
  long heat_bonds_cut_ = 0;
  std::vector<double> xs_, ys_;  // node coordinates by grid index
  std::vector<std::uint8_t> region_;  // per column i: Region
  std::vector<double> jdiag_inv_;     // Jacobi preconditioner
  Source source_;

  double t_ = 0;        // current time of the state (s)
  double front_ = 0;    // cold-front position at t_ (m)
  bool need_init_ = true;
  bool initialised_ = false;
  std::unique_ptr<Cv> cv_;
  std::map<std::string, double> totals_;  // counters accumulated over re-inits
  long reinits_ = 0;
  double seconds_ = 0;
};

void register_thermal_pd_heat(Registry& reg);

// The steady moving-plate profile of pd_heat's model at speed v in its 1D limit
// (steady_profile.cpp, docs/heat.md): the moving-fin parameters the pd_heat block
// and the material map to, and the profile as the text of a tabulated file.
thermal::MovingFinParams steady_profile_params(const Params& heat, const Material& mat, double speed, double dx);
std::string steady_profile_text(const Params& heat, const Material& mat, double speed, double dx,
                                const std::string& origin = "");
void register_thermal_profile_command(Registry& reg);

}  // namespace peritherm::plugins
