#include "xbus/sample_stream.hpp"

#include <algorithm>

#include "xbus/imu_sample.hpp"

namespace maghead::xbus {

namespace {
// Days from 1970-01-01 to a civil date (proleptic Gregorian; H. Hinnant's days_from_civil).
std::int64_t daysFromCivil(std::int64_t y, unsigned m, unsigned d) {
    y -= m <= 2 ? 1 : 0;
    const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
    const auto yoe = static_cast<unsigned>(y - era * 400);
    const unsigned doy = (153 * (m > 2 ? m - 3 : m + 9) + 2) / 5 + d - 1;
    const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}
// The civil date of days since 1970-01-01 (H. Hinnant's civil_from_days).
void civilFromDays(std::int64_t z, std::int64_t& y, unsigned& m, unsigned& d) {
    z += 719468;
    const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
    const auto doe = static_cast<unsigned>(z - era * 146097);
    const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
    const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    const unsigned mp = (5 * doy + 2) / 153;
    d = doy - (153 * mp + 2) / 5 + 1;
    m = mp < 10 ? mp + 3 : mp - 9;
    y = static_cast<std::int64_t>(yoe) + era * 400 + (m <= 2 ? 1 : 0);
}
}  // namespace

UtcTime utcTimeOf(std::int64_t utc_us, std::uint8_t flags) {
    const std::int64_t seconds = utc_us / 1'000'000;
    const std::int64_t of_day = seconds % 86'400;
    std::int64_t year = 0;
    unsigned month = 0, day = 0;
    civilFromDays(seconds / 86'400, year, month, day);
    UtcTime utc;
    utc.nanoseconds = static_cast<std::uint32_t>(utc_us % 1'000'000 * 1000);
    utc.year = static_cast<std::uint16_t>(year);
    utc.month = static_cast<std::uint8_t>(month);
    utc.day = static_cast<std::uint8_t>(day);
    utc.hour = static_cast<std::uint8_t>(of_day / 3600);
    utc.minute = static_cast<std::uint8_t>(of_day / 60 % 60);
    utc.second = static_cast<std::uint8_t>(of_day % 60);
    utc.flags = flags;
    return utc;
}

std::optional<std::int64_t> utcMicroseconds(const std::optional<UtcTime>& utc) {
    constexpr std::uint8_t kUtcValid = 0x04;
    if (!utc || !(utc->flags & kUtcValid)) return std::nullopt;
    if (utc->month < 1 || utc->month > 12 || utc->day < 1 || utc->day > 31 || utc->hour > 23 ||
        utc->minute > 59 || utc->second > 60 || utc->nanoseconds >= 1'000'000'000u)
        return std::nullopt;
    const std::int64_t days = daysFromCivil(utc->year, utc->month, utc->day);
    const std::int64_t seconds = ((days * 24 + utc->hour) * 60 + utc->minute) * 60 + utc->second;
    return seconds * 1'000'000 + utc->nanoseconds / 1000;
}

SampleStream::SampleStream(SampleStreamOptions options) : options_(options), tracker_(options.tracker) {}

void SampleStream::onReopen() {
    reopened_ = true;
    tracker_.reset();
    counter_unwrapped_.reset();
    pending_position_.reset();
    pending_velocity_.reset();
}

const StreamSample* SampleStream::onMtData2(std::span<const std::uint8_t> payload,
                                            std::optional<std::int64_t> arrival_us) {
    ++counters_.messages;
    decodeMtData2(payload, message_);
    counters_.decode_errors += message_.malformed_packets + (message_.truncated ? 1u : 0u);
    if (message_.lat_lon)
        pending_position_ = std::array<double, 2>{(*message_.lat_lon)[0], (*message_.lat_lon)[1]};
    if (message_.velocity) pending_velocity_ = velocityNorthEast(*message_.velocity);

    const TrackedSample tracked = tracker_.update(message_);
    counters_.lost += tracked.lost_before;
    const bool inertial = message_.acceleration || message_.acceleration_hr || message_.rate_of_turn ||
                          message_.rate_of_turn_hr || message_.magnetic_field;
    if (!inertial) return nullptr;  // GNSS only: its position and velocity wait for the next sample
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
    bool counter_jump = false;  // a counter-timed step too long to be one run of lost messages
    std::uint32_t lost_before = tracked.lost_before;
    if (tracked.device_time_us) {
        time_us = *tracked.device_time_us;
    } else if (message_.packet_counter && options_.nominal_period_us > 0) {
        const std::uint16_t counter = *message_.packet_counter;
        const auto step = static_cast<std::uint16_t>(counter - last_counter_);
        counter_jump = counter_unwrapped_ &&
                       std::int64_t{step} * options_.nominal_period_us > options_.tracker.max_gap_us;
        counter_unwrapped_ = counter_unwrapped_ ? *counter_unwrapped_ + step : counter;
        last_counter_ = counter;
        time_us = static_cast<std::int64_t>(*counter_unwrapped_) * options_.nominal_period_us;
        from_counter = true;
        if (counter_jump) {  // a restart or a wrap: the counter cannot tell, so no loss is known
            counters_.lost -= lost_before;
            lost_before = 0;
        }
    } else {
        ++counters_.without_time;
        return nullptr;
    }

    // Discontinuities: the output time goes on from the last one by the gap's real length, from
    // the caller's clock, else the device's UTC, else the device's own step when its clock ran
    // on. A restart seen only in a file has none of these: the gap is unknown.
    const std::optional<std::int64_t> utc_us = utcMicroseconds(message_.utc_time);
    std::int64_t gap_us = 0;
    const bool discontinuity = started_ && (tracked.discontinuity || reopened_ || counter_jump);
    if (discontinuity) {
        ++counters_.discontinuities;
        if (arrival_us && last_arrival_us_) {
            gap_us = std::max<std::int64_t>(*arrival_us - *last_arrival_us_, 1);
        } else if (utc_us && last_utc_us_ && *utc_us - *last_utc_us_ > last_time_us_ - last_utc_output_us_) {
            gap_us = *utc_us - *last_utc_us_ - (last_time_us_ - last_utc_output_us_);
        } else if (!tracked.restart && !reopened_ && !counter_jump) {
            gap_us =
                std::max<std::int64_t>(time_us + offset_us_ - last_time_us_, 1);  // the device's own step
        } else {
            gap_us = kUnknownTimeGapUs;
            ++counters_.unknown_gaps;
        }
        // An unknown gap moves the time on by one period: monotonic, and no length made up.
        const std::int64_t advance_us =
            gap_us == kUnknownTimeGapUs ? std::max(options_.nominal_period_us, kUsPerTick) : gap_us;
        offset_us_ = last_time_us_ + advance_us - time_us;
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
    if (utc_us) {
        last_utc_us_ = utc_us;
        last_utc_output_us_ = output_us;
    }

    const std::optional<ImuSample> imu = toImuSample(message_, output_us);
    sample_.imu = *imu;  // inertial, so there is one
    sample_.imu.time_gap_us = gap_us;
    sample_.imu.has_gnss_velocity = pending_velocity_.has_value();
    if (pending_velocity_) sample_.imu.gnss_velocity_ne = *pending_velocity_;
    pending_velocity_.reset();
    sample_.time_from_counter = from_counter;
    sample_.packet_counter = message_.packet_counter;
    sample_.lost_before = lost_before;
    sample_.status_word = message_.status_word;
    sample_.quaternion = message_.quaternion;
    sample_.position = pending_position_;
    sample_.utc_us = utc_us;
    pending_position_.reset();
    ++counters_.samples;
    return &sample_;
}

}  // namespace maghead::xbus
