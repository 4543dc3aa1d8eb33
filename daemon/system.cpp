#include "system.hpp"

#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <sys/mman.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <limits>

namespace maghead::daemon {

std::string setRealtimePriority(int priority) {
    sched_param parameters{};
    parameters.sched_priority = priority;
    const int error = ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &parameters);
    if (error != 0)
        return std::string(std::strerror(error)) + " (needs CAP_SYS_NICE or an rtprio limit; see the README)";
    return {};
}

std::string lockMemory() {
    if (::mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        return std::string(std::strerror(errno)) + " (needs CAP_IPC_LOCK or a memlock limit; see the README)";
    return {};
}

namespace {
sigset_t stopSignals() {
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    sigaddset(&signals, SIGHUP);
    // Taken and ignored (run() says so) rather than left to their default, which ends the process.
    sigaddset(&signals, SIGUSR1);
    sigaddset(&signals, SIGUSR2);
    return signals;
}
}  // namespace

void blockStopSignals() {
    const sigset_t signals = stopSignals();
    ::pthread_sigmask(SIG_BLOCK, &signals, nullptr);
    // A write to a closed socket or pipe is an error to handle where it happens, not an end.
    ::signal(SIGPIPE, SIG_IGN);
}

int waitForSignal(int timeout_ms) {
    const sigset_t signals = stopSignals();
    timespec timeout{timeout_ms / 1000, static_cast<long>(timeout_ms % 1000) * 1'000'000L};
    const int signal = ::sigtimedwait(&signals, nullptr, &timeout);
    return signal > 0 ? signal : 0;
}

long long wallTimeUs() {
    return std::chrono::duration_cast<std::chrono::microseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
}

long long steadyTimeNs() {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(
               std::chrono::steady_clock::now().time_since_epoch())
        .count();
}

long long wallMinusSteadyUs() {
    long long best_bracket_ns = std::numeric_limits<long long>::max();
    long long wall_minus_steady_ns = 0;
    for (int attempt = 0; attempt < 3; ++attempt) {
        const long long before_ns = steadyTimeNs();
        const long long wall_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                      std::chrono::system_clock::now().time_since_epoch())
                                      .count();
        const long long after_ns = steadyTimeNs();
        if (after_ns - before_ns < best_bracket_ns) {
            best_bracket_ns = after_ns - before_ns;
            wall_minus_steady_ns = wall_ns - before_ns / 2 - after_ns / 2;
        }
    }
    return wall_minus_steady_ns / 1000;
}

void nameThisThread(const char* name) {
    ::pthread_setname_np(::pthread_self(), name);
}

}  // namespace maghead::daemon
