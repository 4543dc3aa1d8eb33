// maghead-report, the real script, on make demo's drive as the README's recipe makes it: simulated
// with its truth, estimated by maghead-offline with and without the calibration procedure,
// reported; and its errors on bad input. Where Chromium is installed the page is rendered headless and the
// screenshot checked.
#include <catch2/catch.hpp>

#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "child_process.hpp"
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

}  // namespace

TEST_CASE("maghead-report shows make demo's drive: five figures and the tables before and after calibration",
          "[tools][report]") {
    const TestDirectory directory("report");
    const std::string dir = directory.path + "/";
    // The README's recipe, run as written in the test's folder.
    const auto recipe = maghead::test::readmeRecipe(MAGHEAD_SOURCE_DIR, "### Reports");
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
    // Self-contained: every figure is in the page, none is fetched. (No std::regex over the page:
    // libstdc++'s recursion overflows the stack on a quarter of a megabyte of base64.)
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
    CHECK(figures == 5);
    CHECK(page.find("src='http") == std::string::npos);
    for (const char* caption :
         {"Heading against the reference", "Heading error with the published 3-sigma band",
          "Magnetometer used or rejected", "Modulus of the magnetic field", "Coverage"})
        CHECK(page.find(caption) != std::string::npos);

    // The drive in the paper's form: calibrated well under 1 deg RMSE, without calibration worse.
    const auto after = rowCells(page, "this run");
    const auto before = rowCells(page, "without calibration");
    REQUIRE(after.size() == 4);
    REQUIRE(before.size() == 4);
    CHECK(std::stod(after[0]) > 20000);  // samples scored: the drive after 250 s, moving
    CHECK(std::stod(after[1]) < 1.0);
    CHECK(std::stod(before[1]) > 3.0 * std::stod(after[1]));
    // The segments between stops: both kinds, each with its mean and max.
    CHECK(page.find("<td>moving</td>") != std::string::npos);
    CHECK(page.find("<td>static</td>") != std::string::npos);

    const std::string chromium_path = programPath("chromium");
    if (chromium_path.empty()) {
        WARN("chromium is not installed: the screenshot of the report is not checked");
        return;
    }
    const std::string shot = dir + "shot.png";
    const auto chromium =
        runToEnd(chromium_path,
                 {"--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                  "--window-size=1200,2600", "--screenshot=" + shot, "file://" + dir + "report/index.html"},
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
    CHECK(slurp(dir + "one/index.html").find("hard iron [0.25, -0.5, 0.125]") != std::string::npos);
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
