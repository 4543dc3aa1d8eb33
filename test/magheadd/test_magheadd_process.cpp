// magheadd run as users run it: a real process, real LCM over UDP multicast (inside the private
// network namespace of test/netns-run), real captures.
#include <fcntl.h>
#include <stdlib.h>
#include <unistd.h>
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <filesystem>
#include <fstream>
#include <thread>
#include <vector>

#include "calibration_store.hpp"
#include "child_process.hpp"
#include "lcm_collector.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/status_t.hpp"
#include "simulated_device.hpp"

using namespace std::chrono_literals;
using maghead::test::binPath;
using maghead::test::ChildProcess;
using maghead::test::Collector;
using maghead::test::runToEnd;
using maghead::test::simulatedSensorRecord;
using maghead::test::TestDirectory;

namespace {

using maghead::test::kLcmUrl;

std::string writeConfig(const std::string& folder, const std::string& text) {
    const std::string path = folder + "/magheadd.yaml";
    std::ofstream(path) << text;
    return path;
}

// maghead-sim's byte stream for `scenario` (its options), as fast as it goes, in the test's folder.
std::string simulatedCapture(const TestDirectory& directory, const std::string& name,
                             std::vector<std::string> scenario) {
    const std::string capture = directory.path + "/" + name;
    scenario.insert(scenario.end(), {"--fast", "--out", capture});
    const auto sim = runToEnd(binPath("maghead-sim"), scenario);
    REQUIRE(sim.exit_code == 0);
    return capture;
}

// magheadd on `capture` as fast as it goes, as device 037003F8, with `record` the only one of its
// calibration file (directory/calibration.yaml).
maghead::test::RunResult replayWithRecord(const TestDirectory& directory, const std::string& capture,
                                          const maghead::settings::CalibrationRecord& record,
                                          const std::string& more_config = "") {
    const std::string calibration_file = directory.path + "/calibration.yaml";
    REQUIRE(maghead::settings::saveCalibration(calibration_file, record).empty());
    const std::string config =
        writeConfig(directory.path, "calibration:\n  file: " + calibration_file + "\n" + more_config);
    return runToEnd(binPath("magheadd"), {"-c", config, "--device", "file:" + capture, "--fast",
                                          "--device-id", "037003F8", "--lcm-url", kLcmUrl});
}

// A pseudo-terminal whose slave side stands for a device; we hold the master.
struct Pty {
    Pty() {
        master = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
        REQUIRE(master >= 0);
        REQUIRE(::grantpt(master) == 0);
        REQUIRE(::unlockpt(master) == 0);
        slave = ::ptsname(master);
    }
    ~Pty() { ::close(master); }
    std::size_t pendingBytes() const {
        char buffer[4096];
        std::size_t total = 0;
        for (ssize_t n; (n = ::read(master, buffer, sizeof buffer)) > 0;)
            total += static_cast<std::size_t>(n);
        return total;
    }
    int master = -1;
    std::string slave;
};

}  // namespace

TEST_CASE("each bad configuration names its key and exits 2 before the device is touched", "[magheadd]") {
    const TestDirectory directory("badconfig");
    const std::string& folder = directory.path;
    struct Case {
        std::string yaml;
        std::string expected;
    };
    const std::vector<Case> cases = {
        {"device:\n  baud: 12345\n", "magheadd.yaml:2: device.baud: must be one of"},
        {"device:\n  bauds: 115200\n", "magheadd.yaml:2: device.bauds: unknown key"},
        {"lcm:\n  publish_imu: often\n",
         "magheadd.yaml:2: lcm.publish_imu: expected true or false, got 'often'"},
        {"geomagnetic:\n  source: compass\n",
         "magheadd.yaml:2: geomagnetic.source: must be one of wmm, fixed"},
    };
    for (const auto& test_case : cases) {
        Pty device;  // were the daemon to open it, GoToConfig would arrive here
        const std::string config = writeConfig(folder, test_case.yaml);
        const auto result = runToEnd(binPath("magheadd"), {"-c", config, "--device", device.slave});
        INFO("config:\n" << test_case.yaml << "stderr: " << result.err);
        REQUIRE(result.exit_code == 2);
        CHECK(result.err.find(test_case.expected) != std::string::npos);
        CHECK(device.pendingBytes() == 0);
    }
    // The device string itself, from the file.
    const std::string config = writeConfig(folder, "device:\n  path: udp://1.2.3.4:5\n");
    const auto result = runToEnd(binPath("magheadd"), {"-c", config});
    CHECK(result.exit_code == 2);
    CHECK(result.err.find("magheadd.yaml: device.path: unknown transport in 'udp://1.2.3.4:5'") !=
          std::string::npos);
    std::filesystem::remove_all(folder);
}

TEST_CASE("the command line is checked too", "[magheadd]") {
    auto result = runToEnd(binPath("magheadd"), {"--no-such-option"});
    CHECK(result.exit_code == 2);
    CHECK(result.err.find("unknown option '--no-such-option'") != std::string::npos);
    result = runToEnd(binPath("magheadd"), {"--device", "tcp://nohost"});
    CHECK(result.exit_code == 2);
    CHECK(result.err.find("--device: expected tcp://HOST:PORT") != std::string::npos);
}

TEST_CASE("the shipped configuration passes --check-config with exit 0", "[magheadd]") {
    const auto result =
        runToEnd(binPath("magheadd"),
                 {"--check-config", "-c", std::string(MAGHEAD_SOURCE_DIR) + "/config/magheadd.yaml"});
    INFO(result.err);
    CHECK(result.exit_code == 0);
    CHECK(result.out.find("valid") != std::string::npos);
}

TEST_CASE("a real capture replays through the daemon as imu_sample_t messages", "[magheadd][replay]") {
    const TestDirectory directory("capture");
    const std::string& folder = directory.path;
    const std::string config = writeConfig(folder, "calibration:\n  file: " + folder + "/calibration.yaml\n");
    lcm::LCM lcm(kLcmUrl);
    REQUIRE(lcm.good());
    Collector<maghead::imu_sample_t> imu;
    lcm.subscribe("MAGHEAD_IMU", &Collector<maghead::imu_sample_t>::onMessage, &imu);

    const std::string capture = std::string(MAGHEAD_DATA_DIR) + "/xsens/einride-1/output.bin";
    // Paced by the device clock (about 1 s): a burst faster than that would overrun UDP buffers.
    ChildProcess daemon(binPath("magheadd"),
                        {"-c", config, "--device", "file:" + capture, "--lcm-url", kLcmUrl});
    std::optional<int> exit_code;
    for (int i = 0; i < 200 && !exit_code; ++i) {  // bounded: at most about 20 s
        lcm.handleTimeout(100);
        exit_code = daemon.waitExit(0ms);
    }
    while (lcm.handleTimeout(200) > 0) {
    }
    INFO(daemon.err());
    REQUIRE(exit_code == 0);             // the end of a capture is the end of the work
    REQUIRE(imu.messages.size() == 96);  // 100 frames, of which 4 carry only GNSS data
    // The first message as einride's own decoder saw it (output.golden).
    const auto& first = imu.messages.front();
    CHECK(first.packet_counter == 43398);
    CHECK(first.has_acc);
    CHECK(first.acc[0] == Approx(-0.017374228686094284).epsilon(1e-7));
    CHECK(first.acc[1] == Approx(-7.255744934082031).epsilon(1e-7));
    CHECK(first.gyr[2] == Approx(0.0017225710907950997).epsilon(1e-7));
    CHECK_FALSE(first.has_mag);  // this capture has no magnetometer output
    // Device time from SampleTimeFine: 100 Hz is 10 ms between samples.
    CHECK(imu.messages[1].device_time_us - first.device_time_us == 10'000);
    CHECK(imu.messages.back().packet_counter == 43398 + 99);
    // Every inertial sample was published, in order, one device period apart; the GNSS messages
    // between them take a packet counter value each but are no lost samples.
    for (std::size_t i = 1; i < imu.messages.size(); ++i) {
        INFO("message " << i);
        CHECK(imu.messages[i].device_time_us - imu.messages[i - 1].device_time_us == 10'000);
        CHECK(imu.messages[i].lost_samples == 0);
    }
    std::filesystem::remove_all(folder);
}

TEST_CASE("a file: capture names no device: --device-id finds its calibration record", "[magheadd][replay]") {
    const TestDirectory directory("device-id");
    const std::string capture =
        simulatedCapture(directory, "parked.bin", {"--scenario", "parked", "--hold", "5", "--seed", "5"});
    const std::string calibration_file = directory.path + "/calibration.yaml";
    maghead::settings::CalibrationRecord record = simulatedSensorRecord();
    REQUIRE(maghead::settings::saveCalibration(calibration_file, record).empty());
    const std::string config =
        writeConfig(directory.path, "calibration:\n  file: " + calibration_file + "\n");

    auto replay = [&](std::vector<std::string> extra) {
        std::vector<std::string> args{"-c",     config,      "--device", "file:" + capture,
                                      "--fast", "--lcm-url", kLcmUrl};
        args.insert(args.end(), extra.begin(), extra.end());
        return runToEnd(binPath("magheadd"), args);
    };
    const auto with_id = replay({"--device-id", "037003F8"});
    INFO(with_id.err);
    CHECK(with_id.exit_code == 0);
    CHECK_THAT(with_id.err,
               Catch::Contains("calibration for device 037003F8 loaded from " + calibration_file));
    const auto without_id = replay({});
    INFO(without_id.err);
    CHECK(without_id.exit_code == 0);
    CHECK_THAT(without_id.err, !Catch::Contains("loaded from"));
    CHECK_THAT(without_id.err,
               Catch::Contains("names no device: running uncalibrated (--device-id says which"));
    CHECK_THAT(without_id.err, !Catch::Contains("00000000"));
    for (const std::string bad : {"0", "xyz", "-1", "12345678901234567"}) {
        const auto refused = replay({"--device-id", bad});
        CHECK(refused.exit_code == 2);
        CHECK_THAT(refused.err, Catch::Contains("--device-id: " + (bad == "0" ? bad : "'" + bad + "'") +
                                                " is not a device id"));
    }
}

TEST_CASE("a --device that is a file or /dev/null is named for what it is, not as an unplugged port",
          "[magheadd]") {
    const TestDirectory directory("not-a-port");
    const std::string config =
        writeConfig(directory.path, "calibration:\n  file: " + directory.path + "/c.yaml\n");
    const std::string capture = directory.path + "/capture.bin";
    std::ofstream(capture) << "bytes";
    for (const auto& [device, words] :
         {std::pair{capture, capture +
                                 " is a regular file, not a serial port (a capture is read with --device "
                                 "file:" +
                                 capture + ")"},
          std::pair{std::string("/dev/null"),
                    std::string("/dev/null is no serial port that libserialport knows")},
          std::pair{directory.path + "/ttyUSB9", std::string("is the device plugged in?")}}) {
        ChildProcess daemon(binPath("magheadd"), {"-c", config, "--device", device, "--lcm-url", kLcmUrl});
        INFO(device);
        CHECK(daemon.waitForOutput(words, 5s));
        daemon.sendSignal(SIGTERM);
        CHECK(daemon.waitExit(5s) == 0);
        INFO(daemon.err());
    }
}

TEST_CASE("SIGTERM and SIGINT stop the daemon with exit 0", "[magheadd]") {
    for (const int signal_number : {SIGTERM, SIGINT}) {
        Pty device;  // a device that never answers: the daemon keeps retrying its setup
        const TestDirectory directory("signal");
        const std::string& folder = directory.path;
        const std::string config =
            writeConfig(folder, "calibration:\n  file: " + folder + "/calibration.yaml\n");
        ChildProcess daemon(binPath("magheadd"),
                            {"-c", config, "--device", device.slave, "--lcm-url", kLcmUrl});
        // It has started when it tries to talk to the device.
        std::size_t sent = 0;
        for (int i = 0; i < 100 && sent == 0; ++i) {
            std::this_thread::sleep_for(20ms);
            sent = device.pendingBytes();
        }
        REQUIRE(sent > 0);
        daemon.sendSignal(signal_number);
        const auto exit_code = daemon.waitExit(5s);
        INFO(daemon.err());
        CHECK(exit_code == 0);
        std::filesystem::remove_all(folder);
    }
}

TEST_CASE(
    "a configuration that is a directory, and a capture that is missing, a directory or not Xbus, "
    "end magheadd with an error",
    "[magheadd][files]") {
    const TestDirectory directory("badfiles");
    const auto as_config = runToEnd(binPath("magheadd"), {"--check-config", "-c", directory.path});
    CHECK(as_config.exit_code == 2);
    CHECK(as_config.err.find(directory.path + ": a directory, not a file") != std::string::npos);

    const std::string config =
        writeConfig(directory.path, "calibration:\n  file: " + directory.path + "/c.yaml\n");
    const std::string garbage = directory.path + "/garbage.bin";
    std::ofstream(garbage) << std::string(5000, 'x');
    for (const auto& [capture, words] :
         {std::pair{directory.path + "/missing.bin", std::string("no such file")},
          std::pair{directory.path, std::string("a directory, not a file")},
          std::pair{garbage, std::string("no Xbus frame in the capture")}}) {
        INFO(capture);
        const auto run = runToEnd(binPath("magheadd"), {"-c", config, "--device", "file:" + capture, "--fast",
                                                        "--lcm-url", kLcmUrl});
        INFO(run.err);
        CHECK(run.exit_code == 1);
        CHECK(run.err.find(words) != std::string::npos);
    }
}

TEST_CASE(
    "the car's iron with only the sensor's calibration: magheadd says once per episode that the heading is "
    "gyro-only",
    "[magheadd][replay]") {
    const TestDirectory directory("gyro-only");
    const std::string capture =
        simulatedCapture(directory, "car.bin", {"--scenario", "car-park", "--car-iron", "--seed", "1"});
    maghead::settings::CalibrationRecord record = simulatedSensorRecord();
    // A vehicle calibration made with the MTi upside down: not this car's mounting.
    record.vehicle.valid = true;
    record.vehicle.mounting = Eigen::Vector3d(1.0, 1.0, 1.0).asDiagonal();
    // Nor is the car's iron fitted to the drive's circles (which would end the gyro-only episode).
    const auto run =
        replayWithRecord(directory, capture, record, "vehicle_learning:\n  calibrate_from_turns: false\n");
    INFO(run.err);
    CHECK(run.exit_code == 0);
    CHECK_THAT(run.err, Catch::Contains("was made with mounting [1, 0, 0, 0, 1, 0, 0, 0, 1]") &&
                            Catch::Contains("no longer applies"));
    // Said once per episode: each warning after the heading was observed again (a GNSS course on
    // a straight stretch ends an episode), each naming a later start. How many episodes the
    // status thread sees depends on how fast the file is replayed, not what it says of each.
    const std::string said = "no magnetometer reading or GNSS course used since device time";
    const std::string again = "the heading is observed again";
    std::size_t at = run.err.find(said);
    REQUIRE(at != std::string::npos);
    double last_since_s = -1.0;
    while (at != std::string::npos) {
        const double since_s = std::stod(run.err.substr(at + said.size()));
        CHECK(since_s > last_since_s);
        last_since_s = since_s;
        const std::size_t next = run.err.find(said, at + 1);
        if (next != std::string::npos) CHECK(run.err.find(again, at) < next);
        at = next;
    }
    CHECK_THAT(run.err, Catch::Contains("the heading is from the gyro alone"));
}

TEST_CASE("a replayed drive keeps nothing it learnt: the calibration file is the live device's",
          "[magheadd][replay]") {
    const TestDirectory directory("learnt-replay");
    const std::string capture = simulatedCapture(
        directory, "drive.bin", {"--scenario", "vehicle", "--car-iron", "--seed", "34", "--mount-yaw", "2"});
    const auto run = replayWithRecord(directory, capture, simulatedSensorRecord());
    const std::string calibration_file = directory.path + "/calibration.yaml";
    INFO(run.err);
    CHECK(run.exit_code == 0);
    CHECK_THAT(run.err, Catch::Contains("calibration for device 037003F8 loaded"));
    CHECK_THAT(run.err, !Catch::Contains("kept in"));
    const auto after = maghead::settings::readCalibrationFile(calibration_file);
    REQUIRE(after.records.count(0x037003F8) == 1);
    CHECK_FALSE(after.records.at(0x037003F8).vehicle.valid);
    CHECK(after.records.at(0x037003F8).created_utc == simulatedSensorRecord().created_utc);
}
