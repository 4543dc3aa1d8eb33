#include "xbus/sample_tracker.hpp"

namespace maghead::xbus {

namespace {
std::int64_t magnitude(std::int64_t v) {
    return v < 0 ? -v : v;
}

// The step from `last` to `now` in ticks, over whichever wrap makes it shortest. The day wrap
// is only possible while both values are below one day.
std::int64_t shortestStep(std::uint32_t last, std::uint32_t now) {
    const std::int64_t raw = std::int64_t{now} - std::int64_t{last};
    std::int64_t best = raw;
    auto consider = [&best](std::int64_t candidate) {
        if (magnitude(candidate) < magnitude(best)) best = candidate;
    };
    consider(raw + kSampleTimeFineU32Wrap);
    consider(raw - kSampleTimeFineU32Wrap);
    if (last < kSampleTimeFineDayWrap && now < kSampleTimeFineDayWrap) {
        consider(raw + kSampleTimeFineDayWrap);
        consider(raw - kSampleTimeFineDayWrap);
    }
    return best;
}
}  // namespace

TrackedSample SampleTracker::update(std::optional<std::uint16_t> packet_counter,
                                    std::optional<std::uint32_t> sample_time_fine) {
    TrackedSample result;
    if (packet_counter) {
        if (last_counter_) {
            const auto step = static_cast<std::uint16_t>(*packet_counter - *last_counter_);
            if (step == 0) {
                result.duplicate = true;
            } else {
                result.lost_before = step - 1u;
                lost_total_ += result.lost_before;
            }
        }
        if (!result.duplicate) last_counter_ = packet_counter;
    }
    if (!sample_time_fine) return result;

    if (!last_ticks_raw_) {
        last_ticks_raw_ = sample_time_fine;
        last_ticks_unwrapped_ = *sample_time_fine;
        result.device_time_us = last_ticks_unwrapped_ * kUsPerTick;
        return result;
    }
    const std::int64_t step = shortestStep(*last_ticks_raw_, *sample_time_fine);
    const std::int64_t max_backstep_ticks = options_.max_backstep_us / kUsPerTick;
    const std::int64_t max_gap_ticks = options_.max_gap_us / kUsPerTick;
    if (step < 0 && -step <= max_backstep_ticks) {
        // Older than the newest: keep the monotonic reference where it is.
        result.out_of_order = true;
        result.device_time_us = (last_ticks_unwrapped_ + step) * kUsPerTick;
        return result;
    }
    if (step < 0 || step > max_gap_ticks) {
        // A restart or a long outage: time goes on from the newest value (one tick later when it
        // went backwards), so that it stays monotonic, and the caller is told.
        result.discontinuity = true;
        ++discontinuities_;
        if (step < 0) {
            // A restart: the counter began again too, and its step (taken for a wrap) is no loss.
            result.restart = true;
            lost_total_ -= result.lost_before;
            result.lost_before = 0;
        }
        last_ticks_unwrapped_ += step < 0 ? 1 : step;
    } else {
        last_ticks_unwrapped_ += step;
    }
    last_ticks_raw_ = sample_time_fine;
    result.device_time_us = last_ticks_unwrapped_ * kUsPerTick;
    return result;
}

std::optional<std::int64_t> SampleTracker::latestUs() const {
    if (!last_ticks_raw_) return std::nullopt;
    return last_ticks_unwrapped_ * kUsPerTick;
}

void SampleTracker::reset() {
    last_counter_.reset();
    last_ticks_raw_.reset();
    last_ticks_unwrapped_ = 0;
}

}  // namespace maghead::xbus
