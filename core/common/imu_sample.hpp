#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace maghead {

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
    /// filters grow their uncertainty by it instead of integrating across it.
    std::int64_t time_gap_us = 0;
};

}  // namespace maghead
