#pragma once
// A thin RAII wrapper over the HDF5 C API: datasets of numbers and strings,
// attributes, groups created on demand. Every HDF5 call is checked; a failure
// throws RunError naming the file and the object.
#include <cstdint>
#include <map>
#include <span>
#include <string>
#include <utility>
#include <variant>
#include <vector>

namespace peritherm {

class H5File {
 public:
  H5File() = default;
  ~H5File();
  H5File(H5File&&) noexcept;
  H5File& operator=(H5File&&) noexcept;
  H5File(const H5File&) = delete;
  H5File& operator=(const H5File&) = delete;

  static H5File create(const std::string& path);     // truncates
  static H5File open_read(const std::string& path);
  static H5File open_rw(const std::string& path);

  bool is_open() const { return id_ >= 0; }
  const std::string& path() const { return path_; }
  bool exists(const std::string& obj) const;  // "/a/b" (any object)

  // Datasets; `dims` empty means 1D of the span's length. Intermediate groups
  // are created. Overwrites an existing dataset of the same name.
  void write(const std::string& dset, std::span<const double> v, std::vector<std::size_t> dims = {});
  void write(const std::string& dset, std::span<const std::uint32_t> v, std::vector<std::size_t> dims = {});
  void write(const std::string& dset, std::span<const std::uint8_t> v, std::vector<std::size_t> dims = {});
  void write(const std::string& dset, std::span<const std::int64_t> v, std::vector<std::size_t> dims = {});
  void write_string(const std::string& dset, const std::string& s);

  std::vector<double> read_doubles(const std::string& dset) const;
  std::vector<std::uint32_t> read_u32(const std::string& dset) const;
  std::vector<std::uint8_t> read_u8(const std::string& dset) const;
  std::vector<std::int64_t> read_i64(const std::string& dset) const;
  std::string read_string(const std::string& dset) const;
  std::vector<std::size_t> dims(const std::string& dset) const;

  // Attributes on an existing object (a group is created if absent).
  void attr(const std::string& obj, const std::string& name, double v);
  void attr(const std::string& obj, const std::string& name, long long v);
  void attr(const std::string& obj, const std::string& name, const std::string& v);
  double attr_double(const std::string& obj, const std::string& name) const;
  long long attr_int(const std::string& obj, const std::string& name) const;
  std::string attr_string(const std::string& obj, const std::string& name) const;

  std::vector<std::string> children(const std::string& group) const;  // sorted names
  // Writes HDF5's cached metadata to the file. Disk space for everything HDF5
  // has allocated is reserved first (fallocate), so a full disk fails before
  // the flush has changed the file, not half-way through it.
  void flush();
  // Flushes (as above) and closes. A file whose flush fails, or that is
  // broken(), is abandon()ed and close() throws RunError.
  void close();
  // True after an HDF5 call of a writing method failed (a full disk: ENOSPC,
  // EFBIG, EIO). The file may hold half of that change in HDF5's cache; it is
  // not written again: flush() throws, close() and the destructor abandon it.
  bool broken() const { return broken_; }
  // Closes the file without writing anything more into it: the file on disk
  // keeps what the last successful flush wrote. Returns false when HDF5
  // could not release the file (the id is then left open; HDF5 does not
  // close files at exit here, so this cannot crash at exit). broken() stays
  // true afterwards. Never throws.
  bool abandon() noexcept;

  // --- additions (io layer) ---
  // Compression of large datasets: deflate `level` (0 = off, 1..9) with the
  // shuffle filter, applied to datasets of at least `min_elements` values
  // (smaller ones stay contiguous). Affects datasets created afterwards.
  void set_deflate(int level, std::size_t min_elements = 65536);
  int deflate_level() const { return deflate_; }
  // A 1D double series that can be rewritten with a different length without
  // growing the file (chunked, unlimited maximum size).
  void write_series(const std::string& dset, std::span<const double> v);
  void write_series(const std::string& dset, std::span<const std::int64_t> v);
  // Unlinks an object (dataset or group with everything below it); false if
  // it did not exist. The space is not reclaimed inside the file (h5repack does).
  bool remove(const std::string& obj);
  // A fixed-length (NUL-padded) string dataset; read_string reads both kinds.
  void write_string_fixed(const std::string& dset, const std::string& s);
  bool has_attr(const std::string& obj, const std::string& name) const;
  bool is_group(const std::string& obj) const;
  bool is_writable() const { return writable_; }

 private:
  struct WriteGuard;
  void close_quietly() noexcept;
  long long id_ = -1;  // hid_t
  std::string path_;
  bool writable_ = false;
  mutable bool broken_ = false;
  int deflate_ = 0;
  std::size_t deflate_min_ = 65536;
  unsigned long long reserved_ = 0;  // bytes of the file known to have disk blocks (flush)
  // Opens `obj` (any object); creates it as a group when absent and `create`.
  // Returns an hid_t the caller closes with H5Oclose.
  long long group_for(const std::string& obj, bool create) const;
  void write_raw(const std::string& dset, const void* data, long long memtype, long long filetype,
                 std::size_t count, std::vector<std::size_t> dims, bool series);
  void read_raw(const std::string& dset, void* data, long long memtype, std::size_t count) const;
  std::size_t count_of(const std::string& dset) const;
};

// Whether the HDF5 library is built thread-safe (one lock around every call), so that
// files may be written from two threads at once (Debian's libhdf5 is).
bool hdf5_threadsafe();

// Checkpoints: everything needed to resume a run bit-for-bit, in one HDF5
// file under a prefix group.
// A checkpoint's datasets in memory, in the order they were written (CheckpointWriter's
// image mode): filled on the run's thread, written into a file later, on another thread
// (CheckpointSaver, io/checkpoint.hpp), so that the run does not wait for the disk.
class CheckpointImage {
 public:
  template <class T>
  void add(std::string path, std::span<const T> v) {
    entries_.push_back({std::move(path), std::vector<T>(v.begin(), v.end())});
  }
  void add_string(std::string path, std::string s) { entries_.push_back({std::move(path), std::move(s)}); }
  void write_to(H5File& f) const;  // every dataset, in order

 private:
  struct Entry {
    std::string path;
    std::variant<std::vector<double>, std::vector<std::uint32_t>, std::vector<std::uint8_t>,
                 std::vector<std::int64_t>, std::string>
        data;
  };
  std::vector<Entry> entries_;
};

// Writes a plugin's state under its prefix group: straight into an open file, or into a
// CheckpointImage (what Simulation's checkpoints use).
class CheckpointWriter {
 public:
  CheckpointWriter(H5File& f, std::string prefix) : f_(&f), prefix_(std::move(prefix)) {}
  CheckpointWriter(CheckpointImage& img, std::string prefix) : img_(&img), prefix_(std::move(prefix)) {}
  void write(const std::string& name, std::span<const double> v) { put(name, v); }
  void write(const std::string& name, std::span<const std::uint32_t> v) { put(name, v); }
  void write(const std::string& name, std::span<const std::uint8_t> v) { put(name, v); }
  void write(const std::string& name, std::span<const std::int64_t> v) { put(name, v); }
  void write_string(const std::string& name, const std::string& s) {
    if (img_)
      img_->add_string(prefix_ + "/" + name, s);
    else
      f_->write_string(prefix_ + "/" + name, s);
  }
  CheckpointWriter sub(const std::string& name) {
    CheckpointWriter w(*this);
    w.prefix_ = prefix_ + "/" + name;
    return w;
  }

 private:
  template <class T>
  void put(const std::string& name, std::span<const T> v) {
    if (img_)
      img_->add(prefix_ + "/" + name, v);
    else
      f_->write(prefix_ + "/" + name, v);
  }
  H5File* f_ = nullptr;
  CheckpointImage* img_ = nullptr;
  std::string prefix_;
};

class CheckpointReader {
 public:
  CheckpointReader(const H5File& f, std::string prefix) : f_(f), prefix_(std::move(prefix)) {}
  bool has(const std::string& name) const { return f_.exists(prefix_ + "/" + name); }
  std::vector<double> doubles(const std::string& name) const { return f_.read_doubles(prefix_ + "/" + name); }
  std::vector<std::uint32_t> u32(const std::string& name) const { return f_.read_u32(prefix_ + "/" + name); }
  std::vector<std::uint8_t> u8(const std::string& name) const { return f_.read_u8(prefix_ + "/" + name); }
  std::vector<std::int64_t> i64(const std::string& name) const { return f_.read_i64(prefix_ + "/" + name); }
  std::string string(const std::string& name) const { return f_.read_string(prefix_ + "/" + name); }
  CheckpointReader sub(const std::string& name) const { return CheckpointReader(f_, prefix_ + "/" + name); }

 private:
  const H5File& f_;
  std::string prefix_;
};

// A plugin's counters in its checkpoint group, by name ("counter_names", one a line, and
// "counters"): a reader takes the names it knows, so that the layout can grow and a run can
// be resumed by a plugin that keeps other counters (the CPU and CUDA linear_pcg).
void write_counters(CheckpointWriter& w, const std::vector<std::pair<std::string, double>>& counters);
// {} when the group holds none (a checkpoint of an older build).
std::map<std::string, double> read_counters(const CheckpointReader& r);
// x = counters[name] where read_counters found it (a counter the writer did not keep stays as is).
template <class T>
void take_counter(const std::map<std::string, double>& counters, const char* name, T& x) {
  const auto it = counters.find(name);
  if (it != counters.end()) x = static_cast<T>(it->second);
}

}  // namespace peritherm
