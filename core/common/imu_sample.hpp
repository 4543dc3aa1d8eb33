#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>

namespace maghead {

/// ImuSample::time_gap_us when the stream broke for a time nobody measured (a device restart in a
/// file: no host clock, no UTC). Longer than any gap a filter bridges, so a consumer that only
/// asks "> 0" still sees a break; never add it to a time.
constexpr std::int64_t kUnknownTimeGapUs = std::numeric_limits<std::int64_t>::max();

/// One inertial sample as the estimators take it: the hand-off between the protocol (or a file
/// reader, or the simulator) and the filters. Vectors are in the sensor frame s, uncorrected.
struct ImuSample {
    std::int64_t device_time_us = 0;                ///< device time, us, unwrapped (monotonic)
    Eigen::Vector3d acc = Eigen::Vector3d::Zero();  ///< specific force, m/s^2
    Eigen::Vector3d gyr = Eigen::Vector3d::Zero();  ///< angular rate, rad/s
    Eigen::Vector3d mag = Eigen::Vector3d::Zero();  ///< magnetic field, magnetometer units
    bool has_acc = false;
    bool has_gyr = false;
    bool has_mag = false;  ///< the magnetometer runs slower than the inertial sensors
    /// > 0: the stream broke for this long before this sample (an unplug, a device restart). The
    /// filters grow their uncertainty by it instead of integrating across it. kUnknownTimeGapUs:
    /// for an unknown time (the filters start again from the next readings).
    std::int64_t time_gap_us = 0;
    /// A GNSS velocity fix that arrived with this sample (MTi-G710 VelocityXYZ, the interchange
    /// CSV's vel_n, vel_e): m/s, north and east of true north. Only on the sample a fix came with.
    bool has_gnss_velocity = false;
    Eigen::Vector2d gnss_velocity_ne = Eigen::Vector2d::Zero();
};

}  // namespace maghead
