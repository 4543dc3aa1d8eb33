// The configuration is validated key by key: each problem names its key and its line.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <iterator>

#include "config.hpp"

using maghead::settings::parseConfig;

namespace {
std::string firstProblem(const std::string& yaml) {
    const auto result = parseConfig(yaml, "test.yaml");
    REQUIRE_FALSE(result.ok());
    return result.problems.front().toString();
}
}  // namespace

TEST_CASE("an empty configuration gives the defaults", "[config]") {
    const auto result = parseConfig("", "empty.yaml");
    REQUIRE(result.ok());
    CHECK(result.config.device.baud == 115200);
    CHECK(result.config.lcm.channel_prefix == "MAGHEAD_");
    CHECK(result.config.mounting.rotation_body_from_sensor.isApprox(
        Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()));
    CHECK(maghead::settings::estimatorParams(result.config)
              .heading.mounting.isApprox(Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()));
}

TEST_CASE("values given in the file replace the defaults", "[config]") {
    const auto result = parseConfig(
        "device:\n  path: tcp://127.0.0.1:4001\n  baud: 921600\n  sample_rate_hz: 400\n  output_delay_us: "
        "1500\n"
        "geomagnetic:\n  source: fixed\n  declination_deg: -10.5\n"
        "mounting:\n  rotation_body_from_sensor: [[0, 1, 0], [1, 0, 0], [0, 0, -1]]\n"
        "lcm:\n  channel_prefix: IMU2_\n",
        "good.yaml");
    REQUIRE(result.ok());
    CHECK(result.config.device.path == "tcp://127.0.0.1:4001");
    CHECK(result.config.device.baud == 921600);
    CHECK(result.config.device.sample_rate_hz == 400);
    CHECK(result.config.device.output_delay_us == 1500);
    CHECK(result.config.geomagnetic.source == maghead::settings::GeomagneticSource::kFixed);
    CHECK(result.config.geomagnetic.declination_deg == -10.5);
    CHECK(result.config.mounting.rotation_body_from_sensor(0, 1) == 1.0);
    CHECK(result.config.mounting.rotation_body_from_sensor(2, 2) == -1.0);
    CHECK(result.config.lcm.channel_prefix == "IMU2_");
}

TEST_CASE("an unknown key is named with its line", "[config]") {
    CHECK(firstProblem("device:\n  baud: 115200\n  buad_rate: 9600\n") ==
          "test.yaml:3: device.buad_rate: unknown key");
    CHECK(firstProblem("devise:\n  baud: 115200\n") == "test.yaml:1: devise: unknown key");
}

TEST_CASE("a wrong type is named with what was expected", "[config]") {
    CHECK(firstProblem("device:\n  baud: fast\n") ==
          "test.yaml:2: device.baud: expected a whole number, got 'fast'");
    CHECK(firstProblem("lcm:\n  publish_imu: maybe\n") ==
          "test.yaml:2: lcm.publish_imu: expected true or false, got 'maybe'");
    CHECK(firstProblem("device: 5\n") == "test.yaml:1: device: expected a mapping of keys, got '5'");
    CHECK(firstProblem("geomagnetic:\n  declination_deg: [1, 2]\n") ==
          "test.yaml:2: geomagnetic.declination_deg: expected a number, got a list");
}

TEST_CASE("a value out of range is named with its bounds", "[config]") {
    CHECK(firstProblem("device:\n  baud: 12345\n") ==
          "test.yaml:2: device.baud: must be one of 9600, 19200, 38400, 57600, 115200, 230400, 460800, "
          "921600, 2000000, 4000000, got 12345");
    CHECK(firstProblem("geomagnetic:\n  latitude_deg: 91\n") ==
          "test.yaml:2: geomagnetic.latitude_deg: must be between -90 and 90, got 91");
    CHECK(firstProblem("device:\n  output_delay_us: -5\n") ==
          "test.yaml:2: device.output_delay_us: must be between 0 and 100000, got -5");
    CHECK(firstProblem("device:\n  utime_source: gps\n") ==
          "test.yaml:2: device.utime_source: must be one of host, gnss_utc, got 'gps'");
    CHECK(firstProblem("estimator:\n  mode: boat\n") ==
          "test.yaml:2: estimator.mode: must be one of vehicle, free, got 'boat'");
    CHECK(
        firstProblem("mounting:\n  rotation_body_from_sensor: [[1, 0, 0], [0, 1, 0], [0, 0, -1]]\n") ==
        "test.yaml:2: mounting.rotation_body_from_sensor: must be a rotation (orthonormal, determinant +1)");
}

TEST_CASE("checks across keys and broken YAML are reported", "[config]") {
    CHECK(firstProblem("device:\n  sample_rate_hz: 300\n") ==
          "test.yaml: device.sample_rate_hz: must divide the device's 10 kHz clock (100, 200, 400, 1000, "
          "2000, ...), got 300");
    CHECK(firstProblem("device:\n  path: [unclosed\n").rfind("test.yaml:", 0) == 0);
    CHECK(firstProblem("device:\n  path: [unclosed\n").find("not valid YAML") != std::string::npos);
}

TEST_CASE("every problem is reported, not only the first", "[config]") {
    const auto result = parseConfig("device:\n  baud: 1\n  nonsense: 2\nlog:\n  level: loud\n", "test.yaml");
    REQUIRE(result.problems.size() == 3);
    CHECK(result.problems[0].key == "device.baud");
    CHECK(result.problems[1].key == "device.nonsense");
    CHECK(result.problems[2].key == "log.level");
    CHECK(result.problems[2].line == 5);
}

TEST_CASE("the shipped configuration is valid", "[config]") {
    const auto result =
        maghead::settings::loadConfig(std::string(MAGHEAD_SOURCE_DIR) + "/config/magheadd.yaml");
    for (const auto& problem : result.problems) UNSCOPED_INFO(problem.toString());
    CHECK(result.ok());
}

TEST_CASE("a missing file is a problem", "[config]") {
    const auto result = maghead::settings::loadConfig("/nonexistent/magheadd.yaml");
    REQUIRE_FALSE(result.ok());
    CHECK(result.problems.front().toString() == "/nonexistent/magheadd.yaml: no such file");
}

TEST_CASE("the estimation keys reach the estimator's parameters", "[config]") {
    const auto result = parseConfig(
        "estimator:\n  mode: free\n"
        "detector:\n  window_s: 0.3\n  max_acc_drift: 0.05\n  gravity: 9.81\n"
        "calibration:\n  procedure:\n    hold_s: 45\n  hard_iron_filter:\n    mag_noise_rel: 0.01\n"
        "heading:\n  gate_dip_deg: 6\n  level_std_deg: 2\n  gate_nis: false\n"
        "online_hard_iron:\n  use: always\n  filter:\n    update_interval_s: 0.05\n"
        "geomagnetic:\n  learn_rest_s: 2.5\n",
        "tuning.yaml");
    for (const auto& problem : result.problems) UNSCOPED_INFO(problem.toString());
    REQUIRE(result.ok());
    CHECK(result.config.calibration.procedure.hold_s == 45.0);
    CHECK(result.config.estimator.mode == maghead::estimation::MotionMode::kFree);
    const maghead::estimation::EstimatorParams params = maghead::settings::estimatorParams(result.config);
    CHECK(params.heading.mode == maghead::estimation::MotionMode::kFree);
    CHECK(params.detector.window_s == 0.3);
    CHECK(params.detector.max_acc_drift == 0.05);
    CHECK(params.procedure.hold_s == 45.0);
    CHECK(params.stage1.mag_noise_rel == 0.01);
    CHECK(params.heading.gate_dip_rad == Approx(6.0 * M_PI / 180.0));
    CHECK(params.heading.level_std == Approx(2.0 * M_PI / 180.0));
    CHECK_FALSE(params.heading.gate_nis);
    CHECK(params.online_hard_iron.use == maghead::estimation::OnlineHardIronUse::kAlways);
    CHECK(params.online_hard_iron.filter.update_interval_s == 0.05);
    CHECK(params.reference.learn_rest_s == 2.5);
    // One gravity for the detector and both filters.
    CHECK(params.stage1.gravity == 9.81);
    CHECK(params.heading.gravity == 9.81);
    // Keys left out keep the core's defaults, and the file's keys are listed as given.
    CHECK(params.heading.gate_norm_rel == maghead::estimation::HeadingFilterParams{}.gate_norm_rel);
    CHECK(result.given.count("heading.gate_dip_deg") == 1);
    CHECK(result.given.count("heading.gate_norm_rel") == 0);
}

TEST_CASE("a key that moved is named with its new place", "[config]") {
    CHECK(firstProblem("calibration:\n  hold_s: 45\n") ==
          "test.yaml:2: calibration.hold_s: unknown key: it is now calibration.procedure.hold_s");
    CHECK(firstProblem("calibration:\n  acc_rest_std: 0.05\n") ==
          "test.yaml:2: calibration.acc_rest_std: unknown key: it is now "
          "calibration.hard_iron_filter.acc_rest_std");
    CHECK(firstProblem("heading:\n  gyro_only_after_s: 5\n") ==
          "test.yaml:2: heading.gyro_only_after_s: unknown key: it is now estimator.gyro_only_after_s");
    CHECK(firstProblem("online_hard_iron:\n  update_interval_s: 0.1\n") ==
          "test.yaml:2: online_hard_iron.update_interval_s: unknown key: it is now "
          "online_hard_iron.filter.update_interval_s");
}

TEST_CASE("estimation keys are checked like the others", "[config]") {
    CHECK(firstProblem("online_hard_iron:\n  use: sometimes\n") ==
          "test.yaml:2: online_hard_iron.use: must be one of off, free_mode_only, always, got 'sometimes'");
    CHECK(firstProblem("heading:\n  gate_dip_deg: 0\n") ==
          "test.yaml:2: heading.gate_dip_deg: must be between 0.1 and 90, got 0");
    CHECK(firstProblem("detector:\n  window_samples: 1000\n") ==
          "test.yaml:2: detector.window_samples: must be between 2 and 256, got 1000");
}

TEST_CASE("the shipped configuration documents every key", "[config]") {
    std::ifstream file(std::string(MAGHEAD_SOURCE_DIR) + "/config/magheadd.yaml");
    REQUIRE(file);
    std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
    const auto keys = maghead::settings::configKeys();
    REQUIRE(keys.size() > 60);
    for (const std::string& key : keys) {
        // "name:" (set, or commented out at its default) inside its section's block.
        const std::string section = key.substr(0, key.find('.'));
        const std::string name = key.substr(key.rfind('.') + 1) + ":";
        const auto start = text.find("\n" + section + ":\n");
        INFO(key);
        REQUIRE(start != std::string::npos);
        auto end = start + 1;
        do {
            end = text.find('\n', end + 1);
        } while (end != std::string::npos && end + 1 < text.size() &&
                 (text[end + 1] == ' ' || text[end + 1] == '\n'));
        const std::string block =
            text.substr(start, end == std::string::npos ? std::string::npos : end - start);
        CHECK((block.find(" " + name) != std::string::npos || block.find("# " + name) != std::string::npos));
        // A key in a subsection ("calibration.procedure.hold_s"): the subsection is there too.
        if (const auto first = key.find('.'), last = key.rfind('.'); first != last)
            CHECK(block.find("\n  " + key.substr(first + 1, last - first - 1) + ":\n") != std::string::npos);
    }
}

TEST_CASE("the vehicle calibration's and the gyro-only keys reach the estimator and are checked",
          "[config]") {
    const auto result = parseConfig(
        "estimator:\n  gyro_only_after_s: 5\n"
        "vehicle_calibration:\n  samples_per_sector: 120\n  max_tilt_deg: 8\n  max_axis_ratio: 1.3\n",
        "car.yaml");
    for (const auto& problem : result.problems) UNSCOPED_INFO(problem.toString());
    REQUIRE(result.ok());
    const maghead::estimation::EstimatorParams params = maghead::settings::estimatorParams(result.config);
    CHECK(params.mag_health.gyro_only_after_s == 5.0);
    CHECK(params.vehicle_calibration.samples_per_sector == 120);
    CHECK(params.vehicle_calibration.max_tilt_rad == Approx(8.0 * M_PI / 180.0));
    CHECK(params.vehicle_calibration.max_axis_ratio == 1.3);
    CHECK(params.vehicle_calibration.timeout_s == maghead::estimation::VehicleCalibrationParams{}.timeout_s);
    CHECK(firstProblem("vehicle_calibration:\n  max_tilt_deg: 60\n") ==
          "test.yaml:2: vehicle_calibration.max_tilt_deg: must be between 1 and 45, got 60");
    CHECK(firstProblem("vehicle_calibration:\n  samples_per_sector: 2\n") ==
          "test.yaml:2: vehicle_calibration.samples_per_sector: must be between 8 and 500, got 2");
}

TEST_CASE("the learning-while-driving keys reach the estimator and are checked", "[config]") {
    const auto result = parseConfig(
        "vehicle_learning:\n  enabled: false\n  apply_misalignment: true\n  min_speed_mps: 6\n"
        "  max_yaw_rate_deg_s: 2\n  initial_misalignment_std_deg: 5\n  calibrate_from_turns: false\n",
        "car.yaml");
    for (const auto& problem : result.problems) UNSCOPED_INFO(problem.toString());
    REQUIRE(result.ok());
    const maghead::estimation::VehicleLearningParams learning =
        maghead::settings::estimatorParams(result.config).vehicle_learning;
    CHECK_FALSE(learning.enabled);
    CHECK(learning.apply_misalignment);
    CHECK_FALSE(learning.calibrate_from_turns);
    CHECK(learning.min_speed_mps == 6.0);
    CHECK(learning.max_yaw_rate == Approx(2.0 * M_PI / 180.0));
    CHECK(learning.initial_misalignment_std == Approx(5.0 * M_PI / 180.0));
    CHECK(learning.straight_s == maghead::estimation::VehicleLearningParams{}.straight_s);
    const maghead::estimation::VehicleLearningParams defaults;
    CHECK(defaults.enabled);  // on by default
    CHECK_FALSE(defaults.apply_misalignment);
    CHECK(defaults.calibrate_from_turns);
    CHECK(firstProblem("vehicle_learning:\n  apply_misalignment: sometimes\n")
              .find("test.yaml:2: vehicle_learning.apply_misalignment: ") == 0);
    CHECK(firstProblem("vehicle_learning:\n  min_speed_mps: 0\n") ==
          "test.yaml:2: vehicle_learning.min_speed_mps: must be between 0.5 and 100, got 0");
}
