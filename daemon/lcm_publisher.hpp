#pragma once

#include <lcm/lcm-cpp.hpp>

#include <array>
#include <atomic>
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
        const bool sent = size >= 0 && static_cast<std::size_t>(size) <= buffer_.size() &&
                          message.encode(buffer_.data(), 0, size) == size &&
                          lcm_.publish(channel, buffer_.data(), static_cast<unsigned>(size)) == 0;
        if (!sent && failures_ != nullptr) failures_->fetch_add(1, std::memory_order_relaxed);
        return sent;
    }

    /// Where to count the messages that could not be published (status_t.publish_failures).
    void countFailuresIn(std::atomic<std::int64_t>& failures) { failures_ = &failures; }

private:
    lcm::LCM& lcm_;
    std::string prefix_;
    std::atomic<std::int64_t>* failures_ = nullptr;
    std::array<std::uint8_t, 8192> buffer_{};
};

}  // namespace maghead::daemon
