#include "tool_options.hpp"

#include <chrono>

#include "calibration_store.hpp"
#include "config.hpp"

namespace maghead::offline {

const std::vector<std::pair<std::string, MagUnit>>& magUnitNames() {
    static const std::vector<std::pair<std::string, MagUnit>> names = {
        {"uT", MagUnit::kMicroTesla}, {"nT", MagUnit::kNanoTesla}, {"au", MagUnit::kDevice}};
    return names;
}

void loadConfigFile(const std::string& path, ToolConfig& config) {
    const settings::ConfigResult loaded = settings::loadConfig(path);
    if (!loaded.ok()) {
        std::string message;
        for (const auto& problem : loaded.problems)
            message += (message.empty() ? "" : "\n") + problem.toString();
        throw UsageError(message);
    }
    config.estimator = settings::estimatorParams(loaded.config);
    // Only what the file says: the defaults of magheadd (the paper's site) mean nothing offline.
    const auto given = [&](const char* key) { return loaded.given.count(key) > 0; };
    const settings::GeomagneticConfig& field = loaded.config.geomagnetic;
    auto& reference = config.reference;
    if (field.source == settings::GeomagneticSource::kFixed) {
        if (given("geomagnetic.declination_deg")) reference.declination_deg = field.declination_deg;
        if (given("geomagnetic.inclination_deg")) reference.inclination_deg = field.inclination_deg;
    } else if (given("geomagnetic.latitude_deg") && given("geomagnetic.longitude_deg")) {
        reference.latitude_deg = field.latitude_deg;
        reference.longitude_deg = field.longitude_deg;
    }
    if (given("geomagnetic.decimal_year") && field.decimal_year > 0.0)
        reference.date = std::to_string(field.decimal_year);
    if (field.intensity_units > 0.0) reference.field_intensity = field.intensity_units;
}

estimation::Calibration loadCalibrationFile(const std::string& path, std::optional<std::uint64_t> device_id,
                                            const Eigen::Matrix3d& mounting, MagUnit unit,
                                            std::string& warning) {
    const settings::CalibrationFile file = settings::readCalibrationFile(path);
    if (!file.error.empty()) throw UsageError(file.error);
    if (!file.exists) throw UsageError("cannot read calibration file " + path);
    auto record = file.records.begin();
    if (device_id) {
        record = file.records.find(*device_id);
        if (record == file.records.end())
            throw UsageError("no calibration for device " + settings::formatDeviceId(*device_id) + " in " +
                             path);
    } else if (file.records.size() != 1) {
        std::string ids;
        for (const auto& [id, each] : file.records) ids += " " + settings::formatDeviceId(id);
        throw UsageError(path + " holds " + std::to_string(file.records.size()) + " calibrations (devices" +
                         ids + ") and the input names no device: give --device-id");
    }
    const std::optional<settings::CalibrationRecord> converted = settings::inUnit(record->second, unit);
    if (!converted)
        throw UsageError(path + ": the calibration of device " + settings::formatDeviceId(record->first) +
                         " is in " + std::string(settings::toString(record->second.mag_unit)) +
                         ", the input in " + std::string(settings::toString(unit)) +
                         " (--mag-unit): au are a device's own and do not convert");
    estimation::Calibration calibration = settings::toEstimatorCalibration(*converted);
    warning = settings::checkVehicleMounting(*converted, mounting);
    if (!warning.empty()) calibration.vehicle = estimation::VehicleCorrection{};
    return calibration;
}

void saveCalibrationFile(const std::string& path, const estimation::Calibration& calibration,
                         std::optional<std::uint64_t> device_id, MagUnit unit) {
    const auto now_us = std::chrono::duration_cast<std::chrono::microseconds>(
                            std::chrono::system_clock::now().time_since_epoch())
                            .count();
    settings::CalibrationRecord record =
        settings::toRecord(calibration, device_id.value_or(0), settings::isoUtc(now_us));
    record.mag_unit = unit;
    if (const std::string error = settings::saveCalibration(path, record); !error.empty())
        throw UsageError(error);
}

}  // namespace maghead::offline
