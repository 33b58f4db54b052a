#include "io/dir_lock.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>

#include "core/error.hpp"

namespace peritherm {

std::string DirLock::lock_file(const std::string& dir) {
  return (std::filesystem::path(dir.empty() ? "." : dir) / ".peritherm.lock").string();
}

DirLock::~DirLock() { release(); }

DirLock::DirLock(DirLock&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }

DirLock& DirLock::operator=(DirLock&& o) noexcept {
  if (this != &o) {
    release();
    fd_ = o.fd_;
    o.fd_ = -1;
  }
  return *this;
}

void DirLock::release() {
  if (fd_ < 0) return;
  ::flock(fd_, LOCK_UN);
  ::close(fd_);
  fd_ = -1;
}

DirLock DirLock::acquire(const std::string& dir) {
  const std::string path = lock_file(dir);
  // No O_TRUNC: opening must not change what the holder wrote.
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0)
    throw RunError("cannot create the lock file '" + path + "' of output directory '" + dir +
                   "': " + std::strerror(errno));
  int r;
  do r = ::flock(fd, LOCK_EX | LOCK_NB);
  while (r != 0 && errno == EINTR);
  if (r != 0) {
    const int e = errno;
    if (e == EWOULDBLOCK) {
      char buf[512] = {0};
      const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
      ::close(fd);
      std::string who = n > 0 ? std::string(buf, static_cast<std::size_t>(n)) : std::string();
      while (!who.empty() && (who.back() == '\n' || who.back() == ' ')) who.pop_back();
      throw InputError(SourceMark{dir, -1, -1}, "",
                       "output directory is in use by another peritherm run (" +
                           (who.empty() ? std::string("process unknown") : who) + ", lock " + path +
                           "); nothing was written. Wait for it to end, or choose another directory with -o");
    }
    ::close(fd);
    throw RunError("cannot lock '" + path + "': " + std::strerror(e));
  }
  DirLock l;
  l.fd_ = fd;
  // Who holds it, for the message of a second run. Best effort: the lock is
  // what protects the directory, not this text.
  char host[256] = "?";
  ::gethostname(host, sizeof host - 1);
  char when[64] = "?";
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  if (gmtime_r(&t, &tm)) std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
  const std::string text =
      "pid " + std::to_string(::getpid()) + " on " + host + ", started " + when + "\n";
  if (::ftruncate(fd, 0) == 0) {
    const ssize_t w = ::pwrite(fd, text.data(), text.size(), 0);
    (void)w;
  }
  return l;
}

}  // namespace peritherm
