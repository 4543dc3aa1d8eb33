#include "lcm_wait.hpp"

#include <poll.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>

namespace maghead::tools {

SignalWatch::SignalWatch() {
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGTERM);
    if (sigprocmask(SIG_BLOCK, &mask, nullptr) != 0) return;
    fd_ = signalfd(-1, &mask, SFD_CLOEXEC | SFD_NONBLOCK);
}

SignalWatch::~SignalWatch() {
    if (fd_ >= 0) close(fd_);
}

bool SignalWatch::consume() {
    signalfd_siginfo info{};
    if (read(fd_, &info, sizeof info) != static_cast<ssize_t>(sizeof info)) return false;
    received_ = static_cast<int>(info.ssi_signo);
    return true;
}

Wake waitAndHandle(lcm::LCM& lcm, SignalWatch& signals, std::chrono::milliseconds timeout) {
    pollfd fds[2] = {{lcm.getFileno(), POLLIN, 0}, {signals.fd(), POLLIN, 0}};
    const int timeout_ms = timeout.count() < 0 ? 0 : static_cast<int>(timeout.count());
    const int ready = poll(fds, 2, timeout_ms);
    if (ready < 0 && errno != EINTR) return Wake::timeout;
    if (ready <= 0) return Wake::timeout;
    if ((fds[1].revents & POLLIN) && signals.consume()) return Wake::signal;
    if (fds[0].revents & POLLIN) {
        lcm.handle();
        return Wake::message;
    }
    return Wake::timeout;
}

std::int64_t unixTimeUs() {
    return std::chrono::duration_cast<std::chrono::microseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
}

}  // namespace maghead::tools
