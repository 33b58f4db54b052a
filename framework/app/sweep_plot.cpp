// Phase diagram of a sweep through peritherm_plot.py (sweep_plot.hpp).
#include "app/sweep_plot.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "app/plot.hpp"
#include "core/error.hpp"

namespace peritherm {

namespace {
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}
}  // namespace

void plot_phase_diagram(const std::string& csv_path, const std::string& png_path) {
  std::string why;
  const int rc = run_plot_tool({"--phase-diagram", csv_path, "-o", png_path}, &why);
  if (rc != 0)
    throw RunError("phase diagram " + png_path + " not written" + (why.empty() ? std::string() : ": " + why));
}

void write_phase_diagram(const std::string& png_path, const std::string& x_key, const std::string& y_key,
                         const std::vector<SweepPoint>& points) {
  const std::string csv = png_path + ".points." + std::to_string(::getpid()) + ".csv";
  {
    std::ofstream f(csv);
    if (!f) throw RunError("cannot write " + csv);
    f << csv_field(x_key) << "," << csv_field(y_key) << ",crack.type\n";
    for (const SweepPoint& p : points) {
      if (p.values.size() < 2) continue;
      std::string t = p.type;
      if (t.size() >= 2 && t.front() == '"' && t.back() == '"') t = t.substr(1, t.size() - 2);
      f << csv_field(p.values[0]) << "," << csv_field(p.values[1]) << "," << csv_field(t) << "\n";
    }
    if (!f.flush()) throw RunError("cannot write " + csv);
  }
  try {
    plot_phase_diagram(csv, png_path);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(csv, ec);
    throw;
  }
  std::error_code ec;
  std::filesystem::remove(csv, ec);
}

}  // namespace peritherm
