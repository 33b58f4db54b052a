#pragma once
// SIGINT and SIGTERM as stop requests, for `peritherm run` and `peritherm sweep`
// (issue 20, "nothing lost").
//
// One request can arrive as two signals a few microseconds apart: timeout(1)
// signals its child and then its own process group, which holds the child; a
// batch system signals every process of a job step; a shell's Ctrl-C reaches
// the whole foreground group. A signal within kStopRepeatSeconds of the last
// counted one is therefore the same request; a later one is a new request (a
// second Ctrl-C, to stop at once). Before this rule, the second copy of
// timeout's SIGTERM killed a run at once, without its summary: 1 in 8 quick
// runs under `timeout 3`, and both GPU runs of diagnosis D1 in session 13.
#include <csignal>

namespace peritherm {

constexpr double kStopRepeatSeconds = 1.0;

// Called from the signal handler (so it must be async-signal-safe) with the
// signal and the number of requests counted so far (1, 2, ...).
using StopHook = void (*)(int sig, int requests);

// Installs the handler for SIGINT and SIGTERM. restart_syscalls: SA_RESTART
// (a run, whose file writes must not fail with EINTR); without it a blocking
// call returns EINTR (the sweep's sleeps end early).
void install_stop_handlers(StopHook hook, bool restart_syscalls);

}  // namespace peritherm
