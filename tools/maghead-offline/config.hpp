#pragma once
// maghead-offline's configuration: the YAML config file, the calibration file, and the errors
// they raise (UsageError: the tool exits with status 2 and the message).

#include <optional>
#include <stdexcept>
#include <string>

#include "estimation/calibration.hpp"
#include "estimation/estimator.hpp"

namespace maghead::offline {

struct UsageError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

enum class MagUnit { kMicroTesla, kNanoTesla, kArbitrary };
MagUnit parseMagUnit(const std::string& text);  ///< "uT" | "nT" | "au"
/// nT per magnetometer unit; empty for arbitrary units (the scale comes from the data).
std::optional<double> nanoTeslaPerUnit(MagUnit unit);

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

/// Reads a YAML config into `config` (only the keys present change). Unknown keys, wrong types
/// and impossible values raise UsageError naming the key.
void loadConfigFile(const std::string& path, ToolConfig& config);

estimation::Calibration loadCalibrationFile(const std::string& path);
void saveCalibrationFile(const std::string& path, const estimation::Calibration& calibration);

}  // namespace maghead::offline
