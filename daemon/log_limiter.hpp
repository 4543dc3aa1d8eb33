#pragma once

#include <cstdint>

namespace maghead::daemon {

/// Lets a repeated complaint (a malformed message, a refused command: anyone on the bus can send
/// them by the thousand) reach the log at most once per interval, and says how many it held back.
class LogLimiter {
public:
    explicit LogLimiter(long long interval_ns = 10'000'000'000LL) : interval_ns_(interval_ns) {}

    /// True when this occurrence may be logged; `held_back` is then how many were not since the
    /// last one that was.
    bool admit(long long now_ns, std::int64_t& held_back) {
        if (logged_once_ && now_ns - last_ns_ < interval_ns_) {
            ++held_back_;
            return false;
        }
        logged_once_ = true;
        last_ns_ = now_ns;
        held_back = held_back_;
        held_back_ = 0;
        return true;
    }

private:
    long long interval_ns_;
    bool logged_once_ = false;
    long long last_ns_ = 0;
    std::int64_t held_back_ = 0;
};

}  // namespace maghead::daemon
