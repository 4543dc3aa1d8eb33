// The regression suite's comparison can fail: a perturbed expected file fails beyond its
// tolerance and passes within it, and the diff names the case, the field, expected and got.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include "child_process.hpp"
#include "compare.hpp"

namespace fs = std::filesystem;
using maghead::regress::compareJsonLines;
using maghead::regress::compareSummaries;
using maghead::regress::formatDiff;

namespace {

const std::string kSummary =
    "# a comment, not compared\n"
    "case: demo\n"
    "output.valid: 90\n"
    "output.final.heading_deg: 123.456\n"
    "calibration.elapsed_s: 400.000\n"
    "calibration.field_units: 1.11118\n";

std::string replaced(const std::string& text, const std::string& from, const std::string& to) {
    std::string out = text;
    const auto at = out.find(from);
    REQUIRE(at != std::string::npos);
    out.replace(at, from.size(), to);
    return out;
}

std::string readText(const std::string& path) {
    std::ifstream in(path);
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
}

void writeText(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::trunc) << text;
}

}  // namespace

TEST_CASE("regress: a summary passes within each field's tolerance and fails beyond it", "[regress]") {
    CHECK(compareSummaries(kSummary, kSummary).empty());
    CHECK(compareSummaries(kSummary, replaced(kSummary, "# a comment", "# another comment")).empty());
    // Within tolerance: 0.01 of 0.02 deg, 0.005 of 0.01 s, 0.05 % of 0.1 %.
    CHECK(compareSummaries(kSummary, replaced(kSummary, "123.456", "123.466")).empty());
    CHECK(compareSummaries(kSummary, replaced(kSummary, "400.000", "400.005")).empty());
    CHECK(compareSummaries(kSummary, replaced(kSummary, "1.11118", "1.11173")).empty());

    const auto angle = compareSummaries(kSummary, replaced(kSummary, "123.456", "123.506"));
    REQUIRE(angle.size() == 1);
    CHECK(angle[0].field == "output.final.heading_deg");
    CHECK(angle[0].expected == "123.456");
    CHECK(angle[0].got == "123.506");
    CHECK(compareSummaries(kSummary, replaced(kSummary, "400.000", "400.020")).size() == 1);
    CHECK(compareSummaries(kSummary, replaced(kSummary, "1.11118", "1.11248")).size() == 1);
    // Counts and words are exact.
    CHECK(compareSummaries(kSummary, replaced(kSummary, "valid: 90", "valid: 91")).size() == 1);
    CHECK(compareSummaries(kSummary, replaced(kSummary, "case: demo", "case: demo2")).size() == 1);

    const auto missing = compareSummaries(kSummary, replaced(kSummary, "output.valid: 90\n", ""));
    REQUIRE(missing.size() == 1);
    CHECK(missing[0].got == "(none)");
    const auto added = compareSummaries(kSummary, kSummary + "output.static: 4\n");
    REQUIRE(added.size() == 1);
    CHECK(added[0].expected == "(none)");

    const std::string diff = formatDiff("demo", "cases/demo.offline.txt", "WORK/demo.offline.txt", angle);
    CHECK(diff.find("--- expected cases/demo.offline.txt") != std::string::npos);
    CHECK(diff.find("@@ demo: 1 field differs @@") != std::string::npos);
    CHECK(diff.find("-output.final.heading_deg: 123.456\n") != std::string::npos);
    CHECK(diff.find("+output.final.heading_deg: 123.506    (off by 0.05, tolerance 0.02)") !=
          std::string::npos);
}

TEST_CASE("regress: JSON lines compare value by value", "[regress]") {
    const std::string lines =
        "# header\n"
        R"({"mid":54,"packet_counter":7,"acceleration":[0.125,-9.80665,0.5],"status":"ok"})"
        "\n{\"dump_counters\":{\"frames\":1}}\n";
    CHECK(compareJsonLines(lines, lines).empty());
    CHECK(compareJsonLines(lines, replaced(lines, "-9.80665", "-9.806650000001")).empty());

    const auto moved = compareJsonLines(lines, replaced(lines, "-9.80665", "-9.80675"));
    REQUIRE(moved.size() == 1);
    CHECK(moved[0].field == "line 2 .acceleration[1]");
    CHECK(moved[0].expected == "-9.80665");
    CHECK(moved[0].got == "-9.80675");
    CHECK(compareJsonLines(lines, replaced(lines, "\"packet_counter\":7", "\"packet_counter\":8")).size() ==
          1);
    CHECK(compareJsonLines(lines, replaced(lines, "\"ok\"", "\"bad\"")).size() == 1);
    CHECK(compareJsonLines(lines, replaced(lines, ",\"status\":\"ok\"", "")).size() == 1);
    const auto fewer = compareJsonLines(lines, replaced(lines, "{\"dump_counters\":{\"frames\":1}}\n", ""));
    REQUIRE(fewer.size() == 1);
    CHECK(fewer[0].field == "line 3");
}

TEST_CASE("regress: maghead-regress fails on a perturbed expected file and passes within tolerance",
          "[regress]") {
    const maghead::test::TestDirectory tmp("regress");
    const std::string cases = std::string(MAGHEAD_SOURCE_DIR) + "/test/regress/cases/";
    // The parked scenario: the shortest case with both files and a heading.
    for (const char* file : {"sim-parked.case", "sim-parked.dump.jsonl", "sim-parked.offline.txt"})
        fs::copy_file(cases + file, tmp.path + "/" + file);
    const std::string spec = tmp.path + "/sim-parked.case";
    const auto regress = [&] {
        return maghead::test::runToEnd(
            {maghead::test::binPath("maghead-regress"), "--work", tmp.path + "/work", spec}, {},
            std::chrono::minutes(2));
    };
    const auto as_checked_in = regress();
    INFO(as_checked_in.out << as_checked_in.err);
    CHECK(as_checked_in.exit_code == 0);

    // The summary's final heading, moved by half and by twice its tolerance (0.02 deg).
    const std::string summary_path = tmp.path + "/sim-parked.offline.txt";
    const std::string summary = readText(summary_path);
    std::smatch heading;
    REQUIRE(std::regex_search(summary, heading, std::regex("output\\.final\\.heading_deg: (\\S+)")));
    const double expected = std::stod(heading[1].str());
    const auto perturb = [&](double by) {
        char text[64];
        std::snprintf(text, sizeof text, "output.final.heading_deg: %.3f", expected + by);
        writeText(summary_path, replaced(summary, heading[0].str(), text));
    };
    perturb(0.01);
    CHECK(regress().exit_code == 0);
    perturb(0.04);
    const auto beyond = regress();
    INFO(beyond.out);
    CHECK(beyond.exit_code == 1);
    CHECK(beyond.out.find("FAIL sim-parked") != std::string::npos);
    CHECK(beyond.out.find("@@ sim-parked: 1 field differs @@") != std::string::npos);
    CHECK(beyond.out.find("-output.final.heading_deg: ") != std::string::npos);
    CHECK(beyond.out.find("+output.final.heading_deg: " + heading[1].str()) != std::string::npos);
    CHECK(beyond.out.find("(off by -0.04, tolerance 0.02)") != std::string::npos);
    writeText(summary_path, summary);

    // One decoded value of the dump, scaled by 1 + 1e-12 (within 1e-9) and by 1.001 (beyond).
    const std::string dump_path = tmp.path + "/sim-parked.dump.jsonl";
    const std::string dump = readText(dump_path);
    std::smatch value;
    REQUIRE(std::regex_search(dump, value, std::regex("\"acc\":\\[(-?[0-9.e-]+)")));
    const auto scale = [&](double by) {
        char text[64];
        std::snprintf(text, sizeof text, "%.17g", std::stod(value[1].str()) * by);
        writeText(dump_path, replaced(dump, value[0].str(), "\"acc\":[" + std::string(text)));
        return std::string(text);
    };
    scale(1.0 + 1e-12);
    CHECK(regress().exit_code == 0);
    const std::string changed = scale(1.001);
    const auto dump_changed = regress();
    INFO(dump_changed.out);
    CHECK(dump_changed.exit_code == 1);
    CHECK(dump_changed.out.find(" .acc[0]: " + changed + "\n") != std::string::npos);
    writeText(dump_path, dump);

    // A case without its expected file says what to do.
    fs::remove(summary_path);
    const auto without = regress();
    CHECK(without.exit_code == 1);
    CHECK(without.out.find("no expected file") != std::string::npos);
    CHECK(without.out.find("run `make regress-update`") != std::string::npos);
}
