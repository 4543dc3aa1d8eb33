// <prefix>RAW end to end: magheadd on the emulated MTi (bits flipped on the line) publishes the
// bytes it reads; run in order through the daemon's own framer and sample stream (RawReplay) they
// give exactly the samples it published on IMU and the framing counts it published on STATUS.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <csignal>
#include <fstream>
#include <map>
#include <vector>

#include "child_process.hpp"
#include "config.hpp"
#include "lcm_codec.hpp"
#include "lcm_collector.hpp"
#include "maghead/command_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/raw_t.hpp"
#include "maghead/status_t.hpp"
#include "raw_replay.hpp"

using namespace std::chrono_literals;
using maghead::test::binPath;
using maghead::test::ChildProcess;
using maghead::test::Collector;
using maghead::test::kLcmUrl;
using maghead::test::TestDirectory;

namespace {

std::vector<std::uint8_t> encoded(const maghead::imu_sample_t& msg) {
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
    REQUIRE(msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())) == static_cast<int>(bytes.size()));
    return bytes;
}

}  // namespace

TEST_CASE("the RAW channel replayed through the daemon's framer gives the live samples and framing errors",
          "[magheadd][sim][raw]") {
    const TestDirectory directory("raw");
    const std::string link = directory.path + "/mti";
    ChildProcess sim(binPath("maghead-sim"), {"--scenario", "parked", "--hold", "4", "--flip-rate", "2e-4",
                                              "--speed", "4", "--pty", "--pty-link", link});
    REQUIRE(maghead::test::waitForPath(link));
    const std::string yaml =
        "calibration:\n  file: " + directory.path + "/calibration.yaml\nlcm:\n  publish_raw: true\n";
    const std::string config_path = directory.path + "/magheadd.yaml";
    std::ofstream(config_path) << yaml;
    lcm::LCM lcm(kLcmUrl);
    REQUIRE(lcm.good());
    Collector<maghead::raw_t> raws;
    Collector<maghead::imu_sample_t> imus;
    Collector<maghead::status_t> statuses;
    // LCM drops what waits beyond a subscription's queue (30 messages by default).
    constexpr int kQueueCapacity = 1 << 16;
    lcm.subscribe("MAGHEAD_RAW", &Collector<maghead::raw_t>::onMessage, &raws)
        ->setQueueCapacity(kQueueCapacity);
    lcm.subscribe("MAGHEAD_IMU", &Collector<maghead::imu_sample_t>::onMessage, &imus)
        ->setQueueCapacity(kQueueCapacity);
    lcm.subscribe("MAGHEAD_STATUS", &Collector<maghead::status_t>::onMessage, &statuses);
    ChildProcess daemon(binPath("magheadd"), {"-c", config_path, "--device", link, "--lcm-url", kLcmUrl});
    const auto until = std::chrono::steady_clock::now() + 60s;
    while (sim.running() && std::chrono::steady_clock::now() < until) lcm.handleTimeout(50);
    daemon.sendSignal(SIGTERM);
    const auto exit_code = daemon.waitExit(5s);
    for (int i = 0; i < 10; ++i) lcm.handleTimeout(20);  // the final STATUS
    INFO(daemon.err() << sim.err());
    CHECK(exit_code == 0);
    REQUIRE_FALSE(raws.messages.empty());
    REQUIRE_FALSE(statuses.messages.empty());
    REQUIRE(imus.messages.size() > 500);

    const auto parsed = maghead::settings::parseConfig(yaml, "magheadd.yaml");
    REQUIRE(parsed.ok());
    maghead::daemon::RawReplay replay(parsed.config);
    std::map<std::int64_t, maghead::imu_sample_t> replayed;  // by device time
    // UDP may lose a datagram on a loaded machine: the bytes are replayed up to the first RAW
    // message missing, and what was received up to there must be reproduced exactly.
    std::size_t fed = 0;
    for (const auto& raw : raws.messages) {
        CHECK(raw.device == link);
        if (raw.sequence != static_cast<std::int64_t>(fed)) break;
        ++fed;
        replay.feed(raw, [&](const maghead::daemon::QueuedSample& sample) {
            maghead::imu_sample_t msg{};
            maghead::daemon::toMessage(sample, 0, msg);
            replayed[msg.device_time_us] = msg;
        });
    }
    const bool every_raw = fed == raws.messages.size();
    INFO(raws.messages.size() << " RAW messages, the first " << fed << " in sequence; "
                              << imus.messages.size() << " IMU messages, " << replayed.size()
                              << " replayed samples");
    REQUIRE_FALSE(replayed.empty());
    CHECK(fed >= raws.messages.size() * 9 / 10);  // the loss allowed
    const std::int64_t replayed_until_us = replayed.rbegin()->first;
    std::size_t matched = 0;
    for (const auto& imu : imus.messages) {
        if (imu.device_time_us > replayed_until_us) continue;  // after the first RAW message lost
        const auto found = replayed.find(imu.device_time_us);
        INFO("device time " << imu.device_time_us);
        REQUIRE(found != replayed.end());
        // The device id is the daemon's (the first samples may come before the identification
        // reached the estimator thread), and so is utime, its clock model's estimate of when the
        // sample was taken (a replay has only the arrival, compared as arrival_utime); the rest
        // comes from the bytes: every field equal.
        maghead::imu_sample_t expected = found->second;
        expected.device_id = imu.device_id;
        expected.utime = imu.utime;
        CHECK(encoded(expected) == encoded(imu));
        ++matched;
    }
    CHECK(matched >= imus.messages.size() * 9 / 10);
    // The final STATUS carries the totals after the last read.
    const auto& status = statuses.messages.back();
    CHECK(status.checksum_errors > 0);  // the flipped bits are there to be reproduced
    if (!every_raw) {
        WARN("RAW messages were lost on the bus: the framing totals are not compared");
        return;
    }
    CHECK(static_cast<std::int64_t>(replay.framerStats().checksum_errors) == status.checksum_errors);
    CHECK(static_cast<std::int64_t>(replay.framerStats().bytes_discarded) == status.bytes_discarded);
    CHECK(static_cast<std::int64_t>(replay.framerStats().frames) == status.frames);
    CHECK(static_cast<std::int64_t>(replayed.size()) >= static_cast<std::int64_t>(imus.messages.size()));
}

TEST_CASE("CMD_PUBLISH_RAW switches the RAW channel on and off, and refuses another argument",
          "[magheadd][sim][raw]") {
    const TestDirectory directory("raw-command");
    const std::string link = directory.path + "/mti";
    ChildProcess sim(binPath("maghead-sim"),
                     {"--scenario", "parked", "--hold", "30", "--pty", "--pty-link", link});
    REQUIRE(maghead::test::waitForPath(link));
    const std::string config_path = directory.path + "/magheadd.yaml";
    std::ofstream(config_path) << "calibration:\n  file: " << directory.path << "/calibration.yaml\n";
    lcm::LCM lcm(kLcmUrl);
    REQUIRE(lcm.good());
    Collector<maghead::raw_t> raws;
    Collector<maghead::imu_sample_t> imus;
    lcm.subscribe("MAGHEAD_RAW", &Collector<maghead::raw_t>::onMessage, &raws);
    lcm.subscribe("MAGHEAD_IMU", &Collector<maghead::imu_sample_t>::onMessage, &imus);
    ChildProcess daemon(binPath("magheadd"), {"-c", config_path, "--device", link, "--lcm-url", kLcmUrl});
    auto handleFor = [&](std::chrono::milliseconds duration) {
        const auto until = std::chrono::steady_clock::now() + duration;
        while (std::chrono::steady_clock::now() < until) lcm.handleTimeout(20);
    };
    auto send = [&](const std::string& argument) {
        maghead::command_t command{};
        command.command = maghead::command_t::CMD_PUBLISH_RAW;
        command.argument = argument;
        REQUIRE(lcm.publish("MAGHEAD_COMMAND", &command) == 0);
    };
    for (int i = 0; i < 250 && imus.messages.size() < 50; ++i) lcm.handleTimeout(20);
    REQUIRE(imus.messages.size() >= 50);
    handleFor(500ms);
    CHECK(raws.messages.empty());  // off by default
    send("on");
    handleFor(1000ms);
    const std::size_t while_on = raws.messages.size();
    CHECK(while_on > 10);
    send("off");
    handleFor(300ms);
    const std::size_t after_off = raws.messages.size();
    handleFor(700ms);
    CHECK(raws.messages.size() == after_off);
    send("maybe");
    REQUIRE(daemon.waitForOutput("CMD_PUBLISH_RAW refused", 3s));
    daemon.sendSignal(SIGTERM);
    CHECK(daemon.waitExit(5s) == 0);
}
