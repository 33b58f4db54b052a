#pragma once
// Logging and progress. On a terminal the progress line is live (carriage
// return, step, percent, ETA, solver iterations); otherwise plain periodic lines.
#include <chrono>
#include <cstdio>
#include <string>

namespace peritherm {

class Log {
 public:
  enum Level { Quiet = 0, Normal = 1, Verbose = 2 };  // Quiet: warnings only
  explicit Log(Level level = Normal, std::FILE* out = stderr);
  void info(const std::string& msg);
  void warn(const std::string& msg);
  void debug(const std::string& msg);
  Level level() const { return level_; }
  std::FILE* stream() const { return out_; }
  bool is_terminal() const { return tty_; }
  void clear_progress_line();
  void set_progress_active(bool a) { progress_active_ = a; }

 private:
  Level level_;
  std::FILE* out_;
  bool tty_;
  bool progress_active_ = false;
};

class Progress {
 public:
  // total: number of steps; every_seconds: interval of plain lines when not a terminal.
  Progress(Log& log, long total, double every_seconds = 10.0);
  void update(long done, const std::string& extra);  // done steps so far
  void finish(const std::string& extra);

 private:
  Log& log_;
  long total_;
  double every_;
  std::chrono::steady_clock::time_point start_, last_;
  long start_done_ = -1;
};

std::string format_duration(double seconds);

}  // namespace peritherm
