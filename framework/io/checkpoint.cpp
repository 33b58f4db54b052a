#include "io/checkpoint.hpp"

#include <chrono>
#include <cstdio>
#include <system_error>

#include "core/error.hpp"
#include "core/version.hpp"
#include "io/atomic_file.hpp"

namespace peritherm {

void write_checkpoint_image(const std::string& path, const CheckpointImage& img) {
  const std::string tmp = path + ".tmp";
  try {
    H5File f = H5File::create(tmp);
    f.attr("/", "format", std::string(kCheckpointFormat));
    f.attr("/", "version", std::string(PERITHERM_VERSION_STRING));
    img.write_to(f);
    f.close();
    fsync_file(tmp);
    rename_atomic(tmp, path);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
}

void write_checkpoint_file(const std::string& path, const std::function<void(CheckpointWriter&)>& fill) {
  CheckpointImage img;
  CheckpointWriter w(img, "");
  fill(w);
  write_checkpoint_image(path, img);
}

CheckpointSaver::~CheckpointSaver() {
  if (!pending_.valid()) return;
  try {
    pending_.get();
  } catch (...) {
    // a destructor does not throw; the owner calls wait() to hear of it
  }
}

void CheckpointSaver::collect() {
  const int step = pending_step_;
  pending_step_ = -1;
  pending_.get();  // rethrows the write's error (pending_ is then empty)
  written_step_ = step;
}

bool CheckpointSaver::poll() {
  if (!pending_.valid()) return false;
  if (pending_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return true;
  collect();
  return false;
}

void CheckpointSaver::wait() {
  if (pending_.valid()) collect();
}

void CheckpointSaver::save(const std::string& path, int step, bool background,
                           const std::function<void(CheckpointWriter&)>& fill) {
  wait();
  auto img = std::make_shared<CheckpointImage>();
  CheckpointWriter w(*img, "");
  fill(w);
  if (background && hdf5_threadsafe()) {
    try {
      pending_ = std::async(std::launch::async, [path, img] { write_checkpoint_image(path, *img); });
      pending_step_ = step;
      return;
    } catch (const std::system_error&) {
      // no thread to be had (resource limits): written here, below
    }
  }
  write_checkpoint_image(path, *img);
  written_step_ = step;
}

H5File open_checkpoint(const std::string& path) {
  H5File f = H5File::open_read(path);
  if (!f.has_attr("/", "format") || f.attr_string("/", "format") != kCheckpointFormat)
    throw RunError("'" + path + "' is not a Peritherm checkpoint (no /format = \"" +
                   std::string(kCheckpointFormat) + "\" attribute)");
  return f;
}

}  // namespace peritherm
