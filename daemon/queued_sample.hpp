#pragma once

#include <array>
#include <cstdint>

#include "common/imu_sample.hpp"

namespace maghead::daemon {

/// What the I/O thread (or the LCM source) hands the estimator for each device sample: the
/// decoded inertial data and what the daemon republishes about it. Plain data, copied into the
/// ring: no allocation.
struct QueuedSample {
    ImuSample imu;                       ///< sensor frame, device time unwrapped
    std::int64_t host_utime = 0;         ///< when the sample was taken, us since the Unix epoch
    std::int64_t arrival_utime = 0;      ///< arrival of the frame's last byte, us since the Unix epoch
    std::int64_t arrival_steady_ns = 0;  ///< the same on the steady clock, for latency figures
    std::int32_t packet_counter = -1;    ///< as sent, -1 when absent
    std::int64_t lost_samples = 0;       ///< counter gap before this sample
    bool has_device_time = false;
    bool has_status = false;
    std::uint32_t status_word = 0;
    bool has_orientation = false;
    std::array<double, 4> device_q{1.0, 0.0, 0.0, 0.0};  ///< device's own orientation [w x y z]
    std::int8_t device_frame = 0;                        ///< imu_sample_t::FRAME_*
    bool has_position = false;                           ///< the device reports a GNSS position (MTi-G710)
    double latitude_deg = 0.0;
    double longitude_deg = 0.0;
};

}  // namespace maghead::daemon
