#include "core/log.hpp"

#include <unistd.h>

#include <cmath>

namespace peritherm {

Log::Log(Level level, std::FILE* out) : level_(level), out_(out), tty_(isatty(fileno(out)) != 0) {}

void Log::clear_progress_line() {
  if (tty_ && progress_active_) {
    std::fputs("\r\033[K", out_);
    progress_active_ = false;
  }
}
void Log::info(const std::string& msg) {
  if (level_ < Normal) return;
  clear_progress_line();
  std::fprintf(out_, "%s\n", msg.c_str());
  std::fflush(out_);
}
void Log::warn(const std::string& msg) {  // at every level: -q silences progress and info, never a warning
  clear_progress_line();
  std::fprintf(out_, "warning: %s\n", msg.c_str());
  std::fflush(out_);
}
void Log::debug(const std::string& msg) {
  if (level_ < Verbose) return;
  clear_progress_line();
  std::fprintf(out_, "%s\n", msg.c_str());
  std::fflush(out_);
}

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "--";
  char buf[64];
  if (s < 60) std::snprintf(buf, sizeof buf, "%.1fs", s);
  else if (s < 3600) std::snprintf(buf, sizeof buf, "%dm%02ds", int(s / 60), int(s) % 60);
  else std::snprintf(buf, sizeof buf, "%dh%02dm", int(s / 3600), (int(s) % 3600) / 60);
  return buf;
}

Progress::Progress(Log& log, long total, double every)
    : log_(log), total_(total), every_(every), start_(std::chrono::steady_clock::now()), last_(start_) {}

void Progress::update(long done, const std::string& extra) {
  if (log_.level() < Log::Normal) return;
  auto now = std::chrono::steady_clock::now();
  if (start_done_ < 0) start_done_ = done > 0 ? done - 1 : 0;
  const double el = std::chrono::duration<double>(now - start_).count();
  const double since = std::chrono::duration<double>(now - last_).count();
  const long run = done - start_done_;
  const double eta = run > 0 ? el / run * (total_ - done) : NAN;
  const double pct = total_ > 0 ? 100.0 * done / total_ : 100.0;
  char buf[160];
  std::snprintf(buf, sizeof buf, "step %ld/%ld (%5.1f%%) elapsed %s ETA %s", done, total_, pct,
                format_duration(el).c_str(), format_duration(eta).c_str());
  if (log_.is_terminal()) {
    std::fprintf(log_.stream(), "\r\033[K%s %s", buf, extra.c_str());
    std::fflush(log_.stream());
    log_.set_progress_active(true);
  } else if (since >= every_ || done == total_) {
    std::fprintf(log_.stream(), "%s %s\n", buf, extra.c_str());
    std::fflush(log_.stream());
    last_ = now;
  }
}

void Progress::finish(const std::string& extra) {
  log_.clear_progress_line();
  const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  log_.info("done: " + std::to_string(total_) + " steps in " + format_duration(el) + " " + extra);
}

}  // namespace peritherm
