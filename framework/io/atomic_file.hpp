#pragma once
// Atomic file replacement: write to `path.tmp`, fsync, rename over `path`.
// A reader (or a crash) sees either the old file or the complete new one,
// never a half-written file. Used for the summary YAML and the XDMF sidecar.
#include <string>

namespace peritherm {

// Writes `text` to `path` atomically. Throws RunError naming the path on failure.
void write_text_atomic(const std::string& path, const std::string& text);

// fsync(2) of an existing file (best effort durability before a rename).
// Throws RunError when the file cannot be opened or synced.
void fsync_file(const std::string& path);

// rename(2) `from` -> `to` (atomic within one filesystem) and fsync the
// directory. Throws RunError naming both paths on failure.
void rename_atomic(const std::string& from, const std::string& to);

}  // namespace peritherm
