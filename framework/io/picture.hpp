#pragma once
// Pictures without ParaView: an RGB image, a PNG writer/reader (libpng), a
// perceptual colormap, a 5x7 bitmap font, a line-plot rasterizer, and line
// integral convolution (Cabral & Leedom 1993; paper Sect. 4.6) of a nodal
// vector field. Used by `peritherm plot` (framework/app/plot.cpp) and the
// sweep's phase diagram. See docs/analysis.md ("Pictures").
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "grid/grid.hpp"

namespace peritherm {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
};

class Image {
 public:
  Image() = default;
  Image(int width, int height, Rgb fill = {255, 255, 255});
  int width() const { return w_; }
  int height() const { return h_; }
  bool inside(int x, int y) const { return x >= 0 && y >= 0 && x < w_ && y < h_; }
  // (x, y) with y = 0 the top row. Writes outside the image are ignored.
  void set(int x, int y, Rgb c);
  Rgb get(int x, int y) const;
  // c over the pixel with opacity a in [0, 1].
  void blend(int x, int y, Rgb c, double a);
  void fill_rect(int x, int y, int w, int h, Rgb c);
  // Copies `src` with its top-left corner at (x, y).
  void paste(const Image& src, int x, int y);
  const std::vector<std::uint8_t>& data() const { return px_; }  // RGB, row-major, top row first

 private:
  int w_ = 0, h_ = 0;
  std::vector<std::uint8_t> px_;
};

// 8-bit RGB PNG. Errors (cannot open, libpng failure) throw RunError naming the file.
void write_png(const Image& img, const std::string& path);
// Reads any 8-bit PNG libpng can convert to RGB (for tests and tools).
Image read_png(const std::string& path);

enum class Colormap {
  Viridis,  // perceptually uniform dark blue -> green -> yellow (van der Walt & Smith's viridis)
  Damage,   // white (D = 0) -> yellow -> red -> near black (D = 1)
};
// t in [0, 1] (clamped; NaN gives grey).
Rgb colormap(Colormap map, double t);

// 5x7 bitmap font (digits, A-Z, common punctuation; lower case drawn as upper
// case; unknown characters as a box). Glyph cell 6 x 8 pixels times `scale`.
void draw_text(Image& img, int x, int y, const std::string& text, Rgb c, int scale = 1);
int text_width(const std::string& text, int scale = 1);
// Text rotated 90 degrees counter-clockwise (reading bottom to top), for y-axis labels;
// (x, y) is the top-left of the rotated box.
void draw_text_vertical(Image& img, int x, int y, const std::string& text, Rgb c, int scale = 1);

// Line of the given thickness (pixels) between points in pixel coordinates.
void draw_line(Image& img, double x0, double y0, double x1, double y1, Rgb c, double thickness = 1);

// ---------------------------------------------------------------------------
// Line plots.
struct Series {
  std::vector<double> x, y;  // NaN values break the line
  Rgb color{0, 0, 0};
  std::string label;
  double thickness = 2;
};
struct PlotLabels {
  std::string title, xlabel, ylabel;
};
// Axes with "nice" 1-2-5 ticks over the finite data range, the series, and a legend.
Image line_plot(const std::vector<Series>& series, const PlotLabels& labels, int width = 900, int height = 540);
// Tick positions covering [lo, hi] with about `target` intervals (1-2-5 steps).
std::vector<double> nice_ticks(double lo, double hi, int target = 6);

// ---------------------------------------------------------------------------
// Nodal fields on a grid -> pictures. Node (i, j) covers the pixel block
// [i s, (i+1) s) x [(ny-1-j) s, (ny-j) s) (y upwards in the plate, down in the image).
int picture_scale(const Grid& g, int max_width = 1600, int max_scale = 8);

struct Curve {
  std::vector<double> x, y;  // plate coordinates (m)
  Rgb color{0, 170, 255};
  double thickness = 2;
};
// Damage map (Colormap::Damage) with curves (e.g. the crack path) on top.
Image render_damage(const Grid& g, std::span<const double> damage, const std::vector<Curve>& curves, int scale);

struct LicOptions {
  int steps = 20;          // streamline steps each way (paper: "e.g. 20 steps")
  double step_px = 1.0;    // step length (pixels; paper: one pixel)
  bool hann = true;        // Hann kernel (else box)
  std::uint32_t seed = 12345;  // white-noise texture seed (pictures are reproducible)
};
// LIC of white noise along the field (vx, vy given per node; SoA halves of a
// 2N vector are fine) on a width x height image covering the grid. Returns the
// convolved noise per pixel (row-major, top row first), not contrast-stretched.
// Streamlines: RK2 (midpoint) on the bilinearly interpolated field, normalised
// to unit speed, stopped at the border or where |v| < 1e-12 max|v|.
std::vector<float> lic_texture(const Grid& g, std::span<const double> vx, std::span<const double> vy, int width,
                               int height, const LicOptions& opt = {});
// The velocity picture of Sect. 4.6: LIC luminance (contrast-stretched to
// mean +- 2 sigma) times the Viridis colour of |v| / v_ref, v_ref = the 99th
// percentile of |v| (so a few crack-opening nodes do not wash out the rest).
// Nodes with damage >= damage_threshold (if damage is given) are drawn dark grey.
// v_ref_out (optional) receives v_ref.
Image render_velocity_lic(const Grid& g, std::span<const double> vx, std::span<const double> vy,
                          std::span<const double> damage, double damage_threshold, int scale,
                          const LicOptions& opt = {}, double* v_ref_out = nullptr);

// A picture with a title band on top and an optional horizontal colour bar
// (from `lo_label` to `hi_label`) below.
Image with_title(const Image& img, const std::string& title, int scale = 2);
Image with_colorbar(const Image& img, Colormap map, const std::string& lo_label, const std::string& hi_label,
                    const std::string& caption);

}  // namespace peritherm
