#pragma once
// Device time and lost samples from the MTData2 counters: SampleTimeFine (10 kHz ticks, wraps
// after one day on the 100-series and at 2^32 otherwise) becomes a monotonic time in
// microseconds; gaps in PacketCounter (u16) count lost messages.

#include <cstdint>
#include <optional>

#include "xbus/mtdata2.hpp"

namespace maghead::xbus {

constexpr std::uint32_t kSampleTimeFineHz = 10'000;
constexpr std::int64_t kUsPerTick = 1'000'000 / kSampleTimeFineHz;
/// The 100-series resets SampleTimeFine at midnight: one day of 10 kHz ticks.
constexpr std::int64_t kSampleTimeFineDayWrap = 864'000'000;
constexpr std::int64_t kSampleTimeFineU32Wrap = std::int64_t{1} << 32;

struct SampleTrackerOptions {
    /// A larger step forward is a discontinuity (the device restarted, or the link was down).
    std::int64_t max_gap_us = 10'000'000;
    /// A sample up to this far behind the newest is out of order, not a restart: GNSS messages
    /// carry the time of their measurement, which is older than the inertial stream.
    std::int64_t max_backstep_us = 2'000'000;
};

struct TrackedSample {
    std::optional<std::int64_t> device_time_us;  ///< nullopt without SampleTimeFine
    std::uint32_t lost_before = 0;  ///< messages missing between the previous counter and this one
    bool duplicate = false;         ///< the same PacketCounter as the previous message
    bool out_of_order = false;      ///< older than the newest sample: do not feed it to a filter
    bool discontinuity = false;     ///< time jumped beyond the limits: restart what depends on it
    /// SampleTimeFine went back beyond max_backstep_us: the device restarted. Its own step then says
    /// nothing of how long it was away, and its PacketCounter restarted too (lost_before is 0).
    bool restart = false;
};

class SampleTracker {
public:
    explicit SampleTracker(SampleTrackerOptions options = {}) : options_(options) {}

    TrackedSample update(const MtData2& message) {
        return update(message.packet_counter, message.sample_time_fine);
    }
    TrackedSample update(std::optional<std::uint16_t> packet_counter,
                         std::optional<std::uint32_t> sample_time_fine);

    std::uint64_t lostTotal() const { return lost_total_; }
    std::uint64_t discontinuities() const { return discontinuities_; }
    /// The newest device time, us (nullopt before the first SampleTimeFine).
    std::optional<std::int64_t> latestUs() const;
    void reset();

private:
    SampleTrackerOptions options_;
    std::optional<std::uint16_t> last_counter_;
    std::optional<std::uint32_t> last_ticks_raw_;  ///< newest raw SampleTimeFine
    std::int64_t last_ticks_unwrapped_ = 0;        ///< newest, unwrapped, monotonic
    std::uint64_t lost_total_ = 0;
    std::uint64_t discontinuities_ = 0;
};

}  // namespace maghead::xbus
