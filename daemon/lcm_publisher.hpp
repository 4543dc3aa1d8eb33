#pragma once

#include <lcm/lcm-cpp.hpp>

#include <array>
#include <cstdint>
#include <string>

namespace maghead::daemon {

/// Publishes LCM messages from a buffer made once: lcm-cpp's publish(msg) allocates a buffer per
/// message, which the per-sample path must not do. Channels are <prefix><NAME>.
class LcmPublisher {
public:
    LcmPublisher(lcm::LCM& lcm, std::string prefix) : lcm_(lcm), prefix_(std::move(prefix)) {}

    std::string channel(const char* name) const { return prefix_ + name; }

    /// Encodes into the fixed buffer and publishes; false if the message does not fit or LCM fails.
    template <typename Message>
    bool publish(const std::string& channel, const Message& message) {
        const int size = message.getEncodedSize();
        if (size < 0 || static_cast<std::size_t>(size) > buffer_.size()) return false;
        if (message.encode(buffer_.data(), 0, size) != size) return false;
        return lcm_.publish(channel, buffer_.data(), static_cast<unsigned>(size)) == 0;
    }

private:
    lcm::LCM& lcm_;
    std::string prefix_;
    std::array<std::uint8_t, 8192> buffer_{};
};

}  // namespace maghead::daemon
