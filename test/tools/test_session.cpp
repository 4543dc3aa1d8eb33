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
#include "maghead/command_t.hpp"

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

// The emulated MTi's calibration as magheadd keeps it, with this hard iron.
void writeSimCalibration(const std::string& path, const std::string& hard_iron) {
    std::ofstream(path) << "format: magheadd-calibration-1\ndevices:\n  037003F8:\n"
                        << "    created_utc: 2026-12-13T14:00:00Z\n    hard_iron: " << hard_iron << "\n"
                        << "    hard_iron_std: [0.001, 0.001, 0.002]\n    accel_bias: [0, 0, 0]\n"
                        << "    gyro_bias: [0, 0, 0]\n    field_intensity: 1.11\n"
                        << "    field_inclination_deg: 63.6\n";
}

// A live session: maghead-log first (so that it holds the daemon's run from its first byte), the
// emulated MTi parked, magheadd with RAW on; `during` runs once magheadd measures. Returns
// maghead-log's exit code and the transcripts.
struct LiveSession {
    std::string config_path, calibration_path, session;
    std::optional<int> logger_exit, daemon_exit;
    std::string transcript;
};
template <typename During>
LiveSession recordLiveSession(const TestDirectory& directory, During during) {
    LiveSession live;
    const std::string link = directory.path + "/mti";
    live.config_path = directory.path + "/magheadd.yaml";
    live.calibration_path = directory.path + "/calibration.yaml";
    live.session = directory.path + "/drive";
    std::ofstream(live.config_path) << "calibration:\n  file: " << live.calibration_path
                                    << "\nlcm:\n  publish_raw: true\n"
                                    << "estimator:\n  heading_decimation: 1\n";
    // The daemon applies it once the file is read, a few samples into the run, and the replay
    // must apply it at the same sample.
    writeSimCalibration(live.calibration_path, "[0.36, -0.28, 0.52]");
    ChildProcess logger(binPath("maghead-log"),
                        {live.session, "--lcm-url", kLcmUrl, "--config", live.config_path, "--calibration",
                         live.calibration_path, "--rotate-mb", "0.3"});
    REQUIRE(logger.waitForOutput("recording", 5s));
    ChildProcess sim(binPath("maghead-sim"), {"--scenario", "parked", "--hold", "5", "--speed", "4",
                                              "--flip-rate", "1e-4", "--pty", "--pty-link", link});
    REQUIRE(maghead::test::waitForPath(link));
    ChildProcess daemon(binPath("magheadd"),
                        {"-c", live.config_path, "--device", link, "--lcm-url", kLcmUrl});
    if (daemon.waitForOutput("measuring", 10s)) during(daemon);
    const auto until = std::chrono::steady_clock::now() + 60s;
    while (sim.running() && std::chrono::steady_clock::now() < until) std::this_thread::sleep_for(50ms);
    std::this_thread::sleep_for(1500ms);  // a STATUS after the stream's end
    logger.sendSignal(SIGINT);
    live.logger_exit = logger.waitExit(10s);
    daemon.sendSignal(SIGTERM);
    live.daemon_exit = daemon.waitExit(5s);
    live.transcript = logger.transcript() + daemon.transcript();
    return live;
}

// A copy of a session's logs without one channel: a session of a magheadd that did not publish it.
void copyWithout(const std::string& session, const std::string& copy, const std::string& channel) {
    fs::create_directories(copy);
    for (int index = 0;; ++index) {
        const std::string name = "log-00" + std::to_string(index) + ".lcmlog";
        if (!fs::exists(session + "/" + name)) break;
        lcm::LogFile in(session + "/" + name, "r");
        lcm::LogFile out(copy + "/" + name, "w");
        REQUIRE((in.good() && out.good()));
        int write_failures = 0;
        while (const lcm::LogEvent* event = in.readNextEvent())
            if (event->channel != channel)
                write_failures += out.writeEvent(const_cast<lcm::LogEvent*>(event)) != 0;
        REQUIRE(write_failures == 0);
    }
    for (const char* file : {"session.yaml", "magheadd.yaml", "calibration.yaml"})
        fs::copy_file(session + "/" + file, copy + "/" + file);
}

}  // namespace

TEST_CASE("maghead-log records a live session that maghead-replay reproduces to 1e-9 deg",
          "[tools][session]") {
    const TestDirectory directory("session");
    const LiveSession live = recordLiveSession(directory, [](ChildProcess&) {});
    const std::string& config_path = live.config_path;
    const std::string& calibration_path = live.calibration_path;
    const std::string& session = live.session;
    INFO(live.transcript);
    CHECK(live.daemon_exit == 0);
    REQUIRE(live.logger_exit == 0);
    CHECK(live.transcript.find(" samples ") != std::string::npos);  // the progress line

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
    CHECK(yaml.find("  APPLIED: 1\n") != std::string::npos);  // the calibration applied at start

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
        // A session of a magheadd without APPLIED: the calibration is placed by the headings.
        const std::string older = directory.path + "/older";
        copyWithout(session, older, "MAGHEAD_APPLIED");
        const Finished inferred = runToEnd("maghead-replay", {older});
        INFO(inferred.transcript);
        CHECK(inferred.exit_code == 0);
        CHECK(inferred.transcript.find("applied at device time") != std::string::npos);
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

TEST_CASE(
    "a filter reset an aborted procedure and a reloaded calibration replay where the live daemon did them",
    "[tools][session]") {
    const TestDirectory directory("session-commands");
    const std::string calibration_path = directory.path + "/calibration.yaml";
    const LiveSession live = recordLiveSession(directory, [&](ChildProcess& daemon) {
        lcm::LCM lcm(kLcmUrl);
        REQUIRE(lcm.good());
        auto send = [&](std::int8_t command) {
            maghead::command_t message{};
            message.command = command;
            REQUIRE(lcm.publish("MAGHEAD_COMMAND", &message) == 0);
        };
        std::this_thread::sleep_for(1500ms);
        send(maghead::command_t::CMD_RESET_FILTER);
        CHECK(daemon.waitForOutput("heading filter reset", 5s));
        send(maghead::command_t::CMD_START_CALIBRATION);
        CHECK(daemon.waitForOutput("calibration started", 5s));
        std::this_thread::sleep_for(500ms);
        send(maghead::command_t::CMD_ABORT_CALIBRATION);
        CHECK(daemon.waitForOutput("calibration aborted", 5s));
        // Another calibration in the file, reloaded: the session's copy holds the first one.
        writeSimCalibration(calibration_path, "[0.30, -0.25, 0.50]");
        daemon.sendSignal(SIGHUP);
        CHECK(daemon.waitForOutput("SIGHUP", 5s));
        std::this_thread::sleep_for(1s);
    });
    INFO(live.transcript);
    REQUIRE(live.logger_exit == 0);
    const std::string yaml = slurp(live.session + "/session.yaml");
    INFO(yaml);
    // Calibration at start, reset, start, abort, calibration reloaded.
    CHECK(yaml.find("  APPLIED: 5\n") != std::string::npos);
    if (yaml.find("raw_messages_missing: 0\n") == std::string::npos) {
        WARN("RAW messages were lost on the bus: the exact replay is not checked");
        return;
    }
    const Finished replayed = runToEnd("maghead-replay", {live.session});
    INFO(replayed.transcript);
    CHECK(replayed.exit_code == 0);
    CHECK(replayed.transcript.find("reproduced within 1e-09 deg") != std::string::npos);
    CHECK(replayed.transcript.find("heading filter reset at device time") != std::string::npos);
    CHECK(replayed.transcript.find("three-axis calibration procedure started at device time") !=
          std::string::npos);
    CHECK(replayed.transcript.find("calibration aborted at device time") != std::string::npos);
    const auto first = replayed.transcript.find("calibration for device 037003F8 applied at device time");
    REQUIRE(first != std::string::npos);
    CHECK(replayed.transcript.find("calibration for device 037003F8 applied at device time", first + 1) !=
          std::string::npos);
    // Without APPLIED (as an older magheadd recorded it) the reset and the abort cannot be placed.
    const std::string older = directory.path + "/older";
    copyWithout(live.session, older, "MAGHEAD_APPLIED");
    const Finished inferred = runToEnd("maghead-replay", {older});
    INFO(inferred.transcript);
    CHECK(inferred.exit_code == 1);
    CHECK(inferred.transcript.find("heading filter reset") == std::string::npos);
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
