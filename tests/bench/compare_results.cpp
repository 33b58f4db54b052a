// Compares a run's results file against a reference run of the same scene
// (work-precision study, docs/performance.md "Work-precision (CPU)").
//
//   compare_results REF.h5 RUN.h5 [--steps s1,s2,...] [--ref-steps r1,r2,...]
//   compare_results --path RUN.h5      (the main crack path, "x y" per line, m)
//
// Prints one line of key=value pairs (machine-readable, parsed by
// docs/scripts/work_precision.py):
//   disp_rel      max over the compared output steps of ||u - u_ref||_2 / ||u_ref||_2
//                 (all nodes; only when both grids are identical and both files hold the
//                 displacement at every compared step, else "nan")
//   disp_rel_last the same at the last compared step
//   path_dist     mean distance from the run's /crack/path/main vertices to the
//                 reference polyline, symmetrised: (d(run->ref) + d(ref->run)) / 2, in m;
//                 restricted to the x-range both paths cover
//   path_dist_max Hausdorff-like maximum of the point-to-polyline distances (m), same range
//   x_cover       the run's path x-extent minus the reference's (m)
//
// Steps: by default the output steps present in both files. With --steps and
// --ref-steps the i-th step of the run is compared to the i-th of the reference
// (a different cold_front.increment reaches the same front at a different step).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "io/h5.hpp"

using namespace peritherm;

namespace {

std::vector<long long> parse_list(const char* s) {
  std::vector<long long> v;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) v.push_back(std::stoll(item));
  return v;
}

std::string step_group(long long k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "/steps/%06lld", k);
  return buf;
}

struct Poly {
  std::vector<double> x, y;
};

Poly read_path(const H5File& f) {
  Poly p;
  if (!f.exists("/crack/path/main")) return p;
  auto v = f.read_doubles("/crack/path/main");
  for (std::size_t i = 0; i + 1 < v.size(); i += 2) {
    p.x.push_back(v[i]);
    p.y.push_back(v[i + 1]);
  }
  return p;
}

// Distance from (px, py) to the polyline q.
double point_poly(double px, double py, const Poly& q) {
  double best = std::numeric_limits<double>::infinity();
  if (q.x.size() == 1) return std::hypot(px - q.x[0], py - q.y[0]);
  for (std::size_t i = 0; i + 1 < q.x.size(); ++i) {
    const double ax = q.x[i], ay = q.y[i], bx = q.x[i + 1], by = q.y[i + 1];
    const double dx = bx - ax, dy = by - ay, L2 = dx * dx + dy * dy;
    double t = L2 > 0 ? ((px - ax) * dx + (py - ay) * dy) / L2 : 0.0;
    t = std::clamp(t, 0.0, 1.0);
    best = std::min(best, std::hypot(px - (ax + t * dx), py - (ay + t * dy)));
  }
  return best;
}

// Mean and max distance of a's vertices with x in [lo, hi] to polyline b.
void directed(const Poly& a, const Poly& b, double lo, double hi, double& mean, double& mx) {
  double s = 0;
  int n = 0;
  mx = 0;
  for (std::size_t i = 0; i < a.x.size(); ++i) {
    if (a.x[i] < lo || a.x[i] > hi) continue;
    const double d = point_poly(a.x[i], a.y[i], b);
    s += d;
    mx = std::max(mx, d);
    ++n;
  }
  mean = n ? s / n : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 3 && !std::strcmp(argv[1], "--path")) {
    // the main crack path of one results file, "x y" per line (m)
    try {
      const Poly p = read_path(H5File::open_read(argv[2]));
      for (std::size_t i = 0; i < p.x.size(); ++i) std::printf("%.6e %.6e\n", p.x[i], p.y[i]);
      return 0;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "compare_results: %s\n", e.what());
      return 1;
    }
  }
  if (argc < 3) {
    std::fprintf(stderr, "usage: compare_results REF.h5 RUN.h5 [--steps a,b] [--ref-steps a,b]\n"
                         "       compare_results --path RUN.h5   (print the main crack path, x y in m)\n");
    return 2;
  }
  try {
    H5File ref = H5File::open_read(argv[1]);
    H5File run = H5File::open_read(argv[2]);
    std::vector<long long> steps, ref_steps;
    for (int i = 3; i + 1 < argc; i += 2) {
      if (!std::strcmp(argv[i], "--steps")) steps = parse_list(argv[i + 1]);
      else if (!std::strcmp(argv[i], "--ref-steps")) ref_steps = parse_list(argv[i + 1]);
    }
    if (steps.empty()) {
      for (const auto& c : run.children("/steps")) {
        const long long k = std::stoll(c);
        if (ref.exists(step_group(k))) steps.push_back(k);
      }
      ref_steps = steps;
    }
    if (ref_steps.empty()) ref_steps = steps;
    const bool same_grid = ref.attr_int("/grid", "nx") == run.attr_int("/grid", "nx") &&
                           ref.attr_int("/grid", "ny") == run.attr_int("/grid", "ny");
    double disp_max = std::numeric_limits<double>::quiet_NaN(), disp_last = disp_max;
    // displacement only where both files wrote it at every compared step (a run with
    // output.fields [damage] has none): else disp_rel stays nan and the paths are still compared
    bool have_disp = same_grid && !steps.empty() && steps.size() == ref_steps.size();
    for (std::size_t i = 0; have_disp && i < steps.size(); ++i)
      have_disp = run.exists(step_group(steps[i]) + "/displacement") &&
                  ref.exists(step_group(ref_steps[i]) + "/displacement");
    if (have_disp) {
      disp_max = 0;
      for (std::size_t i = 0; i < steps.size(); ++i) {
        auto u = run.read_doubles(step_group(steps[i]) + "/displacement");
        auto ur = ref.read_doubles(step_group(ref_steps[i]) + "/displacement");
        double e = 0, n = 0;
        for (std::size_t j = 0; j < u.size() && j < ur.size(); ++j) {
          e += (u[j] - ur[j]) * (u[j] - ur[j]);
          n += ur[j] * ur[j];
        }
        const double rel = n > 0 ? std::sqrt(e / n) : std::sqrt(e);
        disp_max = std::max(disp_max, rel);
        disp_last = rel;
      }
    }
    Poly a = read_path(run), b = read_path(ref);
    double pd = std::numeric_limits<double>::quiet_NaN(), pmax = pd, cover = pd;
    if (!a.x.empty() && !b.x.empty()) {
      const double lo = std::max(*std::min_element(a.x.begin(), a.x.end()), *std::min_element(b.x.begin(), b.x.end()));
      const double hi = std::min(*std::max_element(a.x.begin(), a.x.end()), *std::max_element(b.x.begin(), b.x.end()));
      double m1, x1, m2, x2;
      directed(a, b, lo, hi, m1, x1);
      directed(b, a, lo, hi, m2, x2);
      pd = 0.5 * (m1 + m2);
      pmax = std::max(x1, x2);
      cover = (*std::max_element(a.x.begin(), a.x.end()) - *std::min_element(a.x.begin(), a.x.end())) -
              (*std::max_element(b.x.begin(), b.x.end()) - *std::min_element(b.x.begin(), b.x.end()));
    }
    std::printf("disp_rel=%.6g disp_rel_last=%.6g path_dist=%.6g path_dist_max=%.6g x_cover=%.6g steps=%zu\n",
                disp_max, disp_last, pd, pmax, cover, steps.size());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "compare_results: %s\n", e.what());
    return 1;
  }
}
