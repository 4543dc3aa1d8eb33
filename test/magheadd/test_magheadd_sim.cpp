// magheadd end to end: maghead-sim is the MTi on a pty, magheadd configures and reads it, and this
// test is the LCM subscriber. Real processes, real LCM over UDP multicast inside the private
// network namespace of test/netns-run.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <numbers>
#include <sstream>
#include <thread>
#include <vector>

#include "calibration_store.hpp"
#include "child_process.hpp"
#include "lcm_collector.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/status_t.hpp"
#include "readme_recipe.hpp"
#include "simulated_device.hpp"
#include "truth_table.hpp"

using namespace std::chrono_literals;
using maghead::test::binPath;
using maghead::test::ChildProcess;
using maghead::test::TestDirectory;

namespace {

#if defined(__has_feature)
#if __has_feature(thread_sanitizer)
constexpr bool kThreadSanitizer = true;
#else
constexpr bool kThreadSanitizer = false;
#endif
#else
constexpr bool kThreadSanitizer = false;
#endif

using maghead::test::kLcmUrl;

struct Received {
    std::vector<maghead::heading_t> headings;
    std::vector<maghead::status_t> statuses;
    void onHeading(const lcm::ReceiveBuffer*, const std::string&, const maghead::heading_t* msg) {
        headings.push_back(*msg);
    }
    void onStatus(const lcm::ReceiveBuffer*, const std::string&, const maghead::status_t* msg) {
        statuses.push_back(*msg);
    }
};

// The truth heading by device time (us), from maghead-sim --truth.
std::map<std::int64_t, double> readTruth(const std::string& path) {
    const auto loaded = maghead::tools::loadCsvColumns(path, {"device_time_us", "heading_deg"});
    INFO(loaded.error);
    REQUIRE(loaded.table);
    const std::vector<double>* device_time_us = loaded.table->number("device_time_us");
    const std::vector<double>* heading_deg = loaded.table->number("heading_deg");
    REQUIRE(device_time_us);
    REQUIRE(heading_deg);
    std::map<std::int64_t, double> truth;
    for (std::size_t i = 0; i < loaded.table->rows; ++i)
        truth[std::llround((*device_time_us)[i])] = (*heading_deg)[i];
    return truth;
}

double angleDifferenceDeg(double a, double b) {
    return std::remainder(a - b, 360.0);
}

// One run: simulator on a pty with `sim_args`, magheadd on it with `daemon_yaml`, collected until
// the simulator's scenario ends (bounded by `limit`); its calibration file is `calibration_file`,
// or a new one of its own.
struct Run {
    Received received;
    std::string daemon_log;
    std::string sim_log;
    std::optional<int> daemon_exit;
};

Run runChain(const std::vector<std::string>& sim_args, const std::string& daemon_yaml,
             const std::vector<std::string>& daemon_args = {}, std::chrono::seconds limit = 60s,
             const std::string& calibration_file = {}) {
    Run run;
    const TestDirectory directory("chain");
    const std::string link = directory.path + "/mti";
    std::vector<std::string> args = sim_args;
    args.insert(args.end(), {"--pty", "--pty-link", link});
    ChildProcess sim(binPath("maghead-sim"), args);
    REQUIRE(maghead::test::waitForPath(link));

    const std::string config = directory.path + "/magheadd.yaml";
    std::ofstream(config) << "calibration:\n  file: "
                          << (calibration_file.empty() ? directory.path + "/calibration.yaml"
                                                       : calibration_file)
                          << "\n"
                          << daemon_yaml;
    lcm::LCM lcm(kLcmUrl);
    REQUIRE(lcm.good());
    lcm.subscribe("MAGHEAD_HEADING", &Received::onHeading, &run.received);
    lcm.subscribe("MAGHEAD_STATUS", &Received::onStatus, &run.received);
    std::vector<std::string> command{"-c", config, "--device", link, "--lcm-url", kLcmUrl};
    command.insert(command.end(), daemon_args.begin(), daemon_args.end());
    ChildProcess daemon(binPath("magheadd"), command);

    const auto until = std::chrono::steady_clock::now() + limit;
    while (sim.running() && std::chrono::steady_clock::now() < until) lcm.handleTimeout(50);
    // One more status after the end of the stream.
    for (int i = 0; i < 30; ++i) lcm.handleTimeout(50);
    daemon.sendSignal(SIGTERM);
    run.daemon_exit = daemon.waitExit(5s);
    run.daemon_log = daemon.err();
    run.sim_log = sim.err();
    return run;
}

}  // namespace

TEST_CASE("magheadd calibrates on the emulated MTi and its heading matches the truth", "[magheadd][sim]") {
    const std::vector<std::string> scenario{"--scenario", "vehicle", "--with-calibration", "--hold", "45",
                                            "--seed",     "2"};
    const TestDirectory directory("truth");
    const std::string& folder = directory.path;
    const std::string truth_path = folder + "/truth.csv";
    // Same seed, same drive: the truth of the run below, written ahead of it.
    std::vector<std::string> truth_args = scenario;
    truth_args.insert(truth_args.end(), {"--fast", "--out", "/dev/null", "--truth", truth_path});
    REQUIRE(maghead::test::runToEnd(binPath("maghead-sim"), truth_args).exit_code == 0);
    const auto truth = readTruth(truth_path);
    REQUIRE(truth.size() > 50'000);

    std::vector<std::string> sim_args = scenario;
    // Ten times real time: 1000 frames/s through a pty buffer of a few kilobytes.
    sim_args.insert(sim_args.end(), {"--speed", "10"});
    const Run run =
        runChain(sim_args, "geomagnetic:\n  decimal_year: 2026.0\nestimator:\n  heading_decimation: 5\n",
                 {"--calibrate"}, 120s);
    INFO(run.daemon_log);
    CHECK(run.daemon_exit == 0);
    CHECK(run.daemon_log.find("calibration of device 037003F8 saved") != std::string::npos);

    // The configured rate: every 5th of 100 Hz.
    std::size_t in_heading_stage = 0;
    double sum_sq = 0.0, max_error = 0.0;
    for (const auto& heading : run.received.headings) {
        if (heading.stage != maghead::heading_t::STAGE_HEADING) continue;
        const auto found = truth.find(heading.device_time_us);
        REQUIRE(found != truth.end());
        const double error = angleDifferenceDeg(heading.heading_true_deg, found->second);
        sum_sq += error * error;
        max_error = std::max(max_error, std::abs(error));
        ++in_heading_stage;
        CHECK(heading.calibrated);
    }
    const double rmse = std::sqrt(sum_sq / static_cast<double>(std::max<std::size_t>(1, in_heading_stage)));
    INFO("headings " << run.received.headings.size() << ", in the heading stage " << in_heading_stage
                     << ", rmse " << rmse << " deg, max " << max_error << " deg");
    CHECK(static_cast<double>(run.received.headings.size()) ==
          Approx(static_cast<double>(truth.size()) / 5.0).epsilon(0.02));
    CHECK(in_heading_stage > 8'000);
    // The estimator's figures on this drive (issue: RMSE 0.5 deg, max 2 deg; these include the
    // stretches near the power lines).
    CHECK(rmse < 0.5);
    CHECK(max_error < 2.5);
    REQUIRE_FALSE(run.received.statuses.empty());
    // The emulator drops what a full pty cannot take, as a UART would: on a loaded machine a few
    // frames go, and each is counted. The estimator never falls behind.
    CHECK(run.received.statuses.back().lost_samples < static_cast<std::int64_t>(truth.size() / 200));
    CHECK(run.received.statuses.back().queue_overruns == 0);
    std::filesystem::remove_all(folder);
}

TEST_CASE("a device that keeps streaming during GoToConfig is configured all the same", "[magheadd][sim]") {
    const Run run = runChain(
        {"--scenario", "parked", "--hold", "6", "--stream-during-config", "1.5", "--speed", "4"}, "");
    INFO(run.daemon_log);
    CHECK(run.daemon_exit == 0);
    CHECK(run.daemon_log.find("measuring") != std::string::npos);
    CHECK(run.received.headings.size() > 500);
}

TEST_CASE("a device that refuses the output configuration is reported and retried", "[magheadd][sim]") {
    const Run run = runChain({"--scenario", "parked", "--hold", "4", "--refuse-config", "--speed", "2"}, "");
    INFO(run.daemon_log);
    CHECK(run.daemon_exit == 0);
    CHECK(run.daemon_log.find("device rejected the output configuration") != std::string::npos);
    CHECK(run.received.headings.empty());
    REQUIRE_FALSE(run.received.statuses.empty());
    CHECK(run.received.statuses.front().link_state != maghead::status_t::LINK_MEASURING);
}

TEST_CASE("an unplugged device is reopened, set up again and counted", "[magheadd][sim]") {
    const Run run = runChain({"--scenario", "parked", "--hold", "8", "--unplug-at", "6", "--unplug-for", "2"},
                             "device:\n  reconnect_min_s: 0.1\n  reconnect_max_s: 0.5\n", {}, 40s);
    INFO(run.daemon_log << run.sim_log);
    CHECK(run.daemon_exit == 0);
    REQUIRE_FALSE(run.received.statuses.empty());
    CHECK(run.received.statuses.back().reconnects >= 1);
    // Headings before and after the unplug. The device restarts its clock when plugged in again;
    // the sample time stays monotonic and goes on by the outage's real length (2 s unplugged, and
    // the reconnect), so the filters see the gap as it was.
    std::size_t after_replug = 0;
    std::int64_t longest_step_us = 0;
    bool monotonic = true;
    for (std::size_t i = 1; i < run.received.headings.size(); ++i) {
        const std::int64_t step =
            run.received.headings[i].device_time_us - run.received.headings[i - 1].device_time_us;
        monotonic = monotonic && step > 0;
        if (step > longest_step_us) {
            longest_step_us = step;
            after_replug = i;
        }
    }
    CHECK(monotonic);
    CHECK(longest_step_us > 1'500'000);
    CHECK(longest_step_us < 10'000'000);
    CHECK(after_replug > 100);
    CHECK(run.received.headings.size() - after_replug > 100);
}

TEST_CASE("bit flips on the line cost only the corrupted frames", "[magheadd][sim]") {
    const Run run = runChain({"--scenario", "parked", "--hold", "6", "--flip-rate", "2e-4", "--speed", "4"},
                             "estimator:\n  heading_decimation: 1\n");
    INFO(run.daemon_log << run.sim_log);
    CHECK(run.daemon_exit == 0);
    REQUIRE_FALSE(run.received.statuses.empty());
    const auto& status = run.received.statuses.back();
    // The simulator says how many packets it sent and bits it flipped.
    const auto packets_at = run.sim_log.find(" packets");
    const auto flipped_at = run.sim_log.find(" bits flipped");
    REQUIRE(packets_at != std::string::npos);
    REQUIRE(flipped_at != std::string::npos);
    const long packets = std::stol(run.sim_log.substr(run.sim_log.rfind(' ', packets_at - 1) + 1));
    const long flipped = std::stol(run.sim_log.substr(run.sim_log.rfind(' ', flipped_at - 1) + 1));
    INFO("packets " << packets << ", bits flipped " << flipped << ", frames " << status.frames
                    << ", checksum errors " << status.checksum_errors << ", lost " << status.lost_samples);
    CHECK(flipped > 10);
    CHECK(status.checksum_errors > 0);
    // Each flip spoils at most one frame (and costs at most the frame behind it, whose preamble
    // may hide in the damaged one): everything else arrives.
    CHECK(status.lost_samples <= 2 * flipped);
    CHECK(status.frames >= packets - 2 * flipped);
    CHECK(status.frames + status.lost_samples >= packets - 10);
}

TEST_CASE("the README's record-and-replay recipe, run as written, gives the live run's headings",
          "[magheadd][sim][replay]") {
    // Record with lcm-logger, replay into a second magheadd, then lcm-logplayer: the commands as
    // README.md writes them, run in a folder of their own, beside a live magheadd that uses the
    // shipped configuration as the recipe says.
    const auto recipe = maghead::test::readmeRecipe(MAGHEAD_SOURCE_DIR, "### Record and replay");
    REQUIRE(recipe.size() == 3);
    const auto& record = recipe[0];
    const auto& replay_daemon = recipe[1];
    const auto& play = recipe[2];
    REQUIRE(record.argv.front() == "/usr/bin/lcm-logger");
    REQUIRE(replay_daemon.argv.front() == binPath("magheadd"));
    REQUIRE(replay_daemon.background);
    REQUIRE(play.argv.front() == "/usr/bin/lcm-logplayer");
    const std::string shipped = std::string(MAGHEAD_SOURCE_DIR) + "/config/magheadd.yaml";
    CHECK(std::find(replay_daemon.argv.begin(), replay_daemon.argv.end(), shipped) !=
          replay_daemon.argv.end());

    const TestDirectory directory("lcmlog");
    const std::string& folder = directory.path;
    ChildProcess::Options in_folder;
    in_folder.cwd = folder;
    ChildProcess logger(record.argv, in_folder);
    std::this_thread::sleep_for(300ms);
    Run live;
    {
        const std::string link = folder + "/mti";
        ChildProcess sim(binPath("maghead-sim"), {"--scenario", "parked", "--hold", "5", "--speed", "2",
                                                  "--pty", "--pty-link", link});
        REQUIRE(maghead::test::waitForPath(link));
        lcm::LCM lcm(kLcmUrl);
        REQUIRE(lcm.good());
        lcm.subscribe("MAGHEAD_HEADING", &Received::onHeading, &live.received);
        ChildProcess daemon(binPath("magheadd"), {"-c", shipped, "--device", link});
        const auto until = std::chrono::steady_clock::now() + 40s;
        while (sim.running() && std::chrono::steady_clock::now() < until) lcm.handleTimeout(50);
        for (int i = 0; i < 10; ++i) lcm.handleTimeout(50);
        daemon.sendSignal(SIGTERM);
        live.daemon_exit = daemon.waitExit(5s);
        live.daemon_log = daemon.err();
    }
    std::this_thread::sleep_for(300ms);
    logger.sendSignal(SIGINT);
    REQUIRE(logger.waitExit(5s).has_value());
    INFO(live.daemon_log);
    REQUIRE(live.received.headings.size() > 500);
    REQUIRE(std::filesystem::exists(folder + "/drive.lcmlog"));

    lcm::LCM lcm(kLcmUrl);
    Received replayed;
    lcm.subscribe("REPLAY_HEADING", &Received::onHeading, &replayed);
    ChildProcess daemon(replay_daemon.argv, in_folder);
    std::this_thread::sleep_for(500ms);  // what the user's shell gives it: the time to type the next line
    ChildProcess player(play.argv, in_folder);
    // The replaying daemon ends by itself once the log has played (no sample for 2 s).
    const auto until = std::chrono::steady_clock::now() + 60s;
    while (daemon.running() && std::chrono::steady_clock::now() < until) lcm.handleTimeout(50);
    for (int i = 0; i < 10; ++i) lcm.handleTimeout(50);
    INFO(daemon.err());
    CHECK(daemon.waitExit(5s) == 0);
    CHECK(daemon.err().find("the replay has ended") != std::string::npos);
    CHECK(player.waitExit(5s) == 0);

    // UDP may lose a datagram on a busy machine (on the way to the logger, the replaying daemon or
    // us): compare what was received, matched by device time, and bound the loss. Without a loss
    // on the way in, every replayed heading is the live one to the bit; after one, the filter has
    // seen one sample less and agrees to far below the heading's uncertainty (a tenth of it: on
    // the gyro alone a missed sample's turn stays in the heading).
    std::map<std::int64_t, const maghead::heading_t*> live_by_time;
    for (const auto& heading : live.received.headings) live_by_time[heading.device_time_us] = &heading;
    CHECK(replayed.headings.size() >= live.received.headings.size() * 99 / 100);
    std::size_t matched = 0, identical = 0, close = 0;
    for (const auto& heading : replayed.headings) {
        const auto found = live_by_time.find(heading.device_time_us);
        if (found == live_by_time.end()) continue;  // its live twin was lost on the way to us
        ++matched;
        const double difference = std::abs(heading.heading_true_deg - found->second->heading_true_deg);
        identical += difference == 0.0 && heading.heading_std_deg == found->second->heading_std_deg &&
                     heading.stage == found->second->stage;
        close +=
            std::min(difference, 360.0 - difference) < std::max(0.05, 0.1 * found->second->heading_std_deg);
    }
    CHECK(matched >= live.received.headings.size() * 98 / 100);
    CHECK(close == matched);
    if (replayed.headings.size() == live.received.headings.size()) CHECK(identical == matched);
}

TEST_CASE("a device gone silent is closed, reopened with backoff, set up again and counted",
          "[magheadd][sim]") {
    // The emulated MTi stops sending for 3 s (6 s of device time at twice real time; the port
    // stays open), then answers again. A silence of 1 s is one: a loaded host's scheduling
    // delays stay well below that.
    const Run run = runChain(
        {"--scenario", "parked", "--hold", "2", "--speed", "2", "--stall-at", "6", "--stall-for", "6"},
        "device:\n  silence_timeout_s: 1.0\n  reconnect_min_s: 0.1\n  reconnect_max_s: 0.4\n", {}, 40s);
    INFO(run.daemon_log << run.sim_log);
    CHECK(run.daemon_exit == 0);
    REQUIRE_FALSE(run.received.statuses.empty());
    CHECK(run.received.statuses.back().reconnects >= 1);
    CHECK(run.daemon_log.find("silent") != std::string::npos);
    // Headings on both sides of a gap of about the stall, in device time (which a loaded host's
    // scheduling cannot stretch or shrink, unlike arrival times).
    std::int64_t longest_gap_us = 0;
    std::size_t after_gap = 0;
    for (std::size_t i = 1; i < run.received.headings.size(); ++i) {
        const std::int64_t gap =
            run.received.headings[i].device_time_us - run.received.headings[i - 1].device_time_us;
        if (gap > longest_gap_us) {
            longest_gap_us = gap;
            after_gap = i;
        }
    }
    CHECK(longest_gap_us > 2'500'000);  // the outage as the host measured it (3 s)
    CHECK(after_gap > 100);
    CHECK(run.received.headings.size() - after_gap > 100);
}

TEST_CASE("real-time priority and memory locking are applied, or refused with a warning", "[magheadd][sim]") {
    const TestDirectory directory("realtime");
    const std::string link = directory.path + "/mti";
    ChildProcess sim(binPath("maghead-sim"),
                     {"--scenario", "parked", "--hold", "3", "--pty", "--pty-link", link});
    REQUIRE(maghead::test::waitForPath(link));
    const std::string config = directory.path + "/magheadd.yaml";
    std::ofstream(config) << "realtime:\n  priority: 20\n  lock_memory: true\n"
                          << "calibration:\n  file: " << directory.path << "/calibration.yaml\n";
    ChildProcess daemon(binPath("magheadd"), {"-c", config, "--device", link, "--lcm-url", kLcmUrl});
    REQUIRE(daemon.waitForOutput("measuring", 10s));
    // The I/O and estimator threads' scheduling policy, as the kernel reports it (1 = SCHED_FIFO).
    auto policyOf = [&](const std::string& thread_name) -> int {
        for (const auto& task :
             std::filesystem::directory_iterator("/proc/" + std::to_string(daemon.pid()) + "/task")) {
            std::ifstream comm(task.path() / "comm");
            std::string name;
            std::getline(comm, name);
            if (name != thread_name) continue;
            std::ifstream stat(task.path() / "stat");
            std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
            std::istringstream fields(text.substr(text.rfind(')') + 2));
            std::vector<std::string> values{std::istream_iterator<std::string>(fields), {}};
            return std::stoi(values.at(38));  // field 41 of stat: policy
        }
        return -1;
    };
    const int io_policy = policyOf("maghead-io");
    const int estimator_policy = policyOf("maghead-est");
    const std::string log = daemon.err();
    INFO(log);
    REQUIRE(io_policy >= 0);
    if (log.find("realtime.priority: the system refused") == std::string::npos) {
        CHECK(io_policy == 1);
        CHECK(estimator_policy == 1);
    } else {
        CHECK(io_policy == 0);  // refused, said so, and runs on as a normal thread
    }
    // Memory locking: either the kernel shows the pages locked, or the daemon said it was refused.
    std::ifstream status("/proc/" + std::to_string(daemon.pid()) + "/status");
    long locked_kb = 0;
    for (std::string line; std::getline(status, line);)
        if (line.rfind("VmLck:", 0) == 0) locked_kb = std::stol(line.substr(6));
    if (log.find("realtime.lock_memory: the system refused") != std::string::npos)
        CHECK(locked_kb == 0);
    else if (!kThreadSanitizer)  // TSan makes mlockall() a no-op (its shadow memory is terabytes)
        CHECK(locked_kb > 1000);
    daemon.sendSignal(SIGTERM);
    CHECK(daemon.waitExit(5s) == 0);
}

TEST_CASE("two IMUs, two daemons side by side: each on its own channels with its own device",
          "[magheadd][sim]") {
    const TestDirectory directory("two-imu");
    const std::string link = directory.path + "/mti";
    ChildProcess sim(binPath("maghead-sim"),
                     {"--scenario", "two-imu", "--hold", "20", "--speed", "4", "--pty", "--pty-link", link});
    REQUIRE(maghead::test::waitForPath(link + "2"));
    lcm::LCM lcm(kLcmUrl);
    REQUIRE(lcm.good());
    Received front, back, unprefixed;
    lcm.subscribe("FRONT_HEADING", &Received::onHeading, &front);
    lcm.subscribe("BACK_HEADING", &Received::onHeading, &back);
    lcm.subscribe("MAGHEAD_HEADING", &Received::onHeading, &unprefixed);
    std::vector<std::unique_ptr<ChildProcess>> daemons;
    for (const auto& [prefix, device] : {std::pair{"FRONT_", link}, std::pair{"BACK_", link + "2"}}) {
        const std::string config = directory.path + "/" + prefix + "magheadd.yaml";
        std::ofstream(config) << "calibration:\n  file: " << directory.path << "/calibration.yaml\n";
        daemons.push_back(std::make_unique<ChildProcess>(
            binPath("magheadd"), std::vector<std::string>{"-c", config, "--device", device,
                                                          "--channel-prefix", prefix, "--lcm-url", kLcmUrl}));
    }
    const auto until = std::chrono::steady_clock::now() + 30s;
    while (std::chrono::steady_clock::now() < until &&
           (front.headings.size() < 1000 || back.headings.size() < 1000))
        lcm.handleTimeout(50);
    for (auto& daemon : daemons) {
        daemon->sendSignal(SIGTERM);
        INFO(daemon->err());
        CHECK(daemon->waitExit(5s) == 0);
    }
    REQUIRE(front.headings.size() >= 1000);
    REQUIRE(back.headings.size() >= 1000);
    CHECK(unprefixed.headings.empty());
    // Each daemon speaks for its own device (maghead-sim numbers the second one id + 1).
    CHECK(std::all_of(front.headings.begin(), front.headings.end(),
                      [](const maghead::heading_t& h) { return h.device_id == 0x037003F8; }));
    CHECK(std::all_of(back.headings.begin(), back.headings.end(),
                      [](const maghead::heading_t& h) { return h.device_id == 0x037003F9; }));
}

TEST_CASE(
    "maghead-calibrate --vehicle guides the circles on a car with its own iron and magheadd saves the result",
    "[magheadd][sim]") {
    const TestDirectory directory("vehicle");
    const std::string link = directory.path + "/mti";
    // Ten times real time: the circles end about 10 s after the start.
    ChildProcess sim(binPath("maghead-sim"), {"--scenario", "car-park", "--car-iron", "--seed", "3",
                                              "--speed", "10", "--pty", "--pty-link", link});
    REQUIRE(maghead::test::waitForPath(link));
    const std::string calibration_file = directory.path + "/calibration.yaml";
    const maghead::settings::CalibrationRecord record = maghead::test::simulatedSensorRecord();
    REQUIRE(maghead::settings::saveCalibration(calibration_file, record).empty());
    const std::string config = directory.path + "/magheadd.yaml";
    std::ofstream(config) << "calibration:\n  file: " << calibration_file << "\n";
    ChildProcess daemon(binPath("magheadd"), {"-c", config, "--device", link, "--lcm-url", kLcmUrl});

    const auto calibrate = maghead::test::runToEnd(
        binPath("maghead-calibrate"),
        {"--vehicle", "--save-default", "--lcm-url", kLcmUrl, "--timeout", "60"}, std::chrono::seconds(90));
    daemon.sendSignal(SIGTERM);
    CHECK(daemon.waitExit(5s) == 0);
    INFO(calibrate.out << calibrate.err << daemon.err());
    CHECK(calibrate.exit_code == 0);
    CHECK_THAT(calibrate.out, Catch::Contains("starting the vehicle calibration"));
    CHECK_THAT(calibrate.out, Catch::Contains("keep turning: "));
    CHECK_THAT(calibrate.out, Catch::Contains("sectors of 45 deg covered 8 of 8"));
    CHECK_THAT(calibrate.out, Catch::Contains("the car's iron: residual"));
    CHECK_THAT(daemon.err(), Catch::Contains("calibration started (vehicle)"));
    const auto saved = maghead::settings::findCalibration(calibration_file, 0x037003F8);
    REQUIRE(saved.record);
    CHECK(saved.record->vehicle.valid);
    CHECK(saved.record->sensor_calibrated);
    CHECK(saved.record->hard_iron == record.hard_iron);  // the sensor's part kept
}

TEST_CASE(
    "the car's iron learnt on one drive is kept in the calibration file and the next start begins from it",
    "[magheadd][sim]") {
    // The emulated MTi-G710 in a car with its own iron (and its GNSS velocity, which magheadd asks
    // for), 40 times real time; the sensor's bench calibration in the file.
    const TestDirectory directory("learnt-kept");
    const std::string calibration_file = directory.path + "/calibration.yaml";
    const maghead::settings::CalibrationRecord bench = maghead::test::simulatedSensorRecord();
    REQUIRE(maghead::settings::saveCalibration(calibration_file, bench).empty());
    const std::vector<std::string> drive{"--scenario",  "vehicle", "--car-iron", "--seed", "34",
                                         "--mount-yaw", "2",       "--speed",    "40"};
    // The device names itself; its first samples wait for the file's answer (at 40 times real
    // time the LCM thread's 100 ms to answer are 4 s of the drive).
    const Run first = runChain(drive, "", {}, 60s, calibration_file);
    INFO(first.daemon_log);
    REQUIRE(first.daemon_exit == 0);
    // Kept as it came into use and as it improved: a few times, not once per sample.
    const std::string kept = "vehicle correction learnt for device 037003F8 (predicted heading error ";
    std::size_t saves = 0;
    for (auto at = first.daemon_log.find(kept); at != std::string::npos;
         at = first.daemon_log.find(kept, at + 1))
        ++saves;
    CHECK(saves >= 2);
    CHECK(saves <= 8);
    const auto lookup = maghead::settings::findCalibration(calibration_file, 0x037003F8);
    REQUIRE(lookup.record);
    const maghead::estimation::VehicleCorrection& vehicle = lookup.record->vehicle;
    REQUIRE(vehicle.valid);
    CHECK(vehicle.source == maghead::estimation::VehicleCorrectionSource::kLearnt);
    CHECK(vehicle.predicted_heading_std < 3.0 * std::numbers::pi / 180.0);
    // The misalignment, the course minus the IMU's heading: -2 deg.
    CHECK(std::abs(vehicle.misalignment * 180.0 / std::numbers::pi + 2.0) <=
          3.0 * vehicle.misalignment_std * 180.0 / std::numbers::pi + 0.1);
    CHECK(lookup.record->sensor_calibrated);  // the sensor's own calibration kept as it was
    CHECK(lookup.record->hard_iron == bench.hard_iron);

    const Run next = runChain(drive, "", {}, 60s, calibration_file);
    INFO(next.daemon_log);
    REQUIRE(next.daemon_exit == 0);
    CHECK_THAT(next.daemon_log, !Catch::Contains("estimating uncalibrated until it comes"));
    CHECK_THAT(next.daemon_log,
               Catch::Contains("loaded from " + calibration_file + " (with a vehicle calibration)"));
    // From its start the heading knows the car's iron, and its std says so; the first start's
    // spanned what the learning did not know yet. Matched by device time: UDP may lose a few.
    auto early_median_std = [](const std::vector<maghead::heading_t>& headings, std::size_t& count) {
        std::vector<double> stds;
        if (!headings.empty()) {
            std::int64_t start = headings.front().device_time_us;
            for (const auto& h : headings) start = std::min(start, h.device_time_us);
            for (const auto& h : headings)
                if (h.device_time_us - start < 60'000'000) stds.push_back(h.heading_std_deg);
        }
        count = stds.size();
        if (stds.empty()) return 0.0;
        std::nth_element(stds.begin(), stds.begin() + static_cast<std::ptrdiff_t>(stds.size() / 2),
                         stds.end());
        return stds[stds.size() / 2];
    };
    std::size_t first_count = 0, next_count = 0;
    const double first_std = early_median_std(first.received.headings, first_count);
    const double next_std = early_median_std(next.received.headings, next_count);
    INFO("first 60 s of headings: median heading std " << first_std << " deg over " << first_count
                                                       << " received; next start " << next_std << " deg over "
                                                       << next_count);
    REQUIRE(first_count >= 1000);
    REQUIRE(next_count >= 1000);
    CHECK(next_std < 2.0);
    CHECK(next_std < 0.25 * first_std);
}
