// maghead-log and maghead-replay end to end: the emulated MTi on a pty, magheadd on it with RAW
// on, maghead-log recording the session (rotated into several files), SIGINT; then
// maghead-replay reproduces every recorded heading, and with another configuration does not.
#include <catch2/catch.hpp>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "lcm_collector.hpp"

using namespace std::chrono_literals;
using maghead::test::binPath;
using maghead::test::ChildProcess;
using maghead::test::kLcmUrl;
using maghead::test::TestDirectory;
namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& path) {
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
}

struct Finished {
    std::optional<int> exit_code;
    std::string transcript;
};

Finished runToEnd(const std::string& program, const std::vector<std::string>& args) {
    ChildProcess child(binPath(program), args);
    Finished finished;
    finished.exit_code = child.waitExit(60s);
    finished.transcript = child.transcript();
    return finished;
}

}  // namespace

TEST_CASE("maghead-log records a live session that maghead-replay reproduces to 1e-9 deg",
          "[tools][session]") {
    const TestDirectory directory("session");
    const std::string link = directory.path + "/mti";
    const std::string config_path = directory.path + "/magheadd.yaml";
    std::ofstream(config_path) << "calibration:\n  file: " << directory.path
                               << "/calibration.yaml\nlcm:\n  publish_raw: true\n"
                               << "estimator:\n  heading_decimation: 1\n";
    // The emulated MTi's hard iron, stored for its device id: the daemon applies it once the file
    // is read, a few samples into the run, and the replay must apply it at the same sample.
    const std::string calibration_path = directory.path + "/calibration.yaml";
    std::ofstream(calibration_path)
        << "format: magheadd-calibration-1\ndevices:\n  037003F8:\n"
        << "    created_utc: 2026-12-13T14:00:00Z\n    hard_iron: [0.36, -0.28, 0.52]\n"
        << "    hard_iron_std: [0.001, 0.001, 0.002]\n    accel_bias: [0, 0, 0]\n    gyro_bias: [0, 0, 0]\n  "
           "  field_intensity: 1.11\n"
        << "    field_inclination_deg: 63.6\n";
    const std::string session = directory.path + "/drive";

    // The recorder first, so that the session holds the daemon's run from its first byte.
    ChildProcess logger(binPath("maghead-log"), {session, "--lcm-url", kLcmUrl, "--config", config_path,
                                                 "--calibration", calibration_path, "--rotate-mb", "0.3"});
    REQUIRE(logger.waitForOutput("recording", 5s));
    ChildProcess sim(binPath("maghead-sim"), {"--scenario", "parked", "--hold", "5", "--speed", "4",
                                              "--flip-rate", "1e-4", "--pty", "--pty-link", link});
    REQUIRE(maghead::test::waitForPath(link));
    ChildProcess daemon(binPath("magheadd"), {"-c", config_path, "--device", link, "--lcm-url", kLcmUrl});
    const auto until = std::chrono::steady_clock::now() + 60s;
    while (sim.running() && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(50ms);
    std::this_thread::sleep_for(1500ms);  // a STATUS after the stream's end
    logger.sendSignal(SIGINT);
    const auto logger_exit = logger.waitExit(10s);
    daemon.sendSignal(SIGTERM);
    CHECK(daemon.waitExit(5s) == 0);
    INFO(logger.transcript() << daemon.err());
    REQUIRE(logger_exit == 0);
    CHECK(logger.err().find(" samples ") != std::string::npos);  // the progress line

    // Complete: session.yaml, the copy of the configuration, several logs, nothing half-written.
    REQUIRE(fs::exists(session + "/session.yaml"));
    CHECK(slurp(session + "/magheadd.yaml") == slurp(config_path));
    CHECK(slurp(session + "/calibration.yaml") == slurp(calibration_path));
    int logs = 0;
    for (const auto& entry : fs::directory_iterator(session)) {
        INFO(entry.path());
        CHECK(entry.path().extension() != ".partial");
        logs += entry.path().extension() == ".lcmlog";
    }
    CHECK(logs >= 2);  // rotated at 0.3 MB
    const std::string yaml = slurp(session + "/session.yaml");
    INFO(yaml);
    CHECK(yaml.find("product_code: \"MTi-G-710") != std::string::npos);
    CHECK(yaml.find("end: signal") != std::string::npos);
    CHECK(yaml.find("calibration: \"calibration.yaml\"") != std::string::npos);
    CHECK(yaml.find("samples: 0\n") == std::string::npos);
    CHECK(yaml.find("logs:\n  - log-000.lcmlog\n  - log-001.lcmlog\n") != std::string::npos);

    // UDP may drop a datagram on a loaded machine: then the replay cannot be exact, and must say why.
    const bool raw_complete = yaml.find("raw_messages_missing: 0\n") != std::string::npos;
    const Finished same = runToEnd("maghead-replay", {session});
    INFO(same.transcript);
    CHECK(same.transcript.find("RAW messages") != std::string::npos);
    if (raw_complete) {
        CHECK(same.exit_code == 0);
        CHECK(same.transcript.find("reproduced within 1e-09 deg") != std::string::npos);
        CHECK(same.transcript.find("calibration for device 037003F8 applied") != std::string::npos);
        // The IMU messages of the same session reproduce it as well (none lost either, most likely).
        const Finished from_imu = runToEnd("maghead-replay", {session, "--imu"});
        INFO(from_imu.transcript);
        CHECK(from_imu.exit_code == 0);
    } else {
        WARN("RAW messages were lost on the bus: the exact replay is not checked");
        CHECK(same.transcript.find("RAW messages are missing") != std::string::npos);
    }

    // Another configuration gives other headings: reported, exit 1.
    const std::string other_config = directory.path + "/other.yaml";
    std::ofstream(other_config) << slurp(config_path) << "heading:\n  mag_noise_rel: 0.3\n";
    const Finished other = runToEnd("maghead-replay", {session, "--config", other_config});
    INFO(other.transcript);
    CHECK(other.exit_code == 1);
    CHECK(other.transcript.find("not reproduced") != std::string::npos);
    CHECK(other.transcript.find("largest difference") != std::string::npos);

    // A log cut in the middle of an event: what comes before is used, and the damage said.
    const std::string cut = directory.path + "/cut.lcmlog";
    fs::copy_file(session + "/log-000.lcmlog", cut);
    fs::resize_file(cut, fs::file_size(cut) - 7);
    const Finished truncated =
        runToEnd("maghead-replay", {cut, "--config", config_path, "--calibration", calibration_path});
    INFO(truncated.transcript);
    CHECK(truncated.transcript.find("truncated after byte") != std::string::npos);
    if (raw_complete)
        CHECK(truncated.exit_code == 0);  // the headings read are reproduced
    else
        CHECK(truncated.transcript.find("RAW messages are missing") != std::string::npos);
}

TEST_CASE("maghead-log and maghead-replay refuse a wrong folder with a clear error", "[tools][session]") {
    const TestDirectory directory("session-errors");
    std::ofstream(directory.path + "/something") << "x";
    const Finished not_empty = runToEnd("maghead-log", {directory.path, "--lcm-url", kLcmUrl});
    CHECK(not_empty.exit_code == 2);
    CHECK(not_empty.transcript.find("not empty") != std::string::npos);
    const Finished no_parent = runToEnd("maghead-log", {directory.path + "/a/b", "--lcm-url", kLcmUrl});
    CHECK(no_parent.exit_code == 2);
    CHECK(no_parent.transcript.find("parent folder") != std::string::npos);
    const Finished missing = runToEnd("maghead-replay", {directory.path + "/nothing"});
    CHECK(missing.exit_code == 2);
    CHECK(missing.transcript.find("does not exist") != std::string::npos);
    const Finished no_logs = runToEnd("maghead-replay", {directory.path});
    CHECK(no_logs.exit_code == 2);
    CHECK(no_logs.transcript.find("no log-000.lcmlog") != std::string::npos);
}
