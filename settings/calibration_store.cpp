#include "calibration_store.hpp"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <sstream>

#include "common/angles.hpp"
#include "user_file.hpp"
#include "xbus/messages.hpp"

namespace maghead::settings {
namespace {

constexpr const char* kFormat = "magheadd-calibration-1";

/// N finite numbers (a vector, or a matrix row by row).
template <int N>
std::optional<Eigen::Matrix<double, N, 1>> readNumbers(const YAML::Node& node) {
    if (!node || !node.IsSequence() || node.size() != N) return std::nullopt;
    Eigen::Matrix<double, N, 1> numbers;
    for (std::size_t i = 0; i < N; ++i) {
        double value = 0.0;
        if (!node[i].IsScalar() || !YAML::convert<double>::decode(node[i], value) || !std::isfinite(value))
            return std::nullopt;
        numbers[static_cast<Eigen::Index>(i)] = value;
    }
    return numbers;
}

std::optional<Eigen::Vector3d> readVector(const YAML::Node& node) {
    return readNumbers<3>(node);
}

std::optional<Eigen::Matrix3d> readMatrix(const YAML::Node& node) {
    const auto numbers = readNumbers<9>(node);
    if (!numbers) return std::nullopt;
    return Eigen::Matrix3d(Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(numbers->data()));
}

std::string formatMatrix(const Eigen::Matrix3d& m) {
    std::ostringstream text;
    text << "[";
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) text << (r + c > 0 ? ", " : "") << m(r, c);
    text << "]";
    return text.str();
}

// What a calibration can be at all. The magnetometer's range bounds the hard iron (the MTi's is
// +-8 G, about 16 a.u.); the biases are those of a working MEMS sensor, with a wide margin. A value
// outside is a broken or forged file, not a calibration to apply.
constexpr double kMaxFieldAu = 16.0;
constexpr double kNanoTeslaPerAu = 50'000.0;  // the MTi's range, 8 G, is about 16 a.u.

// For the plausibility bounds, a.u. taken at their nominal size (they convert into nothing).
double nanoTeslaPer(MagUnit unit) {
    return nanoTeslaPerUnit(unit).value_or(kNanoTeslaPerAu);
}

// The bound on a magnetic value of the record, in its unit.
double maxField(MagUnit unit) {
    return kMaxFieldAu * kNanoTeslaPerAu / nanoTeslaPer(unit);
}

std::string boundText(MagUnit unit) {
    char text[48];
    std::snprintf(text, sizeof text, "%g %s", maxField(unit), toString(unit).data());
    return text;
}
constexpr double kMaxAccelBias = 5.0;  // m/s^2
constexpr double kMaxGyroBias = 0.5;   // rad/s

// What a car's iron can be (wider than VehicleCalibrationParams' bounds, which decide a fit):
// beyond these a record is broken or forged.
constexpr double kMaxSoftIronEntry = 3.0;

std::string readVehicle(const YAML::Node& node, MagUnit unit, estimation::VehicleCorrection& vehicle) {
    if (!node.IsMap()) return "vehicle: expected a mapping";
    const auto mounting = readMatrix(node["mounting"]);
    if (!mounting) return "vehicle.mounting: expected 9 finite numbers";
    if (!(*mounting * mounting->transpose()).isIdentity(1e-6) ||
        std::abs(mounting->determinant() - 1.0) > 1e-6)
        return "vehicle.mounting: not a rotation";
    const auto soft_iron = readMatrix(node["soft_iron"]);
    if (!soft_iron) return "vehicle.soft_iron: expected 9 finite numbers";
    if (soft_iron->cwiseAbs().maxCoeff() > kMaxSoftIronEntry || !(soft_iron->determinant() > 0.0))
        return "vehicle.soft_iron: not plausible (entries within +-3, determinant > 0)";
    for (const auto& [key, target] :
         {std::pair{"offset", &vehicle.offset_b}, std::pair{"offset_std", &vehicle.offset_std_b},
          std::pair{"soft_iron_std", &vehicle.soft_iron_std}}) {
        const auto vector = readVector(node[key]);
        if (!vector) return std::string("vehicle.") + key + ": expected 3 finite numbers";
        if (vector->cwiseAbs().maxCoeff() > maxField(unit))
            return std::string("vehicle.") + key + ": not plausible (at most " + boundText(unit) + ")";
        *target = *vector;
    }
    if (vehicle.offset_std_b.minCoeff() < 0.0 || vehicle.soft_iron_std.minCoeff() < 0.0)
        return "vehicle: a standard deviation is not negative";
    double heading_std_deg = 0.0;
    for (const auto& [key, target] : {std::pair{"residual_rel", &vehicle.residual_rel},
                                      std::pair{"predicted_heading_std_deg", &heading_std_deg}}) {
        if (!node[key] || !YAML::convert<double>::decode(node[key], *target) || !std::isfinite(*target) ||
            *target < 0.0)
            return std::string("vehicle.") + key + ": expected a finite number >= 0";
    }
    vehicle.predicted_heading_std = degToRad(heading_std_deg);
    vehicle.vertical_from_reference = node["vertical_from_reference"].as<bool>(false);
    if (const YAML::Node source = node["source"]; source) {
        const std::string name = source.IsScalar() ? source.as<std::string>() : std::string();
        if (name == "learnt")
            vehicle.source = estimation::VehicleCorrectionSource::kLearnt;
        else if (name != "calibration")
            return "vehicle.source: expected calibration or learnt";
    }
    double misalignment_deg = 0.0, misalignment_std_deg = 0.0;
    for (const auto& [key, target] : {std::pair{"misalignment_deg", &misalignment_deg},
                                      std::pair{"misalignment_std_deg", &misalignment_std_deg}}) {
        if (node[key] &&
            (!YAML::convert<double>::decode(node[key], *target) || !(std::abs(*target) <= 180.0)))
            return std::string("vehicle.") + key + ": expected a number within -180 to 180";
    }
    if (misalignment_std_deg < 0.0)
        return "vehicle.misalignment_std_deg: a standard deviation is not negative";
    vehicle.misalignment = degToRad(misalignment_deg);
    vehicle.misalignment_std = degToRad(misalignment_std_deg);
    vehicle.mounting = *mounting;
    vehicle.soft_iron_b = *soft_iron;
    vehicle.valid = true;
    return {};
}

std::string readRecord(const YAML::Node& node, CalibrationRecord& record) {
    if (!node.IsMap()) return "expected a mapping";
    if (const YAML::Node unit = node["mag_unit"]; unit) {
        const std::string name = unit.IsScalar() ? unit.as<std::string>() : std::string();
        bool known = false;
        for (const MagUnit each : {MagUnit::kDevice, MagUnit::kMicroTesla, MagUnit::kNanoTesla})
            if (name == toString(each)) {
                record.mag_unit = each;
                known = true;
            }
        if (!known) return "mag_unit: expected au, uT or nT";
    }
    const double max_field = maxField(record.mag_unit);
    const char* const unit_name = toString(record.mag_unit).data();
    struct VectorField {
        const char* key;
        Eigen::Vector3d* target;
        double limit;
        const char* unit;
    };
    for (const VectorField& field :
         {VectorField{"hard_iron", &record.hard_iron, max_field, unit_name},
          VectorField{"hard_iron_std", &record.hard_iron_std, max_field, unit_name},
          VectorField{"accel_bias", &record.accel_bias, kMaxAccelBias, "m/s^2"},
          VectorField{"gyro_bias", &record.gyro_bias, kMaxGyroBias, "rad/s"}}) {
        const auto vector = readVector(node[field.key]);
        if (!vector) return std::string(field.key) + ": expected 3 finite numbers";
        if (vector->cwiseAbs().maxCoeff() > field.limit) {
            char text[96];
            std::snprintf(text, sizeof text, ": %g is not plausible (at most %g %s)",
                          vector->cwiseAbs().maxCoeff(), field.limit, field.unit);
            return field.key + std::string(text);
        }
        *field.target = *vector;
    }
    if (record.hard_iron_std.minCoeff() < 0.0) return "hard_iron_std: a standard deviation is not negative";
    if (node["created_utc"]) record.created_utc = node["created_utc"].as<std::string>("");
    for (const auto& [key, target] : {std::pair{"field_intensity", &record.field_intensity},
                                      std::pair{"field_inclination_deg", &record.field_inclination_deg}}) {
        if (node[key] && (!YAML::convert<double>::decode(node[key], *target) || !std::isfinite(*target)))
            return std::string(key) + ": expected a finite number";
    }
    if (record.field_intensity < 0.0 || record.field_intensity > max_field)
        return "field_intensity: not plausible (0 to " + boundText(record.mag_unit) + ")";
    if (std::abs(record.field_inclination_deg) > 90.0) return "field_inclination_deg: not within -90 to 90";
    if (node["sensor_calibrated"]) record.sensor_calibrated = node["sensor_calibrated"].as<bool>(true);
    if (node["vehicle"]) return readVehicle(node["vehicle"], record.mag_unit, record.vehicle);
    if (!record.sensor_calibrated) return "sensor_calibrated: false, but no vehicle calibration either";
    return {};
}

std::string errnoText(const std::string& what, const std::string& path) {
    return what + " " + path + ": " + std::strerror(errno);
}

std::string emit(const std::map<std::uint64_t, CalibrationRecord>& records) {
    YAML::Emitter out;
    out.SetDoublePrecision(17);
    out << YAML::Comment("magheadd calibration: written by magheadd, one entry per Xsens device id");
    out << YAML::BeginMap << YAML::Key << "format" << YAML::Value << kFormat;
    out << YAML::Key << "devices" << YAML::Value << YAML::BeginMap;
    for (const auto& [device_id, record] : records) {
        out << YAML::Key << formatDeviceId(device_id) << YAML::Value << YAML::BeginMap;
        out << YAML::Key << "created_utc" << YAML::Value << record.created_utc;
        out << YAML::Key << "mag_unit" << YAML::Value << std::string(toString(record.mag_unit));
        auto vector = [&](const char* key, const Eigen::Vector3d& v) {
            out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq << v.x() << v.y() << v.z()
                << YAML::EndSeq;
        };
        vector("hard_iron", record.hard_iron);
        vector("hard_iron_std", record.hard_iron_std);
        vector("accel_bias", record.accel_bias);
        vector("gyro_bias", record.gyro_bias);
        out << YAML::Key << "field_intensity" << YAML::Value << record.field_intensity;
        out << YAML::Key << "field_inclination_deg" << YAML::Value << record.field_inclination_deg;
        if (!record.sensor_calibrated) out << YAML::Key << "sensor_calibrated" << YAML::Value << false;
        if (const estimation::VehicleCorrection& v = record.vehicle; v.valid) {
            auto matrix = [&](const char* key, const Eigen::Matrix3d& m) {
                out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
                for (int r = 0; r < 3; ++r)
                    for (int c = 0; c < 3; ++c) out << m(r, c);
                out << YAML::EndSeq;
            };
            out << YAML::Key << "vehicle" << YAML::Value << YAML::BeginMap;
            matrix("mounting", v.mounting);
            matrix("soft_iron", v.soft_iron_b);
            vector("offset", v.offset_b);
            vector("offset_std", v.offset_std_b);
            vector("soft_iron_std", v.soft_iron_std);
            out << YAML::Key << "residual_rel" << YAML::Value << v.residual_rel;
            out << YAML::Key << "predicted_heading_std_deg" << YAML::Value
                << radToDeg(v.predicted_heading_std);
            out << YAML::Key << "vertical_from_reference" << YAML::Value << v.vertical_from_reference;
            out << YAML::Key << "source" << YAML::Value
                << (v.source == estimation::VehicleCorrectionSource::kLearnt ? "learnt" : "calibration");
            if (v.misalignment_std > 0.0) {
                out << YAML::Key << "misalignment_deg" << YAML::Value << radToDeg(v.misalignment);
                out << YAML::Key << "misalignment_std_deg" << YAML::Value << radToDeg(v.misalignment_std);
            }
            out << YAML::EndMap;
        }
        out << YAML::EndMap;
    }
    out << YAML::EndMap << YAML::EndMap;
    return std::string(out.c_str()) + "\n";
}

std::string temporaryPrefix(const std::string& path) {
    return path + ".tmp.";
}

// A save that was killed between creating its temporary and renaming it leaves PATH.tmp.PID
// behind: remove those whose process is gone.
void removeStaleTemporaries(const std::string& path) {
    const std::filesystem::path target(path);
    const std::filesystem::path folder = target.has_parent_path() ? target.parent_path() : ".";
    const std::string prefix = target.filename().string() + ".tmp.";
    std::error_code error;
    for (const auto& entry : std::filesystem::directory_iterator(folder, error)) {
        const std::string name = entry.path().filename().string();
        if (name.rfind(prefix, 0) != 0) continue;
        char* end = nullptr;
        const long pid = std::strtol(name.c_str() + prefix.size(), &end, 10);
        if (pid <= 0 || *end != '\0' || pid == ::getpid()) continue;
        if (::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH)
            std::filesystem::remove(entry.path(), error);
    }
}

// Writes `text` to `path` so that readers see the old file or the new one, never a mix.
std::string writeAtomically(const std::string& path, const std::string& text) {
    const std::filesystem::path target(path);
    const std::filesystem::path folder = target.has_parent_path() ? target.parent_path() : ".";
    std::error_code ignored;
    std::filesystem::create_directories(folder, ignored);
    const std::string temporary = temporaryPrefix(path) + std::to_string(::getpid());
    const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW | O_CLOEXEC, 0644);
    if (fd < 0) return errnoText("cannot create", temporary);
    std::size_t written = 0;
    while (written < text.size()) {
        const ssize_t n = ::write(fd, text.data() + written, text.size() - written);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) {
            const std::string error = errnoText("cannot write", temporary);
            ::close(fd);
            ::unlink(temporary.c_str());
            return error;
        }
        written += static_cast<std::size_t>(n);
    }
    if (::fsync(fd) != 0) {
        const std::string error = errnoText("cannot fsync", temporary);
        ::close(fd);
        ::unlink(temporary.c_str());
        return error;
    }
    ::close(fd);
    if (::rename(temporary.c_str(), path.c_str()) != 0) {
        const std::string error = errnoText("cannot rename onto", path);
        ::unlink(temporary.c_str());
        return error;
    }
    // The rename itself must reach the disk too.
    const int folder_fd = ::open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (folder_fd >= 0) {
        ::fsync(folder_fd);
        ::close(folder_fd);
    }
    return {};
}

// The records under 'devices'; the first problem ends the reading with no records.
void readDevices(const YAML::Node& devices, const std::string& path, CalibrationFile& file) {
    for (const auto& entry : devices) {
        const std::string key = entry.first.IsScalar() ? entry.first.Scalar() : std::string();
        const std::optional<std::uint64_t> device_id = parseDeviceId(key);
        if (!device_id) {
            file.error = path + ": device id '" + key + "' is not 8 or 16 hexadecimal digits";
            file.records.clear();
            return;
        }
        CalibrationRecord record;
        record.device_id = *device_id;
        if (std::string problem = readRecord(entry.second, record); !problem.empty()) {
            file.error = path + ": device " + key + ": " + problem;
            file.records.clear();
            return;
        }
        file.records[record.device_id] = record;
    }
}

}  // namespace

std::string formatCalibrationFile(const CalibrationRecord& record) {
    return emit({{record.device_id, record}});
}

estimation::Calibration toEstimatorCalibration(const CalibrationRecord& record) {
    estimation::Calibration calibration;
    calibration.valid = record.sensor_calibrated;
    calibration.vehicle = record.vehicle;
    calibration.hard_iron = record.hard_iron;
    calibration.hard_iron_std = record.hard_iron_std;
    calibration.gyr_bias = record.gyro_bias;
    calibration.acc_bias = record.accel_bias;
    calibration.field_intensity = record.field_intensity;
    calibration.field_inclination = degToRad(record.field_inclination_deg);
    return calibration;
}

CalibrationRecord toRecord(const estimation::Calibration& calibration, std::uint64_t device_id,
                           std::string created_utc) {
    CalibrationRecord record;
    record.device_id = device_id;
    record.created_utc = std::move(created_utc);
    record.hard_iron = calibration.hard_iron;
    record.hard_iron_std = calibration.hard_iron_std;
    record.accel_bias = calibration.acc_bias;
    record.gyro_bias = calibration.gyr_bias;
    record.field_intensity = calibration.field_intensity;
    record.field_inclination_deg = radToDeg(calibration.field_inclination);
    record.sensor_calibrated = calibration.valid;
    record.vehicle = calibration.vehicle;
    return record;
}

std::string checkVehicleMounting(const CalibrationRecord& record, const Eigen::Matrix3d& mounting) {
    if (!record.vehicle.valid || record.vehicle.madeWith(mounting)) return {};
    return "the vehicle calibration of device " + formatDeviceId(record.device_id) +
           " was made with mounting " + formatMatrix(record.vehicle.mounting) + ", the configuration's is " +
           formatMatrix(mounting) + ": it no longer applies (drive the circles again)";
}

std::string isoUtc(std::int64_t utime_us) {
    const std::time_t seconds = static_cast<std::time_t>(utime_us / 1'000'000);
    std::tm utc{};
    ::gmtime_r(&seconds, &utc);
    char text[32];
    std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%SZ", &utc);
    return text;
}

std::optional<std::uint64_t> parseDeviceId(std::string_view text) {
    if (text.size() > 2 && text[0] == '0' && (text[1] == 'x' || text[1] == 'X')) text.remove_prefix(2);
    if (text.empty() || text.size() > 16) return std::nullopt;
    std::uint64_t id = 0;
    for (const char c : text) {
        const int digit = c >= '0' && c <= '9'   ? c - '0'
                          : c >= 'a' && c <= 'f' ? c - 'a' + 10
                          : c >= 'A' && c <= 'F' ? c - 'A' + 10
                                                 : -1;
        if (digit < 0) return std::nullopt;
        id = id * 16 + static_cast<std::uint64_t>(digit);
    }
    return id;
}

std::string_view toString(MagUnit unit) {
    switch (unit) {
        case MagUnit::kMicroTesla:
            return "uT";
        case MagUnit::kNanoTesla:
            return "nT";
        case MagUnit::kDevice:
            break;
    }
    return "au";
}

std::optional<double> nanoTeslaPerUnit(MagUnit unit) {
    switch (unit) {
        case MagUnit::kMicroTesla:
            return 1000.0;
        case MagUnit::kNanoTesla:
            return 1.0;
        case MagUnit::kDevice:
            break;
    }
    return std::nullopt;
}

std::optional<CalibrationRecord> inUnit(const CalibrationRecord& record, MagUnit unit) {
    if (record.mag_unit == unit) return record;
    if (record.mag_unit == MagUnit::kDevice || unit == MagUnit::kDevice) return std::nullopt;
    const double scale = nanoTeslaPer(record.mag_unit) / nanoTeslaPer(unit);
    CalibrationRecord converted = record;
    converted.mag_unit = unit;
    converted.hard_iron *= scale;
    converted.hard_iron_std *= scale;
    converted.field_intensity *= scale;
    converted.vehicle.offset_b *= scale;
    converted.vehicle.offset_std_b *= scale;
    return converted;
}

std::string formatDeviceId(std::uint64_t device_id) {
    return xbus::formatDeviceId(device_id, device_id > 0xFFFFFFFFull ? 8 : 4);
}

CalibrationFile parseCalibrationFile(const std::string& text, const std::string& path) {
    CalibrationFile file;
    file.exists = true;
    YAML::Node root;
    try {
        root = YAML::Load(text);
    } catch (const YAML::Exception& exception) {
        file.error = path + ": not a valid calibration file (line " +
                     std::to_string(exception.mark.line + 1) + ": " + exception.msg + ")";
        return file;
    }
    if (!root.IsMap() || !root["format"] || root["format"].as<std::string>("") != kFormat) {
        file.error = path + ": not a magheadd calibration file (no 'format: " + kFormat + "')";
        return file;
    }
    const YAML::Node devices = root["devices"];
    if (devices && !devices.IsNull() && !devices.IsMap()) {
        file.error = path + ": 'devices' must be a mapping of device ids";
        return file;
    }
    if (!devices || devices.IsNull()) return file;
    try {
        readDevices(devices, path, file);
    } catch (const YAML::Exception& exception) {
        // Whatever the checks above did not foresee is still a broken file, never a crash.
        file.error = path + ": not a valid calibration file (" + exception.msg + ")";
        file.records.clear();
    }
    return file;
}

CalibrationFile readCalibrationFile(const std::string& path) {
    const UserFile read = readUserFile(path, kMaxCalibrationFileBytes);
    if (read.missing) return {};
    if (!read.error.empty()) {
        CalibrationFile file;
        file.exists = true;
        file.error = read.error;
        return file;
    }
    return parseCalibrationFile(read.text, path);
}

CalibrationLookup findCalibration(const std::string& path, std::uint64_t device_id) {
    CalibrationFile file = readCalibrationFile(path);
    if (!file.error.empty()) return {std::nullopt, file.error};
    const auto found = file.records.find(device_id);
    if (found == file.records.end())
        return {std::nullopt, "no calibration for device " + formatDeviceId(device_id) + " in " + path};
    if (found->second.mag_unit != MagUnit::kDevice)
        return {std::nullopt,
                "the calibration of device " + formatDeviceId(device_id) + " in " + path + " is in " +
                    std::string(toString(found->second.mag_unit)) +
                    " (maghead-offline's, of a recording in that unit); the device reads in au, "
                    "which do not convert"};
    return {found->second, {}};
}

std::string saveCalibration(const std::string& path, const CalibrationRecord& record) {
    // Whatever is at the path that is not a regular file (a directory, a FIFO, a device) is not
    // ours to move or replace.
    if (const std::string problem = checkUserFile(path); !problem.empty() && std::filesystem::exists(path))
        return problem;
    // What could not be read back is not written (a field in uT where the file holds a.u.).
    if (const CalibrationFile check = parseCalibrationFile(emit({{record.device_id, record}}), path);
        !check.error.empty())
        return "not saved: " + check.error;
    removeStaleTemporaries(path);
    CalibrationFile file = readCalibrationFile(path);
    if (!file.error.empty()) {
        // Keep what was there for a person to look at; never overwrite it silently.
        const std::string aside = path + ".corrupt";
        if (::rename(path.c_str(), aside.c_str()) != 0)
            return errnoText("cannot move the broken file aside to", aside);
        file.records.clear();
    }
    file.records[record.device_id] = record;
    return writeAtomically(path, emit(file.records));
}

}  // namespace maghead::settings
