#include "io/sweep_plot.hpp"

#include <algorithm>
#include <map>

#include "io/picture.hpp"

namespace peritherm {

namespace {
Rgb type_colour(const std::string& t) {
  if (t == "none") return {150, 150, 150};
  if (t == "straight") return {40, 110, 200};
  if (t == "oscillating") return {40, 170, 80};
  if (t == "branched") return {210, 60, 50};
  return {255, 255, 255};
}
std::string unquote(std::string s) {
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
  return s;
}
}  // namespace

void write_phase_diagram(const std::string& png_path, const std::string& x_key, const std::string& y_key,
                         const std::vector<SweepPoint>& points) {
  std::vector<std::string> xs, ys;
  for (const auto& p : points) {
    if (p.values.size() < 2) continue;
    if (std::find(xs.begin(), xs.end(), p.values[0]) == xs.end()) xs.push_back(p.values[0]);
    if (std::find(ys.begin(), ys.end(), p.values[1]) == ys.end()) ys.push_back(p.values[1]);
  }
  const int cell = 48, left = 150, top = 60, bottom = 110, right = 40;
  const int W = left + cell * static_cast<int>(xs.size()) + right;
  const int H = top + cell * static_cast<int>(ys.size()) + bottom;
  Image img(std::max(W, 520), H, {255, 255, 255});
  draw_text(img, 10, 10, "phase diagram: crack type", {0, 0, 0}, 2);
  for (const auto& p : points) {
    if (p.values.size() < 2) continue;
    const int i = static_cast<int>(std::find(xs.begin(), xs.end(), p.values[0]) - xs.begin());
    const int j = static_cast<int>(std::find(ys.begin(), ys.end(), p.values[1]) - ys.begin());
    const int x = left + i * cell, y = top + (static_cast<int>(ys.size()) - 1 - j) * cell;
    const std::string t = unquote(p.type);
    img.fill_rect(x + 2, y + 2, cell - 4, cell - 4, type_colour(t));
    if (t.empty()) draw_text(img, x + cell / 2 - 3, y + cell / 2 - 4, "?", {0, 0, 0}, 1);
  }
  for (std::size_t i = 0; i < xs.size(); ++i)
    draw_text(img, left + static_cast<int>(i) * cell + 4, top + cell * static_cast<int>(ys.size()) + 6, xs[i],
              {0, 0, 0}, 1);
  for (std::size_t j = 0; j < ys.size(); ++j)
    draw_text(img, left - 8 - text_width(ys[j]), top + (static_cast<int>(ys.size()) - 1 - static_cast<int>(j)) * cell + cell / 2 - 4,
              ys[j], {0, 0, 0}, 1);
  draw_text(img, left, top + cell * static_cast<int>(ys.size()) + 24, x_key, {0, 0, 0}, 2);
  draw_text_vertical(img, 10, top, y_key, {0, 0, 0}, 2);
  int lx = left;
  const int ly = H - 40;
  for (const char* t : {"none", "straight", "oscillating", "branched"}) {
    img.fill_rect(lx, ly, 16, 16, type_colour(t));
    draw_text(img, lx + 22, ly + 4, t, {0, 0, 0}, 1);
    lx += 30 + text_width(t);
  }
  write_png(img, png_path);
}

}  // namespace peritherm
