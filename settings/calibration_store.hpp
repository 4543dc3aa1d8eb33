#pragma once

// The calibration file: one YAML file holding the result of the hard-iron procedure for each
// device, keyed by the Xsens device id (as ArduPilot stores compass offsets by sensor id).
// It is written atomically (temporary file, fsync, rename, fsync of the folder), so that a crash
// or a power cut leaves either the old file or the new one, never half of one.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>

#include "estimation/calibration.hpp"

namespace maghead::settings {

/// The unit of a record's magnetic values (hard iron, field intensity, the vehicle's offset): the
/// device's own arbitrary unit (a.u., what an MTi reports and magheadd reads), or the tesla unit
/// a recording was given in (maghead-offline --mag-unit, for any other IMU).
enum class MagUnit : std::uint8_t { kDevice, kMicroTesla, kNanoTesla };
/// "au", "uT", "nT": as the file and --mag-unit write them.
std::string_view toString(MagUnit unit);
/// nT per unit; empty for au (a device's own scale, which the data give).
std::optional<double> nanoTeslaPerUnit(MagUnit unit);

struct CalibrationRecord {
    std::uint64_t device_id = 0;
    MagUnit mag_unit = MagUnit::kDevice;                      ///< written as `mag_unit`; absent: au
    std::string created_utc;                                  ///< ISO 8601, when the procedure finished
    Eigen::Vector3d hard_iron = Eigen::Vector3d::Zero();      ///< a.u., sensor frame
    Eigen::Vector3d hard_iron_std = Eigen::Vector3d::Zero();  ///< 1-sigma, a.u.
    Eigen::Vector3d accel_bias = Eigen::Vector3d::Zero();     ///< m/s^2, sensor frame
    Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();      ///< rad/s, sensor frame
    double field_intensity = 0.0;        ///< reference intensity seen during the procedure, a.u. (0: unknown)
    double field_inclination_deg = 0.0;  ///< dip of the field seen during the procedure, deg
    /// false: the record holds only an in-vehicle calibration (made without the sensor's own, so
    /// its offset holds all of the hard iron). Written as `sensor_calibrated: false`.
    bool sensor_calibrated = true;
    /// The in-vehicle calibration, under the key `vehicle` (soft_iron and mounting as 9 numbers,
    /// row by row; offset in a.u. in the body frame). Valid only under the mounting it holds.
    estimation::VehicleCorrection vehicle;
};

struct [[nodiscard]] CalibrationFile {
    std::map<std::uint64_t, CalibrationRecord> records;
    std::string error;  ///< empty when the file was read (or does not exist yet)
    bool exists = false;
};

/// The largest calibration file read (one record takes about 400 bytes).
inline constexpr std::size_t kMaxCalibrationFileBytes = 1 << 20;

/// Reads the file. A missing file is no error (no calibration yet); a file that is not ours, is
/// broken, holds an implausible record, is no regular file or is too large gives an error that
/// names the problem, and no records.
CalibrationFile readCalibrationFile(const std::string& path);
/// The same from the file's text; `path` names it in errors.
CalibrationFile parseCalibrationFile(const std::string& text, const std::string& path);

/// The record for one device, or the reason there is none ("no calibration for device 03701234
/// in FILE", or the file's error). For an Xsens device: a record in tesla (maghead-offline's, of
/// another IMU's recording) is none, and the reason says so.
struct [[nodiscard]] CalibrationLookup {
    std::optional<CalibrationRecord> record;
    std::string reason;
};
CalibrationLookup findCalibration(const std::string& path, std::uint64_t device_id);

/// Adds or replaces the device's record and writes the file atomically. Other devices' records
/// are kept. A broken file found there is first kept aside as FILE.corrupt. Returns an error
/// message, empty on success.
[[nodiscard]] std::string saveCalibration(const std::string& path, const CalibrationRecord& record);

/// The text of a calibration file holding this one record, as saveCalibration writes it (doubles to
/// 17 digits: parseCalibrationFile gives the record back).
std::string formatCalibrationFile(const CalibrationRecord& record);

/// The record as the estimator takes it (a valid calibration), and a result as the file keeps it.
estimation::Calibration toEstimatorCalibration(const CalibrationRecord& record);
CalibrationRecord toRecord(const estimation::Calibration& calibration, std::uint64_t device_id,
                           std::string created_utc);

/// The record with its magnetic values in `unit`: uT and nT convert into each other; a.u. (a
/// device's own scale) into nothing. Empty when it cannot be converted.
std::optional<CalibrationRecord> inUnit(const CalibrationRecord& record, MagUnit unit);

/// Empty when the record's vehicle calibration (if any) was made with `mounting` (R_bs, the
/// configured estimator.mounting); otherwise why it no longer applies, naming both mountings.
std::string checkVehicleMounting(const CalibrationRecord& record, const Eigen::Matrix3d& mounting);

/// "2026-12-13T17:10:29Z": a calibration's created_utc from a host time in us since the epoch.
std::string isoUtc(std::int64_t utime_us);

/// "03701234" (16 digits for an 8-byte id): how Xsens writes device ids, in the file and in messages.
std::string formatDeviceId(std::uint64_t device_id);
/// A device id as formatDeviceId writes it (1 to 16 hexadecimal digits, 0x allowed); nothing else.
[[nodiscard]] std::optional<std::uint64_t> parseDeviceId(std::string_view text);

}  // namespace maghead::settings
