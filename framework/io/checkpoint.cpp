#include "io/checkpoint.hpp"

#include <cstdio>

#include "core/error.hpp"
#include "core/version.hpp"
#include "io/atomic_file.hpp"

namespace peritherm {

void write_checkpoint_file(const std::string& path, const std::function<void(CheckpointWriter&)>& fill) {
  const std::string tmp = path + ".tmp";
  try {
    H5File f = H5File::create(tmp);
    f.attr("/", "format", std::string(kCheckpointFormat));
    f.attr("/", "version", std::string(PERITHERM_VERSION_STRING));
    CheckpointWriter w(f, "");
    fill(w);
    f.close();
    fsync_file(tmp);
    rename_atomic(tmp, path);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

H5File open_checkpoint(const std::string& path) {
  H5File f = H5File::open_read(path);
  if (!f.has_attr("/", "format") || f.attr_string("/", "format") != kCheckpointFormat)
    throw RunError("'" + path + "' is not a Peritherm checkpoint (no /format = \"" +
                   std::string(kCheckpointFormat) + "\" attribute)");
  return f;
}

}  // namespace peritherm
