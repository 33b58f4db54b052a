// Images, PNG, colormaps, font, line plots and LIC (picture.hpp).
#include "io/picture.hpp"

#include <png.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <random>

#include "core/error.hpp"

namespace peritherm {

// ---------------------------------------------------------------------------
Image::Image(int width, int height, Rgb fill) : w_(width), h_(height) {
  if (width <= 0 || height <= 0 || width > 65535 || height > 65535)
    throw RunError("image size " + std::to_string(width) + " x " + std::to_string(height) + " out of range");
  px_.resize(static_cast<std::size_t>(w_) * h_ * 3);
  for (std::size_t k = 0; k < px_.size(); k += 3) {
    px_[k] = fill.r;
    px_[k + 1] = fill.g;
    px_[k + 2] = fill.b;
  }
}

void Image::set(int x, int y, Rgb c) {
  if (!inside(x, y)) return;
  const std::size_t k = (static_cast<std::size_t>(y) * w_ + x) * 3;
  px_[k] = c.r;
  px_[k + 1] = c.g;
  px_[k + 2] = c.b;
}

Rgb Image::get(int x, int y) const {
  if (!inside(x, y)) return {};
  const std::size_t k = (static_cast<std::size_t>(y) * w_ + x) * 3;
  return {px_[k], px_[k + 1], px_[k + 2]};
}

void Image::blend(int x, int y, Rgb c, double a) {
  if (!inside(x, y)) return;
  a = std::clamp(a, 0.0, 1.0);
  const Rgb o = get(x, y);
  auto mix = [a](std::uint8_t p, std::uint8_t q) {
    return static_cast<std::uint8_t>(std::lround(p * (1 - a) + q * a));
  };
  set(x, y, {mix(o.r, c.r), mix(o.g, c.g), mix(o.b, c.b)});
}

void Image::fill_rect(int x, int y, int w, int h, Rgb c) {
  for (int yy = std::max(0, y); yy < std::min(h_, y + h); ++yy)
    for (int xx = std::max(0, x); xx < std::min(w_, x + w); ++xx) set(xx, yy, c);
}

void Image::paste(const Image& src, int x, int y) {
  for (int yy = 0; yy < src.height(); ++yy)
    for (int xx = 0; xx < src.width(); ++xx) set(x + xx, y + yy, src.get(xx, yy));
}

// ---------------------------------------------------------------------------
// PNG (libpng's setjmp error handling; nothing C++ lives across the setjmp).
void write_png(const Image& img, const std::string& path) {
  if (img.width() <= 0) throw RunError("cannot write empty image to " + path);
  // Written to PATH.tmp and renamed over PATH once complete: a full disk or
  // any libpng failure leaves no empty or truncated picture behind.
  const std::string tmp = path + ".tmp";
  std::FILE* fp = std::fopen(tmp.c_str(), "wb");
  if (!fp) throw RunError("cannot open '" + tmp + "' for writing: " + std::strerror(errno));
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, &info);
    std::fclose(fp);
    std::remove(tmp.c_str());
    throw RunError("libpng: cannot create write structures for " + path);
  }
  std::vector<png_bytep> rows(img.height());
  for (int y = 0; y < img.height(); ++y)
    rows[y] = const_cast<png_bytep>(img.data().data() + static_cast<std::size_t>(y) * img.width() * 3);
  volatile bool ok = false;  // set after setjmp, read after a longjmp
  if (setjmp(png_jmpbuf(png)) == 0) {
    png_init_io(png, fp);
    png_set_IHDR(png, info, img.width(), img.height(), 8, PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    png_write_image(png, rows.data());
    png_write_end(png, nullptr);
    ok = true;
  }
  const int png_errno = ok ? 0 : errno;  // a failed fwrite in libpng's writer
  png_destroy_write_struct(&png, &info);
  errno = 0;
  const bool flushed = std::fflush(fp) == 0 && !std::ferror(fp);
  const int flush_errno = errno;
  const bool closed = std::fclose(fp) == 0;
  const int close_errno = errno;
  if (!ok || !flushed || !closed) {
    std::remove(tmp.c_str());
    const int e = png_errno ? png_errno : !flushed ? flush_errno : close_errno;
    throw RunError("cannot write '" + path + "'" + (e ? std::string(": ") + std::strerror(e) : std::string(" (libpng failed)")) +
                   "; nothing written");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    std::remove(tmp.c_str());
    throw RunError("cannot rename '" + tmp + "' to '" + path + "': " + std::strerror(e));
  }
}

Image read_png(const std::string& path) {
  std::FILE* fp = std::fopen(path.c_str(), "rb");
  if (!fp) throw RunError("cannot open '" + path + "': " + std::strerror(errno));
  unsigned char sig[8] = {0};
  if (std::fread(sig, 1, 8, fp) != 8 || png_sig_cmp(sig, 0, 8) != 0) {
    std::fclose(fp);
    throw RunError("'" + path + "' is not a PNG file");
  }
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_read_struct(&png, &info, nullptr);
    std::fclose(fp);
    throw RunError("libpng: cannot create read structures for " + path);
  }
  std::vector<std::uint8_t> buf;
  std::vector<png_bytep> rows;
  png_uint_32 w = 0, h = 0;
  bool ok = false;
  if (setjmp(png_jmpbuf(png)) == 0) {
    png_init_io(png, fp);
    png_set_sig_bytes(png, 8);
    png_read_info(png, info);
    w = png_get_image_width(png, info);
    h = png_get_image_height(png, info);
    const int ct = png_get_color_type(png, info), bd = png_get_bit_depth(png, info);
    if (bd == 16) png_set_strip_16(png);
    if (ct == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
    if (ct == PNG_COLOR_TYPE_GRAY || ct == PNG_COLOR_TYPE_GRAY_ALPHA) png_set_gray_to_rgb(png);
    if (ct == PNG_COLOR_TYPE_GRAY && bd < 8) png_set_expand_gray_1_2_4_to_8(png);
    if (ct & PNG_COLOR_MASK_ALPHA) png_set_strip_alpha(png);
    png_read_update_info(png, info);
    if (png_get_rowbytes(png, info) == static_cast<std::size_t>(w) * 3 && w > 0 && h > 0 && w <= 65535 &&
        h <= 65535) {
      buf.resize(static_cast<std::size_t>(w) * h * 3);
      rows.resize(h);
      for (png_uint_32 y = 0; y < h; ++y) rows[y] = buf.data() + static_cast<std::size_t>(y) * w * 3;
      png_read_image(png, rows.data());
      png_read_end(png, nullptr);
      ok = true;
    }
  }
  png_destroy_read_struct(&png, &info, nullptr);
  std::fclose(fp);
  if (!ok) throw RunError("libpng: failed reading '" + path + "'");
  Image img(static_cast<int>(w), static_cast<int>(h));
  for (png_uint_32 y = 0; y < h; ++y)
    for (png_uint_32 x = 0; x < w; ++x) {
      const std::size_t k = (static_cast<std::size_t>(y) * w + x) * 3;
      img.set(static_cast<int>(x), static_cast<int>(y), {buf[k], buf[k + 1], buf[k + 2]});
    }
  return img;
}

// ---------------------------------------------------------------------------
Rgb colormap(Colormap map, double t) {
  // Anchors at t = k / 8; viridis values sampled from matplotlib's table.
  static const std::array<std::array<double, 3>, 9> viridis = {{{68, 1, 84},
                                                                {71, 44, 122},
                                                                {59, 81, 139},
                                                                {44, 113, 142},
                                                                {33, 145, 140},
                                                                {39, 173, 129},
                                                                {92, 200, 99},
                                                                {170, 220, 50},
                                                                {253, 231, 37}}};
  static const std::array<std::array<double, 3>, 9> damage = {{{255, 255, 255},
                                                               {255, 247, 200},
                                                               {254, 227, 145},
                                                               {254, 196, 79},
                                                               {254, 153, 41},
                                                               {236, 112, 20},
                                                               {204, 76, 2},
                                                               {140, 45, 4},
                                                               {40, 10, 5}}};
  if (!std::isfinite(t)) return {128, 128, 128};
  t = std::clamp(t, 0.0, 1.0);
  const auto& tab = map == Colormap::Viridis ? viridis : damage;
  const double s = t * 8;
  const int k = std::min(7, static_cast<int>(s));
  const double f = s - k;
  auto ch = [&](int c) { return static_cast<std::uint8_t>(std::lround(tab[k][c] * (1 - f) + tab[k + 1][c] * f)); };
  return {ch(0), ch(1), ch(2)};
}

// ---------------------------------------------------------------------------
namespace {
struct Glyph {
  char c;
  const char* rows[7];
};
// clang-format off
const Glyph kFont[] = {
  {'0', {".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."}},
  {'1', {"..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###."}},
  {'2', {".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####"}},
  {'3', {"#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###."}},
  {'4', {"...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#."}},
  {'5', {"#####", "#....", "####.", "....#", "....#", "#...#", ".###."}},
  {'6', {"..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###."}},
  {'7', {"#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."}},
  {'8', {".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###."}},
  {'9', {".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##.."}},
  {'A', {".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
  {'B', {"####.", "#...#", "#...#", "####.", "#...#", "#...#", "####."}},
  {'C', {".###.", "#...#", "#....", "#....", "#....", "#...#", ".###."}},
  {'D', {"###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###.."}},
  {'E', {"#####", "#....", "#....", "####.", "#....", "#....", "#####"}},
  {'F', {"#####", "#....", "#....", "####.", "#....", "#....", "#...."}},
  {'G', {".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####"}},
  {'H', {"#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#"}},
  {'I', {".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###."}},
  {'J', {"..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##.."}},
  {'K', {"#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#"}},
  {'L', {"#....", "#....", "#....", "#....", "#....", "#....", "#####"}},
  {'M', {"#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#"}},
  {'N', {"#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#"}},
  {'O', {".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
  {'P', {"####.", "#...#", "#...#", "####.", "#....", "#....", "#...."}},
  {'Q', {".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#"}},
  {'R', {"####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#"}},
  {'S', {".####", "#....", "#....", ".###.", "....#", "....#", "####."}},
  {'T', {"#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."}},
  {'U', {"#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###."}},
  {'V', {"#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#.."}},
  {'W', {"#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#."}},
  {'X', {"#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#"}},
  {'Y', {"#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#.."}},
  {'Z', {"#####", "....#", "...#.", "..#..", ".#...", "#....", "#####"}},
  {' ', {".....", ".....", ".....", ".....", ".....", ".....", "....."}},
  {'.', {".....", ".....", ".....", ".....", ".....", ".##..", ".##.."}},
  {',', {".....", ".....", ".....", ".....", ".##..", "..#..", ".#..."}},
  {'-', {".....", ".....", ".....", "#####", ".....", ".....", "....."}},
  {'+', {".....", "..#..", "..#..", "#####", "..#..", "..#..", "....."}},
  {':', {".....", ".##..", ".##..", ".....", ".##..", ".##..", "....."}},
  {'=', {".....", ".....", "#####", ".....", "#####", ".....", "....."}},
  {'(', {"...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#."}},
  {')', {".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#..."}},
  {'[', {".###.", ".#...", ".#...", ".#...", ".#...", ".#...", ".###."}},
  {']', {".###.", "...#.", "...#.", "...#.", "...#.", "...#.", ".###."}},
  {'/', {".....", "....#", "...#.", "..#..", ".#...", "#....", "....."}},
  {'_', {".....", ".....", ".....", ".....", ".....", ".....", "#####"}},
  {'%', {"##...", "##..#", "...#.", "..#..", ".#...", "#..##", "...##"}},
  {'|', {"..#..", "..#..", "..#..", "..#..", "..#..", "..#..", "..#.."}},
  {'\'', {"..#..", "..#..", ".....", ".....", ".....", ".....", "....."}},
  {'<', {"...#.", "..#..", ".#...", "#....", ".#...", "..#..", "...#."}},
  {'>', {".#...", "..#..", "...#.", "....#", "...#.", "..#..", ".#..."}},
  {'*', {".....", "#.#.#", ".###.", "#####", ".###.", "#.#.#", "....."}},
  {'?', {".###.", "#...#", "....#", "...#.", "..#..", ".....", "..#.."}},
};
// clang-format on
const char* kBox[7] = {"#####", "#...#", "#...#", "#...#", "#...#", "#...#", "#####"};

const char* const* glyph(char c) {
  if (c >= 'a' && c <= 'z') c = static_cast<char>(c - 'a' + 'A');
  for (const Glyph& g : kFont)
    if (g.c == c) return g.rows;
  return kBox;
}
}  // namespace

int text_width(const std::string& text, int scale) { return static_cast<int>(text.size()) * 6 * scale; }

void draw_text(Image& img, int x, int y, const std::string& text, Rgb c, int scale) {
  for (std::size_t k = 0; k < text.size(); ++k) {
    const char* const* g = glyph(text[k]);
    const int ox = x + static_cast<int>(k) * 6 * scale;
    for (int r = 0; r < 7; ++r)
      for (int q = 0; q < 5; ++q)
        if (g[r][q] == '#') img.fill_rect(ox + q * scale, y + r * scale, scale, scale, c);
  }
}

void draw_text_vertical(Image& img, int x, int y, const std::string& text, Rgb c, int scale) {
  // Rotated CCW: glyph column q becomes row (from the bottom), glyph row r becomes column.
  const int len = text_width(text, scale);
  for (std::size_t k = 0; k < text.size(); ++k) {
    const char* const* g = glyph(text[k]);
    const int oy = y + len - static_cast<int>(k) * 6 * scale;  // bottom of this glyph
    for (int r = 0; r < 7; ++r)
      for (int q = 0; q < 5; ++q)
        if (g[r][q] == '#') img.fill_rect(x + r * scale, oy - (q + 1) * scale, scale, scale, c);
  }
}

void draw_line(Image& img, double x0, double y0, double x1, double y1, Rgb c, double thickness) {
  if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) || !std::isfinite(y1)) return;
  const double len = std::hypot(x1 - x0, y1 - y0);
  const int n = std::max(1, static_cast<int>(std::ceil(len * 2)));
  const double r = std::max(0.5, thickness / 2);
  const int ri = static_cast<int>(std::ceil(r));
  if (len > 1e5) return;  // far off-image garbage
  for (int s = 0; s <= n; ++s) {
    const double t = static_cast<double>(s) / n;
    const double px = x0 + t * (x1 - x0), py = y0 + t * (y1 - y0);
    const int cx = static_cast<int>(std::floor(px)), cy = static_cast<int>(std::floor(py));
    for (int dy = -ri; dy <= ri; ++dy)
      for (int dx = -ri; dx <= ri; ++dx) {
        const double ddx = cx + dx + 0.5 - px, ddy = cy + dy + 0.5 - py;
        if (ddx * ddx + ddy * ddy <= r * r) img.set(cx + dx, cy + dy, c);
      }
  }
}

// ---------------------------------------------------------------------------
std::vector<double> nice_ticks(double lo, double hi, int target) {
  std::vector<double> t;
  if (!std::isfinite(lo) || !std::isfinite(hi)) return t;
  if (hi < lo) std::swap(lo, hi);
  if (hi - lo <= 0) {
    t.push_back(lo);
    return t;
  }
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step)
    t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
  return t;
}

namespace {
std::string tick_label(double v, double step) {
  char buf[32];
  const int dec = step >= 1 ? 0 : std::min(6, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
  if (std::abs(v) >= 1e6 || (std::abs(v) < 1e-4 && v != 0))
    std::snprintf(buf, sizeof buf, "%.2g", v);
  else
    std::snprintf(buf, sizeof buf, "%.*f", dec, v);
  return buf;
}
}  // namespace

Image line_plot(const std::vector<Series>& series, const PlotLabels& labels, int width, int height) {
  Image img(width, height);
  const Rgb black{0, 0, 0}, grey{225, 225, 225};
  double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
  for (const Series& s : series)
    for (std::size_t k = 0; k < std::min(s.x.size(), s.y.size()); ++k)
      if (std::isfinite(s.x[k]) && std::isfinite(s.y[k])) {
        xlo = std::min(xlo, s.x[k]);
        xhi = std::max(xhi, s.x[k]);
        ylo = std::min(ylo, s.y[k]);
        yhi = std::max(yhi, s.y[k]);
      }
  const int L = 90, R = 20, T = 40, B = 60;
  const int pw = width - L - R, ph = height - T - B;
  draw_text(img, L, 12, labels.title, black, 2);
  if (!std::isfinite(xlo)) {
    draw_text(img, L + 20, T + ph / 2, "NO DATA", black, 2);
    return img;
  }
  auto pad = [](double& lo, double& hi) {
    if (hi - lo <= 0) {
      const double d = std::max(1e-12, std::abs(lo) * 0.05 + 1e-12);
      lo -= d;
      hi += d;
    } else {
      const double d = 0.05 * (hi - lo);
      lo -= d;
      hi += d;
    }
  };
  pad(xlo, xhi);
  pad(ylo, yhi);
  auto X = [&](double x) { return L + (x - xlo) / (xhi - xlo) * pw; };
  auto Y = [&](double y) { return T + ph - (y - ylo) / (yhi - ylo) * ph; };
  const auto xt = nice_ticks(xlo, xhi, 8), yt = nice_ticks(ylo, yhi, 6);
  const double xs = xt.size() > 1 ? xt[1] - xt[0] : 1, ys = yt.size() > 1 ? yt[1] - yt[0] : 1;
  for (double v : xt) {
    const int px = static_cast<int>(std::lround(X(v)));
    img.fill_rect(px, T, 1, ph, grey);
    img.fill_rect(px, T + ph, 1, 6, black);
    const std::string s = tick_label(v, xs);
    draw_text(img, px - text_width(s) / 2, T + ph + 10, s, black);
  }
  for (double v : yt) {
    const int py = static_cast<int>(std::lround(Y(v)));
    img.fill_rect(L, py, pw, 1, grey);
    img.fill_rect(L - 6, py, 6, 1, black);
    const std::string s = tick_label(v, ys);
    draw_text(img, L - 10 - text_width(s), py - 3, s, black);
  }
  img.fill_rect(L, T, pw, 1, black);
  img.fill_rect(L, T + ph, pw + 1, 1, black);
  img.fill_rect(L, T, 1, ph, black);
  img.fill_rect(L + pw, T, 1, ph, black);
  for (const Series& s : series) {
    for (std::size_t k = 1; k < std::min(s.x.size(), s.y.size()); ++k)
      draw_line(img, X(s.x[k - 1]), Y(s.y[k - 1]), X(s.x[k]), Y(s.y[k]), s.color, s.thickness);
    if (s.x.size() == 1) draw_line(img, X(s.x[0]), Y(s.y[0]), X(s.x[0]), Y(s.y[0]), s.color, s.thickness + 2);
  }
  draw_text(img, L + pw / 2 - text_width(labels.xlabel, 2) / 2, height - 22, labels.xlabel, black, 2);
  draw_text_vertical(img, 8, T + ph / 2 - text_width(labels.ylabel, 2) / 2, labels.ylabel, black, 2);
  int ly = T + 10;
  int lw = 0, ln = 0;
  for (const Series& s : series)
    if (!s.label.empty()) {
      lw = std::max(lw, text_width(s.label, 2));
      ++ln;
    }
  if (ln > 0) {  // legend box, so the legend stays readable over the data
    img.fill_rect(L + 6, T + 4, lw + 46, 20 * ln + 8, {255, 255, 255});
    img.fill_rect(L + 6, T + 4, lw + 46, 1, black);
    img.fill_rect(L + 6, T + 12 + 20 * ln, lw + 46, 1, black);
    img.fill_rect(L + 6, T + 4, 1, 20 * ln + 8, black);
    img.fill_rect(L + 52 + lw, T + 4, 1, 20 * ln + 9, black);
  }
  for (const Series& s : series) {
    if (s.label.empty()) continue;
    img.fill_rect(L + 12, ly + 5, 24, 3, s.color);
    draw_text(img, L + 42, ly, s.label, black, 2);
    ly += 20;
  }
  return img;
}

// ---------------------------------------------------------------------------
int picture_scale(const Grid& g, int max_width, int max_scale) {
  if (g.nx <= 0) return 1;
  return std::clamp(max_width / g.nx, 1, max_scale);
}

Image render_damage(const Grid& g, std::span<const double> damage, const std::vector<Curve>& curves, int scale) {
  if (damage.size() != g.size())
    throw RunError("damage picture: " + std::to_string(damage.size()) + " values for " + std::to_string(g.size()) +
                   " nodes");
  scale = std::max(1, scale);
  Image img(g.nx * scale, g.ny * scale);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i)
      img.fill_rect(i * scale, (g.ny - 1 - j) * scale, scale, scale, colormap(Colormap::Damage, damage[g.index(i, j)]));
  // plate outline (an intact plate is white on white otherwise)
  const Rgb edge{160, 160, 160};
  img.fill_rect(0, 0, img.width(), 1, edge);
  img.fill_rect(0, img.height() - 1, img.width(), 1, edge);
  img.fill_rect(0, 0, 1, img.height(), edge);
  img.fill_rect(img.width() - 1, 0, 1, img.height(), edge);
  auto px = [&](double x) { return (x - g.x0) / g.dx * scale; };
  auto py = [&](double y) { return (g.ny - (y - g.y0) / g.dx) * scale; };
  for (const Curve& c : curves)
    for (std::size_t k = 1; k < std::min(c.x.size(), c.y.size()); ++k)
      draw_line(img, px(c.x[k - 1]), py(c.y[k - 1]), px(c.x[k]), py(c.y[k]), c.color, c.thickness);
  return img;
}

namespace {
// Bilinear interpolation of a nodal field at grid-index coordinates (gi, gj)
// (node (i, j) at integer (i, j)); clamped at the border.
inline void bilinear(const Grid& g, std::span<const double> vx, std::span<const double> vy, double gi, double gj,
                     double& ox, double& oy) {
  gi = std::clamp(gi, 0.0, static_cast<double>(g.nx - 1));
  gj = std::clamp(gj, 0.0, static_cast<double>(g.ny - 1));
  const int i = std::min(static_cast<int>(gi), std::max(0, g.nx - 2));
  const int j = std::min(static_cast<int>(gj), std::max(0, g.ny - 2));
  const double fx = g.nx > 1 ? gi - i : 0, fy = g.ny > 1 ? gj - j : 0;
  const int i1 = std::min(i + 1, g.nx - 1), j1 = std::min(j + 1, g.ny - 1);
  const std::size_t a = g.index(i, j), b = g.index(i1, j), c = g.index(i, j1), d = g.index(i1, j1);
  ox = (1 - fy) * ((1 - fx) * vx[a] + fx * vx[b]) + fy * ((1 - fx) * vx[c] + fx * vx[d]);
  oy = (1 - fy) * ((1 - fx) * vy[a] + fx * vy[b]) + fy * ((1 - fx) * vy[c] + fx * vy[d]);
}
}  // namespace

std::vector<float> lic_texture(const Grid& g, std::span<const double> vx, std::span<const double> vy, int W, int H,
                               const LicOptions& opt) {
  if (vx.size() != g.size() || vy.size() != g.size())
    throw RunError("LIC: velocity components have " + std::to_string(vx.size()) + "/" + std::to_string(vy.size()) +
                   " values for " + std::to_string(g.size()) + " nodes");
  if (W <= 0 || H <= 0 || opt.steps < 1 || !(opt.step_px > 0)) throw RunError("LIC: bad image size or options");
  std::vector<float> noise(static_cast<std::size_t>(W) * H);
  std::mt19937 rng(opt.seed);
  std::uniform_real_distribution<float> U(0.0f, 1.0f);
  for (float& v : noise) v = U(rng);
  double vmax = 0;
  for (std::size_t n = 0; n < g.size(); ++n)
    if (std::isfinite(vx[n]) && std::isfinite(vy[n])) vmax = std::max(vmax, std::hypot(vx[n], vy[n]));
  const double vmin = 1e-12 * vmax;
  // pixel centre (px, py) -> grid index coordinates
  const double sx = static_cast<double>(g.nx) / W, sy = static_cast<double>(g.ny) / H;
  std::vector<float> out(noise.size());
  std::vector<double> w(opt.steps + 1);
  for (int s = 0; s <= opt.steps; ++s)
    w[s] = opt.hann ? 0.5 * (1 + std::cos(M_PI * s / (opt.steps + 1))) : 1.0;
  // Unit direction in pixel coordinates at pixel position (px, py); false where |v| ~ 0.
  auto dir = [&](double px, double py, double& dx, double& dy) {
    double ux, uy;
    bilinear(g, vx, vy, px * sx - 0.5, (H - py) * sy - 0.5, ux, uy);
    // grid -> pixel: x scales by 1/sx, y by -1/sy
    const double ex = ux / sx, ey = -uy / sy;
    const double m = std::hypot(ex, ey);
    if (!(m > vmin / std::max(sx, sy)) || !std::isfinite(m)) return false;
    dx = ex / m;
    dy = ey / m;
    return true;
  };
#pragma omp parallel for schedule(dynamic, 8)
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      double sum = w[0] * noise[static_cast<std::size_t>(y) * W + x], wsum = w[0];
      for (int sgn : {1, -1}) {
        double px = x + 0.5, py = y + 0.5;
        for (int s = 1; s <= opt.steps; ++s) {
          double d1x, d1y, d2x, d2y;
          if (!dir(px, py, d1x, d1y)) break;
          const double h = sgn * opt.step_px;
          if (!dir(px + 0.5 * h * d1x, py + 0.5 * h * d1y, d2x, d2y)) break;
          px += h * d2x;
          py += h * d2y;
          const int ix = static_cast<int>(std::floor(px)), iy = static_cast<int>(std::floor(py));
          if (ix < 0 || iy < 0 || ix >= W || iy >= H) break;
          sum += w[s] * noise[static_cast<std::size_t>(iy) * W + ix];
          wsum += w[s];
        }
      }
      out[static_cast<std::size_t>(y) * W + x] = static_cast<float>(sum / wsum);
    }
  return out;
}

Image render_velocity_lic(const Grid& g, std::span<const double> vx, std::span<const double> vy,
                          std::span<const double> damage, double damage_threshold, int scale, const LicOptions& opt,
                          double* v_ref_out) {
  scale = std::max(1, scale);
  const int W = g.nx * scale, H = g.ny * scale;
  const std::vector<float> L = lic_texture(g, vx, vy, W, H, opt);
  double mean = 0, var = 0;
  for (float v : L) mean += v;
  mean /= static_cast<double>(L.size());
  for (float v : L) var += (v - mean) * (v - mean);
  const double sd = std::sqrt(var / static_cast<double>(L.size()));
  std::vector<double> mag;
  mag.reserve(g.size());
  for (std::size_t n = 0; n < g.size(); ++n) {
    const double m = std::hypot(vx[n], vy[n]);
    if (std::isfinite(m)) mag.push_back(m);
  }
  double vref = 0;
  if (!mag.empty()) {
    const std::size_t k = static_cast<std::size_t>(0.99 * static_cast<double>(mag.size() - 1));
    std::nth_element(mag.begin(), mag.begin() + k, mag.end());
    vref = mag[k];
    if (!(vref > 0)) vref = *std::max_element(mag.begin(), mag.end());
  }
  if (v_ref_out) *v_ref_out = vref;
  const bool show_crack = damage.size() == g.size();
  Image img(W, H);
  const double sx = static_cast<double>(g.nx) / W, sy = static_cast<double>(g.ny) / H;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const int i = std::min(g.nx - 1, static_cast<int>((x + 0.5) * sx));
      const int j = std::min(g.ny - 1, static_cast<int>((H - y - 0.5) * sy));
      const std::size_t n = g.index(i, j);
      if (show_crack && damage[n] >= damage_threshold) {
        img.set(x, y, {40, 40, 40});
        continue;
      }
      double ux, uy;
      bilinear(g, vx, vy, (x + 0.5) * sx - 0.5, (H - y - 0.5) * sy - 0.5, ux, uy);
      const double t = vref > 0 ? std::hypot(ux, uy) / vref : 0;
      const Rgb c = colormap(Colormap::Viridis, t);
      const double lum = sd > 0 ? std::clamp(0.5 + (L[static_cast<std::size_t>(y) * W + x] - mean) / (4 * sd), 0.0, 1.0)
                                : 0.5;
      const double f = 0.25 + 0.75 * lum;  // blend: colour of |v| modulated by the LIC streaks
      img.set(x, y,
              {static_cast<std::uint8_t>(std::lround(c.r * f)), static_cast<std::uint8_t>(std::lround(c.g * f)),
               static_cast<std::uint8_t>(std::lround(c.b * f))});
    }
  return img;
}

Image with_title(const Image& img, const std::string& title, int scale) {
  const int band = 8 * scale + 12;
  const int w = std::max(img.width(), text_width(title, scale) + 20);
  Image out(w, img.height() + band);
  draw_text(out, 10, 6, title, {0, 0, 0}, scale);
  out.paste(img, 0, band);
  return out;
}

Image with_colorbar(const Image& img, Colormap map, const std::string& lo_label, const std::string& hi_label,
                    const std::string& caption) {
  const int band = 44;
  const int w = std::max(img.width(), 420);
  Image out(w, img.height() + band);
  out.paste(img, 0, 0);
  const int bx = 10 + text_width(lo_label, 2) + 8, bw = 200, by = img.height() + 10, bh = 16;
  draw_text(out, 10, by + 1, lo_label, {0, 0, 0}, 2);
  for (int k = 0; k < bw; ++k) out.fill_rect(bx + k, by, 1, bh, colormap(map, static_cast<double>(k) / (bw - 1)));
  draw_text(out, bx + bw + 8, by + 1, hi_label, {0, 0, 0}, 2);
  draw_text(out, bx + bw + 16 + text_width(hi_label, 2), by + 1, caption, {0, 0, 0}, 2);
  return out;
}

}  // namespace peritherm
