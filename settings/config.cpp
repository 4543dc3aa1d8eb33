#include "config.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/LU>  // determinant()

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <limits>
#include <sstream>

#include "common/angles.hpp"
#include "user_file.hpp"

namespace maghead::settings {
namespace {

using estimation::MotionMode;
using estimation::OnlineHardIronUse;

// A key's parser: reads the node into the config, or returns what is wrong with it.
using Apply = std::function<std::string(const YAML::Node&, Config&)>;

struct KeySpec {
    std::string path;  // "device.baud"
    Apply apply;
};

std::string describe(const YAML::Node& node) {
    if (node.IsScalar()) return "'" + node.Scalar() + "'";
    if (node.IsSequence()) return "a list";
    if (node.IsMap()) return "a mapping";
    return "nothing";
}

// Reads a finite number within [min, max] into `value`, or says what is wrong.
std::string readReal(const YAML::Node& node, double min, double max, double& value) {
    if (!node.IsScalar() || !YAML::convert<double>::decode(node, value) || !std::isfinite(value))
        return "expected a number, got " + describe(node);
    if (value < min || value > max) {
        std::ostringstream out;
        out << "must be between " << min << " and " << max << ", got " << node.Scalar();
        return out.str();
    }
    return {};
}

template <typename Field>
KeySpec realKey(std::string path, Field field, double min, double max) {
    return {std::move(path), [field, min, max](const YAML::Node& node, Config& config) -> std::string {
                double value = 0.0;
                if (std::string problem = readReal(node, min, max, value); !problem.empty()) return problem;
                field(config) = value;
                return {};
            }};
}

// An angle written in degrees (its key ends in _deg), kept in radians.
template <typename Field>
KeySpec degreesKey(std::string path, Field field, double min_deg, double max_deg) {
    return {std::move(path),
            [field, min_deg, max_deg](const YAML::Node& node, Config& config) -> std::string {
                double degrees = 0.0;
                if (std::string problem = readReal(node, min_deg, max_deg, degrees); !problem.empty())
                    return problem;
                field(config) = degToRad(degrees);
                return {};
            }};
}

template <typename Field>
KeySpec intKey(std::string path, Field field, long min, long max) {
    return {std::move(path), [field, min, max](const YAML::Node& node, Config& config) -> std::string {
                long value = 0;
                if (!node.IsScalar() || !YAML::convert<long>::decode(node, value))
                    return "expected a whole number, got " + describe(node);
                if (value < min || value > max)
                    return "must be between " + std::to_string(min) + " and " + std::to_string(max) +
                           ", got " + node.Scalar();
                field(config) = static_cast<int>(value);
                return {};
            }};
}

template <typename Field>
KeySpec intChoiceKey(std::string path, Field field, std::vector<long> choices) {
    return {std::move(path), [field, choices](const YAML::Node& node, Config& config) -> std::string {
                long value = 0;
                if (!node.IsScalar() || !YAML::convert<long>::decode(node, value))
                    return "expected a whole number, got " + describe(node);
                if (std::find(choices.begin(), choices.end(), value) == choices.end()) {
                    std::string list;
                    for (long choice : choices) list += (list.empty() ? "" : ", ") + std::to_string(choice);
                    return "must be one of " + list + ", got " + node.Scalar();
                }
                field(config) = static_cast<int>(value);
                return {};
            }};
}

template <typename Field>
KeySpec boolKey(std::string path, Field field) {
    return {std::move(path), [field](const YAML::Node& node, Config& config) -> std::string {
                bool value = false;
                if (!node.IsScalar() || !YAML::convert<bool>::decode(node, value))
                    return "expected true or false, got " + describe(node);
                field(config) = value;
                return {};
            }};
}

template <typename Field>
KeySpec stringKey(std::string path, Field field, bool allow_empty) {
    return {std::move(path), [field, allow_empty](const YAML::Node& node, Config& config) -> std::string {
                if (!node.IsScalar()) return "expected a string, got " + describe(node);
                if (!allow_empty && node.Scalar().empty()) return "must not be empty";
                field(config) = node.Scalar();
                return {};
            }};
}

template <typename Field>
KeySpec choiceKey(std::string path, Field field, std::vector<std::string> choices) {
    return {std::move(path), [field, choices](const YAML::Node& node, Config& config) -> std::string {
                if (!node.IsScalar()) return "expected a string, got " + describe(node);
                if (std::find(choices.begin(), choices.end(), node.Scalar()) == choices.end()) {
                    std::string list;
                    for (const auto& choice : choices) list += (list.empty() ? "" : ", ") + choice;
                    return "must be one of " + list + ", got '" + node.Scalar() + "'";
                }
                field(config) = node.Scalar();
                return {};
            }};
}

// A string from a fixed list, stored as the enum value it names.
template <typename Field, typename Enum>
KeySpec enumKey(std::string path, Field field, std::vector<std::pair<std::string, Enum>> choices) {
    return {std::move(path), [field, choices](const YAML::Node& node, Config& config) -> std::string {
                if (!node.IsScalar()) return "expected a string, got " + describe(node);
                std::string list;
                for (const auto& [name, value] : choices) {
                    if (node.Scalar() == name) {
                        field(config) = value;
                        return {};
                    }
                    list += (list.empty() ? "" : ", ") + name;
                }
                return "must be one of " + list + ", got '" + node.Scalar() + "'";
            }};
}

// A rotation matrix, given as 3 rows of 3 numbers; it must be orthonormal with determinant +1.
template <typename Field>
KeySpec rotationKey(std::string path, Field field) {
    return {std::move(path), [field](const YAML::Node& node, Config& config) -> std::string {
                const std::string shape = "expected 3 rows of 3 numbers, [[r00, r01, r02], [r10, ...], ...]";
                if (!node.IsSequence() || node.size() != 3) return shape;
                Eigen::Matrix3d rotation;
                for (std::size_t row = 0; row < 3; ++row) {
                    const YAML::Node& values = node[row];
                    if (!values.IsSequence() || values.size() != 3) return shape;
                    for (std::size_t col = 0; col < 3; ++col) {
                        double value = 0.0;
                        if (!values[col].IsScalar() || !YAML::convert<double>::decode(values[col], value))
                            return shape;
                        rotation(static_cast<Eigen::Index>(row), static_cast<Eigen::Index>(col)) = value;
                    }
                }
                const double orthogonality_error =
                    (rotation * rotation.transpose() - Eigen::Matrix3d::Identity()).norm();
                if (orthogonality_error > 1e-6 || rotation.determinant() < 0.0)
                    return "must be a rotation (orthonormal, determinant +1)";
                field(config) = rotation;
                return {};
            }};
}

#define CONFIG_FIELD(member)       \
    [](Config & config) -> auto& { \
        return config.member;      \
    }

const std::vector<KeySpec>& schema() {
    static const std::vector<KeySpec> keys = {
        stringKey("device.path", CONFIG_FIELD(device.path), false),
        intChoiceKey("device.baud", CONFIG_FIELD(device.baud),
                     {9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600, 2000000, 4000000}),
        boolKey("device.read_only", CONFIG_FIELD(device.read_only)),
        boolKey("device.configure_output", CONFIG_FIELD(device.configure_output)),
        intKey("device.sample_rate_hz", CONFIG_FIELD(device.sample_rate_hz), 1, 2000),
        intKey("device.mag_rate_hz", CONFIG_FIELD(device.mag_rate_hz), 1, 100),
        enumKey("device.precision", CONFIG_FIELD(device.precision),
                std::vector<std::pair<std::string, xbus::Precision>>{{"float32", xbus::Precision::Float32},
                                                                     {"fp1220", xbus::Precision::Fp1220},
                                                                     {"fp1632", xbus::Precision::Fp1632},
                                                                     {"float64", xbus::Precision::Float64}}),
        boolKey("device.gnss_outputs", CONFIG_FIELD(device.gnss_outputs)),
        realKey("device.silence_timeout_s", CONFIG_FIELD(device.silence_timeout_s), 0.05, 60.0),
        realKey("device.reconnect_min_s", CONFIG_FIELD(device.reconnect_min_s), 0.01, 60.0),
        realKey("device.reconnect_max_s", CONFIG_FIELD(device.reconnect_max_s), 0.01, 600.0),
        realKey("device.setup_timeout_s", CONFIG_FIELD(device.setup_timeout_s), 0.01, 10.0),
        intKey("device.setup_retries", CONFIG_FIELD(device.setup_retries), 1, 100),
        intKey("device.output_delay_us", CONFIG_FIELD(device.output_delay_us), 0, 100'000),
        enumKey("device.utime_source", CONFIG_FIELD(device.utime_source),
                std::vector<std::pair<std::string, UtimeSource>>{{"host", UtimeSource::kHost},
                                                                 {"gnss_utc", UtimeSource::kGnssUtc}}),

        rotationKey("mounting.rotation_body_from_sensor", CONFIG_FIELD(mounting.rotation_body_from_sensor)),

        enumKey("geomagnetic.source", CONFIG_FIELD(geomagnetic.source),
                std::vector<std::pair<std::string, GeomagneticSource>>{{"wmm", GeomagneticSource::kWmm},
                                                                       {"fixed", GeomagneticSource::kFixed}}),
        realKey("geomagnetic.declination_deg", CONFIG_FIELD(geomagnetic.declination_deg), -180.0, 180.0),
        realKey("geomagnetic.inclination_deg", CONFIG_FIELD(geomagnetic.inclination_deg), -90.0, 90.0),
        realKey("geomagnetic.latitude_deg", CONFIG_FIELD(geomagnetic.latitude_deg), -90.0, 90.0),
        realKey("geomagnetic.longitude_deg", CONFIG_FIELD(geomagnetic.longitude_deg), -180.0, 360.0),
        realKey("geomagnetic.height_m", CONFIG_FIELD(geomagnetic.height_m), -1000.0, 100000.0),
        realKey("geomagnetic.decimal_year", CONFIG_FIELD(geomagnetic.decimal_year), 0.0, 2100.0),
        boolKey("geomagnetic.use_device_position", CONFIG_FIELD(geomagnetic.use_device_position)),
        realKey("geomagnetic.intensity_units", CONFIG_FIELD(geomagnetic.intensity_units), 0.0, 1e6),

        realKey("geomagnetic.learn_rest_s", CONFIG_FIELD(geomagnetic.learn_rest_s), 0.05, 60.0),

        enumKey("estimator.mode", CONFIG_FIELD(estimator.mode), motionModeNames()),
        intKey("estimator.heading_decimation", CONFIG_FIELD(estimator.heading_decimation), 1, 1000),
        realKey("estimator.gyro_only_after_s", CONFIG_FIELD(estimator.gyro_only_after_s), 0.1, 600.0),

        // The static detector (core/estimation/static_detector.hpp).
        realKey("detector.window_s", CONFIG_FIELD(detector.window_s), 0.0, 2.56),
        intKey("detector.window_samples", CONFIG_FIELD(detector.window_samples), 2,
               estimation::StaticDetector::kMaxWindow),
        realKey("detector.acc_noise_std", CONFIG_FIELD(detector.acc_noise_std), 1e-4, 10.0),
        realKey("detector.gyr_noise_std", CONFIG_FIELD(detector.gyr_noise_std), 1e-5, 1.0),
        realKey("detector.threshold", CONFIG_FIELD(detector.threshold), 0.01, 100.0),
        realKey("detector.gravity", CONFIG_FIELD(detector.gravity), 9.7, 9.9),
        realKey("detector.gravity_tolerance", CONFIG_FIELD(detector.gravity_tolerance), 0.01, 2.0),
        realKey("detector.enter_static_s", CONFIG_FIELD(detector.enter_static_s), 0.0, 10.0),
        realKey("detector.leave_static_s", CONFIG_FIELD(detector.leave_static_s), 0.0, 10.0),
        realKey("detector.max_mean_rate", CONFIG_FIELD(detector.max_mean_rate), 1e-4, 1.0),
        realKey("detector.max_acc_drift", CONFIG_FIELD(detector.max_acc_drift), 0.0, 1.0),
        realKey("detector.noise_adapt_max", CONFIG_FIELD(detector.noise_adapt_max), 1.0, 10.0),
        realKey("detector.noise_floor_rise_s", CONFIG_FIELD(detector.noise_floor_rise_s), 0.1, 600.0),

        stringKey("calibration.file", CONFIG_FIELD(calibration.file), false),
        boolKey("calibration.load_at_start", CONFIG_FIELD(calibration.load_at_start)),
        boolKey("calibration.save_on_success", CONFIG_FIELD(calibration.save_on_success)),
        boolKey("calibration.save_learnt", CONFIG_FIELD(calibration.save_learnt)),
        // The procedure (calibration_procedure.hpp) and its stage-1 filter (hard_iron_filter.hpp).
        realKey("calibration.procedure.hold_s", CONFIG_FIELD(calibration.procedure.hold_s), 1.0, 600.0),
        realKey("calibration.procedure.max_interruption_s",
                CONFIG_FIELD(calibration.procedure.max_interruption_s), 0.0, 60.0),
        intKey("calibration.procedure.min_poses", CONFIG_FIELD(calibration.procedure.min_poses), 3, 12),
        realKey("calibration.procedure.timeout_s", CONFIG_FIELD(calibration.procedure.timeout_s), 10.0,
                86400.0),
        realKey("calibration.procedure.good_enough_rel", CONFIG_FIELD(calibration.procedure.good_enough_rel),
                1e-5, 0.1),
        realKey("calibration.procedure.max_hard_iron_rel",
                CONFIG_FIELD(calibration.procedure.max_hard_iron_rel), 0.1, 100.0),
        realKey("calibration.procedure.max_acc_bias", CONFIG_FIELD(calibration.procedure.max_acc_bias), 0.01,
                5.0),
        realKey("calibration.procedure.max_gyr_bias", CONFIG_FIELD(calibration.procedure.max_gyr_bias), 1e-4,
                1.0),
        realKey("calibration.hard_iron_filter.gyr_noise_density",
                CONFIG_FIELD(calibration.hard_iron_filter.gyr_noise_density), 1e-6, 0.1),
        realKey("calibration.hard_iron_filter.acc_rest_std",
                CONFIG_FIELD(calibration.hard_iron_filter.acc_rest_std), 1e-4, 5.0),
        realKey("calibration.hard_iron_filter.gyr_rest_std",
                CONFIG_FIELD(calibration.hard_iron_filter.gyr_rest_std), 1e-5, 1.0),
        realKey("calibration.hard_iron_filter.mag_noise_rel",
                CONFIG_FIELD(calibration.hard_iron_filter.mag_noise_rel), 1e-5, 1.0),

        // The heading filter, stage 2 (heading_filter.hpp).
        realKey("heading.gyr_noise_density", CONFIG_FIELD(heading.gyr_noise_density), 1e-6, 0.1),
        realKey("heading.gyr_bias_walk", CONFIG_FIELD(heading.gyr_bias_walk), 0.0, 0.01),
        realKey("heading.gyr_rest_std", CONFIG_FIELD(heading.gyr_rest_std), 1e-5, 1.0),
        realKey("heading.acc_rest_std", CONFIG_FIELD(heading.acc_rest_std), 1e-3, 10.0),
        realKey("heading.mag_noise_rel", CONFIG_FIELD(heading.mag_noise_rel), 1e-4, 1.0),
        degreesKey("heading.level_std_deg", CONFIG_FIELD(heading.level_std), 0.01, 90.0),
        realKey("heading.level_interval_s", CONFIG_FIELD(heading.level_interval_s), 0.0, 600.0),
        realKey("heading.free_acc_std", CONFIG_FIELD(heading.free_acc_std), 1e-3, 10.0),
        realKey("heading.free_acc_correlation_s", CONFIG_FIELD(heading.free_acc_correlation_s), 1e-4, 10.0),
        realKey("heading.free_acc_norm_tolerance", CONFIG_FIELD(heading.free_acc_norm_tolerance), 0.0, 20.0),
        realKey("heading.free_max_rate", CONFIG_FIELD(heading.free_max_rate), 0.0, 50.0),
        realKey("heading.free_acc_interval_s", CONFIG_FIELD(heading.free_acc_interval_s), 0.0, 5.0),
        realKey("heading.free_velocity_std", CONFIG_FIELD(heading.free_velocity_std), 0.0, 100.0),
        realKey("heading.mag_tilt_noise_rel", CONFIG_FIELD(heading.mag_tilt_noise_rel), 1e-4, 10.0),
        realKey("heading.mag_interval_s", CONFIG_FIELD(heading.mag_interval_s), 0.0, 1.0),
        realKey("heading.rest_interval_s", CONFIG_FIELD(heading.rest_interval_s), 0.0, 1.0),
        boolKey("heading.gate_norm", CONFIG_FIELD(heading.gate_norm)),
        realKey("heading.gate_norm_rel", CONFIG_FIELD(heading.gate_norm_rel), 1e-3, 1.0),
        boolKey("heading.gate_dip", CONFIG_FIELD(heading.gate_dip)),
        degreesKey("heading.gate_dip_deg", CONFIG_FIELD(heading.gate_dip_rad), 0.1, 90.0),
        boolKey("heading.gate_nis", CONFIG_FIELD(heading.gate_nis)),
        realKey("heading.gate_nis_threshold", CONFIG_FIELD(heading.gate_nis_threshold), 1.0, 1000.0),
        realKey("heading.nis_lockout_s", CONFIG_FIELD(heading.nis_lockout_s), 0.0, 600.0),
        realKey("heading.mag_holdoff_s", CONFIG_FIELD(heading.mag_holdoff_s), 0.0, 60.0),
        realKey("heading.mag_disturbance_inflation", CONFIG_FIELD(heading.mag_disturbance_inflation), 0.0,
                1000.0),

        // The in-vehicle calibration (vehicle_calibration.hpp): coverage, and the bounds of a fit.
        intKey("vehicle_calibration.samples_per_sector", CONFIG_FIELD(vehicle_calibration.samples_per_sector),
               8, 500),
        realKey("vehicle_calibration.timeout_s", CONFIG_FIELD(vehicle_calibration.timeout_s), 10.0, 86400.0),
        degreesKey("vehicle_calibration.max_tilt_deg", CONFIG_FIELD(vehicle_calibration.max_tilt_rad), 1.0,
                   45.0),
        realKey("vehicle_calibration.max_tilted_fraction",
                CONFIG_FIELD(vehicle_calibration.max_tilted_fraction), 0.0, 1.0),
        realKey("vehicle_calibration.outlier_rel", CONFIG_FIELD(vehicle_calibration.outlier_rel), 1e-3, 1.0),
        realKey("vehicle_calibration.max_outlier_fraction",
                CONFIG_FIELD(vehicle_calibration.max_outlier_fraction), 0.0, 1.0),
        realKey("vehicle_calibration.max_residual_rel", CONFIG_FIELD(vehicle_calibration.max_residual_rel),
                1e-4, 1.0),
        realKey("vehicle_calibration.max_offset_rel", CONFIG_FIELD(vehicle_calibration.max_offset_rel), 0.0,
                20.0),
        realKey("vehicle_calibration.max_axis_ratio", CONFIG_FIELD(vehicle_calibration.max_axis_ratio), 1.0,
                10.0),

        // Learning while driving (vehicle_learning.hpp).
        boolKey("vehicle_learning.enabled", CONFIG_FIELD(vehicle_learning.enabled)),
        boolKey("vehicle_learning.apply_misalignment", CONFIG_FIELD(vehicle_learning.apply_misalignment)),
        boolKey("vehicle_learning.calibrate_from_turns", CONFIG_FIELD(vehicle_learning.calibrate_from_turns)),
        realKey("vehicle_learning.min_speed_mps", CONFIG_FIELD(vehicle_learning.min_speed_mps), 0.5, 100.0),
        degreesKey("vehicle_learning.max_yaw_rate_deg_s", CONFIG_FIELD(vehicle_learning.max_yaw_rate), 0.01,
                   30.0),
        realKey("vehicle_learning.straight_s", CONFIG_FIELD(vehicle_learning.straight_s), 0.0, 60.0),
        realKey("vehicle_learning.gnss_velocity_std", CONFIG_FIELD(vehicle_learning.gnss_velocity_std), 1e-3,
                5.0),
        degreesKey("vehicle_learning.course_std_floor_deg", CONFIG_FIELD(vehicle_learning.course_std_floor),
                   0.01, 30.0),
        degreesKey("vehicle_learning.initial_misalignment_std_deg",
                   CONFIG_FIELD(vehicle_learning.initial_misalignment_std), 0.1, 90.0),

        // The online hard-iron estimate (online_hard_iron.hpp) and when it replaces the calibration.
        enumKey("online_hard_iron.use", CONFIG_FIELD(online_hard_iron.use),
                std::vector<std::pair<std::string, OnlineHardIronUse>>{
                    {"off", OnlineHardIronUse::kOff},
                    {"free_mode_only", OnlineHardIronUse::kFreeModeOnly},
                    {"always", OnlineHardIronUse::kAlways}}),
        realKey("online_hard_iron.apply_rel", CONFIG_FIELD(online_hard_iron.apply_rel), 0.0, 10.0),
        realKey("online_hard_iron.refine_rel", CONFIG_FIELD(online_hard_iron.refine_rel), 0.0, 1.0),
        realKey("online_hard_iron.filter.update_interval_s",
                CONFIG_FIELD(online_hard_iron.filter.update_interval_s), 0.0, 1.0),

        stringKey("lcm.url", CONFIG_FIELD(lcm.url), true),
        stringKey("lcm.channel_prefix", CONFIG_FIELD(lcm.channel_prefix), true),
        boolKey("lcm.publish_imu", CONFIG_FIELD(lcm.publish_imu)),
        boolKey("lcm.publish_raw", CONFIG_FIELD(lcm.publish_raw)),
        enumKey("lcm.commands_from", CONFIG_FIELD(lcm.commands_from),
                std::vector<std::pair<std::string, CommandSenders>>{{"this_host", CommandSenders::kThisHost},
                                                                    {"any", CommandSenders::kAny}}),
        stringKey("lcm.command_key_file", CONFIG_FIELD(lcm.command_key_file), true),
        realKey("lcm.command_max_age_s", CONFIG_FIELD(lcm.command_max_age_s), 1.0, 3600.0),

        intKey("realtime.priority", CONFIG_FIELD(realtime.priority), 0, 99),
        boolKey("realtime.lock_memory", CONFIG_FIELD(realtime.lock_memory)),

        choiceKey("log.level", CONFIG_FIELD(log.level), {"trace", "debug", "info", "warn", "error"}),
    };
    return keys;
}

#undef CONFIG_FIELD

// Keys that now live elsewhere: an old file is told where, not just that the key is unknown.
const char* movedTo(const std::string& path) {
    static const std::vector<std::pair<std::string, std::string>> moved = [] {
        std::vector<std::pair<std::string, std::string>> keys = {
            {"heading.gyro_only_after_s", "estimator.gyro_only_after_s"},
            {"online_hard_iron.update_interval_s", "online_hard_iron.filter.update_interval_s"},
        };
        for (const char* key : {"hold_s", "max_interruption_s", "min_poses", "timeout_s", "good_enough_rel",
                                "max_hard_iron_rel", "max_acc_bias", "max_gyr_bias"})
            keys.emplace_back(std::string("calibration.") + key, std::string("calibration.procedure.") + key);
        for (const char* key : {"gyr_noise_density", "acc_rest_std", "gyr_rest_std", "mag_noise_rel"})
            keys.emplace_back(std::string("calibration.") + key,
                              std::string("calibration.hard_iron_filter.") + key);
        return keys;
    }();
    for (const auto& [old_path, new_path] : moved)
        if (old_path == path) return new_path.c_str();
    return nullptr;
}

const KeySpec* findKey(const std::string& path) {
    for (const auto& key : schema())
        if (key.path == path) return &key;
    return nullptr;
}

bool isSection(const std::string& path) {
    const std::string prefix = path + ".";
    return std::any_of(schema().begin(), schema().end(),
                       [&](const KeySpec& key) { return key.path.compare(0, prefix.size(), prefix) == 0; });
}

int lineOf(const YAML::Node& node) {
    return node.Mark().line + 1;
}

void visit(const YAML::Node& map, const std::string& prefix, const std::string& file, ConfigResult& result) {
    Config& config = result.config;
    std::vector<ConfigProblem>& problems = result.problems;
    for (const auto& entry : map) {
        const std::string name = entry.first.Scalar();
        const std::string path = prefix.empty() ? name : prefix + "." + name;
        const int line = lineOf(entry.first);
        if (const KeySpec* key = findKey(path)) {
            if (std::string problem = key->apply(entry.second, config); !problem.empty())
                problems.push_back({file, line, path, problem});
            else
                result.given.insert(path);
        } else if (isSection(path)) {
            if (entry.second.IsMap())
                visit(entry.second, path, file, result);
            else if (!entry.second.IsNull())
                problems.push_back(
                    {file, line, path, "expected a mapping of keys, got " + describe(entry.second)});
        } else if (const char* moved = movedTo(path)) {
            problems.push_back({file, line, path, std::string("unknown key: it is now ") + moved});
        } else {
            problems.push_back({file, line, path, "unknown key"});
        }
    }
}

// Checks that involve more than one key.
void crossCheck(const Config& config, const std::string& file, std::vector<ConfigProblem>& problems) {
    if (config.device.reconnect_max_s < config.device.reconnect_min_s)
        problems.push_back(
            {file, 0, "device.reconnect_max_s", "must not be smaller than device.reconnect_min_s"});
    if (config.device.mag_rate_hz > config.device.sample_rate_hz)
        problems.push_back({file, 0, "device.mag_rate_hz", "must not exceed device.sample_rate_hz"});
    if (config.lcm.commands_from == CommandSenders::kAny && config.lcm.command_key_file.empty())
        problems.push_back({file, 0, "lcm.commands_from",
                            "'any' needs lcm.command_key_file: commands from other hosts must be signed"});
    if (config.device.sample_rate_hz > 0 && 10000 % config.device.sample_rate_hz != 0)
        problems.push_back({file, 0, "device.sample_rate_hz",
                            "must divide the device's 10 kHz clock (100, 200, 400, 1000, 2000, ...), got " +
                                std::to_string(config.device.sample_rate_hz)});
}

}  // namespace

std::string ConfigProblem::toString() const {
    std::string out = file;
    if (line > 0) out += ":" + std::to_string(line);
    out += ": ";
    if (!key.empty()) out += key + ": ";
    return out + problem;
}

const std::vector<std::pair<std::string, MotionMode>>& motionModeNames() {
    static const std::vector<std::pair<std::string, MotionMode>> names = {{"vehicle", MotionMode::kVehicle},
                                                                          {"free", MotionMode::kFree}};
    return names;
}

estimation::EstimatorParams estimatorParams(const Config& config) {
    estimation::EstimatorParams params;
    params.detector = config.detector;
    params.procedure = config.calibration.procedure;
    params.stage1 = config.calibration.hard_iron_filter;
    params.heading = config.heading;
    params.heading.mode = config.estimator.mode;
    params.heading.mounting = config.mounting.rotation_body_from_sensor;
    // One gravity for the detector and both filters.
    params.stage1.gravity = config.detector.gravity;
    params.heading.gravity = config.detector.gravity;
    params.reference.learn_rest_s = config.geomagnetic.learn_rest_s;
    params.mag_health.gyro_only_after_s = config.estimator.gyro_only_after_s;
    params.vehicle_calibration = config.vehicle_calibration;
    params.vehicle_learning = config.vehicle_learning;
    params.online_hard_iron = config.online_hard_iron;
    return params;
}

std::vector<std::string> configKeys() {
    std::vector<std::string> keys;
    for (const auto& key : schema()) keys.push_back(key.path);
    return keys;
}

ConfigResult parseConfig(const std::string& yaml_text, const std::string& name) {
    ConfigResult result;
    YAML::Node root;
    try {
        root = YAML::Load(yaml_text);
    } catch (const YAML::ParserException& error) {
        result.problems.push_back({name, error.mark.line + 1, "", "not valid YAML: " + error.msg});
        return result;
    }
    if (root.IsNull()) return result;  // an empty file: all defaults
    if (!root.IsMap()) {
        result.problems.push_back(
            {name, lineOf(root), "", "expected a mapping of sections at the top level"});
        return result;
    }
    try {
        visit(root, "", name, result);
    } catch (const YAML::Exception& error) {
        // What the schema's checks did not foresee is still a problem to report, never a crash.
        result.problems.push_back({name, error.mark.line + 1, "", "not a valid configuration: " + error.msg});
        return result;
    }
    if (result.problems.empty()) crossCheck(result.config, name, result.problems);
    return result;
}

ConfigResult loadConfig(const std::string& path) {
    constexpr std::size_t kMaxConfigBytes = 1 << 20;
    const UserFile read = readUserFile(path, kMaxConfigBytes);
    if (!read.error.empty()) {
        ConfigResult result;
        result.problems.push_back({path, 0, "", read.problem});
        return result;
    }
    return parseConfig(read.text, path);
}

}  // namespace maghead::settings
