#pragma once
// Device time to UTC, from the device's own UtcTime (an MTi-G710 with a GNSS fix): each valid
// UtcTime is the UTC of its sample, exact to the receiver's time pulse, so no envelope is needed:
// the line is fitted through the oldest and the newest pair of a window (the crystal's rate),
// anchored on the newest. A pair off that line by more than `max_step_us` is a jump (a new fix,
// a leap second, a restart): the mapping starts again from it.
//
// I/O-free, no clock of its own, no allocation.

#include <array>
#include <cstdint>
#include <optional>

namespace maghead::timing {

struct UtcMappingParams {
    std::int64_t window_us = 60'000'000;  ///< us of device time the rate is fitted over. Default 60 s
    std::int64_t max_step_us = 1'000;     ///< us: a pair this far off the line restarts it. Default 1000
};

class UtcMapping {
public:
    explicit UtcMapping(const UtcMappingParams& params = {}) : params_(params) {}

    /// A sample's device time and its valid UTC (us since 1970). Returns true when it restarted
    /// the mapping (its first pair included).
    bool add(std::int64_t device_us, std::int64_t utc_us);
    /// UTC of a device time, us since 1970; nothing before the first pair.
    std::optional<std::int64_t> utcUs(std::int64_t device_us) const;
    void reset() { count_ = 0; }

private:
    struct Pair {
        std::int64_t device_us = 0;
        std::int64_t utc_us = 0;
    };
    static constexpr int kCapacity = 64;  ///< pairs kept, at least window_us / kCapacity apart

    UtcMappingParams params_;
    std::array<Pair, kCapacity> pairs_{};  ///< a ring, oldest at first_
    int first_ = 0;
    int count_ = 0;
    double rate_ = 1.0;  ///< UTC us per device us
};

}  // namespace maghead::timing
