// `peritherm analyze RESULT.h5 [--step K] [--threshold D]`: the crack
// classification (docs/analysis.md, "Classes") of one output step's damage
// field, read back from a results file, printed as YAML. Nothing is rerun: the
// grid comes from /grid, the damage from /steps/K/damage, and the analysis
// options the run used from the attributes of /crack (defaults otherwise).
// The crack plugin registers it as a command (Registry::add_command), so the
// app runs it without including this plugin's headers.
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>

#include "analysis_crack.hpp"
#include "core/error.hpp"
#include "crack_analysis.hpp"
#include "grid/grid.hpp"
#include "io/h5.hpp"

namespace fs = std::filesystem;

namespace peritherm {

std::string analyze_result(const std::string& path, std::optional<int> step, std::optional<double> threshold) {
  if (!fs::exists(path)) throw RunError("no such results file: " + path);
  const H5File f = H5File::open_read(path);
  Grid g;
  g.nx = static_cast<int>(f.attr_int("/grid", "nx"));
  g.ny = static_cast<int>(f.attr_int("/grid", "ny"));
  g.dx = f.attr_double("/grid", "dx");
  g.x0 = f.attr_double("/grid", "x0");
  g.y0 = f.attr_double("/grid", "y0");
  if (g.nx <= 0 || g.ny <= 0 || !(g.dx > 0)) throw RunError(path + ": /grid attributes describe an empty grid");

  const std::vector<std::string> steps = f.exists("/steps") ? f.children("/steps") : std::vector<std::string>{};
  if (steps.empty()) throw RunError(path + ": no output steps under /steps");
  std::string sname = steps.back();
  if (step) {
    char b[16];
    std::snprintf(b, sizeof b, "%06d", *step);
    sname = b;
    if (!f.exists("/steps/" + sname)) {
      std::string have;
      for (std::size_t k = 0; k < steps.size() && k < 12; ++k) have += (k ? ", " : "") + steps[k];
      if (steps.size() > 12) have += ", ... " + steps.back();
      throw RunError(path + ": no output step " + std::to_string(*step) + " (steps in the file: " + have + ")");
    }
  }
  const std::string sg = "/steps/" + sname;
  if (!f.exists(sg + "/damage")) throw RunError(path + ": " + sg + " has no damage field");
  const std::vector<double> damage = f.read_doubles(sg + "/damage");
  if (damage.size() != g.size())
    throw RunError(path + ": " + sg + "/damage has " + std::to_string(damage.size()) + " values for " +
                   std::to_string(g.size()) + " nodes");

  // The options the run used (attributes of /crack), else the defaults with
  // delta = /stencil horizon or 6 dx (the paper's m).
  double horizon = 6 * g.dx;
  if (f.exists("/stencil") && f.has_attr("/stencil", "horizon")) horizon = f.attr_double("/stencil", "horizon");
  crack::CrackOptions opt = crack::CrackOptions::for_plate(g, horizon, 1e-3);
  std::string source = "defaults";
  if (f.exists("/crack")) {
    source = "/crack attributes";
    if (f.has_attr("/crack", "horizon")) {
      opt.horizon = f.attr_double("/crack", "horizon");
      opt.x_min = opt.notch_tip_x + opt.horizon;
    }
    if (f.has_attr("/crack", "threshold")) opt.threshold = f.attr_double("/crack", "threshold");
    if (f.has_attr("/crack", "notch_tip_x")) opt.notch_tip_x = f.attr_double("/crack", "notch_tip_x");
    if (f.has_attr("/crack", "notch_tip_y")) opt.notch_tip_y = f.attr_double("/crack", "notch_tip_y");
    if (f.has_attr("/crack", "x_min")) opt.x_min = f.attr_double("/crack", "x_min");
  }
  if (threshold) opt.threshold = *threshold;
  const crack::CrackPath c = crack::analyse_damage(g, damage, opt);

  char head[512];
  std::snprintf(head, sizeof head,
                "step: %d\n"
                "options: {source: %s, threshold: %.6g, horizon: %.6g, notch_tip_x: %.6g, notch_tip_y: %.6g, "
                "x_min: %.6g}\ngrid: {nx: %d, ny: %d, dx: %.6g, width: %.6g}\n",
                std::stoi(sname), source == "defaults" ? "defaults" : "\"/crack attributes\"",
                opt.threshold, opt.horizon, opt.notch_tip_x, opt.notch_tip_y, opt.x_min, g.nx, g.ny, g.dx, g.width());
  return "# peritherm analyze (SI units; docs/analysis.md, \"Classes\")\nfile: \"" + path + "\"\n" + head +
         crack::to_yaml(c);
}

int analyze_command(int argc, char** argv) {
  const char* usage = "usage: peritherm analyze RESULT.h5 [--step K] [--threshold D]\n";
  std::string file;
  std::optional<int> step;
  std::optional<double> threshold;
  for (int a = 1; a < argc; ++a) {
    const std::string s = argv[a];
    if (s == "-h" || s == "--help") {
      std::cout << usage
                << "  classifies the crack in the damage field of one output step (YAML on stdout)\n"
                   "  --step K        output step (default: the last one in the file)\n"
                   "  --threshold D   damage threshold (default: the run's, attribute /crack threshold)\n";
      return 0;
    }
    if (s == "--step" || s == "--threshold") {
      if (a + 1 >= argc) {
        std::cerr << "analyze: " << s << " needs a value\n" << usage;
        return 2;
      }
      const std::string v = argv[++a];
      char* end = nullptr;
      if (s == "--step") {
        const long k = std::strtol(v.c_str(), &end, 10);
        if (v.empty() || *end != '\0' || k < 0 || k > 99999999) {
          std::cerr << "analyze: --step needs a non-negative integer, got '" << v << "'\n";
          return 2;
        }
        step = static_cast<int>(k);
      } else {
        const double d = std::strtod(v.c_str(), &end);
        if (v.empty() || *end != '\0' || !(d > 0 && d <= 1)) {
          std::cerr << "analyze: --threshold needs a number in (0, 1], got '" << v << "'\n";
          return 2;
        }
        threshold = d;
      }
    } else if (!s.empty() && s[0] == '-') {
      std::cerr << "analyze: unknown option " << s << "\n" << usage;
      return 2;
    } else if (file.empty()) {
      file = s;
    } else {
      std::cerr << "analyze: more than one results file given (" << file << ", " << s << ")\n" << usage;
      return 2;
    }
  }
  if (file.empty()) {
    std::cerr << usage;
    return 2;
  }
  try {
    std::cout << analyze_result(file, step, threshold);
  } catch (const std::exception& e) {
    std::cerr << "analyze: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

}  // namespace peritherm
