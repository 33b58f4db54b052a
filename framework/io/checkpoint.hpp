#pragma once
// Checkpoint files: one HDF5 file, written to `path.tmp` and renamed over
// `path` only when complete, so the previous checkpoint survives a crash in
// the middle of writing the next. What goes in is the driver's choice; this
// layer adds /format = "peritherm-checkpoint" and /version attributes.
#include <functional>
#include <string>

#include "io/h5.hpp"

namespace peritherm {

inline constexpr const char* kCheckpointFormat = "peritherm-checkpoint";

// Calls `fill` with a CheckpointWriter rooted at "/" of a fresh file.
// Any exception from `fill` removes the temporary and propagates; the old
// checkpoint at `path` is left untouched.
void write_checkpoint_file(const std::string& path, const std::function<void(CheckpointWriter&)>& fill);

// Opens a checkpoint for reading; RunError if absent, not HDF5, or not a
// Peritherm checkpoint. Read it with CheckpointReader(file, "").
H5File open_checkpoint(const std::string& path);

}  // namespace peritherm
