#pragma once
// The simulator's text outputs, formatted into a caller's buffer (no I/O, no heap):
// - the truth CSV (what accuracy is measured against), one row per sample;
// - the CSV interchange format of data/README.md (as the BROAD recordings), so that
//   offline tools read simulated and recorded data the same way.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "sim/simulator.hpp"

namespace maghead::sim {

/// The truth CSV's column names, comma separated, no newline. For two IMUs the per-IMU columns
/// (packet counter, biases, hard iron) come once per IMU, the second with the suffix "_2".
///   t_s, device_time_us, host_time_us (host clock, us since the Unix epoch, when the sample was
///   taken: the caller's, since the simulator has no clock), phase, heading_deg, qw, qx, qy, qz (q_nb),
///   roll_deg, pitch_deg, static, disturbed, lat_deg, lon_deg, vel_n, vel_e, vel_d, packet_counter,
///   hard_iron_x/y/z (device units, sensor frame), gyro_bias_x/y/z (rad/s), accel_bias_x/y/z (m/s^2)
std::string truthCsvHeader(int imu_count);

/// One row of it (no newline). Returns the length written, or 0 if `out` is too small
/// (1024 bytes are always enough).
std::size_t formatTruthCsvRow(const Frame& frame, std::int64_t host_time_us, std::span<char> out);

/// "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz,moving,vel_n,vel_e"
std::string interchangeCsvHeader();

/// One interchange row for IMU `imu` (no newline): gyro rad/s, accel m/s^2, mag in uT
/// (mag_unit_nT nT per device unit; `nan` where the magnetometer had no new sample), ref_q the
/// true sensor-to-ENU rotation against magnetic north (declination_rad from the field), moving
/// = not static, vel_n, vel_e the GNSS velocity (m/s, true north; `nan` between fixes and
/// without GNSS). Returns the length, or 0 if `out` is too small (512 bytes are enough).
std::size_t formatInterchangeCsvRow(const Frame& frame, int imu, double mag_unit_nT, double declination_rad,
                                    std::span<char> out);

}  // namespace maghead::sim
