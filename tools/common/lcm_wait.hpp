#pragma once

#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <cstdint>

namespace maghead::tools {

/// SIGINT and SIGTERM as readable events instead of asynchronous handlers: they are blocked in
/// the calling thread (create this before lcm::LCM, so that LCM's own threads inherit the mask)
/// and read from a signalfd in the same poll as LCM's socket. No race, no flag to miss.
class SignalWatch {
public:
    SignalWatch();
    ~SignalWatch();
    SignalWatch(const SignalWatch&) = delete;
    SignalWatch& operator=(const SignalWatch&) = delete;

    bool good() const { return fd_ >= 0; }
    int fd() const { return fd_; }
    /// The signal that arrived (SIGINT or SIGTERM), once read; 0 when none did.
    int received() const { return received_; }
    /// Reads a pending signal from the descriptor; true when one was there.
    bool consume();

private:
    int fd_ = -1;
    int received_ = 0;
};

enum class Wake { message, signal, timeout };

/// Waits up to timeout for an LCM message (and handles it: one callback) or a signal.
Wake waitAndHandle(lcm::LCM& lcm, SignalWatch& signals, std::chrono::milliseconds timeout);

/// Host time, us since the Unix epoch (what the messages' utime fields carry).
std::int64_t unixTimeUs();

}  // namespace maghead::tools
