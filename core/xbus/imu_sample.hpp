#pragma once
// From a decoded MTData2 message to the estimators' ImuSample (sensor frame, device units).

#include <cstdint>
#include <optional>

#include "common/imu_sample.hpp"
#include "xbus/mtdata2.hpp"

namespace maghead::xbus {

/// The inertial part of `message` at `device_time_us` (from SampleTracker): Acceleration (or
/// AccelerationHR), RateOfTurn (or RateOfTurnHR) and MagneticField, all in the sensor frame, as
/// the device sent them. nullopt if the message carries none of the three (a GNSS message).
std::optional<ImuSample> toImuSample(const MtData2& message, std::int64_t device_time_us);

/// VelocityXYZ as north and east (m/s), whichever frame (ENU, NED, NWU) the device sent it in.
Eigen::Vector2d velocityNorthEast(const Reals<3>& velocity);

}  // namespace maghead::xbus
