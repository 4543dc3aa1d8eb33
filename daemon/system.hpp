#pragma once

#include <string>

namespace maghead::daemon {

/// Gives the calling thread SCHED_FIFO at `priority` (1-99). Returns why the system refused,
/// empty on success.
std::string setRealtimePriority(int priority);

/// Names the calling thread (at most 15 characters), as top -H and ps -L show it.
void nameThisThread(const char* name);

/// Locks all present and future pages in memory. Returns why the system refused, empty on success.
std::string lockMemory();

/// Blocks SIGINT, SIGTERM, SIGHUP, SIGUSR1 and SIGUSR2 in the calling thread and every thread it
/// starts after, so that one thread receives them with waitForSignal(); ignores SIGPIPE.
void blockStopSignals();

/// Waits up to timeout_ms for SIGINT, SIGTERM or SIGHUP; returns the signal, or 0 on timeout.
int waitForSignal(int timeout_ms);

/// Now, on the wall clock, in microseconds since the Unix epoch.
long long wallTimeUs();
/// Now, on the steady clock, in nanoseconds.
long long steadyTimeNs();
/// The wall clock minus the steady clock, us: the tightest of three steady-wall-steady readings.
/// Two plain reads one after the other put any preemption between them into the difference, and
/// with it into every time converted by it.
long long wallMinusSteadyUs();

}  // namespace maghead::daemon
