#pragma once
// A thin RAII wrapper over the HDF5 C API: datasets of numbers and strings,
// attributes, groups created on demand. Every HDF5 call is checked; a failure
// throws RunError naming the file and the object.
#include <cstdint>
#include <span>
#include <string>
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
  void flush();
  void close();

 private:
  long long id_ = -1;  // hid_t
  std::string path_;
  long long group_for(const std::string& obj, bool create) const;
};

// Checkpoints: everything needed to resume a run bit-for-bit, in one HDF5
// file under a prefix group.
class CheckpointWriter {
 public:
  CheckpointWriter(H5File& f, std::string prefix) : f_(f), prefix_(std::move(prefix)) {}
  void write(const std::string& name, std::span<const double> v) { f_.write(prefix_ + "/" + name, v); }
  void write(const std::string& name, std::span<const std::uint32_t> v) { f_.write(prefix_ + "/" + name, v); }
  void write(const std::string& name, std::span<const std::uint8_t> v) { f_.write(prefix_ + "/" + name, v); }
  void write(const std::string& name, std::span<const std::int64_t> v) { f_.write(prefix_ + "/" + name, v); }
  void write_string(const std::string& name, const std::string& s) { f_.write_string(prefix_ + "/" + name, s); }
  CheckpointWriter sub(const std::string& name) { return CheckpointWriter(f_, prefix_ + "/" + name); }

 private:
  H5File& f_;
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

}  // namespace peritherm
