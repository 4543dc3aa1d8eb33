#include "xbus/sample_stream.hpp"

#include <algorithm>

#include "xbus/imu_sample.hpp"

namespace maghead::xbus {

SampleStream::SampleStream(SampleStreamOptions options) : options_(options), tracker_(options.tracker) {}

void SampleStream::onReopen() {
    reopened_ = true;
    tracker_.reset();
    counter_unwrapped_.reset();
    pending_position_.reset();
}

const StreamSample* SampleStream::onMtData2(std::span<const std::uint8_t> payload,
                                            std::optional<std::int64_t> arrival_us) {
    ++counters_.messages;
    decodeMtData2(payload, message_);
    counters_.decode_errors += message_.malformed_packets + (message_.truncated ? 1u : 0u);
    if (message_.lat_lon)
        pending_position_ = std::array<double, 2>{(*message_.lat_lon)[0], (*message_.lat_lon)[1]};

    const TrackedSample tracked = tracker_.update(message_);
    counters_.lost += tracked.lost_before;
    const bool inertial = message_.acceleration || message_.acceleration_hr || message_.rate_of_turn ||
                          message_.rate_of_turn_hr || message_.magnetic_field;
    if (!inertial) return nullptr;  // GNSS only: its position waits for the next sample
    if (tracked.duplicate) {
        ++counters_.duplicates;
        return nullptr;
    }
    if (tracked.out_of_order) {
        ++counters_.out_of_order;
        return nullptr;
    }

    // The sample's time on the tracker's clock, or from the counter at the nominal period.
    std::int64_t time_us = 0;
    bool from_counter = false;
    if (tracked.device_time_us) {
        time_us = *tracked.device_time_us;
    } else if (message_.packet_counter && options_.nominal_period_us > 0) {
        const std::uint16_t counter = *message_.packet_counter;
        const auto step = static_cast<std::uint16_t>(counter - last_counter_);
        counter_unwrapped_ = counter_unwrapped_ ? *counter_unwrapped_ + step : counter;
        last_counter_ = counter;
        time_us = static_cast<std::int64_t>(*counter_unwrapped_) * options_.nominal_period_us;
        from_counter = true;
    } else {
        ++counters_.without_time;
        return nullptr;
    }

    // Discontinuities: the output time goes on from the last one by the gap's real length.
    std::int64_t gap_us = 0;
    const bool discontinuity = started_ && (tracked.discontinuity || reopened_);
    if (discontinuity) {
        ++counters_.discontinuities;
        if (arrival_us && last_arrival_us_) {
            gap_us = std::max<std::int64_t>(*arrival_us - *last_arrival_us_, 1);
        } else {
            gap_us =
                std::max<std::int64_t>(time_us + offset_us_ - last_time_us_, 1);  // the device's own step
        }
        offset_us_ = last_time_us_ + gap_us - time_us;
    }
    reopened_ = false;
    std::int64_t output_us = time_us + offset_us_;
    if (started_ && output_us <= last_time_us_ && !discontinuity) {
        // A time that does not advance (a counter or clock reset the tracker took as a step):
        // kept monotonic, as one tick later.
        offset_us_ = last_time_us_ + kUsPerTick - time_us;
        output_us = last_time_us_ + kUsPerTick;
    }
    started_ = true;
    last_time_us_ = output_us;
    if (arrival_us) last_arrival_us_ = arrival_us;

    const std::optional<ImuSample> imu = toImuSample(message_, output_us);
    sample_.imu = *imu;  // inertial, so there is one
    sample_.imu.time_gap_us = gap_us;
    sample_.time_from_counter = from_counter;
    sample_.packet_counter = message_.packet_counter;
    sample_.lost_before = tracked.lost_before;
    sample_.status_word = message_.status_word;
    sample_.quaternion = message_.quaternion;
    sample_.position = pending_position_;
    pending_position_.reset();
    ++counters_.samples;
    return &sample_;
}

}  // namespace maghead::xbus
