// A run's XDMF sidecar opened by a real reader: VTK's Xdmf2 reader
// (vtkmodules.vtkIOXdmf2.vtkXdmfReader, the reader behind ParaView's "XDMF
// Reader"), in pvpython or in a python3 that has it (Debian: python3-paraview;
// Debian's python3-vtk9 has no Xdmf module). Checks the time steps, the node
// count and coordinates, the field names and sizes, and values against the HDF5
// file. Reports SKIP when no such reader is installed (`XDMF_READER=1 ./setup.sh`).
#include <catch2/catch.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "io/h5.hpp"
#include "support/shell.hpp"
#include "support/skip.hpp"

namespace fs = std::filesystem;
using namespace peritherm_test;

namespace {

// "pvpython --force-offscreen-rendering" or a python3 with vtkIOXdmf2, or "".
std::string xdmf_python() {
  if (shell("command -v pvpython").rc == 0 &&
      shell("pvpython --force-offscreen-rendering -c 'import vtkmodules.vtkIOXdmf2'").rc == 0)
    return "pvpython --force-offscreen-rendering";
  for (const char* py : {"python3", "/usr/bin/python3"})
    if (shell(std::string(py) + " -c 'import vtkmodules.vtkIOXdmf2'").rc == 0) return py;
  return "";
}

const char* kDeck = R"(domain: {length: 6 mm, width: 3 mm, horizon: 0.8 mm, m: 3}
precracks:
  - {start: [0 mm, 0.01 mm], length: 1 mm, angle: 45}
cold_front: {start: -2 mm, increment: 0.2 mm}
active_region: {mode: front, inactive_beyond: 4 mm}
thermal: {type: analytical, T0: 20 degC, T_gap: 300 degC, H: 3 mm, L_D: 1 mm}
failure: [{type: critical_stretch}]
run: {steps: 6, output_every: 3}
output: {fields: [displacement, temperature, damage, velocity, fixed]}
)";

const char* kCheck = R"py(
import sys
from vtkmodules.vtkIOXdmf2 import vtkXdmfReader
from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as SDDP
xmf, nx, ny, node, x, y = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5]), float(sys.argv[6])
expect = {}
for kv in sys.argv[7:]:
    k, v = kv.split("=")
    expect[k] = [float(c) for c in v.split(",")]
r = vtkXdmfReader()
r.SetFileName(xmf)
r.UpdateInformation()
ts = list(r.GetOutputInformation(0).Get(SDDP.TIME_STEPS()) or [])
print("time steps", ts)
assert ts == [0.0, 3.0, 6.0], ts
r.UpdateTimeStep(6.0)
d = r.GetOutputDataObject(0)
if d.IsA("vtkCompositeDataSet"):
    it = d.NewIterator(); it.InitTraversal(); d = it.GetCurrentDataObject()
print("data", d.GetClassName(), d.GetNumberOfPoints())
assert d.GetNumberOfPoints() == nx * ny, (d.GetNumberOfPoints(), nx * ny)
p = d.GetPoint(node)
assert abs(p[0] - x) < 1e-12 and abs(p[1] - y) < 1e-12 and p[2] == 0.0, (p, x, y)
pd = d.GetPointData()
names = sorted(pd.GetArrayName(k) for k in range(pd.GetNumberOfArrays()))
print("arrays", names)
assert names == ["Damage", "Displacement", "Fixed", "Temperature", "Velocity"], names
for name, want in expect.items():
    a = pd.GetArray(name)
    assert a.GetNumberOfTuples() == nx * ny, (name, a.GetNumberOfTuples())
    comps = 3 if len(want) == 2 else 1
    assert a.GetNumberOfComponents() == comps, (name, a.GetNumberOfComponents())
    got = a.GetTuple(node)
    print(name, got, want)
    assert all(abs(g - w) <= 1e-12 * max(1.0, abs(w)) for g, w in zip(got, want)), (name, got, want)
    if comps == 3:
        assert got[2] == 0.0, (name, got)
print("PERITHERM_XDMF_OK")
)py";

std::string num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

}  // namespace

TEST_CASE("VTK's XDMF reader opens a run's sidecar: steps, nodes, fields, values", "[io][xdmf]") {
  const std::string py = xdmf_python();
  if (py.empty())
    skip("no VTK XDMF reader (pvpython, or python3 with vtkmodules.vtkIOXdmf2: Debian paraview python3-paraview)");
  const fs::path d = fresh_dir("xdmf_reader");
  std::ofstream(d / "x.yaml") << kDeck;
  const ShellResult run = shell(std::string(PERITHERM_EXE) + " run " + shq((d / "x.yaml").string()) +
                                " -q --set execution.threads=1 -o " + shq((d / "run").string()));
  INFO(run.out);
  REQUIRE(run.rc == 0);
  const fs::path h5 = d / "run" / "x.h5", xmf = d / "run" / "x.xmf";
  REQUIRE(fs::exists(xmf));
  // what the reader must see, from the HDF5 file: a node in the hot, deformed part
  const peritherm::H5File f = peritherm::H5File::open_read(h5.string());
  const long long nx = f.attr_int("/grid", "nx"), ny = f.attr_int("/grid", "ny");
  const std::vector<double> gx = f.read_doubles("/grid/x"), gy = f.read_doubles("/grid/y");
  const long long i = nx / 2, j = ny / 4;
  const std::size_t n = static_cast<std::size_t>(j * nx + i);
  const std::string s = "/steps/000006/";
  const auto u = f.read_doubles(s + "displacement"), v = f.read_doubles(s + "velocity");
  const auto T = f.read_doubles(s + "temperature"), D = f.read_doubles(s + "damage");
  const auto fixed = f.read_u8(s + "fixed");
  REQUIRE(u[2 * n] != 0.0);  // a value that can be told from a zero-filled array
  std::string cmd = py + " " + shq((d / "check.py").string()) + " " + shq(xmf.string()) + " " +
                    std::to_string(nx) + " " + std::to_string(ny) + " " + std::to_string(n) + " " + num(gx[i]) + " " +
                    num(gy[j]) + " Displacement=" + num(u[2 * n]) + "," + num(u[2 * n + 1]) + " Velocity=" +
                    num(v[2 * n]) + "," + num(v[2 * n + 1]) + " Temperature=" + num(T[n]) + " Damage=" + num(D[n]) +
                    " Fixed=" + std::to_string(static_cast<int>(fixed[n]));
  std::ofstream(d / "check.py") << kCheck;
  const ShellResult r = shell(cmd);
  INFO(cmd << "\n" << r.out);
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Catch::Contains("PERITHERM_XDMF_OK"));
}
