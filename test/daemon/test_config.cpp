// The configuration is validated key by key: each problem names its key and its line.
#include <catch2/catch.hpp>

#include <fstream>

#include "config.hpp"

using maghead::daemon::parseConfig;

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
    CHECK(result.config.mounting_rotation.isApprox(Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()));
}

TEST_CASE("values given in the file replace the defaults", "[config]") {
    const auto result = parseConfig(
        "device:\n  path: tcp://127.0.0.1:4001\n  baud: 921600\n  sample_rate_hz: 400\n"
        "geomagnetic:\n  source: fixed\n  declination_deg: -10.5\n"
        "mounting:\n  rotation_body_from_sensor: [[0, 1, 0], [1, 0, 0], [0, 0, -1]]\n"
        "lcm:\n  channel_prefix: IMU2_\n",
        "good.yaml");
    REQUIRE(result.ok());
    CHECK(result.config.device.device == "tcp://127.0.0.1:4001");
    CHECK(result.config.device.baud == 921600);
    CHECK(result.config.device.sample_rate_hz == 400);
    CHECK(result.config.geomagnetic.source == "fixed");
    CHECK(result.config.geomagnetic.declination_deg == -10.5);
    CHECK(result.config.mounting_rotation(0, 1) == 1.0);
    CHECK(result.config.mounting_rotation(2, 2) == -1.0);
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
        maghead::daemon::loadConfig(std::string(MAGHEAD_SOURCE_DIR) + "/config/magheadd.yaml");
    for (const auto& problem : result.problems) UNSCOPED_INFO(problem.toString());
    CHECK(result.ok());
}

TEST_CASE("a missing file is a problem", "[config]") {
    const auto result = maghead::daemon::loadConfig("/nonexistent/magheadd.yaml");
    REQUIRE_FALSE(result.ok());
    CHECK(result.problems.front().toString() == "/nonexistent/magheadd.yaml: cannot read the file");
}
