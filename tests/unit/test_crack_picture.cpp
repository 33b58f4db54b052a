// Pictures: PNG validity, colormap, font/plot smoke, LIC streak direction, and
// `peritherm plot` end to end on a synthetic results file.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "analysis_crack.hpp"
#include "crack_test_util.hpp"
#include "io/h5.hpp"
#include "io/picture.hpp"
#include "run/plugin.hpp"
// plot.cpp belongs to the app target; compiled into this test so that
// plot_result is tested without spawning the executable.
#include "app/plot.cpp"

using namespace peritherm;
namespace fs = std::filesystem;

namespace {
const std::string kDir = PERITHERM_BINARY_DIR "/tests/tmp_crack_picture";

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3];
}

// Pearson correlation of the texture with itself shifted by (sx, sy) pixels.
double autocorr(const std::vector<float>& t, int W, int H, int sx, int sy) {
  double ma = 0, mb = 0, n = 0;
  for (int y = 40; y < H - 40; ++y)
    for (int x = 40; x < W - 40; ++x) {
      ma += t[y * W + x];
      mb += t[(y + sy) * W + x + sx];
      n += 1;
    }
  ma /= n;
  mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (int y = 40; y < H - 40; ++y)
    for (int x = 40; x < W - 40; ++x) {
      const double a = t[y * W + x] - ma, b = t[(y + sy) * W + x + sx] - mb;
      sab += a * b;
      saa += a * a;
      sbb += b * b;
    }
  return sab / std::sqrt(saa * sbb);
}
}  // namespace

TEST_CASE("PNG written is a valid PNG and reads back pixel for pixel", "[crack][picture]") {
  fs::create_directories(kDir);
  Image img(37, 23, {10, 20, 30});
  img.set(0, 0, {255, 0, 0});
  img.set(36, 22, {0, 255, 0});
  draw_text(img, 2, 2, "Ab1.", {255, 255, 255});
  const std::string p = kDir + "/t.png";
  write_png(img, p);
  // header by hand: signature, then the IHDR chunk with width and height (big endian)
  std::ifstream in(p, std::ios::binary);
  unsigned char h[24];
  in.read(reinterpret_cast<char*>(h), 24);
  REQUIRE(in.gcount() == 24);
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  CHECK(std::equal(sig, sig + 8, h));
  CHECK(std::string(reinterpret_cast<char*>(h + 12), 4) == "IHDR");
  CHECK(be32(h + 16) == 37);
  CHECK(be32(h + 20) == 23);
  // and through libpng (which checks every chunk CRC and the zlib stream)
  const Image back = read_png(p);
  REQUIRE(back.width() == 37);
  REQUIRE(back.height() == 23);
  CHECK(back.data() == img.data());  // lossless
  CHECK_THROWS_WITH(write_png(img, kDir + "/no/such/dir/x.png"), Catch::Contains("cannot open"));
  CHECK_THROWS_WITH(read_png(kDir + "/missing.png"), Catch::Contains("cannot open"));
}

TEST_CASE("colormap end points and monotone luminance", "[crack][picture]") {
  const Rgb a = colormap(Colormap::Viridis, 0), b = colormap(Colormap::Viridis, 1);
  CHECK((a.r == 68 && a.g == 1 && a.b == 84));  // matplotlib viridis(0)
  CHECK((b.r == 253 && b.g == 231 && b.b == 37));
  // perceptual ordering: luminance (Rec. 709) increases along viridis and decreases along Damage
  auto lum = [](Rgb c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; };
  for (int k = 1; k <= 50; ++k) {
    CHECK(lum(colormap(Colormap::Viridis, k / 50.0)) > lum(colormap(Colormap::Viridis, (k - 1) / 50.0)));
    CHECK(lum(colormap(Colormap::Damage, k / 50.0)) < lum(colormap(Colormap::Damage, (k - 1) / 50.0)));
  }
  const Rgb g = colormap(Colormap::Viridis, std::nan(""));
  CHECK(g.r == 128);
}

TEST_CASE("nice ticks and a line plot", "[crack][picture]") {
  const auto t = nice_ticks(0.0, 23.0, 6);
  REQUIRE(t.size() >= 4);
  CHECK(t.front() == 0.0);
  CHECK(t[1] - t[0] == Approx(5.0));
  Series s;
  for (int k = 0; k <= 100; ++k) {
    s.x.push_back(k);
    s.y.push_back(std::sin(k / 10.0));
  }
  s.label = "SINE";
  s.color = {200, 0, 0};
  const Image img = line_plot({s}, {"TITLE", "STEP", "Y (MM)"}, 600, 400);
  int red = 0;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x)
      if (img.get(x, y).r == 200 && img.get(x, y).g == 0) ++red;
  CHECK(red > 500);  // a 2-px line over ~500 px of plot width, plus the legend swatch
  write_png(img, kDir + "/plot.png");
}

TEST_CASE("LIC of a uniform field gives streaks along the field", "[crack][picture]") {
  Grid g;
  g.nx = 100;
  g.ny = 100;
  g.dx = 1e-4;
  g.x0 = 0;
  g.y0 = 0;
  const int W = 200, H = 200;  // 2 pixels per node
  struct Dir {
    double vx, vy;
    int ax, ay;  // a lag of 6 px along (ax, ay) (image y points down) and across (-ay, ax)
  };
  for (const Dir& d : {Dir{1, 0, 6, 0}, Dir{0, 1, 0, 6}, Dir{1, 1, 4, -4}}) {
    std::vector<double> vx(g.size(), d.vx * 1e-6), vy(g.size(), d.vy * 1e-6);
    const std::vector<float> t = lic_texture(g, vx, vy, W, H);
    const double along = autocorr(t, W, H, d.ax, d.ay), across = autocorr(t, W, H, -d.ay, d.ax);
    INFO("v = (" << d.vx << ", " << d.vy << "): corr along " << along << ", across " << across);
    // Hann kernel over +-20 px: two streamlines 6 px apart share most of their weighted samples,
    // theory ~0.8 along; across, the streamlines sample disjoint noise: ~0 (|corr| < 0.1 for 14k px)
    CHECK(along > 0.6);
    CHECK(std::abs(across) < 0.15);
  }
  // zero field: no streamlines, the texture is the noise itself (no crash, no NaN)
  std::vector<double> z(g.size(), 0.0);
  const std::vector<float> t0 = lic_texture(g, z, z, 50, 50);
  for (float v : t0) REQUIRE((v >= 0 && v <= 1));
}

TEST_CASE("LIC picture of a vortex and damage map with a path", "[crack][picture]") {
  Grid g;
  g.nx = 120;
  g.ny = 80;
  g.dx = 1e-4;
  g.x0 = 0;
  g.y0 = -4e-3;
  std::vector<double> vx(g.size()), vy(g.size()), D(g.size(), 0.0);
  for (int j = 0; j < g.ny; ++j)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.x(i) - 6e-3, y = g.y(j);
      vx[g.index(i, j)] = -y;
      vy[g.index(i, j)] = x;
      D[g.index(i, j)] = std::abs(y) < 1.5e-4 && g.x(i) < 5e-3 ? 0.45 : 0.0;
    }
  double vref = 0;
  const Image lic = render_velocity_lic(g, vx, vy, D, 0.35, 3, LicOptions{}, &vref);
  CHECK(lic.width() == 360);
  CHECK(lic.height() == 240);
  CHECK(vref > 0);
  write_png(lic, kDir + "/vortex_lic.png");
  Curve c;
  c.x = {0.0, 5e-3};
  c.y = {0.0, 0.0};
  const Image dm = render_damage(g, D, {c}, 2);
  // the path colour at the centre line in the middle of the path
  const Rgb p = dm.get(50, 80);
  CHECK((p.r == c.color.r && p.g == c.color.g && p.b == c.color.b));
  // an undamaged pixel far from it is white
  const Rgb w = dm.get(230, 10);  // (inside the 1-px grey outline)
  CHECK((w.r == 255 && w.g == 255 && w.b == 255));
}

TEST_CASE("peritherm plot on a synthetic results file", "[crack][picture]") {
  using namespace crack_test;
  constexpr double mm = 1e-3, delta = 0.4e-3;
  Plate p;
  p.init(16 * mm, 6 * mm, delta);
  cut_segment(p, 0, 0, 1 * mm, 0);
  cut_sine(p, 1 * mm, 14 * mm, 0.8 * mm, 4 * mm, 0, 0.05 * mm);
  p.update_damage();
  const std::string file = kDir + "/result.h5";
  fs::create_directories(kDir);
  {
    H5File f = H5File::create(file);
    f.attr("/grid", "nx", static_cast<long long>(p.g.nx));
    f.attr("/grid", "ny", static_cast<long long>(p.g.ny));
    f.attr("/grid", "dx", p.g.dx);
    f.attr("/grid", "x0", p.g.x0);
    f.attr("/grid", "y0", p.g.y0);
    const std::size_t N = p.g.size();
    std::vector<double> vel(2 * N);  // a vortex about (8 mm, 0), rows [vx, vy]
    for (std::size_t n = 0; n < N; ++n) {
      vel[2 * n] = -p.g.yn(n);
      vel[2 * n + 1] = p.g.xn(n) - 8 * mm;
    }
    f.write("/steps/000010/damage", p.damage);
    f.write("/steps/000010/velocity", vel, {N, 2});
    f.attr("/steps/000010", "step", 10LL);
    crack::CrackAnalysis a(crack::CrackOptions::for_plate(p.g, delta, 1 * mm));
    a.write(f);  // tip history is empty here: the plot then has "NO DATA"
  }
  const std::string out = kDir + "/pics";
  fs::remove_all(out);
  const auto files = plot_result(file, std::nullopt, out);
  CHECK(files.size() == 3);
  for (const char* name : {"damage.png", "velocity_lic.png", "tip_history.png"}) {
    INFO(name);
    REQUIRE(fs::exists(out + "/" + name));
    const Image img = read_png(out + "/" + name);
    CHECK(img.width() > 100);
  }
  // errors: a step that is not there, a missing file; usage errors return 2
  CHECK_THROWS_WITH(plot_result(file, 7, out), Catch::Contains("no output step 7") && Catch::Contains("000010"));
  CHECK_THROWS_WITH(plot_result(kDir + "/nope.h5", std::nullopt, out), Catch::Contains("no such results file"));
  std::string a0 = "plot", a1 = "--step", a2 = "x";
  char* argv[] = {a0.data(), a1.data(), a2.data()};
  CHECK(plot_command(3, argv) == 2);
  std::string b1 = file, b2 = "-o", b3 = out, b4 = "--step", b5 = "10";
  char* argv2[] = {a0.data(), b1.data(), b2.data(), b3.data(), b4.data(), b5.data()};
  CHECK(plot_command(6, argv2) == 0);
}
