// Opens the XDMF sidecar with ParaView's own reader (pvpython, headless) when
// pvpython is installed; otherwise it reports SKIP to CTest (support/skip.hpp;
// Debian's paraview + python3-paraview: `XDMF_READER=1 ./setup.sh`).
// What it checks: the temporal collection's time values, that the 2D grid
// lies in the XY plane with the node coordinates of Grid, and that the
// 2-component Displacement arrives as a 3-component vector (ux, uy, 0).
#include <catch2/catch.hpp>

#include <cstdlib>
#include <fstream>

#include "core/log.hpp"
#include "grid/grid.hpp"
#include "io/output.hpp"
#include "run/material.hpp"
#include "run/plugin.hpp"
#include "support/skip.hpp"
#include "unit/io_test_util.hpp"

using namespace peritherm;

TEST_CASE("ParaView's XDMF reader opens the sidecar (skipped without pvpython)", "[io][xdmf][paraview]") {
  if (std::system("command -v pvpython > /dev/null 2>&1") != 0)
    peritherm_test::skip("pvpython not found: the real ParaView check needs paraview python3-paraview");
  io_test::TempDir dir("pv");
  const std::string h5 = dir / "pv.h5";
  Grid g = Grid::rectangle(2e-3, 1e-3, 0.25e-3, -1e-3, -0.5e-3);  // 8 x 4 nodes
  Stencil st = Stencil::build(0.75e-3, 3);
  BondState b(g, st);
  Fields f;
  f.resize(g.size());
  const std::size_t N = g.size();
  for (std::size_t n = 0; n < N; ++n) {
    f.u[n] = 1.0 + n;
    f.u[N + n] = -2.0 - n;
    f.T[n] = 300.0 + n;
  }
  Material m;
  Log log(Log::Quiet);
  {
    OutputWriter w(h5, g, "d: 1\n", "test");
    for (int s = 0; s < 3; ++s) {
      RunState rs{g, st, m, b, f, StepInfo{s, 3, 0, 0}, 0, log};
      w.write_step(rs, {"displacement", "velocity", "temperature", "damage"}, false);
    }
    w.finalize("completed");
  }
  const std::string script = dir / "check.py";
  std::ofstream(script) << R"py(
import sys
from paraview.simple import XDMFReader
from paraview import servermanager
r = XDMFReader(FileNames=[sys.argv[1]])
ts = [float(t) for t in r.TimestepValues]
assert ts == [0.0, 1.0, 2.0], ts
r.UpdatePipeline(2.0)
d = servermanager.Fetch(r)
if d.IsA('vtkCompositeDataSet'):
    it = d.NewIterator(); it.InitTraversal(); d = it.GetCurrentDataObject()
assert d.GetNumberOfPoints() == 32, d.GetNumberOfPoints()
# node 9 = (i=1, j=1): x = -1e-3 + 1.5 * 0.25e-3, y = -0.5e-3 + 1.5 * 0.25e-3
p = d.GetPoint(9)
assert abs(p[0] - (-1e-3 + 1.5 * 0.25e-3)) < 1e-12 and abs(p[1] - (-0.5e-3 + 1.5 * 0.25e-3)) < 1e-12 and p[2] == 0.0, p
u = d.GetPointData().GetArray('Displacement')
assert u.GetNumberOfComponents() == 3, u.GetNumberOfComponents()
assert u.GetTuple3(9) == (10.0, -11.0, 0.0), u.GetTuple3(9)
T = d.GetPointData().GetArray('Temperature')
assert T.GetTuple1(9) == 309.0, T.GetTuple1(9)
print('PERITHERM_XDMF_OK')
)py";
  const std::string logf = dir / "pv.log";
  const std::string cmd = "pvpython --force-offscreen-rendering " + script + " " + (dir / "pv.xmf") + " > " + logf +
                          " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string out = io_test::slurp(logf);
  INFO("pvpython output:\n" << out);
  CHECK(rc == 0);
  CHECK(out.find("PERITHERM_XDMF_OK") != std::string::npos);
}
