#pragma once
// Checkpoint files: one HDF5 file, written to `path.tmp` and renamed over
// `path` only when complete, so the previous checkpoint survives a crash in
// the middle of writing the next. What goes in is the driver's choice; this
// layer adds /format = "peritherm-checkpoint" and /version attributes.
#include <functional>
#include <future>
#include <string>

#include "io/h5.hpp"

namespace peritherm {

inline constexpr const char* kCheckpointFormat = "peritherm-checkpoint";

// Calls `fill` with a CheckpointWriter rooted at "/", then writes what it
// wrote (write_checkpoint_image). Any exception removes the temporary and
// propagates; the old checkpoint at `path` is left untouched.
void write_checkpoint_file(const std::string& path, const std::function<void(CheckpointWriter&)>& fill);

// `img` into a fresh `path.tmp` (with the attributes), synced to the disk and
// renamed over `path`. On failure the temporary is removed and the RunError
// propagates; the old checkpoint at `path` stays.
void write_checkpoint_image(const std::string& path, const CheckpointImage& img);

// The run's checkpoints, written while the run goes on (session 24: at
// 405,000 nodes a checkpoint held the step cycle for 59 ms, 16 of them 0.95 s
// of a 21 s GPU run). save() fills the image on the calling thread (whatever
// `fill` reads is copied before save returns) and a worker thread writes it
// with write_checkpoint_image. One write at a time: save() first waits for
// the one in flight. A failed write's RunError comes out of the next save(),
// poll() or wait(), after which written_step() still names the newest
// checkpoint on disk. Where HDF5 is not thread-safe, save() writes the file
// itself (synchronously).
class CheckpointSaver {
 public:
  CheckpointSaver() = default;
  CheckpointSaver(const CheckpointSaver&) = delete;
  CheckpointSaver& operator=(const CheckpointSaver&) = delete;
  ~CheckpointSaver();  // waits for the write in flight; its error is dropped (call wait() first)

  // background false: the file is written before save returns (its error thrown from save)
  void save(const std::string& path, int step, bool background, const std::function<void(CheckpointWriter&)>& fill);
  // Collects a finished write (its error rethrown); true while one is in flight.
  bool poll();
  // Waits for the write in flight; rethrows its error.
  void wait();
  // The step of the newest checkpoint this saver completed on disk (-1: none).
  int written_step() const { return written_step_; }

 private:
  void collect();  // pending_ is ready: take its result
  std::future<void> pending_;
  int pending_step_ = -1;
  int written_step_ = -1;
};

// Opens a checkpoint for reading; RunError if absent, not HDF5, or not a
// Peritherm checkpoint. Read it with CheckpointReader(file, "").
H5File open_checkpoint(const std::string& path);

}  // namespace peritherm
