// `peritherm plot` (framework/app/plot.cpp + peritherm_plot.py, matplotlib) as a
// user runs it, on the results of tiny runs: the three pictures, --step, a panel of
// runs, a phase diagram, exit 1 (and no picture, no temporary left) when a picture
// cannot be written, exit 1 naming the Debian packages when the interpreter has no
// matplotlib or there is no interpreter, and the numpy LIC's streaks. Test cases
// that need matplotlib report SKIP when `peritherm plot --check` finds none.
#include <catch2/catch.hpp>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "support/shell.hpp"
#include "support/skip.hpp"

namespace fs = std::filesystem;
using namespace peritherm_test;

namespace {

const std::string exe = PERITHERM_EXE;

const char* kTiny = R"(domain: {length: 6 mm, width: 3 mm, horizon: 0.8 mm, m: 3}
precracks:
  - {start: [0 mm, 0.01 mm], length: 1 mm, angle: 45}
cold_front: {start: -2 mm, increment: 0.2 mm}
active_region: {mode: front, inactive_beyond: 4 mm}
thermal: {type: analytical, T0: 20 degC, T_gap: 200 degC, H: 3 mm, L_D: 1 mm}
failure: [{type: critical_stretch}]
analysis: [{type: crack}]
run: {steps: 4, output_every: 2}
output: {fields: [displacement, temperature, damage, velocity]}
)";

// The interpreter `peritherm plot` uses, or skip this test case when it finds none.
std::string plot_python_or_skip() {
  const ShellResult c = shell(exe + " plot --check");
  if (c.rc != 0) skip("no Python 3 with numpy, h5py and matplotlib: " + c.out);
  const auto a = c.out.find("python: ");
  REQUIRE(a != std::string::npos);
  const auto b = c.out.find(" (", a);
  return c.out.substr(a + 8, b - a - 8);
}

// A tiny run (6 x 3 mm, 4 steps, output every 2) into dir/run; returns its results file.
fs::path tiny_run(const fs::path& dir, const std::string& sets = "") {
  std::ofstream(dir / "tiny.yaml") << kTiny;
  const ShellResult r = shell(exe + " run " + shq((dir / "tiny.yaml").string()) + " -q --set execution.threads=1 " +
                              sets + " -o " + shq((dir / "run").string()));
  INFO(r.out);
  REQUIRE(r.rc == 0);
  REQUIRE(fs::exists(dir / "run" / "tiny.h5"));
  return dir / "run" / "tiny.h5";
}

std::uint32_t be32(const std::string& s, std::size_t at) {
  auto b = [&](std::size_t k) { return static_cast<std::uint32_t>(static_cast<unsigned char>(s[at + k])); };
  return (b(0) << 24) | (b(1) << 16) | (b(2) << 8) | b(3);
}

struct Png {
  bool ok = false;
  std::uint32_t width = 0, height = 0;
  std::uintmax_t bytes = 0;
};

// Signature, the IHDR chunk's size and the IEND chunk at the end.
Png png_info(const fs::path& p) {
  Png r;
  if (!fs::exists(p)) return r;
  const std::string s = read_text(p);
  r.bytes = s.size();
  if (s.size() < 45 || s.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0 || s.compare(12, 4, "IHDR") != 0) return r;
  r.width = be32(s, 16);
  r.height = be32(s, 20);
  r.ok = s.compare(s.size() - 8, 4, "IEND") == 0;
  return r;
}

bool has_temporaries(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().extension() == ".tmp") return true;
  return false;
}

}  // namespace

TEST_CASE("plot draws damage map, velocity LIC and tip history of a run", "[plot]") {
  plot_python_or_skip();
  const fs::path d = fresh_dir("plot_three");
  const fs::path h5 = tiny_run(d);
  const ShellResult p = shell(exe + " plot " + shq(h5.string()));
  INFO(p.out);
  REQUIRE(p.rc == 0);
  for (const char* name : {"damage.png", "velocity_lic.png", "tip_history.png"}) {
    INFO(name);
    const Png png = png_info(d / "run" / name);  // default: beside the results file
    CHECK(png.ok);
    CHECK(png.bytes > 10000);  // axes, labels, colour bar: not an empty canvas
    CHECK(png.width >= 800);
    CHECK(png.height >= 300);
    CHECK_THAT(p.out, Catch::Contains(name));
  }
  CHECK_FALSE(has_temporaries(d / "run"));

  // another step into another folder; the errors
  const ShellResult s2 = shell(exe + " plot " + shq(h5.string()) + " --step 2 -o " + shq((d / "s2").string()));
  INFO(s2.out);
  CHECK(s2.rc == 0);
  CHECK(png_info(d / "s2" / "damage.png").ok);
  const ShellResult missing_step = shell(exe + " plot " + shq(h5.string()) + " --step 3 -o " + shq(d.string()));
  CHECK(missing_step.rc == 1);
  CHECK_THAT(missing_step.out, Catch::Contains("no output step 3") && Catch::Contains("000002"));
  CHECK(shell(exe + " plot " + shq(h5.string()) + " --step x").rc == 2);
  CHECK(shell(exe + " plot").rc == 2);
  CHECK(shell(exe + " plot " + shq(h5.string()) + " " + shq(h5.string())).rc == 2);
  const ShellResult nofile = shell(exe + " plot " + shq((d / "nope.h5").string()));
  CHECK(nofile.rc == 1);
  CHECK_THAT(nofile.out, Catch::Contains("no such results file"));
  std::ofstream(d / "junk.h5") << "not hdf5";
  const ShellResult junk = shell(exe + " plot " + shq((d / "junk.h5").string()));
  CHECK(junk.rc == 1);
  CHECK_THAT(junk.out, Catch::Contains("junk.h5"));
}

TEST_CASE("plot exits 1 and leaves no file when a picture cannot be written", "[plot]") {
  plot_python_or_skip();
  const fs::path d = fresh_dir("plot_unwritable");
  const fs::path h5 = tiny_run(d);
  // -o below a regular file: the folder cannot be made
  std::ofstream(d / "file") << "x";
  const ShellResult a = shell(exe + " plot " + shq(h5.string()) + " -o " + shq((d / "file" / "pics").string()));
  INFO(a.out);
  CHECK(a.rc == 1);
  CHECK_THAT(a.out, Catch::Contains("cannot create"));
  // a folder where damage.png should go: the rename fails after the picture was drawn
  fs::create_directories(d / "pics" / "damage.png");
  const ShellResult b = shell(exe + " plot " + shq(h5.string()) + " -o " + shq((d / "pics").string()));
  INFO(b.out);
  CHECK(b.rc == 1);
  CHECK_THAT(b.out, Catch::Contains("cannot write") && Catch::Contains("damage.png"));
  CHECK(fs::is_directory(d / "pics" / "damage.png"));
  CHECK_FALSE(has_temporaries(d / "pics"));
  // a file system that takes no new files (even for root)
  const ShellResult c = shell(exe + " plot --panel " + shq(h5.string()) + " -o /proc/peritherm_panel.png");
  INFO(c.out);
  CHECK(c.rc == 1);
  CHECK_THAT(c.out, Catch::Contains("cannot write /proc/peritherm_panel.png"));
  CHECK_FALSE(fs::exists("/proc/peritherm_panel.png"));
}

TEST_CASE("plot without python3 says which packages to install", "[plot]") {
  const fs::path d = fresh_dir("plot_nopython");
  std::ofstream(d / "r.h5") << "never read";
  const ShellResult none = shell("PERITHERM_PYTHON=" + shq((d / "no" / "python3").string()) + " " + exe + " plot " +
                                 shq((d / "r.h5").string()) + " -o " + shq((d / "pics").string()));
  INFO(none.out);
  CHECK(none.rc == 1);
  CHECK_THAT(none.out, Catch::Contains("no/python3: not found") && Catch::Contains("python3-matplotlib") &&
                           Catch::Contains("python3-h5py") && Catch::Contains("PERITHERM_PYTHON"));
  CHECK_FALSE(fs::exists(d / "pics"));
}

TEST_CASE("plot with a python3 whose matplotlib is missing says which package to install", "[plot]") {
  // The interpreter plot uses, with matplotlib hidden by a PYTHONPATH entry whose
  // `import matplotlib` fails: numpy and h5py are still there.
  const std::string py = plot_python_or_skip();
  const fs::path d = fresh_dir("plot_nompl");
  std::ofstream(d / "r.h5") << "never read";
  fs::create_directories(d / "shadow" / "matplotlib");
  std::ofstream(d / "shadow" / "matplotlib" / "__init__.py") << "raise ImportError('hidden by test_plot')\n";
  std::ofstream(d / "python3") << "#!/bin/sh\nPYTHONPATH=" << shq((d / "shadow").string()) << " exec " << shq(py)
                               << " \"$@\"\n";
  fs::permissions(d / "python3", fs::perms::owner_all);
  const ShellResult nompl = shell("PERITHERM_PYTHON=" + shq((d / "python3").string()) + " " + exe + " plot " +
                                  shq((d / "r.h5").string()) + " -o " + shq((d / "pics").string()));
  INFO(nompl.out);
  CHECK(nompl.rc == 1);
  CHECK_THAT(nompl.out, Catch::Contains("cannot import numpy, h5py or matplotlib") &&
                            Catch::Contains("apt-get install python3-numpy python3-h5py python3-matplotlib"));
  CHECK_FALSE(fs::exists(d / "pics"));
  // the script on its own names the module and its package
  const ShellResult direct = shell("PYTHONPATH=" + shq((d / "shadow").string()) + " " + shq(py) + " " +
                                   shq((fs::path(exe).parent_path() / "peritherm_plot.py").string()) + " " +
                                   shq((d / "r.h5").string()));
  INFO(direct.out);
  CHECK(direct.rc == 3);
  CHECK_THAT(direct.out, Catch::Contains("cannot import matplotlib (hidden by test_plot)") &&
                             Catch::Contains("apt-get install python3-matplotlib"));
}

TEST_CASE("plot --panel draws several runs in one figure", "[plot]") {
  plot_python_or_skip();
  const fs::path a = fresh_dir("plot_panel_a"), b = fresh_dir("plot_panel_b");
  const fs::path ha = tiny_run(a), hb = tiny_run(b, "--set thermal.T_gap=300");
  const fs::path out = a / "panel.png";
  const ShellResult p = shell(exe + " plot --panel " + shq(ha.string()) + " " + shq(hb.string()) +
                              " --labels 'T_gap 200,T_gap 300' -o " + shq(out.string()));
  INFO(p.out);
  REQUIRE(p.rc == 0);
  const Png png = png_info(out);
  CHECK(png.ok);
  CHECK(png.bytes > 10000);
  // two plates of 6 x 3 mm stacked: taller for its width than one plate's damage map
  REQUIRE(shell(exe + " plot " + shq(ha.string())).rc == 0);
  const Png one = png_info(a / "run" / "damage.png");
  REQUIRE(one.ok);
  CHECK(static_cast<double>(png.height) / png.width > 1.3 * one.height / one.width);
  CHECK(shell(exe + " plot --panel " + shq(ha.string()) + " --labels a,b -o " + shq(out.string())).rc == 1);
}

TEST_CASE("plot --phase-diagram draws a sweep table with the paper's markers", "[plot][sweep]") {
  plot_python_or_skip();
  const fs::path d = fresh_dir("plot_phase");
  std::ofstream(d / "sweep.csv")
      << "v,domain.width,crack.type,crack.wavelength,crack.amplitude,crack.tip_x,crack.branches,run.wall_seconds,run.status\n"
         "0.05 mm/s,6 mm,none,.nan,.nan,0.001,0,1,completed\n"
         "0.05 mm/s,10 mm,straight,.nan,.nan,0.02,1,1,completed\n"
         "0.05 mm/s,15 mm,oscillating,0.012,0.002,0.02,1,1,completed\n"
         "0.05 mm/s,18 mm,branched,.nan,.nan,0.02,2,1,completed\n"
         "0.5 mm/s,6 mm,irregular,.nan,.nan,0.02,1,1,completed\n"
         "0.5 mm/s,10 mm,,,,,,,missing\n";
  const ShellResult p = shell(exe + " plot --phase-diagram " + shq((d / "sweep.csv").string()));
  INFO(p.out);
  REQUIRE(p.rc == 0);
  const Png png = png_info(d / "phase_diagram.png");  // default: beside the table
  CHECK(png.ok);
  CHECK(png.bytes > 10000);
  std::ofstream(d / "bad.csv") << "a,b\n1,2\n";
  const ShellResult bad = shell(exe + " plot --phase-diagram " + shq((d / "bad.csv").string()));
  CHECK(bad.rc == 1);
  CHECK_THAT(bad.out, Catch::Contains("no crack.type column"));
}

TEST_CASE("numpy LIC: streaks along a uniform field, the noise itself for a zero field", "[plot][lic]") {
  const std::string py = plot_python_or_skip();
  const fs::path d = fresh_dir("plot_lic");
  std::ofstream(d / "lic.py") << R"py(
import sys
sys.path.insert(0, sys.argv[1])
import numpy as np
import peritherm_plot as pp

def corr(t, sx, sy):
    a = t[40:-40, 40:-40]
    b = t[40 + sy:t.shape[0] - 40 + sy, 40 + sx:t.shape[1] - 40 + sx]
    a = a - a.mean(); b = b - b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))

W = H = 160
for (vx, vy), along, across in (((1, 0), (6, 0), (0, 6)), ((0, 1), (0, 6), (6, 0)),
                                ((1, 1), (4, 4), (4, -4))):
    V = np.zeros((40, 40, 2)); V[..., 0] = vx; V[..., 1] = vy
    t = pp.lic_texture(V, W, H)
    ca, cc = corr(t, *along), corr(t, *across)
    print("field", (vx, vy), "corr along", round(ca, 3), "across", round(cc, 3))
    assert ca > 0.6 and abs(cc) < 0.15, (ca, cc)
z = pp.lic_texture(np.zeros((40, 40, 2)), 50, 50)
noise = np.random.default_rng(12345).random(50 * 50).astype(np.float32).reshape(50, 50)
assert np.allclose(z, noise), "zero field: the noise itself"
print("LIC_OK")
)py";
  const ShellResult r = shell(shq(py) + " " + shq((d / "lic.py").string()) + " " +
                              shq(fs::path(exe).parent_path().string()));
  INFO(r.out);
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("LIC_OK"));
}
