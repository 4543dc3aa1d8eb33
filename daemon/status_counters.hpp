#pragma once

#include <atomic>
#include <cstdint>
#include <limits>

#include "estimation/heading_filter.hpp"

namespace maghead::daemon {

/// Totals the threads update and the status publisher reads. Relaxed atomics: each is a counter
/// on its own, read once a second.
struct StatusCounters {
    std::atomic<std::uint64_t> device_id{0};
    std::atomic<std::int8_t> link_state{0};  // status_t::LINK_*
    std::atomic<std::int64_t> frames{0};
    std::atomic<std::int64_t> checksum_errors{0};
    std::atomic<std::int64_t> bytes_discarded{0};
    std::atomic<std::int64_t> decode_errors{0};
    std::atomic<std::int64_t> lost_samples{0};
    std::atomic<std::int64_t> queue_overruns{0};
    std::atomic<std::int64_t> reconnects{0};
    std::atomic<std::int64_t> messages_malformed{0};
    std::atomic<std::int64_t> commands_refused{0};
    std::atomic<std::int64_t> publish_failures{0};
    std::atomic<std::int64_t> samples{0};  // samples the estimator took
    // The estimator's latency figures over its last second, us.
    std::atomic<double> latency_p50_us{0.0};
    std::atomic<double> latency_p99_us{0.0};
    std::atomic<double> latency_max_us{0.0};
    // The calibration in use, as the estimator saw it on its last sample.
    std::atomic<bool> calibrated{false};
    std::atomic<double> calibration_heading_std_deg{0.0};
    // The magnetometer's health on the last estimate (heading_t.gyro_only and its since and why).
    std::atomic<bool> gyro_only{false};
    std::atomic<std::int64_t> gyro_only_since_us{0};
    std::atomic<estimation::MagStatus> gyro_only_reason{estimation::MagStatus::kNoSample};
    // Learning while driving on the last estimate (status_t.learning and what follows it).
    std::atomic<bool> learning{false};
    std::atomic<bool> learning_applied{false};
    std::atomic<double> learning_heading_std_deg{0.0};
    std::atomic<std::int64_t> course_observations{0};
    std::atomic<double> misalignment_deg{0.0};
    std::atomic<double> misalignment_std_deg{0.0};
    std::atomic<bool> misalignment_applied{false};
    // The clock model, as the I/O thread left it after its newest sample.
    std::atomic<std::int64_t> clock_offset_us{0};
    std::atomic<double> clock_drift_ppm{0.0};
    std::atomic<double> clock_residual_us{0.0};
    std::atomic<double> host_minus_gnss_utc_us{std::numeric_limits<double>::quiet_NaN()};
};

}  // namespace maghead::daemon
