#include "core/format.hpp"
#include "io/output.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <set>

#include "core/error.hpp"
#include "io/atomic_file.hpp"
#include "run/plugin.hpp"

namespace peritherm {

namespace {

std::string num(double v) { return format_g(v, 17); }

// Field name -> (XDMF attribute name, components, dataset type for XDMF).
struct FieldInfo {
  const char* name;
  const char* xdmf;
  int components;
  const char* number_type;
  int precision;
};
const FieldInfo kFields[] = {
    {"displacement", "Displacement", 2, "Float", 8},
    {"velocity", "Velocity", 2, "Float", 8},
    {"temperature", "Temperature", 1, "Float", 8},
    {"damage", "Damage", 1, "Float", 8},
    {"fixed", "Fixed", 1, "UChar", 1},
};

std::string xml_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

}  // namespace

const std::vector<std::string>& OutputWriter::known_fields() {
  static const std::vector<std::string> k = [] {
    std::vector<std::string> v;
    for (auto& f : kFields) v.push_back(f.name);
    return v;
  }();
  return k;
}

std::string OutputWriter::step_group(int step) {
  char b[32];
  std::snprintf(b, sizeof b, "/steps/%06d", step);
  return b;
}

std::string OutputWriter::xdmf_path() const {
  std::filesystem::path p(final_path_);
  if (p.extension() == ".h5" || p.extension() == ".hdf5") return p.replace_extension(".xmf").string();
  return final_path_ + ".xmf";
}

OutputWriter::OutputWriter(std::string final_path, const Grid& grid, const std::string& deck,
                           const std::string& version)
    : OutputWriter(std::move(final_path), grid, deck, version, Options{}) {}

OutputWriter::OutputWriter(std::string final_path, const Grid& grid, const std::string& deck,
                           const std::string& version, Options options)
    : final_path_(std::move(final_path)), options_(options) {
  if (final_path_.empty()) throw RunError("output file name is empty");
  nx_ = grid.nx, ny_ = grid.ny, dx_ = grid.dx, x0_ = grid.x0, y0_ = grid.y0;
  file_ = H5File::create(partial_path());
  file_.set_deflate(options_.compression);
  file_.attr("/", "version", version);
  file_.attr("/", "status", std::string("running"));
  file_.attr("/grid", "nx", static_cast<long long>(nx_));
  file_.attr("/grid", "ny", static_cast<long long>(ny_));
  file_.attr("/grid", "dx", dx_);
  file_.attr("/grid", "x0", x0_);
  file_.attr("/grid", "y0", y0_);
  std::vector<double> x(nx_), y(ny_);
  for (int i = 0; i < nx_; ++i) x[i] = grid.x(i);
  for (int j = 0; j < ny_; ++j) y[j] = grid.y(j);
  file_.write("/grid/x", x);
  file_.write("/grid/y", y);
  file_.write_string("/deck", deck);
  // On disk now: a run that fails before its first output step still leaves
  // a readable file (grid and deck), not an HDF5 file without its metadata.
  file_.flush();
  last_flush_ = std::chrono::steady_clock::now();
}

OutputWriter OutputWriter::resume(const std::string& final_path, int last_step, Options options) {
  OutputWriter w;
  w.final_path_ = final_path;
  w.options_ = options;
  std::error_code ec;
  const std::string partial = w.partial_path();
  if (!std::filesystem::exists(partial, ec)) {
    if (std::filesystem::exists(final_path, ec)) {
      rename_atomic(final_path, partial);  // a finalized (failed) run goes on
    } else {
      throw RunError("cannot resume output: neither '" + partial + "' nor '" + final_path + "' exists");
    }
  }
  w.file_ = H5File::open_rw(partial);
  w.file_.set_deflate(options.compression);
  H5File& f = w.file_;
  if (!f.exists("/grid") || !f.has_attr("/grid", "nx"))
    throw RunError("cannot resume output '" + partial + "': no /grid (not a Peritherm results file)");
  w.nx_ = static_cast<int>(f.attr_int("/grid", "nx"));
  w.ny_ = static_cast<int>(f.attr_int("/grid", "ny"));
  w.dx_ = f.attr_double("/grid", "dx");
  w.x0_ = f.attr_double("/grid", "x0");
  w.y0_ = f.attr_double("/grid", "y0");
  for (int s : w.steps())
    if (s > last_step) f.remove(step_group(s));
  if (f.exists("/statistics/step")) {
    const auto st = f.read_i64("/statistics/step");
    for (const auto& name : f.children("/statistics")) {
      if (name == "step") continue;
      const auto v = f.read_doubles("/statistics/" + name);
      for (std::size_t r = 0; r < st.size() && r < v.size(); ++r)
        if (st[r] <= last_step && !std::isnan(v[r])) w.stats_[static_cast<int>(st[r])][name] = v[r];
    }
    for (auto s : st)
      if (s <= last_step) w.stats_[static_cast<int>(s)];  // keep rows with no values too
  }
  w.stencil_written_ = f.exists("/stencil");
  f.attr("/", "status", std::string("running"));
  w.write_statistics();  // truncated series on disk now, not only at the next flush
  f.flush();
  w.last_flush_ = std::chrono::steady_clock::now();
  return w;
}

OutputWriter::~OutputWriter() {
  if (finalized_ || !file_.is_open()) return;
  if (file_.broken()) {
    file_.abandon();  // the .partial keeps what the last flush wrote
    return;
  }
  try {
    write_statistics();
    file_.close();
  } catch (...) {
    // A destructor must not throw; the .partial file keeps what was flushed.
  }
}

void OutputWriter::check_open() const {
  if (finalized_) throw RunError("output '" + final_path_ + "' is already finalized");
  if (file_.broken())
    throw RunError("output '" + final_path_ + "': not written: an earlier write into '" + partial_path() + "' failed");
  if (!file_.is_open()) throw RunError("output '" + final_path_ + "' is not open");
}

H5File& OutputWriter::file() {
  check_open();
  return file_;
}

std::vector<int> OutputWriter::steps() const {
  std::vector<int> out;
  if (!file_.is_open() || !file_.exists("/steps")) return out;
  for (const auto& n : file_.children("/steps")) {
    char* end = nullptr;
    const long v = std::strtol(n.c_str(), &end, 10);
    if (end && *end == '\0' && !n.empty()) out.push_back(static_cast<int>(v));
  }
  std::sort(out.begin(), out.end());
  return out;
}

void OutputWriter::write_step(const RunState& state, const std::vector<std::string>& fields, bool bonds) {
  check_open();
  const std::size_t N = static_cast<std::size_t>(nx_) * static_cast<std::size_t>(ny_);
  if (state.grid.nx != nx_ || state.grid.ny != ny_)
    throw RunError("output '" + final_path_ + "': the run's grid (" + std::to_string(state.grid.nx) + " x " +
                   std::to_string(state.grid.ny) + ") is not the file's (" + std::to_string(nx_) + " x " +
                   std::to_string(ny_) + ")");
  for (const auto& f : fields)
    if (std::find(known_fields().begin(), known_fields().end(), f) == known_fields().end()) {
      std::string k;
      for (auto& n : known_fields()) k += (k.empty() ? "" : ", ") + n;
      throw RunError("output '" + final_path_ + "': unknown output field '" + f + "' (known: " + k + ")");
    }
  const int step = state.step.step;
  const std::string g = step_group(step);
  if (file_.exists(g)) file_.remove(g);
  file_.attr(g, "step", static_cast<long long>(step));
  file_.attr(g, "front", state.step.front);
  file_.attr(g, "time", state.step.time);

  const Fields& F = state.fields;
  auto need = [&](const std::vector<double>& v, std::size_t n, const char* what) {
    if (v.size() != n)
      throw RunError("output '" + final_path_ + "': field " + what + " has " + std::to_string(v.size()) +
                     " values, expected " + std::to_string(n));
  };
  std::vector<double> buf;
  auto interleave = [&](const std::vector<double>& soa) {
    buf.resize(2 * N);
    for (std::size_t n = 0; n < N; ++n) {
      buf[2 * n] = soa[n];
      buf[2 * n + 1] = soa[N + n];
    }
  };
  for (const auto& f : fields) {
    if (f == "displacement") {
      need(F.u, 2 * N, "displacement");
      interleave(F.u);
      file_.write(g + "/displacement", buf, {N, 2});
    } else if (f == "velocity") {
      need(F.velocity, 2 * N, "velocity");
      interleave(F.velocity);
      file_.write(g + "/velocity", buf, {N, 2});
    } else if (f == "temperature") {
      need(F.T, N, "temperature");
      file_.write(g + "/temperature", F.T);
    } else if (f == "damage") {
      need(F.damage, N, "damage");
      file_.write(g + "/damage", F.damage);
    } else if (f == "fixed") {
      if (F.fixed.size() != N)
        throw RunError("output '" + final_path_ + "': field fixed has " + std::to_string(F.fixed.size()) +
                       " values, expected " + std::to_string(N));
      file_.write(g + "/fixed", F.fixed);
    }
  }
  if (bonds) {
    const auto words = state.bonds.words();
    const std::size_t W = static_cast<std::size_t>(state.bonds.words_per_node());
    if (W == 0 || words.size() != N * W)
      throw RunError("output '" + final_path_ + "': bond state has " + std::to_string(words.size()) +
                     " words, expected " + std::to_string(N) + " x " + std::to_string(W));
    file_.write(g + "/bonds", words, {N, W});
    file_.attr(g + "/bonds", "offsets", static_cast<long long>(state.stencil.size()));
    if (!stencil_written_) {
      std::vector<std::int64_t> di, dj;
      for (const auto& o : state.stencil.offsets) di.push_back(o.di), dj.push_back(o.dj);
      file_.write("/stencil/di", di);
      file_.write("/stencil/dj", dj);
      file_.attr("/stencil", "horizon", state.stencil.horizon);
      file_.attr("/stencil", "m", static_cast<long long>(state.stencil.m));
      file_.attr("/stencil", "force_count", static_cast<long long>(state.stencil.force_count));
      stencil_written_ = true;
    }
  }
  const double since =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - last_flush_).count();
  if (options_.flush_every_seconds <= 0 || since >= options_.flush_every_seconds) {
    flush();
  } else {
    // HDF5's metadata of this step goes to disk now (cheap: a few kB), so a
    // failed later write or a kill loses no complete step; the statistics and
    // the XDMF sidecar wait for the timed flush.
    file_.flush();
  }
}

void OutputWriter::add_step_statistics(int step, const std::map<std::string, double>& stats) {
  check_open();
  auto& row = stats_[step];
  row.clear();
  for (const auto& [k, v] : stats) {
    if (k.empty() || k == "step" || k.find('/') != std::string::npos || k == ".")
      throw RunError("output '" + final_path_ + "': invalid statistics name '" + k +
                     "' (must be non-empty, not 'step', without '/')");
    row[k] = v;
  }
}

void OutputWriter::write_statistics() {
  if (stats_.empty()) {
    if (file_.exists("/statistics")) file_.remove("/statistics");
    return;
  }
  std::set<std::string> names;
  for (const auto& [s, row] : stats_)
    for (const auto& [k, v] : row) names.insert(k);
  std::vector<std::int64_t> st;
  st.reserve(stats_.size());
  for (const auto& [s, row] : stats_) st.push_back(s);
  file_.write_series("/statistics/step", st);
  std::vector<double> col(stats_.size());
  for (const auto& name : names) {
    std::size_t r = 0;
    for (const auto& [s, row] : stats_) {
      auto it = row.find(name);
      col[r++] = it == row.end() ? std::numeric_limits<double>::quiet_NaN() : it->second;
    }
    file_.write_series("/statistics/" + name, col);
  }
  // A series that is no longer reported (after a resume) is dropped.
  for (const auto& c : file_.children("/statistics"))
    if (c != "step" && !names.count(c)) file_.remove("/statistics/" + c);
}

std::string OutputWriter::xdmf_text(const std::string& h5_name) const {
  const std::string dims = std::to_string(ny_) + " " + std::to_string(nx_);
  std::string s;
  s += "<?xml version=\"1.0\" ?>\n";
  s += "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n";
  s += "<!-- Peritherm results: open with ParaView's \"XDMF Reader\". One Uniform grid per output\n"
       "     step; Time = step number (front and time are attributes of /steps/NNNNNN in the HDF5).\n"
       "     The 2D grid is a single-layer 3DCoRectMesh so that it lies in the XY plane. -->\n";
  s += "<Xdmf Version=\"2.0\">\n <Domain>\n";
  s += "  <Grid Name=\"steps\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  const std::string h5 = xml_escape(h5_name);
  for (int step : steps()) {
    const std::string g = step_group(step);
    char name[32];
    std::snprintf(name, sizeof name, "step_%06d", step);
    s += "   <Grid Name=\"" + std::string(name) + "\" GridType=\"Uniform\">\n";
    s += "    <Time Value=\"" + std::to_string(step) + "\"/>\n";
    s += "    <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"1 " + dims + "\"/>\n";
    s += "    <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n";
    s += "     <DataItem Name=\"Origin\" Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">0 " +
         num(y0_ + 0.5 * dx_) + " " + num(x0_ + 0.5 * dx_) + "</DataItem>\n";
    s += "     <DataItem Name=\"Spacing\" Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">" +
         num(dx_) + " " + num(dx_) + " " + num(dx_) + "</DataItem>\n";
    s += "    </Geometry>\n";
    for (const auto& fi : kFields) {
      const std::string path = g + "/" + fi.name;
      if (!file_.exists(path)) continue;
      const bool vec = fi.components == 2;
      s += "    <Attribute Name=\"" + std::string(fi.xdmf) + "\" AttributeType=\"" + (vec ? "Vector" : "Scalar") +
           "\" Center=\"Node\">\n";
      s += "     <DataItem Dimensions=\"1 " + dims + (vec ? " 2" : "") + "\" NumberType=\"" + fi.number_type +
           "\" Precision=\"" + std::to_string(fi.precision) + "\" Format=\"HDF\">" + h5 + ":" + path +
           "</DataItem>\n";
      s += "    </Attribute>\n";
    }
    s += "   </Grid>\n";
  }
  s += "  </Grid>\n </Domain>\n</Xdmf>\n";
  return s;
}

void OutputWriter::write_xdmf(const std::string& h5_path) {
  // The sidecar sits beside the HDF5 file and names it relative to itself. It lists the output
  // steps only: a flush with no new step (each checkpoint flushes) leaves it as it is, which saves
  // an atomic write with its two fsyncs.
  std::string text = xdmf_text(std::filesystem::path(h5_path).filename().string());
  if (text == xdmf_written_ && std::filesystem::exists(xdmf_path())) return;
  write_text_atomic(xdmf_path(), text);
  xdmf_written_ = std::move(text);
}

std::string OutputWriter::describe_partial() const {
  const std::string p = partial_path();
  try {
    H5File f = H5File::open_read(p);
    std::vector<int> st;
    if (f.exists("/steps"))
      for (const auto& n : f.children("/steps")) st.push_back(std::atoi(n.c_str()));
    std::sort(st.begin(), st.end());
    if (st.empty()) return "'" + p + "' is readable but holds no output step";
    // Read the last step's datasets back: listed is not the same as complete.
    const std::string g = step_group(st.back());
    for (const char* c : {"displacement", "velocity", "temperature", "damage"})
      if (f.exists(g + "/" + c)) f.read_doubles(g + "/" + c);
    return "'" + p + "' is readable and holds the output steps up to " + std::to_string(st.back());
  } catch (const std::exception& e) {
    return "'" + p + "' is not readable (" + std::string(e.what()) + ")";
  }
}

void OutputWriter::flush() {
  check_open();
  write_statistics();
  file_.flush();
  write_xdmf(partial_path());
  last_flush_ = std::chrono::steady_clock::now();
}

void OutputWriter::finalize(const std::string& status) {
  if (finalized_) return;
  if (file_.broken()) {
    // Nothing more goes into a file whose write failed: it stays .partial,
    // as its last successful flush left it (readable; --resume continues it).
    file_.abandon();
    return;
  }
  if (!file_.is_open()) throw RunError("output '" + final_path_ + "' is not open");
  write_statistics();
  file_.attr("/", "status", status);
  // The XDMF text is built while the file is open (it lists the steps); it is
  // written after the rename so that it never names a file that is not there.
  const std::string xmf = xdmf_text(std::filesystem::path(final_path_).filename().string());
  file_.close();
  fsync_file(partial_path());
  rename_atomic(partial_path(), final_path_);
  finalized_ = true;
  write_text_atomic(xdmf_path(), xmf);
}

}  // namespace peritherm
