// maghead-log end to end: the emulated MTi on a pty, magheadd on it with RAW on, maghead-log
// recording the session (rotated into several files), SIGINT.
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

TEST_CASE("maghead-log records a live session: rotated logs and session.yaml, nothing half-written",
          "[tools][session]") {
    const TestDirectory directory("session");
    const std::string link = directory.path + "/mti";
    const std::string config_path = directory.path + "/magheadd.yaml";
    std::ofstream(config_path) << "calibration:\n  file: " << directory.path
                               << "/calibration.yaml\nlcm:\n  publish_raw: true\n"
                               << "estimator:\n  heading_decimation: 1\n";
    const std::string session = directory.path + "/drive";

    // The recorder first, so that the session holds the daemon's run from its first byte.
    ChildProcess logger(binPath("maghead-log"),
                        {session, "--lcm-url", kLcmUrl, "--config", config_path, "--rotate-mb", "0.3"});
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
    CHECK(yaml.find("samples: 0\n") == std::string::npos);
    CHECK(yaml.find("logs:\n  - log-000.lcmlog\n  - log-001.lcmlog\n") != std::string::npos);
}

TEST_CASE("maghead-log refuses a wrong folder with a clear error", "[tools][session]") {
    const TestDirectory directory("session-errors");
    std::ofstream(directory.path + "/something") << "x";
    const Finished not_empty = runToEnd("maghead-log", {directory.path, "--lcm-url", kLcmUrl});
    CHECK(not_empty.exit_code == 2);
    CHECK(not_empty.transcript.find("not empty") != std::string::npos);
    const Finished no_parent = runToEnd("maghead-log", {directory.path + "/a/b", "--lcm-url", kLcmUrl});
    CHECK(no_parent.exit_code == 2);
    CHECK(no_parent.transcript.find("parent folder") != std::string::npos);
}
