#pragma once

// Every conversion between the daemon's types and the LCM messages, in one place: what the
// estimator thread publishes (IMU, HEADING, CALIBRATION) and what an lcm: input brings in.
// Plain copies with no allocation (but a calibration message's text) and no clock.

#include <cstdint>

#include "estimator_pipeline.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "queued_sample.hpp"

namespace maghead::daemon {

/// The procedures' names in command_t.CMD_START_CALIBRATION's argument and applied_t's.
inline constexpr const char* kThreeAxisProcedure = "three-axis";
inline constexpr const char* kVehicleProcedure = "vehicle";

void toMessage(const QueuedSample& sample, std::uint64_t device_id, maghead::imu_sample_t& msg);
void toMessage(const HeadingReport& report, maghead::heading_t& msg);
void toMessage(const CalibrationReport& report, maghead::calibration_t& msg);

/// A sample from an lcm: input, arrived at `arrival_steady_ns`; check plausible() first.
QueuedSample fromMessage(const maghead::imu_sample_t& msg, long long arrival_steady_ns);

/// What an imu_sample_t from the bus must satisfy before it reaches the estimator: finite values
/// within far more than any IMU measures, and counts that cannot overflow the totals.
bool plausible(const maghead::imu_sample_t& msg);

std::int8_t toLcm(estimation::MagStatus status);
std::int8_t toLcm(estimation::EstimatorPhase phase);
std::int8_t toLcm(estimation::CalibrationStep step);

}  // namespace maghead::daemon
