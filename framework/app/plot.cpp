// `peritherm plot`: damage map with crack path, velocity LIC, tip history.
#include "app/plot.hpp"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>

#include "core/error.hpp"
#include "crack_analysis.hpp"  // plugins/analysis_crack (linked through peritherm_builtin)
#include "grid/grid.hpp"
#include "io/h5.hpp"
#include "io/picture.hpp"

namespace fs = std::filesystem;

namespace peritherm {

namespace {

std::string step_name(int k) {
  char b[16];
  std::snprintf(b, sizeof b, "%06d", k);
  return b;
}

std::string fmt_mm(double v) {
  if (!std::isfinite(v)) return "-";
  char b[32];
  std::snprintf(b, sizeof b, "%.2f MM", v * 1e3);
  return b;
}

// Vector dataset of N nodes: (N x 2) rows [vx, vy], or 2N values SoA.
void read_vector(const H5File& f, const std::string& name, std::size_t N, std::vector<double>& vx,
                 std::vector<double>& vy) {
  const std::vector<double> v = f.read_doubles(name);
  const std::vector<std::size_t> d = f.dims(name);
  if (v.size() != 2 * N)
    throw RunError(f.path() + ": " + name + " has " + std::to_string(v.size()) + " values, expected " +
                   std::to_string(2 * N));
  vx.resize(N);
  vy.resize(N);
  const bool rows = d.size() == 2 && d[1] == 2;
  for (std::size_t n = 0; n < N; ++n) {
    vx[n] = rows ? v[2 * n] : v[n];
    vy[n] = rows ? v[2 * n + 1] : v[N + n];
  }
}

}  // namespace

std::vector<std::string> plot_result(const std::string& path, std::optional<int> step, const std::string& dir_in) {
  if (!fs::exists(path)) throw RunError("no such results file: " + path);
  const H5File f = H5File::open_read(path);
  Grid g;
  g.nx = static_cast<int>(f.attr_int("/grid", "nx"));
  g.ny = static_cast<int>(f.attr_int("/grid", "ny"));
  g.dx = f.attr_double("/grid", "dx");
  g.x0 = f.attr_double("/grid", "x0");
  g.y0 = f.attr_double("/grid", "y0");
  if (g.nx <= 0 || g.ny <= 0 || !(g.dx > 0)) throw RunError(path + ": /grid attributes describe an empty grid");
  const std::size_t N = g.size();

  const std::vector<std::string> steps = f.exists("/steps") ? f.children("/steps") : std::vector<std::string>{};
  if (steps.empty()) throw RunError(path + ": no output steps under /steps");
  std::string sname = steps.back();
  if (step) {
    sname = step_name(*step);
    if (!f.exists("/steps/" + sname)) {
      std::string have;
      for (std::size_t k = 0; k < steps.size() && k < 12; ++k) have += (k ? ", " : "") + steps[k];
      if (steps.size() > 12) have += ", ... " + steps.back();
      throw RunError(path + ": no output step " + std::to_string(*step) + " (steps in the file: " + have + ")");
    }
  }
  const std::string sg = "/steps/" + sname;
  const int k = std::stoi(sname);
  const std::string dir = dir_in.empty() ? fs::path(path).parent_path().string() : dir_in;
  if (!dir.empty()) {
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) throw RunError("cannot create " + dir + ": " + ec.message());
  }
  auto out = [&](const std::string& name) { return (dir.empty() ? fs::path(name) : fs::path(dir) / name).string(); };
  std::vector<std::string> written;
  const int scale = picture_scale(g);

  // Crack analysis options: those the run used (attributes of /crack) or the defaults.
  double horizon = 6 * g.dx;  // m = 6 (the paper's ratio) when the file does not say
  if (f.exists("/stencil") && f.has_attr("/stencil", "horizon")) horizon = f.attr_double("/stencil", "horizon");
  crack::CrackOptions opt = crack::CrackOptions::for_plate(g, horizon, 1e-3);
  if (f.exists("/crack")) {
    if (f.has_attr("/crack", "horizon")) opt.horizon = f.attr_double("/crack", "horizon");
    if (f.has_attr("/crack", "threshold")) opt.threshold = f.attr_double("/crack", "threshold");
    if (f.has_attr("/crack", "notch_tip_x")) opt.notch_tip_x = f.attr_double("/crack", "notch_tip_x");
    if (f.has_attr("/crack", "notch_tip_y")) opt.notch_tip_y = f.attr_double("/crack", "notch_tip_y");
    if (f.has_attr("/crack", "x_min")) opt.x_min = f.attr_double("/crack", "x_min");
  }

  std::vector<double> damage;
  if (f.exists(sg + "/damage")) {
    damage = f.read_doubles(sg + "/damage");
    if (damage.size() != N)
      throw RunError(path + ": " + sg + "/damage has " + std::to_string(damage.size()) + " values for " +
                     std::to_string(N) + " nodes");
    const crack::CrackPath c = crack::analyse_damage(g, damage, opt);
    std::vector<Curve> curves;
    for (std::size_t b = 0; b < c.chains.size(); ++b) {
      Curve cv;
      cv.x = c.chains[b].x;
      cv.y = c.chains[b].y;
      cv.color = b == 0 ? Rgb{0, 150, 255} : Rgb{150, 60, 255};
      cv.thickness = std::max(1.5, scale * 0.75);
      curves.push_back(std::move(cv));
    }
    Image img = render_damage(g, damage, curves, scale);
    img = with_colorbar(img, Colormap::Damage, "D=0", "1", "CRACK PATH: BLUE");
    std::string title = "DAMAGE, STEP " + std::to_string(k) + ": " + c.cls;
    if (std::isfinite(c.wavelength) && (c.type == "oscillating" || c.cls == "hybrid")) title += ", WAVELENGTH " + fmt_mm(c.wavelength) + ", AMPLITUDE " + fmt_mm(c.amplitude);
    if (c.branches > 1) title += ", " + std::to_string(c.branches) + " BRANCHES";
    if (c.edge_cracks > 0) title += ", " + std::to_string(c.edge_cracks) + " EDGE CRACKS";
    title += ", TIP X " + fmt_mm(c.tip_x);
    img = with_title(img, title);
    write_png(img, out("damage.png"));
    written.push_back(out("damage.png"));
  } else {
    std::cerr << "plot: " << sg << " has no damage field; damage.png not written\n";
  }

  if (f.exists(sg + "/velocity")) {
    std::vector<double> vx, vy;
    read_vector(f, sg + "/velocity", N, vx, vy);
    double vref = 0;
    Image img = render_velocity_lic(g, vx, vy, damage, opt.threshold, scale, LicOptions{}, &vref);
    char cap[64];
    std::snprintf(cap, sizeof cap, "|V|/%.3g M", vref);
    img = with_colorbar(img, Colormap::Viridis, "0", "1", cap);
    img = with_title(img, "VELOCITY U(K)-U(K-1), LIC, STEP " + std::to_string(k));
    write_png(img, out("velocity_lic.png"));
    written.push_back(out("velocity_lic.png"));
  } else {
    std::cerr << "plot: " << sg << " has no velocity field; velocity_lic.png not written\n";
  }

  if (f.exists("/crack/tip_history/tip_x")) {
    const auto st = f.read_i64("/crack/tip_history/step");
    const auto tx = f.read_doubles("/crack/tip_history/tip_x");
    const auto fr = f.read_doubles("/crack/tip_history/front");
    Series tip, front;
    tip.label = "CRACK TIP X";
    tip.color = {200, 30, 30};
    front.label = "COLD FRONT X";
    front.color = {30, 90, 200};
    for (std::size_t q = 0; q < st.size() && q < tx.size() && q < fr.size(); ++q) {
      tip.x.push_back(static_cast<double>(st[q]));
      tip.y.push_back(tx[q] * 1e3);
      front.x.push_back(static_cast<double>(st[q]));
      front.y.push_back(fr[q] * 1e3);
    }
    const Image img = line_plot({tip, front}, {"CRACK TIP AND COLD FRONT", "STEP", "X (MM)"});
    write_png(img, out("tip_history.png"));
    written.push_back(out("tip_history.png"));
  } else {
    std::cerr << "plot: no /crack/tip_history (run without analysis `crack`); tip_history.png not written\n";
  }
  return written;
}

int plot_command(int argc, char** argv) {
  const char* usage = "usage: peritherm plot RESULT.h5 [--step K] [-o DIR]\n";
  std::string file, dir;
  std::optional<int> step;
  for (int a = 1; a < argc; ++a) {
    const std::string s = argv[a];
    if (s == "-h" || s == "--help") {
      std::cout << usage
                << "  writes DIR/damage.png, DIR/velocity_lic.png, DIR/tip_history.png\n"
                   "  --step K   output step to draw (default: the last one in the file)\n"
                   "  -o DIR     directory for the pictures (default: the directory of RESULT.h5)\n";
      return 0;
    }
    if (s == "--step" || s == "-o") {
      if (a + 1 >= argc) {
        std::cerr << "plot: " << s << " needs a value\n" << usage;
        return 2;
      }
      const std::string v = argv[++a];
      if (s == "-o") {
        dir = v;
        continue;
      }
      char* end = nullptr;
      const long k = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || k < 0 || k > 99999999) {
        std::cerr << "plot: --step needs a non-negative integer, got '" << v << "'\n";
        return 2;
      }
      step = static_cast<int>(k);
    } else if (!s.empty() && s[0] == '-') {
      std::cerr << "plot: unknown option " << s << "\n" << usage;
      return 2;
    } else if (file.empty()) {
      file = s;
    } else {
      std::cerr << "plot: more than one results file given (" << file << ", " << s << ")\n" << usage;
      return 2;
    }
  }
  if (file.empty()) {
    std::cerr << usage;
    return 2;
  }
  try {
    for (const std::string& w : plot_result(file, step, dir)) std::cout << w << "\n";
  } catch (const std::exception& e) {
    std::cerr << "plot: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace peritherm
