// maghead-report, the real script, on make demo's drive as the README's recipes make it: a session
// maghead-log recorded while magheadd ran on the emulator, replayed and reported; the simulator's
// files estimated by maghead-offline with and without the calibration procedure, reported; and
// its errors on bad input. Where Chromium is installed the page is rendered headless and the
// screenshot checked.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <lcm/lcm-cpp.hpp>

#include "child_process.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "readme_recipe.hpp"

namespace {

using maghead::test::ChildProcess;
using maghead::test::runToEnd;
using maghead::test::TestDirectory;

const std::string kBin = MAGHEAD_BIN_DIR;

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    return text.str();
}

// The cells after the first of the drive table's row whose first cell starts with `label`.
std::vector<std::string> rowCells(const std::string& page, const std::string& label) {
    const std::size_t table = page.find("<h2>The drive</h2>");
    if (table == std::string::npos) return {};
    const std::string drive = page.substr(table, page.find("</table>", table) - table);
    const std::regex row("<tr><td>" + label + "[^<]*</td>((?:<td>[^<]*</td>)*)</tr>");
    std::smatch match;
    if (!std::regex_search(drive, match, row)) return {};
    std::vector<std::string> cells;
    const std::string rest = match[1];
    const std::regex cell("<td>([^<]*)</td>");
    for (auto it = std::sregex_iterator(rest.begin(), rest.end(), cell); it != std::sregex_iterator(); ++it)
        cells.push_back((*it)[1]);
    return cells;
}

// The path of a program on PATH, empty when there is none.
std::string programPath(const std::string& name) {
    const auto found = runToEnd("/bin/sh", {"-c", "command -v " + name});
    if (found.exit_code != 0) return {};
    std::string path = found.out;
    while (!path.empty() && (path.back() == '\n' || path.back() == ' ')) path.pop_back();
    return path;
}

// The figures embedded in a page, each checked to be base64 of some size. (No std::regex over the
// page: libstdc++'s recursion overflows the stack on a quarter of a megabyte of base64.)
int embeddedFigures(const std::string& page) {
    const std::string image_start = "src='data:image/png;base64,";
    int figures = 0;
    for (std::size_t at = page.find(image_start); at != std::string::npos;
         at = page.find(image_start, at + 1)) {
        const std::size_t data = at + image_start.size();
        const std::size_t end = page.find('\'', data);
        REQUIRE(end != std::string::npos);
        const std::string base64 = page.substr(data, end - data);
        CHECK(base64.size() > 1000);
        CHECK(base64.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/=") ==
              std::string::npos);
        ++figures;
    }
    return figures;
}

// The rows of the table under `heading` (an <h2>'s text), each as its cells.
std::vector<std::vector<std::string>> tableRows(const std::string& page, const std::string& heading) {
    const std::size_t table = page.find("<h2>" + heading + "</h2>");
    if (table == std::string::npos) return {};
    const std::string rows = page.substr(table, page.find("</table>", table) - table);
    std::vector<std::vector<std::string>> out;
    const std::regex row("<tr>((?:<td>[^<]*</td>)+)</tr>");
    const std::regex cell("<td>([^<]*)</td>");
    for (auto it = std::sregex_iterator(rows.begin(), rows.end(), row); it != std::sregex_iterator(); ++it) {
        const std::string cells = (*it)[1];
        std::vector<std::string> fields;
        for (auto c = std::sregex_iterator(cells.begin(), cells.end(), cell); c != std::sregex_iterator();
             ++c)
            fields.push_back((*c)[1]);
        out.push_back(fields);
    }
    return out;
}

// Renders a page in headless Chromium (when there is one) and checks the screenshot shows the
// figures: not blank, and with the heading's blue.
void checkScreenshot(const std::string& dir, const std::string& page_path) {
    const std::string chromium_path = programPath("chromium");
    if (chromium_path.empty()) {
        WARN("chromium is not installed: the screenshot of the report is not checked");
        return;
    }
    const std::string shot = dir + "shot.png";
    const auto chromium = runToEnd(chromium_path,
                                   {"--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                                    "--window-size=1200,2600", "--screenshot=" + shot, "file://" + page_path},
                                   std::chrono::seconds(120));
    INFO(chromium.err);
    REQUIRE(chromium.exit_code == 0);
    const auto checked =
        runToEnd(std::string(MAGHEAD_SOURCE_DIR) + "/test/tools/check_screenshot.py", {shot});
    REQUIRE(checked.exit_code == 0);
    std::istringstream figures_drawn(checked.out);
    double drawn_share = 0.0;
    long blue_pixels = 0;
    figures_drawn >> drawn_share >> blue_pixels;
    INFO("screenshot: " << drawn_share << " of the page drawn, " << blue_pixels
                        << " pixels of the heading's blue");
    CHECK(drawn_share > 0.03);  // a blank page, or one with broken images, is nearly all white
    CHECK(blue_pixels > 5000);  // the heading and error curves are there
}

}  // namespace

TEST_CASE("maghead-report shows make demo's drive: five figures and the tables before and after calibration",
          "[tools][report]") {
    const TestDirectory directory("report");
    const std::string dir = directory.path + "/";
    // The README's recipe, run as written in the test's folder.
    const auto recipe = maghead::test::readmeRecipe(MAGHEAD_SOURCE_DIR, "#### From maghead-offline's output");
    REQUIRE(recipe.size() == 4);
    CHECK(recipe[0].argv.front() == kBin + "/maghead-sim");
    CHECK(recipe[3].argv.front() == kBin + "/maghead-report");
    ChildProcess::Options in_folder;
    in_folder.cwd = directory.path;
    for (const auto& command : recipe) {
        REQUIRE_FALSE(command.background);
        const auto result = runToEnd(command.argv, in_folder, std::chrono::seconds(120));
        INFO(command.line << "\n" << result.out << result.err);
        REQUIRE(result.exit_code == 0);
    }
    const std::string page = slurp(dir + "report/index.html");
    // Self-contained: every figure is in the page, none is fetched.
    const int figures = embeddedFigures(page);
    CHECK(figures == 5);
    CHECK(page.find("src='http") == std::string::npos);
    for (const char* caption :
         {"Heading against the reference", "Heading error with the published 3-sigma band",
          "Magnetometer used or rejected", "Modulus of the magnetic field", "Coverage"})
        CHECK(page.find(caption) != std::string::npos);

    // The drive in the paper's form: calibrated well under 1 deg RMSE; without calibration
    // worse (the GNSS course leads it while the learning takes the hard iron for the car's).
    const auto after = rowCells(page, "this run");
    const auto before = rowCells(page, "without calibration");
    REQUIRE(after.size() == 4);
    REQUIRE(before.size() == 4);
    CHECK(std::stod(after[0]) > 20000);  // samples scored: the drive after 250 s, moving
    CHECK(std::stod(after[1]) < 1.0);
    CHECK(std::stod(before[1]) > std::stod(after[1]));
    // The segments between stops: both kinds, each with its mean and max.
    CHECK(page.find("<td>moving</td>") != std::string::npos);
    CHECK(page.find("<td>static</td>") != std::string::npos);

    checkScreenshot(dir, dir + "report/index.html");
}

TEST_CASE("the README's session of make demo's drive: logged on the emulator and replayed and reported",
          "[tools][report][session]") {
    const TestDirectory directory("report-session");
    const std::string dir = directory.path + "/";
    const auto recipe =
        maghead::test::readmeRecipe(MAGHEAD_SOURCE_DIR, "#### A session of make demo's drive");
    REQUIRE(recipe.size() == 7);
    CHECK(recipe[1].argv.front() == kBin + "/maghead-log");
    CHECK(recipe[3].argv.front() == kBin + "/magheadd");
    REQUIRE(recipe[4].argv == std::vector<std::string>{"/usr/bin/wait"});  // sh's builtin: done here
    CHECK(recipe[5].argv.front() == kBin + "/maghead-replay");
    CHECK(recipe[6].argv.front() == kBin + "/maghead-report");
    ChildProcess::Options in_folder;
    in_folder.cwd = directory.path;
    std::vector<std::unique_ptr<ChildProcess>> background;
    std::string replay_output;
    for (const auto& command : recipe) {
        if (command.background) {
            // What a shell gives between two lines: magheadd opens the emulator's pty once it is there.
            if (command.argv.front() == kBin + "/magheadd") REQUIRE(maghead::test::waitForPath(dir + "mti"));
            background.push_back(std::make_unique<ChildProcess>(command.argv, in_folder));
            std::this_thread::sleep_for(std::chrono::milliseconds(300));
            continue;
        }
        if (command.argv.front() == "/usr/bin/wait") {
            // Each ends by itself: the emulator at the drive's end (64 s at 10 times real time),
            // magheadd and maghead-log a few seconds after the last sample.
            for (auto& child : background) {
                const auto exit_code = child->waitExit(std::chrono::seconds(200));
                INFO(child->transcript());
                REQUIRE(exit_code == 0);
            }
            continue;
        }
        const auto result = runToEnd(command.argv, in_folder, std::chrono::seconds(180));
        INFO(command.line << "\n" << result.out << result.err);
        if (command.argv.front() == kBin + "/maghead-replay") {
            // UDP may drop a datagram on a loaded machine: then the replay cannot be exact, and says why.
            const std::string session_yaml = slurp(dir + "demo-session/session.yaml");
            INFO(session_yaml);
            if (session_yaml.find("raw_messages_missing: 0\n") != std::string::npos) {
                CHECK(result.exit_code == 0);
                CHECK(result.out.find("three-axis calibration procedure started") != std::string::npos);
                CHECK(result.out.find("reproduced within 1e-09 deg") != std::string::npos);
            } else {
                WARN("RAW messages were lost on the bus: the exact replay is not checked");
                CHECK(result.err.find("RAW messages are missing") != std::string::npos);
            }
            replay_output = result.out;
            continue;
        }
        REQUIRE(result.exit_code == 0);
    }
    const std::string page = slurp(dir + "demo-report/index.html");
    CHECK(embeddedFigures(page) == 5);
    CHECK(page.find("src='http") == std::string::npos);
    CHECK(page.find("calibration procedure finished at device time") != std::string::npos);

    // The drive after the calibration holds, as make demo scores it: well under 1 deg.
    const auto after = rowCells(page, "this run");
    REQUIRE(after.size() == 4);
    CHECK(std::stod(after[0]) > 2000);  // headings scored: 10 Hz, moving, after 250 s
    CHECK(std::stod(after[1]) < 1.0);

    // The power lines at a glance: stretches on the gyro alone where the truth says the field was
    // disturbed, the readings rejected there (or withheld, while the GNSS course led the heading),
    // the 3-sigma band no narrower than before (the gyro's drift widens it, by less than its
    // rounding while the car's iron the learning has not yet measured is most of it), the error
    // in it.
    const auto stretches = tableRows(page, "On the gyro alone (the magnetometer not used)");
    INFO(page.substr(std::min(page.find("<h2>On the gyro"), page.size()), 3000));
    int near_power_lines = 0, rejected_there = 0;
    for (const auto& row : stretches) {
        REQUIRE(row.size() == 8);
        if (row[7] != "yes") continue;
        ++near_power_lines;
        const bool rejected = row[3].rfind("rejected", 0) == 0;
        rejected_there += rejected;
        CHECK((rejected || row[3] == "withheld"));
        CHECK(std::stod(row[5]) >= std::stod(row[4]));
        CHECK(std::stod(row[6]) < std::stod(row[5]));
    }
    CHECK(near_power_lines >= 2);
    CHECK(rejected_there >= 1);  // once the magnetometer is back, the power lines' field is rejected
    checkScreenshot(dir, dir + "demo-report/index.html");

    // The same session against the course over ground of its GNSS positions: a coarser reference
    // (a position's noise over 4 s of driving), where the car drives faster than 5 m/s.
    const auto gnss =
        runToEnd(kBin + "/maghead-report",
                 {dir + "demo-session", "--gnss", "--skip-s", "250", "--out", dir + "gnss-report"},
                 std::chrono::seconds(120));
    INFO(gnss.err);
    REQUIRE(gnss.exit_code == 0);
    const auto against_gnss = rowCells(slurp(dir + "gnss-report/index.html"), "this run");
    REQUIRE(against_gnss.size() == 4);
    CHECK(std::stod(against_gnss[0]) > 1000);
    CHECK(std::stod(against_gnss[1]) < 3.0);
}

TEST_CASE("maghead-report names the file and line of bad input and exits 2", "[tools][report]") {
    const TestDirectory directory("report-bad");
    const std::string dir = directory.path + "/";
    std::ofstream(dir + "no_std.csv") << "t_s,heading_deg,is_static,mag_status\n0,1,0,used\n";
    std::ofstream(dir + "short.csv") << "# a comment\nt_s,heading_deg,heading_std_deg,is_static,mag_status\n"
                                        "0,1,0.5,0,used\n0.01,2,0.5\n";
    std::ofstream(dir + "word.csv")
        << "t_s,heading_deg,heading_std_deg,is_static,mag_status\n0,north,0.5,0,used\n";
    const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
        {{"--offline", dir + "missing.csv"}, "cannot read " + dir + "missing.csv"},
        {{"--offline", dir + "no_std.csv"}, dir + "no_std.csv:1: the header lacks column(s) heading_std_deg"},
        {{"--offline", dir + "short.csv"}, dir + "short.csv:4: 3 fields, the header has 5"},
        {{"--offline", dir + "word.csv"}, dir + "word.csv:2: heading_deg is not a number ('north')"},
    };
    // A calibration file: its device's hard iron is taken off the raw field (said on the page);
    // with two devices and none named, which one is asked for.
    std::ofstream(dir + "run.csv")
        << "t_s,heading_deg,heading_std_deg,is_static,mag_status\n0,10,0.5,0,used\n"
           "0.01,11,0.5,0,used\n";
    std::ofstream(dir + "in.csv") << "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z\n"
                                     "0,0,0,0,0,0,9.8,0.5,0.1,0.9\n0.01,0,0,0,0,0,9.8,0.5,0.1,0.9\n";
    const std::string record = "    hard_iron: [0.25, -0.5, 0.125]\n    field_intensity: 1.0\n";
    std::ofstream(dir + "one.yaml") << "format: magheadd-calibration-1\ndevices:\n  037003F8:\n" << record;
    std::ofstream(dir + "two.yaml") << "format: magheadd-calibration-1\ndevices:\n  037003F8:\n"
                                    << record << "  037003F9:\n"
                                    << record;
    const auto one =
        runToEnd(kBin + "/maghead-report", {"--offline", dir + "run.csv", "--input", dir + "in.csv",
                                            "--calibration", dir + "one.yaml", "--out", dir + "one"});
    INFO(one.err);
    REQUIRE(one.exit_code == 0);
    CHECK(slurp(dir + "one/index.html").find("hard iron [0.25, -0.5, 0.125] au") != std::string::npos);
    // A record keeps its unit: a uT record against an input in nT is converted; the Xsens
    // arbitrary unit against nT cannot be.
    std::ofstream(dir + "micro.yaml") << "format: magheadd-calibration-1\ndevices:\n  037003F8:\n"
                                      << "    mag_unit: uT\n"
                                      << record;
    const auto nano = runToEnd(kBin + "/maghead-report",
                               {"--offline", dir + "run.csv", "--input", dir + "in.csv", "--calibration",
                                dir + "micro.yaml", "--mag-unit", "nT", "--out", dir + "nano"});
    INFO(nano.err);
    REQUIRE(nano.exit_code == 0);
    CHECK(slurp(dir + "nano/index.html").find("hard iron [250, -500, 125] nT") != std::string::npos);
    const auto mixed = runToEnd(kBin + "/maghead-report",
                                {"--offline", dir + "run.csv", "--input", dir + "in.csv", "--calibration",
                                 dir + "one.yaml", "--mag-unit", "nT", "--out", dir + "mixed"});
    CHECK(mixed.exit_code == 2);
    CHECK(mixed.err.find("the record is in au, the input in nT") != std::string::npos);
    const auto two =
        runToEnd(kBin + "/maghead-report", {"--offline", dir + "run.csv", "--input", dir + "in.csv",
                                            "--calibration", dir + "two.yaml", "--out", dir + "two"});
    CHECK(two.exit_code == 2);
    CHECK(two.err.find("2 devices; name one with --device-id") != std::string::npos);

    for (const auto& [args, expected] : cases) {
        std::vector<std::string> argv = args;
        argv.insert(argv.end(), {"--out", dir + "out"});
        const auto result = runToEnd(kBin + "/maghead-report", argv);
        INFO(result.err);
        CHECK(result.exit_code == 2);
        CHECK(result.err.find(expected) != std::string::npos);
    }
}

namespace {

// One LCM event of a message, as lcm-logger writes it.
template <typename Message>
void writeEvent(lcm::LogFile& log, std::int64_t number, const std::string& channel, const Message& message) {
    std::vector<std::uint8_t> bytes(static_cast<std::size_t>(message.getEncodedSize()));
    REQUIRE(message.encode(bytes.data(), 0, static_cast<int>(bytes.size())) ==
            static_cast<int>(bytes.size()));
    lcm::LogEvent event;
    event.eventnum = number;
    event.timestamp = message.utime;
    event.channel = channel;
    event.datalen = static_cast<std::int32_t>(bytes.size());
    event.data = bytes.data();
    REQUIRE(log.writeEvent(&event) == 0);
}

}  // namespace

TEST_CASE("maghead-report refuses a wrong folder and reports a session cut short up to the damage",
          "[tools][report][session]") {
    const TestDirectory directory("report-session-bad");
    const std::string dir = directory.path + "/";
    std::filesystem::create_directories(dir + "empty");
    const auto empty = runToEnd(kBin + "/maghead-report", {dir + "empty", "--out", dir + "out"});
    CHECK(empty.exit_code == 2);
    CHECK(empty.err.find("no log-000.lcmlog (is it a session folder of maghead-log?)") != std::string::npos);
    const auto missing = runToEnd(kBin + "/maghead-report", {dir + "nothing", "--out", dir + "out"});
    CHECK(missing.exit_code == 2);
    CHECK(missing.err.find("does not exist") != std::string::npos);

    // A session of 400 headings and field samples (10 s), its log cut inside the last event.
    std::filesystem::create_directories(dir + "cut");
    const std::string log_path = dir + "cut/log-000.lcmlog";
    {
        lcm::LogFile log(log_path, "w");
        REQUIRE(log.good());
        std::int64_t number = 0;
        for (int i = 0; i < 400; ++i) {
            maghead::imu_sample_t imu{};
            imu.utime = 1'800'000'000'000'000 + i * 25'000;
            imu.device_time_us = i * 25'000;
            imu.has_device_time = imu.has_mag = true;
            imu.mag[0] = 0.5;
            imu.mag[1] = 0.1 + 0.001 * i;
            imu.mag[2] = 0.9;
            writeEvent(log, number++, "MAGHEAD_IMU", imu);
            maghead::heading_t heading{};
            heading.utime = imu.utime;
            heading.device_time_us = imu.device_time_us;
            heading.heading_true_deg = heading.heading_magnetic_deg = 0.9 * i;
            heading.heading_std_deg = 0.5;
            heading.stage = maghead::heading_t::STAGE_HEADING;
            heading.mag_status =
                i > 300 ? maghead::heading_t::MAG_REJECTED_NORM : maghead::heading_t::MAG_USED;
            heading.gyro_only = i > 340;
            writeEvent(log, number++, "MAGHEAD_HEADING", heading);
        }
    }
    std::filesystem::resize_file(log_path, std::filesystem::file_size(log_path) - 7);
    const auto cut = runToEnd(kBin + "/maghead-report", {dir + "cut", "--out", dir + "cut-report"});
    INFO(cut.out << cut.err);
    REQUIRE(cut.exit_code == 0);
    CHECK(cut.err.find("truncated after byte") != std::string::npos);
    CHECK(cut.err.find("drawing heading.png") != std::string::npos);  // the progress
    const std::string page = slurp(dir + "cut-report/index.html");
    CHECK(page.find("Damaged: ") != std::string::npos);
    CHECK(page.find("399 headings") != std::string::npos);  // the last one was in the damaged part
    CHECK(embeddedFigures(page) == 4);                      // no reference: no error figure
    const auto stretches = tableRows(page, "On the gyro alone (the magnetometer not used)");
    REQUIRE(stretches.size() == 1);
    CHECK(stretches[0][0] == "8.5");  // 341 * 25 ms after the first
    CHECK(stretches[0][3] == "rejected_norm");
}
