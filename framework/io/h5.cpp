// HDF5 1.10 C API behind the small H5File interface of io/h5.hpp.
//
// Rules kept throughout:
//  - HDF5's automatic error printing is switched off once (H5Eset_auto2); every
//    call's result is checked and a failure becomes a RunError that names the
//    file and the object, plus the innermost HDF5 error description.
//  - Every identifier is owned by a small RAII holder, so an exception never
//    leaks an open object (which would keep the file open and block a rename).
#include "io/h5.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <numeric>
#include <type_traits>

#include "core/error.hpp"

namespace peritherm {

namespace {

static_assert(sizeof(hid_t) <= sizeof(long long), "hid_t must fit in long long");

void silence_hdf5() {
  static std::once_flag once;
  std::call_once(once, [] {
    // No H5close at exit: after a failed write HDF5 can keep a file id whose
    // close failed, and closing it again at exit dereferences freed memory
    // (SIGSEGV, measured with HDF5 1.10.8). Every file is closed by its owner
    // (H5File); nothing is left for an exit-time close to do.
    H5dont_atexit();
    H5open();
  });
  // A thread-safe HDF5 keeps an error stack, and its automatic printing, per
  // thread: each thread that opens a file switches it off for itself
  // (CheckpointSaver writes on a thread of its own).
  thread_local bool silenced = false;
  if (!silenced) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    silenced = true;
  }
}

// The innermost (most specific) description on the current HDF5 error stack.
herr_t walk_cb(unsigned n, const H5E_error2_t* e, void* data) {
  auto* out = static_cast<std::string*>(data);
  if (n == 0 && e && e->desc && *e->desc) *out = e->desc;
  return 0;
}
std::string h5_detail() {
  std::string d;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk_cb, &d);
  H5Eclear2(H5E_DEFAULT);
  return d.empty() ? std::string() : " (HDF5: " + d + ")";
}

// Counts failed file I/O on this thread (an HDF5 error with a low-level I/O
// entry on its stack: a write, seek, truncate or flush that the system
// refused), so that a writing method can tell a file that may now hold half
// a change from a refused request (a bad path, a wrong type) that changed
// nothing (WriteGuard below).
thread_local unsigned long t_hdf5_failures = 0;

herr_t io_cb(unsigned, const H5E_error2_t* e, void* data) {
  if (e && e->maj_num == H5E_IO) *static_cast<bool*>(data) = true;
  return 0;
}

[[noreturn]] void fail(const std::string& file, const std::string& what) {
  bool io = false;
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, io_cb, &io);
  if (io) ++t_hdf5_failures;
  const std::string detail = h5_detail();
  throw RunError("HDF5 file '" + file + "': " + what + detail);
}

// RAII holder of one HDF5 identifier.
struct Hid {
  hid_t id = -1;
  herr_t (*closer)(hid_t) = nullptr;
  Hid() = default;
  Hid(hid_t i, herr_t (*c)(hid_t)) : id(i), closer(c) {}
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  Hid(Hid&& o) noexcept : id(o.id), closer(o.closer) { o.id = -1; }
  ~Hid() {
    if (id >= 0 && closer) closer(id);
  }
  operator hid_t() const { return id; }
};

}  // namespace

// Marks the file broken when an HDF5 call of a writing method failed: from then
// on nothing more is written into it, and it is closed by abandon().
struct H5File::WriteGuard {
  const H5File& f;
  unsigned long before = t_hdf5_failures;
  explicit WriteGuard(const H5File& file) : f(file) {
    if (f.broken_)
      throw RunError("HDF5 file '" + f.path_ + "': not written: an earlier write into it failed");
  }
  ~WriteGuard() {
    if (t_hdf5_failures != before && f.writable_) f.broken_ = true;
  }
};

namespace {

std::string norm(const std::string& obj) {
  if (obj.empty()) return "/";
  std::string s = obj[0] == '/' ? obj : "/" + obj;
  // collapse "//" (a prefix "" in CheckpointWriter gives "/name"; "a//b" is a slip)
  std::string out;
  for (char c : s) {
    if (c == '/' && !out.empty() && out.back() == '/') continue;
    out += c;
  }
  if (out.size() > 1 && out.back() == '/') out.pop_back();
  return out;
}

std::vector<hsize_t> to_hs(const std::vector<std::size_t>& d) { return {d.begin(), d.end()}; }

std::string dims_str(const std::vector<hsize_t>& d) {
  std::string s;
  for (std::size_t i = 0; i < d.size(); ++i) s += (i ? " x " : "") + std::to_string(d[i]);
  return s.empty() ? "scalar" : s;
}

Hid lcpl_intermediate(const std::string& file) {
  Hid p(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  if (p < 0 || H5Pset_create_intermediate_group(p, 1) < 0) fail(file, "cannot create a link property list");
  return p;
}

Hid vlen_string_type(const std::string& file) {
  Hid t(H5Tcopy(H5T_C_S1), H5Tclose);
  if (t < 0 || H5Tset_size(t, H5T_VARIABLE) < 0 || H5Tset_cset(t, H5T_CSET_UTF8) < 0)
    fail(file, "cannot build the string type");
  return t;
}

// Reads a string from a dataset or attribute of string type (variable or fixed length).
template <class ReadFn>
std::string read_string_of(hid_t type, hid_t space, const std::string& file, const std::string& what,
                           ReadFn read) {
  if (H5Tget_class(type) != H5T_STRING) throw RunError("HDF5 file '" + file + "': " + what + " is not a string");
  const hssize_t n = H5Sget_simple_extent_npoints(space);
  if (n != 1) throw RunError("HDF5 file '" + file + "': " + what + " is not a single string");
  const htri_t var = H5Tis_variable_str(type);
  if (var < 0) fail(file, "cannot inspect the type of " + what);
  if (var > 0) {
    Hid mt = vlen_string_type(file);
    if (H5Tset_cset(mt, H5Tget_cset(type)) < 0) fail(file, "cannot build the string type for " + what);
    char* p = nullptr;
    if (read(mt.id, static_cast<void*>(&p)) < 0) fail(file, "cannot read " + what);
    std::string s = p ? p : "";
    if (p) {
      Hid sp(H5Screate(H5S_SCALAR), H5Sclose);
      H5Dvlen_reclaim(mt, sp, H5P_DEFAULT, &p);
    }
    return s;
  }
  const std::size_t size = H5Tget_size(type);
  if (size == 0) fail(file, "cannot get the size of " + what);
  Hid mt(H5Tcopy(H5T_C_S1), H5Tclose);
  if (mt < 0 || H5Tset_size(mt, size + 1) < 0 || H5Tset_strpad(mt, H5T_STR_NULLTERM) < 0 ||
      H5Tset_cset(mt, H5Tget_cset(type)) < 0)
    fail(file, "cannot build the string type for " + what);
  std::string buf(size + 1, '\0');
  if (read(mt.id, static_cast<void*>(buf.data())) < 0) fail(file, "cannot read " + what);
  buf.resize(std::strlen(buf.c_str()));
  return buf;
}

}  // namespace

// ---------------------------------------------------------------------------
H5File::~H5File() { close_quietly(); }

void H5File::close_quietly() noexcept {
  if (id_ < 0) return;
  if (broken_) {
    abandon();
    return;
  }
  try {
    close();
  } catch (...) {
    // close() abandoned the file if its flush failed; a destructor does not throw.
  }
}

H5File::H5File(H5File&& o) noexcept
    : id_(o.id_), path_(std::move(o.path_)), writable_(o.writable_), broken_(o.broken_),
      deflate_(o.deflate_), deflate_min_(o.deflate_min_), reserved_(o.reserved_) {
  o.id_ = -1;
  o.broken_ = false;
}

H5File& H5File::operator=(H5File&& o) noexcept {
  if (this != &o) {
    close_quietly();
    id_ = o.id_;
    path_ = std::move(o.path_);
    writable_ = o.writable_;
    broken_ = o.broken_;
    deflate_ = o.deflate_;
    deflate_min_ = o.deflate_min_;
    reserved_ = o.reserved_;
    o.id_ = -1;
    o.broken_ = false;
  }
  return *this;
}

namespace {
Hid file_access(const std::string& path) {
  Hid fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // STRONG: closing the file closes everything in it, so a rename that
  // follows close() never races a lingering handle.
  if (fapl < 0 || H5Pset_fclose_degree(fapl, H5F_CLOSE_STRONG) < 0)
    fail(path, "cannot create a file access property list");
  return fapl;
}
}  // namespace

H5File H5File::create(const std::string& path) {
  silence_hdf5();
  Hid fapl = file_access(path);
  const hid_t id = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl);
  if (id < 0) fail(path, "cannot create the file");
  H5File f;
  f.id_ = id;
  f.path_ = path;
  f.writable_ = true;
  return f;
}

H5File H5File::open_read(const std::string& path) {
  silence_hdf5();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw RunError("HDF5 file '" + path + "': cannot open for reading: no such file");
  if (std::filesystem::is_directory(path, ec))
    throw RunError("HDF5 file '" + path + "': cannot open for reading: it is a directory");
  const htri_t is = H5Fis_hdf5(path.c_str());
  if (is == 0) throw RunError("HDF5 file '" + path + "': cannot open for reading: not an HDF5 file");
  if (is < 0) fail(path, "cannot open for reading");
  Hid fapl = file_access(path);
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl);
  if (id < 0) fail(path, "cannot open for reading");
  H5File f;
  f.id_ = id;
  f.path_ = path;
  f.writable_ = false;
  return f;
}

H5File H5File::open_rw(const std::string& path) {
  silence_hdf5();
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw RunError("HDF5 file '" + path + "': cannot open for writing: no such file");
  if (std::filesystem::is_directory(path, ec))
    throw RunError("HDF5 file '" + path + "': cannot open for writing: it is a directory");
  const htri_t is = H5Fis_hdf5(path.c_str());
  if (is == 0) throw RunError("HDF5 file '" + path + "': cannot open for writing: not an HDF5 file");
  if (is < 0) fail(path, "cannot open for writing");
  Hid fapl = file_access(path);
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDWR, fapl);
  if (id < 0) fail(path, "cannot open for writing");
  H5File f;
  f.id_ = id;
  f.path_ = path;
  f.writable_ = true;
  return f;
}

// ---------------------------------------------------------------------------
bool H5File::exists(const std::string& obj) const {
  if (id_ < 0) return false;
  const std::string p = norm(obj);
  if (p == "/") return true;
  // Walk "/a", "/a/b", ...: H5Lexists fails (not "false") on a missing parent.
  std::size_t pos = 0;
  while (true) {
    pos = p.find('/', pos + 1);
    const std::string prefix = p.substr(0, pos);
    const htri_t e = H5Lexists(static_cast<hid_t>(id_), prefix.c_str(), H5P_DEFAULT);
    if (e <= 0) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
    if (pos == std::string::npos) break;
    // the prefix must be a group to have children
    H5O_info_t info;
    if (H5Oget_info_by_name(static_cast<hid_t>(id_), prefix.c_str(), &info, H5P_DEFAULT) < 0 ||
        info.type != H5O_TYPE_GROUP) {
      H5Eclear2(H5E_DEFAULT);
      return false;
    }
  }
  return true;
}

bool H5File::is_group(const std::string& obj) const {
  if (!exists(obj)) return false;
  H5O_info_t info;
  if (H5Oget_info_by_name(static_cast<hid_t>(id_), norm(obj).c_str(), &info, H5P_DEFAULT) < 0)
    fail(path_, "cannot inspect '" + norm(obj) + "'");
  return info.type == H5O_TYPE_GROUP;
}

bool H5File::remove(const std::string& obj) {
  WriteGuard guard(*this);
  if (id_ < 0) throw RunError("HDF5 file '" + path_ + "': remove '" + obj + "' on a closed file");
  const std::string p = norm(obj);
  if (p == "/") throw RunError("HDF5 file '" + path_ + "': cannot remove the root group");
  if (!exists(p)) return false;
  if (H5Ldelete(static_cast<hid_t>(id_), p.c_str(), H5P_DEFAULT) < 0) fail(path_, "cannot remove '" + p + "'");
  return true;
}

void H5File::set_deflate(int level, std::size_t min_elements) {
  if (level < 0 || level > 9) throw RunError("HDF5 deflate level must be in 0..9, got " + std::to_string(level));
  if (level > 0 && H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0)
    throw RunError("HDF5 library has no deflate filter; set compression to 0");
  deflate_ = level;
  deflate_min_ = std::max<std::size_t>(1, min_elements);
}

// ---------------------------------------------------------------------------
void H5File::write_raw(const std::string& dset, const void* data, long long memtype_ll,
                       long long filetype_ll, std::size_t count, std::vector<std::size_t> dims_in,
                       bool series) {
  WriteGuard guard(*this);
  const hid_t memtype = static_cast<hid_t>(memtype_ll), filetype = static_cast<hid_t>(filetype_ll);
  const std::string p = norm(dset);
  if (id_ < 0) throw RunError("HDF5 file '" + path_ + "': write '" + p + "' on a closed file");
  if (!writable_) throw RunError("HDF5 file '" + path_ + "': write '" + p + "': file is open read-only");
  if (dims_in.empty()) dims_in = {count};
  const std::size_t prod =
      std::accumulate(dims_in.begin(), dims_in.end(), std::size_t{1}, std::multiplies<>());
  if (prod != count)
    throw RunError("HDF5 file '" + path_ + "': dataset '" + p + "': dims " + dims_str(to_hs(dims_in)) +
                   " do not match " + std::to_string(count) + " values");
  if (series && dims_in.size() != 1)
    throw RunError("HDF5 file '" + path_ + "': series '" + p + "' must be 1D");
  std::vector<hsize_t> dims = to_hs(dims_in);
  const hid_t fid = static_cast<hid_t>(id_);

  // Reuse an existing dataset of the same type and shape (or a resizable
  // series): no file growth when a dataset is rewritten (statistics at every flush).
  if (exists(p)) {
    bool reused = false;
    H5O_info_t info;
    if (H5Oget_info_by_name(fid, p.c_str(), &info, H5P_DEFAULT) < 0) fail(path_, "cannot inspect '" + p + "'");
    if (info.type == H5O_TYPE_DATASET) {
      Hid d(H5Dopen2(fid, p.c_str(), H5P_DEFAULT), H5Dclose);
      if (d < 0) fail(path_, "cannot open dataset '" + p + "'");
      Hid t(H5Dget_type(d), H5Tclose);
      Hid s(H5Dget_space(d), H5Sclose);
      if (t < 0 || s < 0) fail(path_, "cannot inspect dataset '" + p + "'");
      const int rank = H5Sget_simple_extent_ndims(s);
      std::vector<hsize_t> cur(std::max(rank, 0)), mx(std::max(rank, 0));
      if (rank < 0 || H5Sget_simple_extent_dims(s, cur.data(), mx.data()) < 0)
        fail(path_, "cannot get the shape of '" + p + "'");
      const htri_t same_type = H5Tequal(t, filetype);
      if (same_type > 0 && static_cast<std::size_t>(rank) == dims.size()) {
        bool fits = cur == dims;
        if (!fits && series && rank == 1 && mx[0] == H5S_UNLIMITED) {
          if (H5Dset_extent(d, dims.data()) < 0) fail(path_, "cannot resize series '" + p + "'");
          fits = true;
        }
        if (fits) {
          if (count > 0 && H5Dwrite(d, memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
            fail(path_, "cannot write dataset '" + p + "'");
          reused = true;
        }
      }
    }
    if (reused) return;
    if (H5Ldelete(fid, p.c_str(), H5P_DEFAULT) < 0) fail(path_, "cannot replace '" + p + "'");
  }

  std::vector<hsize_t> maxdims = dims;
  if (series) maxdims[0] = H5S_UNLIMITED;
  Hid space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()), H5Sclose);
  if (space < 0) fail(path_, "cannot create the dataspace of '" + p + "' (" + dims_str(dims) + ")");
  Hid dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (dcpl < 0) fail(path_, "cannot create a dataset property list for '" + p + "'");
  if (series) {
    hsize_t chunk = 1024;
    if (H5Pset_chunk(dcpl, 1, &chunk) < 0) fail(path_, "cannot set chunking of '" + p + "'");
  } else if (deflate_ > 0 && count >= deflate_min_) {
    // Chunks of whole rows, about 1 MiB each.
    std::vector<hsize_t> chunk = dims;
    const std::size_t elem = H5Tget_size(filetype);
    std::size_t row = elem;
    for (std::size_t i = 1; i < dims.size(); ++i) row *= dims[i];
    chunk[0] = std::max<hsize_t>(1, std::min<hsize_t>(dims[0], (1u << 20) / std::max<std::size_t>(row, 1)));
    if (H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data()) < 0 || H5Pset_shuffle(dcpl) < 0 ||
        H5Pset_deflate(dcpl, static_cast<unsigned>(deflate_)) < 0)
      fail(path_, "cannot set compression of '" + p + "'");
  }
  Hid lcpl = lcpl_intermediate(path_);
  Hid d(H5Dcreate2(fid, p.c_str(), filetype, space, lcpl, dcpl, H5P_DEFAULT), H5Dclose);
  if (d < 0) fail(path_, "cannot create dataset '" + p + "'");
  if (count > 0 && H5Dwrite(d, memtype, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    fail(path_, "cannot write dataset '" + p + "'");
}

void H5File::write(const std::string& dset, std::span<const double> v, std::vector<std::size_t> dims) {
  write_raw(dset, v.data(), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, v.size(), std::move(dims), false);
}
void H5File::write(const std::string& dset, std::span<const std::uint32_t> v, std::vector<std::size_t> dims) {
  write_raw(dset, v.data(), H5T_NATIVE_UINT32, H5T_STD_U32LE, v.size(), std::move(dims), false);
}
void H5File::write(const std::string& dset, std::span<const std::uint8_t> v, std::vector<std::size_t> dims) {
  write_raw(dset, v.data(), H5T_NATIVE_UINT8, H5T_STD_U8LE, v.size(), std::move(dims), false);
}
void H5File::write(const std::string& dset, std::span<const std::int64_t> v, std::vector<std::size_t> dims) {
  write_raw(dset, v.data(), H5T_NATIVE_INT64, H5T_STD_I64LE, v.size(), std::move(dims), false);
}
void H5File::write_series(const std::string& dset, std::span<const double> v) {
  write_raw(dset, v.data(), H5T_NATIVE_DOUBLE, H5T_IEEE_F64LE, v.size(), {}, true);
}
void H5File::write_series(const std::string& dset, std::span<const std::int64_t> v) {
  write_raw(dset, v.data(), H5T_NATIVE_INT64, H5T_STD_I64LE, v.size(), {}, true);
}

void H5File::write_string(const std::string& dset, const std::string& s) {
  WriteGuard guard(*this);
  const std::string p = norm(dset);
  if (id_ < 0) throw RunError("HDF5 file '" + path_ + "': write '" + p + "' on a closed file");
  if (!writable_) throw RunError("HDF5 file '" + path_ + "': write '" + p + "': file is open read-only");
  const hid_t fid = static_cast<hid_t>(id_);
  if (exists(p) && H5Ldelete(fid, p.c_str(), H5P_DEFAULT) < 0) fail(path_, "cannot replace '" + p + "'");
  Hid t = vlen_string_type(path_);
  Hid space(H5Screate(H5S_SCALAR), H5Sclose);
  if (space < 0) fail(path_, "cannot create the dataspace of '" + p + "'");
  Hid lcpl = lcpl_intermediate(path_);
  Hid d(H5Dcreate2(fid, p.c_str(), t, space, lcpl, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (d < 0) fail(path_, "cannot create string dataset '" + p + "'");
  const char* c = s.c_str();
  if (H5Dwrite(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, &c) < 0) fail(path_, "cannot write string dataset '" + p + "'");
}

void H5File::write_string_fixed(const std::string& dset, const std::string& s) {
  WriteGuard guard(*this);
  const std::string p = norm(dset);
  if (id_ < 0) throw RunError("HDF5 file '" + path_ + "': write '" + p + "' on a closed file");
  if (!writable_) throw RunError("HDF5 file '" + path_ + "': write '" + p + "': file is open read-only");
  const hid_t fid = static_cast<hid_t>(id_);
  if (exists(p) && H5Ldelete(fid, p.c_str(), H5P_DEFAULT) < 0) fail(path_, "cannot replace '" + p + "'");
  Hid t(H5Tcopy(H5T_C_S1), H5Tclose);
  if (t < 0 || H5Tset_size(t, std::max<std::size_t>(1, s.size())) < 0 || H5Tset_strpad(t, H5T_STR_NULLPAD) < 0 ||
      H5Tset_cset(t, H5T_CSET_UTF8) < 0)
    fail(path_, "cannot build the string type of '" + p + "'");
  Hid space(H5Screate(H5S_SCALAR), H5Sclose);
  if (space < 0) fail(path_, "cannot create the dataspace of '" + p + "'");
  Hid lcpl = lcpl_intermediate(path_);
  Hid d(H5Dcreate2(fid, p.c_str(), t, space, lcpl, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (d < 0) fail(path_, "cannot create string dataset '" + p + "'");
  std::string buf = s.empty() ? std::string(1, '\0') : s;
  if (H5Dwrite(d, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
    fail(path_, "cannot write string dataset '" + p + "'");
}

// ---------------------------------------------------------------------------
std::size_t H5File::count_of(const std::string& dset) const {
  const auto d = dims(dset);
  return std::accumulate(d.begin(), d.end(), std::size_t{1}, std::multiplies<>());
}

std::vector<std::size_t> H5File::dims(const std::string& dset) const {
  const std::string p = norm(dset);
  if (id_ < 0) throw RunError("HDF5 file '" + path_ + "': read '" + p + "' on a closed file");
  if (!exists(p)) throw RunError("HDF5 file '" + path_ + "': no dataset '" + p + "'");
  Hid d(H5Dopen2(static_cast<hid_t>(id_), p.c_str(), H5P_DEFAULT), H5Dclose);
  if (d < 0) fail(path_, "'" + p + "' is not a dataset");
  Hid s(H5Dget_space(d), H5Sclose);
  if (s < 0) fail(path_, "cannot get the dataspace of '" + p + "'");
  const int rank = H5Sget_simple_extent_ndims(s);
  if (rank < 0) fail(path_, "cannot get the rank of '" + p + "'");
  std::vector<hsize_t> h(rank);
  if (rank > 0 && H5Sget_simple_extent_dims(s, h.data(), nullptr) < 0) fail(path_, "cannot get the shape of '" + p + "'");
  return {h.begin(), h.end()};
}

void H5File::read_raw(const std::string& dset, void* data, long long memtype, std::size_t count) const {
  const std::string p = norm(dset);
  Hid d(H5Dopen2(static_cast<hid_t>(id_), p.c_str(), H5P_DEFAULT), H5Dclose);
  if (d < 0) fail(path_, "cannot open dataset '" + p + "'");
  Hid t(H5Dget_type(d), H5Tclose);
  if (t < 0) fail(path_, "cannot get the type of '" + p + "'");
  const H5T_class_t cls = H5Tget_class(t);
  if (cls != H5T_INTEGER && cls != H5T_FLOAT)
    throw RunError("HDF5 file '" + path_ + "': dataset '" + p + "' is not numeric");
  if (count == 0) return;
  if (H5Dread(d, static_cast<hid_t>(memtype), H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0)
    fail(path_, "cannot read dataset '" + p + "'");
}

std::vector<double> H5File::read_doubles(const std::string& dset) const {
  std::vector<double> v(count_of(dset));
  read_raw(dset, v.data(), H5T_NATIVE_DOUBLE, v.size());
  return v;
}
std::vector<std::uint32_t> H5File::read_u32(const std::string& dset) const {
  std::vector<std::uint32_t> v(count_of(dset));
  read_raw(dset, v.data(), H5T_NATIVE_UINT32, v.size());
  return v;
}
std::vector<std::uint8_t> H5File::read_u8(const std::string& dset) const {
  std::vector<std::uint8_t> v(count_of(dset));
  read_raw(dset, v.data(), H5T_NATIVE_UINT8, v.size());
  return v;
}
std::vector<std::int64_t> H5File::read_i64(const std::string& dset) const {
  std::vector<std::int64_t> v(count_of(dset));
  read_raw(dset, v.data(), H5T_NATIVE_INT64, v.size());
  return v;
}

std::string H5File::read_string(const std::string& dset) const {
  const std::string p = norm(dset);
  if (id_ < 0) throw RunError("HDF5 file '" + path_ + "': read '" + p + "' on a closed file");
  if (!exists(p)) throw RunError("HDF5 file '" + path_ + "': no dataset '" + p + "'");
  Hid d(H5Dopen2(static_cast<hid_t>(id_), p.c_str(), H5P_DEFAULT), H5Dclose);
  if (d < 0) fail(path_, "cannot open dataset '" + p + "'");
  Hid t(H5Dget_type(d), H5Tclose);
  Hid s(H5Dget_space(d), H5Sclose);
  if (t < 0 || s < 0) fail(path_, "cannot inspect dataset '" + p + "'");
  return read_string_of(t, s, path_, "dataset '" + p + "'", [&](hid_t mt, void* buf) {
    return H5Dread(d, mt, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
  });
}

// ---------------------------------------------------------------------------
long long H5File::group_for(const std::string& obj, bool create) const {
  const std::string p = norm(obj);
  const hid_t fid = static_cast<hid_t>(id_);
  if (exists(p)) {
    const hid_t o = H5Oopen(fid, p.c_str(), H5P_DEFAULT);
    if (o < 0) fail(path_, "cannot open '" + p + "'");
    return o;
  }
  if (!create) throw RunError("HDF5 file '" + path_ + "': no object '" + p + "'");
  Hid lcpl = lcpl_intermediate(path_);
  const hid_t g = H5Gcreate2(fid, p.c_str(), lcpl, H5P_DEFAULT, H5P_DEFAULT);
  if (g < 0) fail(path_, "cannot create group '" + p + "'");
  return g;  // a group id; H5Oclose closes it too
}

namespace {
// Deletes attribute `name` on `o` when present; then creates a scalar one.
Hid fresh_attr(hid_t o, const std::string& name, hid_t type, const std::string& file, const std::string& where) {
  const htri_t e = H5Aexists(o, name.c_str());
  if (e < 0) fail(file, "cannot inspect attribute '" + name + "' of '" + where + "'");
  if (e > 0 && H5Adelete(o, name.c_str()) < 0) fail(file, "cannot replace attribute '" + name + "' of '" + where + "'");
  Hid space(H5Screate(H5S_SCALAR), H5Sclose);
  Hid a(H5Acreate2(o, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (a < 0) fail(file, "cannot create attribute '" + name + "' of '" + where + "'");
  return a;
}
}  // namespace

void H5File::attr(const std::string& obj, const std::string& name, double v) {
  WriteGuard guard(*this);
  if (id_ < 0 || !writable_) throw RunError("HDF5 file '" + path_ + "': attribute '" + name + "': file not writable");
  Hid o(group_for(obj, true), H5Oclose);
  Hid a = fresh_attr(o, name, H5T_IEEE_F64LE, path_, norm(obj));
  if (H5Awrite(a, H5T_NATIVE_DOUBLE, &v) < 0) fail(path_, "cannot write attribute '" + name + "' of '" + norm(obj) + "'");
}
void H5File::attr(const std::string& obj, const std::string& name, long long v) {
  WriteGuard guard(*this);
  if (id_ < 0 || !writable_) throw RunError("HDF5 file '" + path_ + "': attribute '" + name + "': file not writable");
  Hid o(group_for(obj, true), H5Oclose);
  Hid a = fresh_attr(o, name, H5T_STD_I64LE, path_, norm(obj));
  if (H5Awrite(a, H5T_NATIVE_LLONG, &v) < 0) fail(path_, "cannot write attribute '" + name + "' of '" + norm(obj) + "'");
}
void H5File::attr(const std::string& obj, const std::string& name, const std::string& v) {
  WriteGuard guard(*this);
  if (id_ < 0 || !writable_) throw RunError("HDF5 file '" + path_ + "': attribute '" + name + "': file not writable");
  Hid o(group_for(obj, true), H5Oclose);
  Hid t = vlen_string_type(path_);
  Hid a = fresh_attr(o, name, t, path_, norm(obj));
  const char* c = v.c_str();
  if (H5Awrite(a, t, &c) < 0) fail(path_, "cannot write attribute '" + name + "' of '" + norm(obj) + "'");
}

bool H5File::has_attr(const std::string& obj, const std::string& name) const {
  if (id_ < 0 || !exists(obj)) return false;
  const htri_t e = H5Aexists_by_name(static_cast<hid_t>(id_), norm(obj).c_str(), name.c_str(), H5P_DEFAULT);
  if (e < 0) fail(path_, "cannot inspect attribute '" + name + "' of '" + norm(obj) + "'");
  return e > 0;
}

namespace {
Hid open_attr(hid_t fid, const std::string& obj, const std::string& name, const std::string& file, bool exists_obj) {
  if (!exists_obj) throw RunError("HDF5 file '" + file + "': no object '" + obj + "' (reading attribute '" + name + "')");
  const htri_t e = H5Aexists_by_name(fid, obj.c_str(), name.c_str(), H5P_DEFAULT);
  if (e < 0) fail(file, "cannot inspect attribute '" + name + "' of '" + obj + "'");
  if (e == 0) throw RunError("HDF5 file '" + file + "': '" + obj + "' has no attribute '" + name + "'");
  Hid a(H5Aopen_by_name(fid, obj.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (a < 0) fail(file, "cannot open attribute '" + name + "' of '" + obj + "'");
  return a;
}
template <class T>
T read_num_attr(hid_t fid, const std::string& obj, const std::string& name, const std::string& file, bool ex,
                hid_t memtype) {
  Hid a = open_attr(fid, obj, name, file, ex);
  Hid t(H5Aget_type(a), H5Tclose);
  const H5T_class_t cls = H5Tget_class(t);
  if (cls != H5T_INTEGER && cls != H5T_FLOAT)
    throw RunError("HDF5 file '" + file + "': attribute '" + name + "' of '" + obj + "' is not a number");
  Hid s(H5Aget_space(a), H5Sclose);
  if (H5Sget_simple_extent_npoints(s) != 1)
    throw RunError("HDF5 file '" + file + "': attribute '" + name + "' of '" + obj + "' is not a single value");
  T v{};
  if (H5Aread(a, memtype, &v) < 0) fail(file, "cannot read attribute '" + name + "' of '" + obj + "'");
  return v;
}
}  // namespace

double H5File::attr_double(const std::string& obj, const std::string& name) const {
  return read_num_attr<double>(static_cast<hid_t>(id_), norm(obj), name, path_, exists(obj), H5T_NATIVE_DOUBLE);
}
long long H5File::attr_int(const std::string& obj, const std::string& name) const {
  return read_num_attr<long long>(static_cast<hid_t>(id_), norm(obj), name, path_, exists(obj), H5T_NATIVE_LLONG);
}
std::string H5File::attr_string(const std::string& obj, const std::string& name) const {
  const std::string p = norm(obj);
  Hid a = open_attr(static_cast<hid_t>(id_), p, name, path_, exists(obj));
  Hid t(H5Aget_type(a), H5Tclose);
  Hid s(H5Aget_space(a), H5Sclose);
  if (t < 0 || s < 0) fail(path_, "cannot inspect attribute '" + name + "' of '" + p + "'");
  return read_string_of(t, s, path_, "attribute '" + name + "' of '" + p + "'",
                        [&](hid_t mt, void* buf) { return H5Aread(a, mt, buf); });
}

// ---------------------------------------------------------------------------
namespace {
herr_t child_cb(hid_t, const char* name, const H5L_info_t*, void* data) {
  static_cast<std::vector<std::string>*>(data)->push_back(name);
  return 0;
}
}  // namespace

std::vector<std::string> H5File::children(const std::string& group) const {
  const std::string p = norm(group);
  if (id_ < 0) throw RunError("HDF5 file '" + path_ + "': list '" + p + "' on a closed file");
  if (!exists(p)) throw RunError("HDF5 file '" + path_ + "': no group '" + p + "'");
  Hid g(H5Gopen2(static_cast<hid_t>(id_), p.c_str(), H5P_DEFAULT), H5Gclose);
  if (g < 0) fail(path_, "'" + p + "' is not a group");
  std::vector<std::string> names;
  hsize_t idx = 0;
  if (H5Literate(g, H5_INDEX_NAME, H5_ITER_INC, &idx, child_cb, &names) < 0)
    fail(path_, "cannot list group '" + p + "'");
  std::sort(names.begin(), names.end());
  return names;
}

namespace {
// Makes sure the file has disk blocks for every byte HDF5 has allocated
// (its end of allocation, EOA), so that the metadata a flush writes inside
// [0, EOA) cannot fail half-way for lack of space (ENOSPC) or a file-size
// limit (EFBIG). Space the kernel cannot allocate fails here, before the
// flush has changed anything on disk. A filesystem without fallocate(2) is
// skipped (best effort).
void reserve_allocated(hid_t id, const std::string& path, unsigned long long& reserved) {
  hsize_t size = 0;
  if (H5Fget_filesize(id, &size) < 0) fail(path, "cannot get the file size");
  void* handle = nullptr;
  if (H5Fget_vfd_handle(id, H5P_DEFAULT, &handle) < 0 || !handle) {
    H5Eclear2(H5E_DEFAULT);
    return;  // not the sec2 driver: nothing to reserve through
  }
  const int fd = *static_cast<int*>(handle);
  if (size <= reserved) return;
  // fallocate(2), not posix_fallocate: glibc's emulation of the latter reads
  // every block of the range, which on a network filesystem is a slow scan.
  // [0, reserved) was allocated by an earlier call and stays allocated.
  int r;
  do r = ::fallocate(fd, 0, static_cast<off_t>(reserved), static_cast<off_t>(size - reserved)) == 0 ? 0 : errno;
  while (r == EINTR);
  if (r == 0) {
    reserved = size;
    return;
  }
  if (r == EOPNOTSUPP || r == ENOSYS) return;
  ++t_hdf5_failures;
  throw RunError("HDF5 file '" + path + "': cannot reserve " + std::to_string(size) +
                 " bytes on disk before writing its metadata: " + std::strerror(r));
}
}  // namespace

void H5File::flush() {
  if (id_ < 0) return;
  WriteGuard guard(*this);
  if (writable_) reserve_allocated(static_cast<hid_t>(id_), path_, reserved_);
  if (H5Fflush(static_cast<hid_t>(id_), H5F_SCOPE_LOCAL) < 0) fail(path_, "cannot flush");
}

void H5File::close() {
  if (id_ < 0) return;
  if (broken_) {
    abandon();
    throw RunError("HDF5 file '" + path_ + "': closed without writing: an earlier write into it failed");
  }
  if (writable_) {
    // Flush first (with the space reserved): a close that fails half-way
    // leaves HDF5 with a file id it can neither use nor free.
    try {
      flush();
    } catch (...) {
      abandon();
      throw;
    }
  }
  const hid_t id = static_cast<hid_t>(id_);
  id_ = -1;
  if (H5Fclose(id) < 0) fail(path_, "cannot close (data may be incomplete)");
}

bool H5File::abandon() noexcept {
  if (id_ < 0) return true;
  const hid_t id = static_cast<hid_t>(id_);
  id_ = -1;
  if (!writable_) {
    const bool ok = H5Fclose(id) >= 0;
    H5Eclear2(H5E_DEFAULT);
    return ok;
  }
  // HDF5 has no "close without flushing". Point the file's descriptor at an
  // anonymous memory file instead, so that whatever the close still writes
  // (dirty metadata of the change that failed) lands there and the file on
  // disk stays as its last successful flush left it. A file-size limit
  // (RLIMIT_FSIZE) would refuse those writes too, so the soft limit is raised
  // to the hard one for the close.
  void* handle = nullptr;
  bool redirected = false;
  if (H5Fget_vfd_handle(id, H5P_DEFAULT, &handle) >= 0 && handle) {
    const int fd = *static_cast<int*>(handle);
    int sink = ::memfd_create("peritherm-abandoned-h5", MFD_CLOEXEC);
    if (sink < 0) sink = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    if (sink >= 0) {
      redirected = ::dup2(sink, fd) >= 0;
      ::close(sink);
    }
  }
  H5Eclear2(H5E_DEFAULT);
  rlimit old{};
  const bool have_limit = ::getrlimit(RLIMIT_FSIZE, &old) == 0 && old.rlim_cur != old.rlim_max;
  if (have_limit) {
    rlimit up = old;
    up.rlim_cur = old.rlim_max;
    ::setrlimit(RLIMIT_FSIZE, &up);
  }
  // Without a sink a close would write into the real file: the id is then
  // left open instead (H5dont_atexit: nothing closes it at exit either).
  const bool ok = redirected && H5Fclose(id) >= 0;
  if (have_limit) ::setrlimit(RLIMIT_FSIZE, &old);
  H5Eclear2(H5E_DEFAULT);
  broken_ = true;  // stays: the file on disk is the last flush's, not this object's last change
  return ok;
}

bool hdf5_threadsafe() {
  silence_hdf5();
  hbool_t ts = 0;
  return H5is_library_threadsafe(&ts) >= 0 && ts;
}

void CheckpointImage::write_to(H5File& f) const {
  for (const Entry& e : entries_)
    std::visit(
        [&](const auto& d) {
          if constexpr (std::is_same_v<std::decay_t<decltype(d)>, std::string>)
            f.write_string(e.path, d);
          else
            f.write(e.path, std::span(d.data(), d.size()));
        },
        e.data);
}

void write_counters(CheckpointWriter& w, const std::vector<std::pair<std::string, double>>& counters) {
  std::string names;
  std::vector<double> values;
  for (const auto& [name, value] : counters) {
    names += name + "\n";
    values.push_back(value);
  }
  w.write_string("counter_names", names);
  w.write("counters", std::span<const double>(values));
}

std::map<std::string, double> read_counters(const CheckpointReader& r) {
  std::map<std::string, double> out;
  if (!r.has("counter_names") || !r.has("counters")) return out;
  const std::string names = r.string("counter_names");
  const std::vector<double> values = r.doubles("counters");
  std::size_t i = 0, at = 0;
  while (at < names.size()) {
    const std::size_t nl = names.find('\n', at);
    const std::string name = names.substr(at, nl == std::string::npos ? std::string::npos : nl - at);
    if (i >= values.size()) throw RunError("checkpoint: more counter names than counters");
    if (!name.empty()) out[name] = values[i];
    ++i;
    if (nl == std::string::npos) break;
    at = nl + 1;
  }
  if (i != values.size()) throw RunError("checkpoint: more counters than counter names");
  return out;
}

}  // namespace peritherm
