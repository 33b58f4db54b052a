#include "io/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "core/error.hpp"

namespace peritherm {

namespace {
std::string errstr() { return std::strerror(errno); }

void fsync_dir_of(const std::string& path) {
  std::filesystem::path dir = std::filesystem::path(path).parent_path();
  if (dir.empty()) dir = ".";
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return;  // best effort: some filesystems refuse directory fds
  ::fsync(fd);
  ::close(fd);
}
}  // namespace

void fsync_file(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) throw RunError("cannot open '" + path + "' to sync it: " + errstr());
  if (::fsync(fd) != 0) {
    const std::string e = errstr();
    ::close(fd);
    throw RunError("cannot sync '" + path + "' to disk: " + e);
  }
  ::close(fd);
}

void rename_atomic(const std::string& from, const std::string& to) {
  if (std::rename(from.c_str(), to.c_str()) != 0)
    throw RunError("cannot rename '" + from + "' to '" + to + "': " + errstr());
  fsync_dir_of(to);
}

void write_text_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) throw RunError("cannot write '" + path + "': cannot create '" + tmp + "': " + errstr());
  const char* p = text.data();
  std::size_t left = text.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, p, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string e = errstr();
      ::close(fd);
      ::unlink(tmp.c_str());
      throw RunError("cannot write '" + tmp + "': " + e);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string e = errstr();
    ::unlink(tmp.c_str());
    throw RunError("cannot write '" + tmp + "': " + e);
  }
  try {
    rename_atomic(tmp, path);
  } catch (...) {
    ::unlink(tmp.c_str());
    throw;
  }
}

}  // namespace peritherm
