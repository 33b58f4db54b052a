#pragma once
// Wall-clock seconds for the timings in statistics and summaries.
#include <chrono>

namespace peritherm {

// Seconds from t (a steady_clock reading) to now.
inline double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace peritherm
