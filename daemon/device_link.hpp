#pragma once

// The I/O thread's work: open the device (and reopen it with backoff when it goes away), set it
// up through the core's session state machine, then read, frame, decode and hand each sample on.

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "byte_source.hpp"
#include "config.hpp"
#include "queued_sample.hpp"
#include "raw_publisher.hpp"
#include "status_counters.hpp"

namespace maghead::daemon {

using settings::Config;

class DeviceLink {
public:
    /// Called once the device has said who it is.
    using OnIdentified = std::function<void(std::uint64_t device_id, const std::string& product_code,
                                            const std::string& firmware)>;
    /// Hands one sample on; returns false when the consumer's ring is full (an overrun).
    using Deliver = std::function<bool(const QueuedSample&)>;

    /// Sees every chunk read from the device, on the I/O thread, before it is framed.
    using OnBytes = std::function<void(std::span<const std::uint8_t> bytes, const RawContext& context)>;

    DeviceLink(const Config& config, DeviceSpec spec, bool fast_replay, StatusCounters& counters,
               OnIdentified on_identified);
    ~DeviceLink();

    /// Runs until `stop`, or until a replayed file ends.
    /// Returns why a capture (file:) could not be replayed, empty otherwise.
    std::string run(const std::atomic<bool>& stop, const Deliver& deliver);
    /// Set before run().
    void tapBytes(OnBytes on_bytes);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace maghead::daemon
