// maghead-monitor as a real process: the test publishes heading_t, status_t and calibration_t over
// UDP multicast (inside test/netns-run's private namespace) and reads what the tool prints.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "lcm_collector.hpp"
#include "maghead/calibration_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/status_t.hpp"
#include "truth_table.hpp"

namespace {

using namespace std::chrono_literals;
using maghead::test::ChildProcess;
using maghead::test::TestDirectory;

constexpr const char* kUrl = maghead::test::kLcmUrl;
const std::string kMonitor = std::string(MAGHEAD_BIN_DIR) + "/maghead-monitor";

/// The raw value of "key" in a one-line JSON object (numbers, null, or a quoted string).
std::string jsonField(const std::string& json, const std::string& key) {
    const std::string needle = "\"" + key + "\":";
    const auto at = json.find(needle);
    if (at == std::string::npos) return "<missing " + key + ">";
    const auto begin = at + needle.size();
    if (json[begin] == '"') return json.substr(begin, json.find('"', begin + 1) - begin + 1);
    return json.substr(begin, json.find_first_of(",}", begin) - begin);
}
double jsonNumber(const std::string& json, const std::string& key) {
    const std::string value = jsonField(json, key);
    INFO(key << " = " << value);
    return std::stod(value);
}

double wrap360(double deg) {
    const double wrapped = std::fmod(deg, 360.0);
    return wrapped < 0.0 ? wrapped + 360.0 : wrapped;
}
double wrap180(double deg) {
    return wrap360(deg + 180.0) - 180.0;
}

// The truth the test writes: turning at 20 deg/s from 350 deg (through north) for 5 s, then
// holding 90 deg. Linear between the file's rows, so interpolation of the rows gives it exactly.
double truthHeadingDeg(double t_s) {
    return 350.0 + 20.0 * std::min(t_s, 5.0);
}
constexpr double kTruthEnd_s = 10.0;

void writeTruthFile(const std::string& path) {
    std::ofstream out(path);
    out << "# maghead-sim truth (written by the test)\n";
    out << "t_s,roll_deg,heading_deg,pitch_deg\n";
    for (int row = 0; row <= 100; ++row) {
        const double t = row * 0.1;
        char line[128];
        // Heading in (-180, 180], as the simulator writes it.
        std::snprintf(line, sizeof line, "%.3f,0.5,%.9f,-0.25\n", t, wrap180(truthHeadingDeg(t)));
        out << line;
    }
}

struct Figures {
    double sum_squares = 0.0, max_abs = 0.0;
    int count = 0;
    void add(double error) {
        sum_squares += error * error;
        max_abs = std::max(max_abs, std::abs(error));
        ++count;
    }
    double rmse() const { return std::sqrt(sum_squares / count); }
};

maghead::status_t makeStatus(std::int64_t frames) {
    maghead::status_t status{};
    status.utime = 1;
    status.device_id = 0x0380ABCD;
    status.product_code = "MTi-G-710-2A8G4";
    status.firmware = "1.8.2";
    status.device = "/dev/pts/7";
    status.link_state = maghead::status_t::LINK_MEASURING;
    status.sample_rate_hz = 99.5;
    status.frames = frames;
    status.checksum_errors = 3;
    status.bytes_discarded = 17;
    status.lost_samples = 5;
    status.queue_overruns = 2;
    status.reconnects = 1;
    status.latency_p50_us = 40.0;
    status.latency_p99_us = 123.0;
    status.latency_max_us = 250.0;
    return status;
}

}  // namespace

TEST_CASE("monitor scores heading against the truth file: RMSE and max as computed from the sequence",
          "[tools][monitor]") {
    TestDirectory directory("monitor-truth");
    const std::string truth_path = directory.path + "/truth.csv";
    writeTruthFile(truth_path);

    constexpr double kOffset_s = 1000.0;  // device time of truth t_s = 0
    constexpr double kSkip_s = 4.0;
    // The live table (a line every 10 ms) tells how far the monitor has read: the test publishes
    // in batches and waits for each batch's last heading, so that no datagram is dropped by a
    // full socket buffer while the monitor is not scheduled on a busy machine.
    ChildProcess monitor({kMonitor, "--lcm-url", kUrl, "--truth", truth_path, "--truth-offset-s", "1000",
                          "--skip-s", "4", "--interval-ms", "10", "--json", "--idle", "1.0"});
    REQUIRE(monitor.waitForOutput("listening on", 5s));

    lcm::LCM lcm(kUrl);
    REQUIRE(lcm.good());
    // Headings from 0.2 s before the truth starts to 0.3 s after it ends, every 37 ms (between the
    // truth rows), each off the truth by a known error.
    Figures all, after_skip;
    int published = 0, outside = 0;
    for (int k = 0;; ++k) {
        const double t_nominal = -0.2 + 0.037 * k;
        if (t_nominal > kTruthEnd_s + 0.3) break;
        maghead::heading_t heading{};
        heading.device_time_us = std::llround((kOffset_s + t_nominal) * 1e6);
        const double t = static_cast<double>(heading.device_time_us) * 1e-6 - kOffset_s;  // as the tool does
        const double error = 3.0 * std::sin(0.7 * k) + 0.5;
        heading.heading_true_deg = wrap360(truthHeadingDeg(t) + error);
        heading.heading_magnetic_deg =
            wrap360(heading.heading_true_deg - 40.0);  // must not be the one scored
        heading.stage = maghead::heading_t::STAGE_HEADING;
        if (t < 0.0 || t > kTruthEnd_s) {
            ++outside;
        } else {
            all.add(error);
            if (t >= kSkip_s) after_skip.add(error);
        }
        REQUIRE(lcm.publish("MAGHEAD_HEADING", &heading) == 0);
        ++published;
        if (k % 20 == 0) {
            const maghead::status_t status = makeStatus(1000 + k);
            REQUIRE(lcm.publish("MAGHEAD_STATUS", &status) == 0);
        }
        if (k % 25 == 24) {
            char row_start[32];
            std::snprintf(row_start, sizeof row_start, "\n%11.3f ",
                          static_cast<double>(heading.device_time_us) * 1e-6);
            INFO(monitor.transcript());
            REQUIRE(monitor.waitForOutput(row_start, 5s));
        }
    }
    const maghead::status_t last_status = makeStatus(987654);
    REQUIRE(lcm.publish("MAGHEAD_STATUS", &last_status) == 0);

    const auto exit_code = monitor.waitExit(10s);
    INFO(monitor.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 0);
    const auto json_start = monitor.out().rfind("\n{");
    REQUIRE(json_start != std::string::npos);
    const std::string json = monitor.out().substr(json_start + 1);
    CHECK(jsonField(json, "end") == "\"idle\"");
    CHECK(jsonNumber(json, "heading_messages") == published);
    CHECK(jsonNumber(json, "outside_truth") == outside);
    CHECK(jsonNumber(json, "samples") == all.count);
    CHECK(jsonNumber(json, "rmse_deg") == Approx(all.rmse()).margin(1e-6));
    CHECK(jsonNumber(json, "max_abs_error_deg") == Approx(all.max_abs).margin(1e-6));
    CHECK(jsonNumber(json, "after_skip_samples") == after_skip.count);
    CHECK(jsonNumber(json, "after_skip_rmse_deg") == Approx(after_skip.rmse()).margin(1e-6));
    CHECK(jsonNumber(json, "after_skip_max_abs_error_deg") == Approx(after_skip.max_abs).margin(1e-6));
    CHECK(after_skip.count < all.count);  // the warm-up really removed samples
    CHECK(jsonNumber(json, "frames") == 987654);
    CHECK(jsonNumber(json, "lost_samples") == 5);
    CHECK(jsonNumber(json, "queue_overruns") == 2);
    CHECK(jsonNumber(json, "reconnects") == 1);
    CHECK(jsonNumber(json, "latency_p99_us") == 123.0);
    CHECK(jsonField(json, "link_state") == "\"measuring\"");
}

TEST_CASE("monitor reads the truth maghead-sim writes, matched on its device_time_us column",
          "[tools][monitor][sim]") {
    TestDirectory directory("monitor-sim");
    const std::string truth_path = directory.path + "/truth.csv";
    // The real simulator's truth file. Matched on its device_time_us column, the device time that
    // magheadd publishes in heading_t, no offset is needed whatever the device clock's start.
    ChildProcess sim({std::string(MAGHEAD_BIN_DIR) + "/maghead-sim", "--scenario", "calibration", "--hold",
                      "1", "--fast", "--out", "/dev/null", "--truth", truth_path});
    const auto sim_exit = sim.waitExit(60s);
    INFO(sim.transcript());
    REQUIRE(sim_exit == 0);

    // Read the columns back with the tools' own reader, to know what the monitor should find.
    const auto loaded = maghead::tools::loadCsvColumns(truth_path, {"device_time_us", "heading_deg"});
    INFO(loaded.error);
    REQUIRE(loaded.table);
    REQUIRE(loaded.table->number("device_time_us"));
    REQUIRE(loaded.table->number("heading_deg"));
    std::vector<std::pair<std::int64_t, double>> rows;  // device_time_us, heading_deg
    for (std::size_t i = 0; i < loaded.table->rows; ++i)
        rows.emplace_back(std::llround((*loaded.table->number("device_time_us"))[i]),
                          (*loaded.table->number("heading_deg"))[i]);
    REQUIRE(rows.size() > 200);

    ChildProcess monitor({kMonitor, "--lcm-url", kUrl, "--truth", truth_path, "--truth-time-column",
                          "device_time_us", "--truth-time-unit", "us", "--skip-s", "1", "--interval-ms", "10",
                          "--json", "--idle", "1.0"});
    REQUIRE(monitor.waitForOutput("listening on", 5s));
    lcm::LCM lcm(kUrl);
    Figures all, after_skip;
    int published = 0;
    for (std::size_t row = 0; row < rows.size(); row += 5) {
        maghead::heading_t heading{};
        heading.device_time_us = rows[row].first;
        const double error = 2.0 * std::cos(0.3 * published) - 0.25;
        heading.heading_true_deg = wrap360(rows[row].second + error);
        all.add(error);
        if (static_cast<double>(rows[row].first - rows.front().first) * 1e-6 >= 1.0) after_skip.add(error);
        REQUIRE(lcm.publish("MAGHEAD_HEADING", &heading) == 0);
        if (++published % 25 == 0) {  // let the monitor catch up (see the first test)
            char row_start[32];
            std::snprintf(row_start, sizeof row_start, "\n%11.3f ",
                          static_cast<double>(heading.device_time_us) * 1e-6);
            INFO(monitor.transcript());
            REQUIRE(monitor.waitForOutput(row_start, 5s));
        }
    }
    const auto exit_code = monitor.waitExit(10s);
    INFO(monitor.transcript());
    REQUIRE(exit_code == 0);
    const std::string json = monitor.out().substr(monitor.out().rfind("\n{") + 1);
    CHECK(jsonNumber(json, "heading_messages") == published);
    CHECK(jsonNumber(json, "outside_truth") == 0);
    CHECK(jsonNumber(json, "samples") == all.count);
    CHECK(jsonNumber(json, "rmse_deg") == Approx(all.rmse()).margin(1e-6));
    CHECK(jsonNumber(json, "max_abs_error_deg") == Approx(all.max_abs).margin(1e-6));
    CHECK(jsonNumber(json, "after_skip_samples") == after_skip.count);
    CHECK(jsonNumber(json, "after_skip_rmse_deg") == Approx(after_skip.rmse()).margin(1e-6));
}

TEST_CASE("monitor scores the magnetic heading when asked, and the text summary gives the same figures",
          "[tools][monitor]") {
    TestDirectory directory("monitor-magnetic");
    const std::string truth_path = directory.path + "/truth.csv";
    writeTruthFile(truth_path);
    ChildProcess monitor({kMonitor, "--lcm-url", kUrl, "--truth", truth_path, "--compare", "magnetic",
                          "--summary-only", "--idle", "0.5"});
    REQUIRE(monitor.waitForOutput("listening on", 5s));
    lcm::LCM lcm(kUrl);
    Figures all;
    for (int k = 0; k < 50; ++k) {
        maghead::heading_t heading{};
        heading.device_time_us = 100'000 * k;  // 0 .. 4.9 s
        const double t = 0.1 * k;
        const double error = (k % 2 ? 1.0 : -1.0) * 0.1 * (k % 7);
        heading.heading_magnetic_deg = wrap360(truthHeadingDeg(t) + error);
        heading.heading_true_deg = wrap360(heading.heading_magnetic_deg + 90.0);
        all.add(error);
        REQUIRE(lcm.publish("MAGHEAD_HEADING", &heading) == 0);
        std::this_thread::sleep_for(200us);
    }
    const auto exit_code = monitor.waitExit(10s);
    INFO(monitor.transcript());
    REQUIRE(exit_code == 0);
    char expected[128];
    std::snprintf(expected, sizeof expected, "heading error      samples %d, rmse %.6f deg, max %.6f deg",
                  all.count, all.rmse(), all.max_abs);
    CHECK(monitor.out().find(expected) != std::string::npos);
    CHECK(monitor.out().find("(magnetic heading)") != std::string::npos);
}

TEST_CASE("monitor with --heading-stage-only leaves out the estimates made before stage 2",
          "[tools][monitor]") {
    TestDirectory directory("monitor-stage");
    const std::string truth_path = directory.path + "/truth.csv";
    writeTruthFile(truth_path);
    ChildProcess monitor({kMonitor, "--lcm-url", kUrl, "--truth", truth_path, "--heading-stage-only",
                          "--summary-only", "--json", "--idle", "0.5"});
    REQUIRE(monitor.waitForOutput("listening on", 5s));
    lcm::LCM lcm(kUrl);
    for (int k = 0; k < 20; ++k) {
        maghead::heading_t heading{};
        heading.device_time_us = 200'000 * k;
        const bool calibrating = k < 10;
        heading.stage =
            calibrating ? maghead::heading_t::STAGE_CALIBRATING : maghead::heading_t::STAGE_HEADING;
        heading.heading_true_deg = wrap360(truthHeadingDeg(0.2 * k) + (calibrating ? 50.0 : -1.5));
        REQUIRE(lcm.publish("MAGHEAD_HEADING", &heading) == 0);
    }
    const auto exit_code = monitor.waitExit(10s);
    INFO(monitor.transcript());
    REQUIRE(exit_code == 0);
    CHECK(jsonField(monitor.out(), "not_scored_stage") == "10");
    CHECK(jsonField(monitor.out(), "samples") == "10");
    CHECK(jsonNumber(monitor.out(), "rmse_deg") == Approx(1.5).margin(1e-9));
    CHECK(jsonNumber(monitor.out(), "max_abs_error_deg") == Approx(1.5).margin(1e-9));
}

TEST_CASE("monitor says so when no heading falls within the truth's time span", "[tools][monitor]") {
    TestDirectory directory("monitor-offset");
    const std::string truth_path = directory.path + "/truth.csv";
    writeTruthFile(truth_path);
    // The headings carry device times around 500 s, the truth covers 0 .. 10 s: the offset is missing.
    ChildProcess monitor(
        {kMonitor, "--lcm-url", kUrl, "--truth", truth_path, "--summary-only", "--json", "--idle", "0.5"});
    REQUIRE(monitor.waitForOutput("listening on", 5s));
    lcm::LCM lcm(kUrl);
    for (int k = 0; k < 5; ++k) {
        maghead::heading_t heading{};
        heading.device_time_us = 500'000'000 + 10'000 * k;
        REQUIRE(lcm.publish("MAGHEAD_HEADING", &heading) == 0);
    }
    const auto exit_code = monitor.waitExit(10s);
    INFO(monitor.transcript());
    REQUIRE(exit_code == 0);
    CHECK(jsonField(monitor.out(), "samples") == "0");
    CHECK(jsonField(monitor.out(), "rmse_deg") == "null");
    CHECK(jsonField(monitor.out(), "outside_truth") == "5");
    CHECK(
        monitor.err().find("no heading fell within the truth's time span 0.000 .. 10.000 s; device time ran "
                           "500.000 .. 500.040 s: check --truth-offset-s (now 0)") != std::string::npos);
}

TEST_CASE("monitor prints a live table in words with the status counters, and SIGTERM ends it with exit 0",
          "[tools][monitor]") {
    ChildProcess monitor({kMonitor, "--lcm-url", kUrl, "--channel-prefix", "CAR2_", "--interval-ms", "20"});
    REQUIRE(monitor.waitForOutput("listening on CAR2_HEADING", 5s));
    lcm::LCM lcm(kUrl);
    maghead::heading_t heading{};
    heading.device_time_us = 12'345'678;
    heading.heading_true_deg = 123.45;
    heading.heading_magnetic_deg = 120.25;
    heading.heading_std_deg = 0.75;
    heading.roll_deg = 1.5;
    heading.pitch_deg = -2.25;
    heading.is_static = true;
    heading.calibrated = false;  // shown, so that an uncalibrated heading is not taken at its word
    heading.stage = maghead::heading_t::STAGE_HEADING;
    heading.mag_status = maghead::heading_t::MAG_REJECTED_NORM;
    const maghead::status_t status = makeStatus(4242);
    maghead::calibration_t calibration{};
    calibration.state = maghead::calibration_t::STATE_HOLDING;
    calibration.axis_up = maghead::calibration_t::AXIS_Y;
    calibration.message = "keep still";
    // The table shows the latest status with each new heading: publish until a row carries both.
    const std::string expected_row_part =
        "yes     NO  heading     rejected: norm  |    99.5      4242       3      5       2      1      123";
    bool seen = false;
    for (int attempt = 0; attempt < 100 && !seen; ++attempt) {
        REQUIRE(lcm.publish("CAR2_STATUS", &status) == 0);
        REQUIRE(lcm.publish("CAR2_CALIBRATION", &calibration) == 0);
        REQUIRE(lcm.publish("CAR2_HEADING", &heading) == 0);
        seen = monitor.waitForOutput(expected_row_part, 50ms);
    }
    INFO(monitor.transcript());
    REQUIRE(seen);
    CHECK(monitor.out().find("     12.346   123.45   120.25    0.75      1.50     -2.25") !=
          std::string::npos);
    CHECK(monitor.out().find("dev_time_s") != std::string::npos);
    CHECK(monitor.out().find(" calib ") != std::string::npos);
    CHECK(monitor.out().find("err_deg") == std::string::npos);  // no truth, no error column
    CHECK(monitor.out().find("# calibration holding, axis Y, progress x 0.00 y 0.00 z 0.00: keep still") !=
          std::string::npos);
    CHECK(monitor.out().find(
              "# link measuring: device '/dev/pts/7' MTi-G-710-2A8G4 firmware 1.8.2, id 0380ABCD") !=
          std::string::npos);
    monitor.sendSignal(SIGTERM);
    const auto exit_code = monitor.waitExit(5s);
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 0);
    CHECK(monitor.out().find("summary (ended by signal)") != std::string::npos);
    CHECK(monitor.out().find(
              "last status        link measuring, rate 99.5 Hz, frames 4242, checksum errors 3, "
              "lost samples 5, overruns 2, reconnects 1, latency p99 123 us") != std::string::npos);
}

TEST_CASE("monitor ends after --duration and exits 1 when no heading came", "[tools][monitor]") {
    ChildProcess monitor({kMonitor, "--lcm-url", kUrl, "--duration", "0.3", "--summary-only", "--json"});
    const auto exit_code = monitor.waitExit(10s);
    INFO(monitor.transcript());
    REQUIRE(exit_code.has_value());
    CHECK(*exit_code == 1);
    CHECK(jsonField(monitor.out(), "end") == "\"duration\"");
    CHECK(jsonField(monitor.out(), "heading_messages") == "0");
    CHECK(monitor.err().find("no message on MAGHEAD_HEADING") != std::string::npos);
}

TEST_CASE("monitor refuses a bad truth file or option with one clear line and exit 2", "[tools][monitor]") {
    TestDirectory directory("monitor-bad");
    const std::string decreasing = directory.path + "/decreasing.csv";
    std::ofstream(decreasing) << "t_s,heading_deg\n0.0,10\n0.1,11\n0.1,12\n";
    const std::string no_heading = directory.path + "/no_heading.csv";
    std::ofstream(no_heading) << "t_s,yaw\n0.0,10\n0.1,11\n";
    const std::string not_number = directory.path + "/not_number.csv";
    std::ofstream(not_number) << "t_s,heading_deg\n0.0,10\n0.1,north\n";

    struct Case {
        std::vector<std::string> args;
        std::string expected_error;
    };
    const std::vector<Case> cases = {
        {{"--truth", decreasing}, decreasing + ":4: time 0.1 does not increase"},
        {{"--truth", no_heading}, "needs columns 't_s' and 'heading_deg'; it has: t_s, yaw"},
        {{"--truth", not_number}, not_number + ":3: 'heading_deg' is not a finite number: 'north'"},
        {{"--truth", directory.path + "/missing.csv"}, "cannot open the truth file"},
        {{"--interval-ms", "fast"}, "--interval-ms: 'fast' is not a number"},
        {{"--compare", "grid"}, "--compare: 'grid' is neither 'true' nor 'magnetic'"},
        {{"--truth-time-unit", "ms"}, "--truth-time-unit: 'ms' is neither 's' nor 'us'"},
        {{"--colour"}, "unknown option '--colour'"},
    };
    for (const Case& c : cases) {
        std::vector<std::string> argv = {kMonitor};
        argv.insert(argv.end(), c.args.begin(), c.args.end());
        ChildProcess monitor(argv);
        const auto exit_code = monitor.waitExit(5s);
        INFO("expected: " << c.expected_error << "\n" << monitor.transcript());
        REQUIRE(exit_code.has_value());
        CHECK(*exit_code == 2);
        CHECK(monitor.err().find(c.expected_error) != std::string::npos);
    }
}
