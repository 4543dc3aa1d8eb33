// magheadd driven as a vehicle computer drives it: commands over LCM (the calibration by
// maghead-calibrate, a person's tool), SIGHUP, a serial-to-Ethernet bridge on tcp://, and
// --list-ports. Real processes, real LCM over UDP multicast inside test/netns-run's namespace.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "calibration_store.hpp"
#include "child_process.hpp"
#include "command_auth.hpp"
#include "command_key.hpp"
#include "lcm_collector.hpp"
#include "loopback_listener.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/command_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/status_t.hpp"
#include "readme_recipe.hpp"

using namespace std::chrono_literals;
using maghead::test::binPath;
using maghead::test::ChildProcess;
using maghead::test::Collector;
using maghead::test::TestDirectory;

namespace {

using maghead::test::kLcmUrl;
constexpr std::uint64_t kSimDeviceId = 0x037003F8;  // maghead-sim's device id

// maghead-sim on a pty (behind a symlink) and magheadd reading it with `yaml` as its config.
struct LiveDaemon {
    LiveDaemon(const TestDirectory& directory, std::vector<std::string> sim_args, const std::string& yaml,
               const std::vector<std::string>& daemon_args = {})
        : link(directory.path + "/mti"), config(directory.path + "/magheadd.yaml") {
        sim_args.insert(sim_args.end(), {"--pty", "--pty-link", link});
        sim = std::make_unique<ChildProcess>(binPath("maghead-sim"), sim_args);
        REQUIRE(maghead::test::waitForPath(link));
        std::ofstream(config) << yaml;
        std::vector<std::string> args{"-c", config, "--device", link, "--lcm-url", kLcmUrl};
        args.insert(args.end(), daemon_args.begin(), daemon_args.end());
        daemon = std::make_unique<ChildProcess>(binPath("magheadd"), args);
    }
    ~LiveDaemon() {
        daemon->sendSignal(SIGTERM);
        daemon->waitExit(5s);
    }
    std::string link, config;
    std::unique_ptr<ChildProcess> sim, daemon;
};

// What a daemon publishes on HEADING, CALIBRATION and STATUS, collected as it comes.
struct DaemonOutput {
    DaemonOutput() {
        lcm.subscribe("MAGHEAD_HEADING", &Collector<maghead::heading_t>::onMessage, &headings);
        lcm.subscribe("MAGHEAD_CALIBRATION", &Collector<maghead::calibration_t>::onMessage, &reports);
        lcm.subscribe("MAGHEAD_STATUS", &Collector<maghead::status_t>::onMessage, &statuses);
    }
    lcm::LCM lcm{kLcmUrl};
    Collector<maghead::heading_t> headings;
    Collector<maghead::calibration_t> reports;
    Collector<maghead::status_t> statuses;
};

// Handles LCM until `done()` holds or `timeout` passes; true if it held.
template <typename Predicate>
bool handleUntil(lcm::LCM& lcm, Predicate done, std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!done()) {
        if (std::chrono::steady_clock::now() >= until) return false;
        lcm.handleTimeout(20);
    }
    return true;
}

void sendCommand(lcm::LCM& lcm, std::int8_t command, const std::string& argument = {},
                 std::int64_t device_id = 0) {
    maghead::command_t message{};
    message.device_id = device_id;
    message.command = command;
    message.argument = argument;
    REQUIRE(lcm.publish("MAGHEAD_COMMAND", &message) == 0);
}

// A calibration of the emulated MTi (its hard iron, field and dip), saved as magheadd keeps it.
std::string saveSimCalibration(const std::string& path) {
    maghead::settings::CalibrationRecord record;
    record.device_id = kSimDeviceId;
    record.hard_iron = {0.36, -0.28, 0.52};
    record.field_intensity = 1.11;
    record.field_inclination_deg = 63.6;
    return maghead::settings::saveCalibration(path, record);
}

std::size_t occurrences(const std::string& text, const std::string& needle) {
    std::size_t count = 0;
    for (auto at = text.find(needle); at != std::string::npos; at = text.find(needle, at + 1)) ++count;
    return count;
}

// A pose as maghead-calibrate words it ("Z axis pointing up", "X axis points down") and as
// maghead-sim --follow takes it ("z up", "x down"); empty when the line names none.
std::string poseNamedIn(const std::string& line) {
    for (const char axis : {'X', 'Y', 'Z'})
        for (const std::string verb : {" axis pointing ", " axis points "})
            for (const std::string direction : {"up", "down"})
                if (line.find(std::string(1, axis) + verb + direction) != std::string::npos)
                    return std::string(1, static_cast<char>(axis - 'X' + 'x')) + " " + direction;
    return {};
}

std::vector<std::string> linesStartingWith(const std::string& text, const std::string& prefix) {
    std::vector<std::string> lines;
    std::istringstream in(text);
    for (std::string line; std::getline(in, line);)
        if (line.rfind(prefix, 0) == 0) lines.push_back(line.substr(prefix.size()));
    return lines;
}

// The emulated MTi as the person holding it: it lies with z up, takes each pose it is told (on
// its stdin, a FIFO) and says on stderr when it holds one. doAsTold() reads maghead-calibrate's
// words, tells the emulator, and checks every instruction against what the emulator holds. Paced
// by the instructions, not by the clock, so a slow machine only takes longer.
struct PersonWithDevice {
    PersonWithDevice(const TestDirectory& directory, const std::string& seed)
        : requests(directory.path + "/poses"), link(directory.path + "/mti") {
        REQUIRE(::mkfifo(requests.c_str(), 0600) == 0);
        to_person = ::open(requests.c_str(), O_RDWR);  // read-write: opening never waits
        REQUIRE(to_person >= 0);
        ChildProcess::Options options;
        options.stdin_path = requests;
        sim = std::make_unique<ChildProcess>(
            std::vector<std::string>{binPath("maghead-sim"), "--scenario", "calibration", "--follow",
                                     "--hold", "300", "--speed", "4", "--seed", seed, "--pty", "--pty-link",
                                     link},
            options);
        REQUIRE(maghead::test::waitForPath(link));
    }
    ~PersonWithDevice() { ::close(to_person); }

    struct Session {
        std::vector<std::string> told;      // poses the person was told to take, in order
        std::vector<std::string> measured;  // poses the daemon measured, in order
        std::vector<std::string> mismatches;
    };
    // Until maghead-calibrate exits or `timeout` passes.
    Session doAsTold(ChildProcess& calibrate, std::chrono::seconds timeout) {
        Session session;
        auto& [told, measured, mismatches] = session;
        std::size_t instructions_seen = 0;
        const auto deadline = std::chrono::steady_clock::now() + timeout;
        while (calibrate.running() && std::chrono::steady_clock::now() < deadline) {
            const std::vector<std::string> instructions = linesStartingWith(calibrate.out(), ">> ");
            const std::vector<std::string> holds = linesStartingWith(sim->err(), "maghead-sim: holding ");
            const std::string held = holds.empty() ? "" : holds.back().substr(0, holds.back().find(" from"));
            for (; instructions_seen < instructions.size(); ++instructions_seen) {
                const std::string& words = instructions[instructions_seen];
                const std::string pose = poseNamedIn(words);
                if (words.rfind("keep still: measuring with the ", 0) == 0) {
                    // Measuring: the pose it names is the one the device holds.
                    if (pose != held) mismatches.push_back("'" + words + "' while the device holds " + held);
                    if (measured.empty() || measured.back() != pose) measured.push_back(pose);
                } else if (!pose.empty() && (told.empty() || told.back() != pose)) {
                    // Asked for a pose: a new one, never one held and done before.
                    if (std::find(told.begin(), told.end(), pose) != told.end())
                        mismatches.push_back("'" + words + "': that pose was held before");
                    told.push_back(pose);
                    if (told.size() == 1 && pose == held) continue;  // already lying so: keep still
                    const std::string line = pose + "\n";
                    REQUIRE(::write(to_person, line.data(), line.size()) ==
                            static_cast<ssize_t>(line.size()));
                }
            }
            std::this_thread::sleep_for(50ms);
        }
        return session;
    }

    std::string requests, link;
    int to_person = -1;
    std::unique_ptr<ChildProcess> sim;
};

}  // namespace

TEST_CASE("maghead-calibrate runs the procedure on a live magheadd over LCM and the daemon saves when asked",
          "[magheadd][commands][calibration]") {
    const TestDirectory directory("lcm-calibration");
    const std::string configured = directory.path + "/configured.yaml",
                      config = directory.path + "/magheadd.yaml";
    PersonWithDevice person(directory, "3");
    std::ofstream(config) << "calibration:\n  file: " << configured
                          << "\n  save_on_success: false\n  procedure:\n    hold_s: 8\n";
    ChildProcess daemon(binPath("magheadd"), {"-c", config, "--device", person.link, "--lcm-url", kLcmUrl});
    ChildProcess calibrate(binPath("maghead-calibrate"),
                           {"--lcm-url", kLcmUrl, "--save", configured, "--timeout", "150"});
    const PersonWithDevice::Session session = person.doAsTold(calibrate, 170s);
    const auto exit_code = calibrate.waitExit(5s);
    INFO(calibrate.transcript());
    INFO(daemon.err());
    for (const std::string& m : session.mismatches) UNSCOPED_INFO(m);
    CHECK(session.mismatches.empty());
    REQUIRE(exit_code == 0);
    // It told the person which axis to point up, and the daemon answered the save with where it wrote.
    CHECK(calibrate.out().find("axis points up") != std::string::npos);
    CHECK(calibrate.out().find("calibration done") != std::string::npos);
    CHECK(calibrate.out().find("magheadd: calibration of device 037003F8 saved to " + configured) !=
          std::string::npos);
    const auto file = maghead::settings::readCalibrationFile(configured);
    REQUIRE(file.error.empty());
    REQUIRE(file.records.count(kSimDeviceId) == 1);
    const auto& record = file.records.at(kSimDeviceId);
    CHECK(record.hard_iron.norm() > 0.1);  // the emulated MTi has a hard iron of about 0.7 of the field
    CHECK(record.hard_iron_std.maxCoeff() < 0.01);
}

TEST_CASE("a person doing what maghead-calibrate says (the README's recipe) finishes on the first try",
          "[magheadd][commands][calibration]") {
    const TestDirectory directory("guided-calibration");
    PersonWithDevice person(directory, "11");
    const std::string config = directory.path + "/magheadd.yaml";
    const std::string configured = directory.path + "/calibration.yaml";
    std::ofstream(config) << "calibration:\n  file: " << configured
                          << "\n  save_on_success: false\n  procedure:\n    hold_s: 8\n";
    ChildProcess daemon(binPath("magheadd"), {"-c", config, "--device", person.link, "--lcm-url", kLcmUrl});
    // The README's recipe, as written, with a bound on its time.
    const auto recipe = maghead::test::readmeRecipe(MAGHEAD_SOURCE_DIR, "### Calibration");
    REQUIRE(recipe.size() == 1);
    std::vector<std::string> calibrate_argv = recipe.front().argv;
    REQUIRE(calibrate_argv.front() == binPath("maghead-calibrate"));
    calibrate_argv.insert(calibrate_argv.end(), {"--timeout", "150"});
    ChildProcess calibrate(calibrate_argv);

    const auto [told, measured, mismatches] = person.doAsTold(calibrate, 170s);
    const auto exit_code = calibrate.waitExit(5s);
    INFO(calibrate.transcript());
    INFO(person.sim->err());
    INFO(daemon.err());
    CHECK(mismatches.empty());
    for (const std::string& m : mismatches) UNSCOPED_INFO(m);
    REQUIRE(exit_code == 0);
    CHECK_THAT(calibrate.out(), Catch::Contains("calibration done"));
    // Three poses measured, each once, none asked for twice or interrupted: the first try.
    CHECK(measured.size() == 3);
    CHECK(std::set<std::string>(measured.begin(), measured.end()).size() == measured.size());
    CHECK(std::set<std::string>(told.begin(), told.end()).size() == told.size());
    for (const std::string& pose : told)
        CHECK(std::find(measured.begin(), measured.end(), pose) != measured.end());
    CHECK(calibrate.out().find("interrupted") == std::string::npos);
    const auto file = maghead::settings::readCalibrationFile(configured);
    REQUIRE(file.error.empty());
    REQUIRE(file.records.count(kSimDeviceId) == 1);
    CHECK(file.records.at(kSimDeviceId).hard_iron_std.maxCoeff() < 0.01);
    daemon.sendSignal(SIGTERM);
    CHECK(daemon.waitExit(5s) == 0);
}

TEST_CASE(
    "a calibration that fails, or is aborted, leaves magheadd publishing headings on the calibration in use",
    "[magheadd][commands][calibration]") {
    const TestDirectory directory("failed-calibration");
    const std::string calibration_file = directory.path + "/calibration.yaml";
    REQUIRE(saveSimCalibration(calibration_file).empty());
    // A drive: the vehicle never holds a pose, so the procedure started at once times out at 10 s.
    LiveDaemon live(directory, {"--scenario", "vehicle", "--seed", "6"},
                    "calibration:\n  file: " + calibration_file + "\n  procedure:\n    timeout_s: 10\n",
                    {"--calibrate"});
    DaemonOutput output;
    REQUIRE(output.lcm.good());
    // Plain references, not a structured binding: clang 14 does not let lambdas capture those.
    lcm::LCM& lcm = output.lcm;
    auto& headings = output.headings;
    auto& reports = output.reports;
    INFO(live.daemon->err());
    auto failed = [&] {
        return !reports.messages.empty() &&
               reports.messages.back().state == maghead::calibration_t::STATE_FAILED;
    };
    REQUIRE(handleUntil(lcm, failed, 20s));
    const std::size_t at_failure = headings.messages.size();
    REQUIRE(handleUntil(
        lcm, [&] { return headings.messages.size() > at_failure + 100; }, 5s));
    const maghead::heading_t& after = headings.messages.back();
    CHECK(after.stage == maghead::heading_t::STAGE_HEADING);
    CHECK(after.calibrated);
    CHECK(after.hard_iron[0] == Approx(0.36));

    // Started again and aborted: answered at once, and the heading goes on likewise.
    sendCommand(lcm, maghead::command_t::CMD_START_CALIBRATION);
    REQUIRE(handleUntil(
        lcm, [&] { return headings.messages.back().stage == maghead::heading_t::STAGE_CALIBRATING; }, 5s));
    sendCommand(lcm, maghead::command_t::CMD_ABORT_CALIBRATION);
    REQUIRE(handleUntil(
        lcm, [&] { return reports.messages.back().state == maghead::calibration_t::STATE_ABORTED; }, 5s));
    const std::size_t at_abort = headings.messages.size();
    REQUIRE(handleUntil(
        lcm,
        [&] {
            return headings.messages.size() > at_abort + 100 &&
                   headings.messages.back().stage == maghead::heading_t::STAGE_HEADING;
        },
        5s));
    CHECK(headings.messages.back().calibrated);
    // Nothing is running now: an abort says so.
    sendCommand(lcm, maghead::command_t::CMD_ABORT_CALIBRATION);
    REQUIRE(handleUntil(
        lcm, [&] { return reports.messages.back().message.find("nothing to abort") != std::string::npos; },
        5s));
}

TEST_CASE("malformed and hostile messages on COMMAND are dropped or refused, and the heading goes on",
          "[magheadd][commands][hostile]") {
    const TestDirectory directory("hostile");
    const std::string configured = directory.path + "/calibration.yaml";
    const std::string elsewhere = directory.path + "/elsewhere.yaml";
    std::ofstream(elsewhere) << "someone's configuration\n";
    LiveDaemon live(directory, {"--scenario", "parked", "--hold", "60", "--seed", "5"},
                    "calibration:\n  file: " + configured + "\n");
    DaemonOutput output;
    REQUIRE(output.lcm.good());
    // Plain references, not a structured binding: clang 14 does not let lambdas capture those.
    lcm::LCM& lcm = output.lcm;
    auto& headings = output.headings;
    auto& reports = output.reports;
    auto& statuses = output.statuses;
    INFO(live.daemon->err());
    REQUIRE(handleUntil(
        lcm, [&] { return headings.messages.size() > 10; }, 20s));

    // The 29 bytes that killed it: a valid command_t up to its string, whose length is 0, -2 or INT_MIN.
    maghead::command_t valid{};
    valid.command = maghead::command_t::CMD_RESET_FILTER;
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(valid.getEncodedSize()));
    REQUIRE(valid.encode(bytes.data(), 0, static_cast<int>(bytes.size())) > 0);
    bytes.resize(29);
    int malformed_sent = 0;
    for (const std::uint32_t length : {0u, 0xFFFFFFFEu, 0x80000000u}) {
        for (int i = 0; i < 4; ++i)
            bytes[25 + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(length >> (24 - 8 * i));
        REQUIRE(lcm.publish("MAGHEAD_COMMAND", bytes.data(), static_cast<unsigned>(bytes.size())) == 0);
        ++malformed_sent;
    }
    // Random bytes after a valid fingerprint (fixed seed), paced so that the socket keeps up.
    std::mt19937 random(19);
    for (int i = 0; i < 2000; ++i) {
        std::vector<std::uint8_t> noise(bytes.begin(), bytes.begin() + 8);
        const std::size_t extra = random() % 64;
        for (std::size_t k = 0; k < extra; ++k) noise.push_back(static_cast<std::uint8_t>(random()));
        if (noise.size() > 29 && noise.back() == 0) noise.back() = 1;  // never well-formed by chance
        REQUIRE(lcm.publish("MAGHEAD_COMMAND", noise.data(), static_cast<unsigned>(noise.size())) == 0);
        ++malformed_sent;
        if (i % 10 == 9) std::this_thread::sleep_for(5ms);
    }
    // Well-formed but refused: an unknown command, a save elsewhere, a procedure magheadd does not have.
    sendCommand(lcm, 99);
    sendCommand(lcm, maghead::command_t::CMD_SAVE_CALIBRATION, elsewhere);
    sendCommand(lcm, maghead::command_t::CMD_START_CALIBRATION, "poses");

    auto replied = [&](const std::string& words) {
        return std::any_of(
            reports.messages.begin(), reports.messages.end(),
            [&](const maghead::calibration_t& r) { return r.message.find(words) != std::string::npos; });
    };
    REQUIRE(handleUntil(
        lcm,
        [&] {
            return replied("unknown command") && replied("saves only to its configured") &&
                   replied("unknown procedure 'poses'");
        },
        10s));
    // Signals it has no use for are ignored, not the end of it.
    live.daemon->sendSignal(SIGUSR1);
    live.daemon->sendSignal(SIGPIPE);
    REQUIRE(live.daemon->waitForOutput("SIGUSR1: ignored", 10s));
    // The status counts what came, and the daemon is still estimating.
    handleUntil(
        lcm,
        [&] {
            return !statuses.messages.empty() && statuses.messages.back().commands_refused == 3 &&
                   statuses.messages.back().messages_malformed >= malformed_sent * 9 / 10;
        },
        10s);
    INFO(live.daemon->err());
    REQUIRE_FALSE(statuses.messages.empty());
    CHECK(statuses.messages.back().commands_refused == 3);
    CHECK(statuses.messages.back().messages_malformed >= malformed_sent * 9 / 10);
    CHECK(statuses.messages.back().messages_malformed <= malformed_sent);
    const std::size_t before = headings.messages.size();
    REQUIRE(handleUntil(
        lcm, [&] { return headings.messages.size() > before + 100; }, 10s));
    CHECK(headings.messages.back().stage != maghead::heading_t::STAGE_CALIBRATING);
    // Uncalibrated (the emulated MTi has a hard iron of 0.65 of the field): every message says so,
    // and the heading's std carries the calibration's uncertainty.
    CHECK_FALSE(headings.messages.back().calibrated);
    CHECK_FALSE(statuses.messages.back().calibrated);
    CHECK(statuses.messages.back().calibration_heading_std_deg > 10.0);
    CHECK(headings.messages.back().heading_std_deg >=
          statuses.messages.back().calibration_heading_std_deg * 0.9);
    // Nothing was written anywhere, and the log said so a bounded number of times.
    std::ifstream kept(elsewhere);
    CHECK(std::string(std::istreambuf_iterator<char>(kept), {}) == "someone's configuration\n");
    CHECK_FALSE(std::filesystem::exists(configured));
    CHECK(occurrences(live.daemon->err(), "malformed message") <= 2);
}

TEST_CASE(
    "SIGHUP and CMD_RELOAD_CONFIG reload the calibration file, and a broken one is reported and not used",
    "[magheadd][commands][reload]") {
    const TestDirectory directory("reload");
    const std::string calibration_file = directory.path + "/calibration.yaml";
    LiveDaemon live(directory, {"--scenario", "parked", "--hold", "60", "--seed", "4"},
                    "calibration:\n  file: " + calibration_file + "\n", {"--verbose"});
    DaemonOutput output;
    REQUIRE(output.lcm.good());
    // Plain references, not a structured binding: clang 14 does not let lambdas capture those.
    lcm::LCM& lcm = output.lcm;
    auto& headings = output.headings;
    auto& reports = output.reports;
    auto latest_heading_is = [&](bool calibrated) {
        return !headings.messages.empty() && headings.messages.back().calibrated == calibrated;
    };

    REQUIRE(handleUntil(
        lcm, [&] { return latest_heading_is(false); }, 20s));
    INFO(live.daemon->err());
    CHECK(live.daemon->err().find("no calibration for device 037003F8") != std::string::npos);
    // Commands come through the kernel filter that keeps the daemon's own messages away from it.
    CHECK(live.daemon->err().find("filtered in the kernel: only MAGHEAD_COMMAND reaches magheadd") !=
          std::string::npos);

    // A calibration for this device appears in the file: SIGHUP applies it.
    REQUIRE(saveSimCalibration(calibration_file).empty());
    live.daemon->sendSignal(SIGHUP);
    REQUIRE(live.daemon->waitForOutput("calibration for device 037003F8 loaded", 10s));
    REQUIRE(handleUntil(
        lcm, [&] { return latest_heading_is(true); }, 10s));

    // The file is broken: CMD_RELOAD_CONFIG reports it and the calibration in use stays.
    std::ofstream(calibration_file) << "format: magheadd-calibration-1\ndevices: [not, a, mapping\n";
    sendCommand(lcm, maghead::command_t::CMD_RELOAD_CONFIG);
    REQUIRE(live.daemon->waitForOutput("keeping the calibration in use", 10s));
    const std::size_t before = headings.messages.size();
    REQUIRE(handleUntil(
        lcm, [&] { return headings.messages.size() > before + 50; }, 10s));
    CHECK(std::all_of(headings.messages.begin() + static_cast<std::ptrdiff_t>(before),
                      headings.messages.end(),
                      [](const maghead::heading_t& heading) { return heading.calibrated; }));
    // A broken file is never overwritten by a reload.
    std::ifstream broken(calibration_file);
    CHECK(std::string(std::istreambuf_iterator<char>(broken), {}).find("not, a, mapping") !=
          std::string::npos);

    // Nothing was calibrated in this run: CMD_SAVE_CALIBRATION says so on CALIBRATION and writes nothing.
    sendCommand(lcm, maghead::command_t::CMD_SAVE_CALIBRATION);
    REQUIRE(handleUntil(
        lcm, [&] { return !reports.messages.empty(); }, 10s));
    CHECK(reports.messages.back().message.find("nothing to save") != std::string::npos);
    CHECK(reports.messages.back().state == maghead::calibration_t::STATE_IDLE);
    CHECK(reports.messages.back().device_id == static_cast<std::int64_t>(kSimDeviceId));
    std::ifstream still_broken(calibration_file);
    CHECK(std::string(std::istreambuf_iterator<char>(still_broken), {}).find("not, a, mapping") !=
          std::string::npos);

    // A command for another device is ignored; one for this device (or any) is obeyed.
    sendCommand(lcm, maghead::command_t::CMD_RESET_FILTER, {}, 0x01234567);
    sendCommand(lcm, maghead::command_t::CMD_RESET_FILTER, {}, static_cast<std::int64_t>(kSimDeviceId));
    REQUIRE(live.daemon->waitForOutput("heading filter reset", 10s));
    lcm.handleTimeout(500);
    CHECK(occurrences(live.daemon->err(), "heading filter reset") == 1);
}

namespace {

// A key file as a user makes one (the README's recipe: 32 random bytes in hex, readable by its owner).
std::string writeKeyFile(const std::string& path, const std::string& hex) {
    std::ofstream(path) << hex << "\n";
    std::filesystem::permissions(path,
                                 std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
    return path;
}

std::int64_t unixNowUs() {
    return std::chrono::duration_cast<std::chrono::microseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
}

}  // namespace

TEST_CASE(
    "with lcm.command_key_file magheadd takes only commands signed with the key, fresh and not replayed",
    "[magheadd][commands][hostile]") {
    const TestDirectory directory("signed-commands");
    const std::string key_hex = "00112233445566778899aabbccddeeff0123456789abcdef0123456789abcdef";
    const std::string key_file = writeKeyFile(directory.path + "/command.key", key_hex);
    const std::string wrong_key_hex = "ffeeddccbbaa99887766554433221100ffeeddccbbaa99887766554433221100";
    const std::string wrong_key_file = writeKeyFile(directory.path + "/wrong.key", wrong_key_hex);
    const std::vector<std::uint8_t> key = *maghead::wire::parseCommandKey(key_hex);
    const std::vector<std::uint8_t> wrong_key = *maghead::wire::parseCommandKey(wrong_key_hex);
    // Commands from any host, as on a vehicle network: the key is then what keeps others out.
    LiveDaemon live(directory, {"--scenario", "parked", "--hold", "60", "--seed", "5"},
                    "calibration:\n  file: " + directory.path +
                        "/calibration.yaml\n  save_on_success: false\n"
                        "lcm:\n  commands_from: any\n  command_key_file: " +
                        key_file + "\n  command_max_age_s: 10\n");
    DaemonOutput output;
    REQUIRE(output.lcm.good());
    // Plain references, not a structured binding: clang 14 does not let lambdas capture those.
    lcm::LCM& lcm = output.lcm;
    auto& headings = output.headings;
    auto& reports = output.reports;
    auto& statuses = output.statuses;
    INFO(live.daemon->err());
    REQUIRE(handleUntil(
        lcm, [&] { return headings.messages.size() > 10; }, 20s));

    std::int64_t last_utime = unixNowUs();
    auto command = [&](std::int8_t kind, const std::vector<std::uint8_t>* signing_key,
                       std::int64_t age_us = 0) {
        maghead::command_t message{};
        last_utime = std::max(last_utime + 1, unixNowUs());
        message.utime = last_utime - age_us;
        message.command = kind;
        if (signing_key) maghead::wire::signCommand(message, "MAGHEAD_COMMAND", *signing_key);
        REQUIRE(lcm.publish("MAGHEAD_COMMAND", &message) == 0);
        return message;
    };
    // The answer that names a command's utime: refused, with the reason.
    auto refusalOf = [&](const maghead::command_t& sent) -> std::optional<std::string> {
        for (const auto& r : reports.messages)
            if (r.refused_command_utime == sent.utime) return r.message;
        return std::nullopt;
    };
    auto awaitRefusal = [&](const maghead::command_t& sent) {
        handleUntil(
            lcm, [&] { return refusalOf(sent).has_value(); }, 5s);
        return refusalOf(sent).value_or("(no refusal)");
    };
    const auto calibrating = [&] {
        return std::any_of(reports.messages.begin(), reports.messages.end(),
                           [](const maghead::calibration_t& r) {
                               return r.state == maghead::calibration_t::STATE_WAIT_STATIC ||
                                      r.state == maghead::calibration_t::STATE_HOLDING;
                           });
    };

    CHECK_THAT(awaitRefusal(command(maghead::command_t::CMD_START_CALIBRATION, nullptr)),
               Catch::Contains("unsigned"));
    CHECK_THAT(awaitRefusal(command(maghead::command_t::CMD_START_CALIBRATION, &wrong_key)),
               Catch::Contains("MAC does not match"));
    CHECK_THAT(awaitRefusal(command(maghead::command_t::CMD_START_CALIBRATION, &key, 60'000'000)),
               Catch::Contains("too far from magheadd's clock"));
    // A command signed for another daemon's channel is refused here.
    maghead::command_t other_channel{};
    other_channel.utime = last_utime = last_utime + 1;
    other_channel.command = maghead::command_t::CMD_START_CALIBRATION;
    maghead::wire::signCommand(other_channel, "CAR2_COMMAND", key);
    REQUIRE(lcm.publish("MAGHEAD_COMMAND", &other_channel) == 0);
    CHECK_THAT(awaitRefusal(other_channel), Catch::Contains("MAC does not match"));
    CHECK_FALSE(calibrating());

    // Signed and fresh: taken. The same bytes again (a recording of it) are a replay.
    const maghead::command_t start = command(maghead::command_t::CMD_START_CALIBRATION, &key);
    REQUIRE(handleUntil(lcm, calibrating, 5s));
    CHECK_FALSE(refusalOf(start).has_value());
    REQUIRE(lcm.publish("MAGHEAD_COMMAND", &start) == 0);
    CHECK_THAT(awaitRefusal(start), Catch::Contains("replay"));

    // maghead-calibrate signs with --key-file; with another key it is told why it was refused.
    const auto refused =
        maghead::test::runToEnd(binPath("maghead-calibrate"),
                                {"--lcm-url", kLcmUrl, "--key-file", wrong_key_file, "--timeout", "20"}, 30s);
    INFO(refused.out << refused.err);
    CHECK(refused.exit_code == 1);
    CHECK_THAT(refused.out, Catch::Contains("magheadd refused: command 1 refused: its MAC does not match"));
    const std::size_t reports_before = reports.messages.size();
    command(maghead::command_t::CMD_ABORT_CALIBRATION, &key);
    REQUIRE(handleUntil(
        lcm,
        [&] {
            return std::any_of(reports.messages.begin() + static_cast<std::ptrdiff_t>(reports_before),
                               reports.messages.end(), [](const maghead::calibration_t& r) {
                                   return r.state == maghead::calibration_t::STATE_ABORTED;
                               });
        },
        5s));
    // Every refusal was counted (5 here, 5 from maghead-calibrate's retries at most), and the
    // heading never stopped.
    REQUIRE(handleUntil(
        lcm, [&] { return !statuses.messages.empty() && statuses.messages.back().commands_refused >= 6; },
        5s));
    CHECK(statuses.messages.back().commands_refused <= 10);
    const std::size_t headings_before = headings.messages.size();
    CHECK(handleUntil(
        lcm, [&] { return headings.messages.size() > headings_before + 50; }, 5s));
}

TEST_CASE("the README's recipe for a command key makes a private key that magheadd takes",
          "[magheadd][commands]") {
    const auto recipe = maghead::test::readmeRecipe(MAGHEAD_SOURCE_DIR, "### LCM channels");
    REQUIRE_FALSE(recipe.empty());
    std::string line = recipe.front().line;
    const std::string target = "/etc/magheadd/command.key";
    REQUIRE(line.find(target) != std::string::npos);
    const TestDirectory directory("key-recipe");
    const std::string key_file = directory.path + "/command.key";
    line.replace(line.find(target), target.size(), key_file);
    const auto made = maghead::test::runToEnd("/bin/sh", {"-c", line});
    INFO(line << "\n" << made.err);
    REQUIRE(made.exit_code == 0);
    const maghead::settings::CommandKeyFile key = maghead::settings::loadCommandKey(key_file);
    CHECK(key.error.empty());
    CHECK(key.key.size() == 32);
    // Two runs of it give two keys (it is random, not a constant).
    const std::string second = directory.path + "/second.key";
    std::string again = recipe.front().line;
    again.replace(again.find(target), target.size(), second);
    REQUIRE(maghead::test::runToEnd("/bin/sh", {"-c", again}).exit_code == 0);
    CHECK(maghead::settings::loadCommandKey(second).key != key.key);
}

TEST_CASE("a wrong lcm.command_key_file is named before the device is opened", "[magheadd][commands]") {
    const TestDirectory directory("bad-key");
    const std::string config = directory.path + "/magheadd.yaml";
    const std::string world_readable = directory.path + "/open.key";
    std::ofstream(world_readable) << "00112233445566778899aabbccddeeff\n";
    std::filesystem::permissions(world_readable, std::filesystem::perms::owner_read |
                                                     std::filesystem::perms::owner_write |
                                                     std::filesystem::perms::others_read);
    const std::string short_key = writeKeyFile(directory.path + "/short.key", "0011223344");
    struct Case {
        std::string lcm_section, expected;
    };
    const std::vector<Case> cases{
        {"  commands_from: any\n", "lcm.commands_from: 'any' needs lcm.command_key_file"},
        {"  command_key_file: " + world_readable + "\n", "readable by every user"},
        {"  command_key_file: " + short_key + "\n", "not a key: expected at least 32 hexadecimal digits"},
        {"  command_key_file: " + directory.path + "\n", "a directory, not a file"},
        {"  command_key_file: " + directory.path + "/missing.key\n", "no such file"},
    };
    for (const Case& c : cases) {
        std::ofstream(config) << "lcm:\n" << c.lcm_section;
        const auto result = maghead::test::runToEnd(
            binPath("magheadd"), {"-c", config, "--device", "/dev/null", "--check-config"});
        INFO(c.lcm_section << result.err);
        CHECK(result.exit_code == 2);
        CHECK_THAT(result.err, Catch::Contains(c.expected));
    }
}

TEST_CASE("a command is answered while the device is unplugged", "[magheadd][commands]") {
    const TestDirectory directory("unplugged-command");
    LiveDaemon live(directory,
                    {"--scenario", "parked", "--hold", "8", "--unplug-at", "2", "--unplug-for", "30"},
                    "calibration:\n  file: " + directory.path + "/calibration.yaml\n");
    lcm::LCM lcm(kLcmUrl);
    REQUIRE(lcm.good());
    Collector<maghead::calibration_t> reports;
    lcm.subscribe("MAGHEAD_CALIBRATION", &Collector<maghead::calibration_t>::onMessage, &reports);
    INFO(live.daemon->err());
    REQUIRE(live.daemon->waitForOutput("cannot open", 15s));  // the device is gone: no sample comes
    sendCommand(lcm, maghead::command_t::CMD_SAVE_CALIBRATION);
    REQUIRE(handleUntil(
        lcm, [&] { return !reports.messages.empty(); }, 5s));
    CHECK(reports.messages.back().message.find("nothing to save") != std::string::npos);
}

TEST_CASE("a serial-to-Ethernet bridge on tcp:// is read like the port, and reconnected when it drops",
          "[magheadd][tcp]") {
    const std::string capture = std::string(MAGHEAD_DATA_DIR) + "/xsens/einride-1/output.bin";
    std::ifstream in(capture, std::ios::binary);
    const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    REQUIRE(bytes.size() > 10000);

    // The bridge: a loopback listener that sends the capture on each of two connections, paced
    // (about 1 s each, as the device would), then hangs up.
    maghead::test::LoopbackListener bridge_listener(2);
    REQUIRE(bridge_listener.fd >= 0);
    const int listener = bridge_listener.fd;
    const int port = bridge_listener.port;
    std::atomic<int> connections{0};
    std::thread bridge([&] {
        for (int round = 0; round < 2; ++round) {
            timeval wait{10, 0};  // bounded: a daemon that never connects ends the test, not hangs it
            ::setsockopt(listener, SOL_SOCKET, SO_RCVTIMEO, &wait, sizeof wait);
            const int connection = ::accept(listener, nullptr, nullptr);
            if (connection < 0) return;
            ++connections;
            for (std::size_t at = 0; at < bytes.size(); at += 256) {
                const std::size_t n = std::min<std::size_t>(256, bytes.size() - at);
                if (::send(connection, bytes.data() + at, n, MSG_NOSIGNAL) != static_cast<ssize_t>(n)) break;
                std::this_thread::sleep_for(15ms);
            }
            ::close(connection);
        }
    });

    const TestDirectory directory("tcp");
    const std::string config = directory.path + "/magheadd.yaml";
    // A capture cannot answer the setup: the bridge is receive-only here.
    std::ofstream(config) << "device:\n  read_only: true\n  reconnect_min_s: 0.1\n"
                          << "calibration:\n  file: " << directory.path << "/calibration.yaml\n";
    lcm::LCM lcm(kLcmUrl);
    REQUIRE(lcm.good());
    Collector<maghead::imu_sample_t> imu;
    Collector<maghead::status_t> statuses;
    lcm.subscribe("MAGHEAD_IMU", &Collector<maghead::imu_sample_t>::onMessage, &imu);
    lcm.subscribe("MAGHEAD_STATUS", &Collector<maghead::status_t>::onMessage, &statuses);
    ChildProcess daemon(
        binPath("magheadd"),
        {"-c", config, "--device", "tcp://127.0.0.1:" + std::to_string(port), "--lcm-url", kLcmUrl});
    // 96 of the capture's 100 frames carry inertial data (4 only GNSS), on each connection.
    handleUntil(
        lcm, [&] { return imu.messages.size() >= 192; }, 20s);
    bridge.join();
    bridge_listener.close();
    handleUntil(
        lcm, [&] { return !statuses.messages.empty() && statuses.messages.back().reconnects >= 1; }, 5s);
    daemon.sendSignal(SIGTERM);
    INFO(daemon.err());
    CHECK(daemon.waitExit(5s) == 0);
    CHECK(connections == 2);
    CHECK(imu.messages.size() == 192);
    REQUIRE_FALSE(imu.messages.empty());
    // The same first sample on both connections: the stream is read from its first frame each time.
    CHECK(imu.messages.front().packet_counter == imu.messages[96].packet_counter);
    CHECK(imu.messages.front().acc[2] == imu.messages[96].acc[2]);
    REQUIRE_FALSE(statuses.messages.empty());
    CHECK(statuses.messages.back().reconnects >= 1);
    CHECK(statuses.messages.back().checksum_errors == 0);
}

TEST_CASE("magheadd --list-ports lists the serial ports that exist and exits 0", "[magheadd]") {
    const auto result = maghead::test::runToEnd(binPath("magheadd"), {"--list-ports"});
    INFO(result.out << result.err);
    REQUIRE(result.exit_code == 0);
    std::istringstream lines(result.out);
    std::size_t listed = 0;
    for (std::string line; std::getline(lines, line);) {
        if (line == "no serial ports found") continue;
        const std::string path = line.substr(0, line.find_first_of(" \t"));
        INFO(line);
        CHECK(path.rfind("/dev/", 0) == 0);
        CHECK(std::filesystem::exists(path));
        ++listed;
    }
    CHECK((listed > 0 || result.out == "no serial ports found\n"));
}
