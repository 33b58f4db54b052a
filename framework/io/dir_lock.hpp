#pragma once
// One run per output directory (docs/output.md, "One run per output folder").
//
// DirLock::acquire(dir) takes an exclusive flock(2) on `dir/.peritherm.lock`
// before anything of the run is opened or written, and holds it until the
// object is destroyed. The lock belongs to the open file description, so the
// kernel releases it when the process ends in any way (a crash or SIGKILL
// never leaves a stale lock); the file itself stays and is harmless. The
// holder writes "pid=..., host=..., started=..." into it so that a second run
// can name the process that holds the folder.
#include <string>

namespace peritherm {

class DirLock {
 public:
  DirLock() = default;
  ~DirLock();
  DirLock(DirLock&& o) noexcept;
  DirLock& operator=(DirLock&& o) noexcept;
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;

  // Takes the lock without waiting. A directory that another live process
  // holds throws InputError (exit 2) naming the directory and that process;
  // a lock file that cannot be created or locked for another reason throws RunError.
  static DirLock acquire(const std::string& dir);
  static std::string lock_file(const std::string& dir);  // dir/.peritherm.lock

  bool held() const { return fd_ >= 0; }
  void release();

 private:
  int fd_ = -1;
};

}  // namespace peritherm
