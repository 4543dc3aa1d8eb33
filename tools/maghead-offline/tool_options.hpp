#pragma once
// maghead-offline's own inputs besides the data: the magnetometer unit, the reference field from
// the command line, and what it takes from magheadd's configuration and calibration files
// (settings/, the same readers the daemon uses). UsageError: the tool exits with 2 and the message.

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "calibration_store.hpp"
#include "estimation/calibration.hpp"
#include "estimation/estimator.hpp"

namespace maghead::offline {

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

using settings::MagUnit;
/// The words of --mag-unit: "uT", "nT", "au".
const std::vector<std::pair<std::string, MagUnit>>& magUnitNames();
using settings::nanoTeslaPerUnit;

/// Where the field reference comes from, before the WMM and the data fill the gaps.
struct ReferenceOverrides {
    std::optional<double> declination_deg, inclination_deg, field_intensity;
    std::optional<double> latitude_deg, longitude_deg;
    std::optional<std::string> date;  ///< YYYY-MM-DD or a decimal year
};

struct ToolConfig {
    estimation::EstimatorParams estimator;
    ReferenceOverrides reference;
    std::optional<MagUnit> mag_unit;
};

/// Reads a magheadd configuration (config/magheadd.yaml's format, validated as magheadd does):
/// its estimation parameters, and the geomagnetic keys it sets (fixed declination and
/// inclination, WMM position and date, intensity). Problems raise UsageError, one per line.
void loadConfigFile(const std::string& path, ToolConfig& config);

/// The calibration of `device_id` in a magheadd calibration file, in the input's `unit`; with no
/// device id (a CSV input), the file's only record. UsageError when there is none, the choice is
/// ambiguous, or the record's unit does not convert into `unit` (a.u. into tesla or back).
/// A vehicle calibration made with another mounting than `mounting` is dropped, and `warning`
/// says why.
estimation::Calibration loadCalibrationFile(const std::string& path, std::optional<std::uint64_t> device_id,
                                            const Eigen::Matrix3d& mounting, MagUnit unit,
                                            std::string& warning);
/// Adds or replaces the device's record (device id 0 when unknown), in the input's `unit`, atomically.
void saveCalibrationFile(const std::string& path, const estimation::Calibration& calibration,
                         std::optional<std::uint64_t> device_id, MagUnit unit);

}  // namespace maghead::offline
