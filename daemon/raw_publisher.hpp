#pragma once

// Publishes the device's bytes as raw_t on <prefix>RAW from the I/O thread, encoded by hand into
// a buffer made once: lcm-gen's raw_t holds its bytes in a std::vector, which the per-read path
// must not allocate. A read longer than raw_t::MAX_CHUNK goes out as several messages.

#include <lcm/lcm-cpp.hpp>

#include <atomic>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace maghead::daemon {

/// Where a chunk of bytes was read: what a replay needs to treat it as the live run did.
struct RawContext {
    std::int64_t utime = 0;              ///< host time of the read, us since the Unix epoch
    std::int64_t arrival_steady_us = 0;  ///< the same on the steady clock
    std::int32_t link_opens = 0;         ///< times the device was opened so far
    std::int8_t phase = 0;               ///< raw_t::PHASE_*
};

class RawPublisher {
public:
    RawPublisher(lcm::LCM& lcm, std::string channel, const std::string& device);

    /// Publishes `bytes` in messages of at most raw_t::MAX_CHUNK bytes, each with the next
    /// sequence number; false if LCM refused one (each refusal is counted).
    bool publish(std::span<const std::uint8_t> bytes, const RawContext& context);

    /// Where to count the messages that could not be published (status_t.publish_failures).
    void countFailuresIn(std::atomic<std::int64_t>& failures) { failures_ = &failures; }

private:
    lcm::LCM& lcm_;
    std::string channel_;
    std::vector<std::uint8_t> buffer_;  // fingerprint and fields, device string, length, data
    std::size_t length_at_ = 0;         // where the length field is; the data follows it
    std::int64_t sequence_ = 0;
    std::atomic<std::int64_t>* failures_ = nullptr;
};

}  // namespace maghead::daemon
