#include "app/stop_signals.hpp"

#include <atomic>
#include <cerrno>
#include <ctime>

namespace peritherm {
namespace {

StopHook g_hook = nullptr;
volatile std::sig_atomic_t g_requests = 0;
std::atomic<long long> g_last_ns{0};
static_assert(std::atomic<long long>::is_always_lock_free, "the handler's clock must be lock-free");

long long monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);  // async-signal-safe (POSIX)
  return static_cast<long long>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void on_stop_signal(int sig) {
  const int saved_errno = errno;
  const long long now = monotonic_ns();
  if (g_requests > 0 && now - g_last_ns.load() < static_cast<long long>(kStopRepeatSeconds * 1e9)) {
    errno = saved_errno;  // the same request, delivered twice
    return;
  }
  g_last_ns.store(now);
  g_requests = g_requests + 1;
  if (g_hook) g_hook(sig, g_requests);
  errno = saved_errno;
}

}  // namespace

void install_stop_handlers(StopHook hook, bool restart_syscalls) {
  g_hook = hook;
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaddset(&sa.sa_mask, SIGINT);  // one handler at a time: the count stays exact
  sigaddset(&sa.sa_mask, SIGTERM);
  sa.sa_flags = restart_syscalls ? SA_RESTART : 0;
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

}  // namespace peritherm
