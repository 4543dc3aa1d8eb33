// The truth table the monitor scores against (reading the simulator's CSV, interpolating it), the
// named-columns reader the regression suite uses, the line reader under both and the error figures.
#include <catch2/catch.hpp>

#include <cmath>
#include <fstream>
#include <string>

#include "child_process.hpp"
#include "csv.hpp"
#include "truth_table.hpp"

using maghead::test::TestDirectory;
using maghead::tools::ErrorStats;
using maghead::tools::loadTruthCsv;
using maghead::tools::TruthInterpolator;
using maghead::tools::TruthTable;

TEST_CASE("truth CSV: columns found by name, comments and blank lines skipped", "[tools][truth]") {
    TestDirectory directory("truth-csv");
    const std::string path = directory.path + "/truth.csv";
    std::ofstream(path) << "# written by maghead-sim\n"
                           "index, t_s , q_w, heading_deg\n"
                           "\n"
                           "0, 0.00, 1, 179.5\n"
                           "1, 0.01, 1, -179.5\r\n"
                           "2, 0.02, 1, -178.0\n";
    const auto result = loadTruthCsv(path);
    INFO(result.error);
    REQUIRE(result.table.has_value());
    CHECK(result.table->t_s == std::vector<double>{0.0, 0.01, 0.02});
    CHECK(result.table->heading_deg == std::vector<double>{179.5, -179.5, -178.0});

    const auto other_columns = loadTruthCsv(path, "index", "q_w");
    REQUIRE(other_columns.table.has_value());
    CHECK(other_columns.table->t_s == std::vector<double>{0.0, 1.0, 2.0});
}

TEST_CASE("truth CSV: a broken file names the line and what is wrong", "[tools][truth]") {
    TestDirectory directory("truth-bad");
    const std::string path = directory.path + "/truth.csv";
    const std::vector<std::pair<std::string, std::string>> cases = {
        {"t_s,heading_deg\n0,1\n0.1,2,3\n", path + ":3: expected 2 fields as in the header, got 3"},
        {"t_s,heading_deg\n0,1\n0.1,nan\n", path + ":3: 'heading_deg' is not a finite number: 'nan'"},
        {"t_s,heading_deg\n0,1\n", path + ":2: fewer than two data lines"},
        {"# only a comment\n", path + ":1: no header line"},
        {"time,heading_deg\n0,1\n1,2\n",
         path + ":1: the header needs columns 't_s' and 'heading_deg'; it has: time, heading_deg"},
    };
    for (const auto& [content, expected] : cases) {
        std::ofstream(path) << content;
        const auto result = loadTruthCsv(path);
        INFO("content:\n" << content);
        CHECK_FALSE(result.table.has_value());
        CHECK(result.error == expected);
    }
}

TEST_CASE("truth interpolation takes the shorter arc through north and stays within 0 .. 360 deg",
          "[tools][truth]") {
    const TruthTable table{{0.0, 1.0, 2.0, 4.0}, {350.0, 10.0, -170.0, 180.0}};
    TruthInterpolator truth(table);
    CHECK(*truth.headingAt(0.0) == Approx(350.0));
    CHECK(*truth.headingAt(0.25) == Approx(355.0));
    CHECK(*truth.headingAt(0.5) == Approx(0.0).margin(1e-9));
    CHECK(*truth.headingAt(0.75) == Approx(5.0));
    // 10 -> -170 (190) is half a turn either way: differences wrap to [-180, 180), so it turns west.
    CHECK(*truth.headingAt(1.5) == Approx(280.0));
    CHECK(*truth.headingAt(3.0) == Approx(185.0));  // -170 (190) -> 180: 10 deg the short way
    CHECK(*truth.headingAt(4.0) == Approx(180.0));
    CHECK_FALSE(truth.headingAt(-0.001).has_value());
    CHECK_FALSE(truth.headingAt(4.001).has_value());
    // Out of order: the cursor searches back and forward again.
    CHECK(*truth.headingAt(0.25) == Approx(355.0));
    CHECK(*truth.headingAt(3.5) == Approx(182.5));
    CHECK(*truth.headingAt(1.0) == Approx(10.0));
}

TEST_CASE("error figures: RMSE, mean and max of absolute error", "[tools][truth]") {
    ErrorStats stats;
    CHECK(std::isnan(stats.rmse()));
    CHECK(std::isnan(stats.mean()));
    for (const double error : {3.0, -4.0, 0.0, 0.0}) stats.add(error);
    CHECK(stats.count == 4);
    CHECK(stats.rmse() == Approx(2.5));  // sqrt(25 / 4)
    CHECK(stats.mean() == Approx(-0.25));
    CHECK(stats.max_abs == 4.0);
}

TEST_CASE("CSV columns: the asked-for columns the header has, numbers, nan and words", "[tools][csv]") {
    TestDirectory directory("csv-columns");
    const std::string path = directory.path + "/out.csv";
    std::ofstream(path) << "# maghead-offline\n"
                           "t_s,heading_deg,mag_status\n"
                           "0.00,nan,learning_reference\n"
                           "0.01,12.5,used\n";
    const auto result =
        maghead::tools::loadCsvColumns(path, {"t_s", "heading_deg", "roll_deg"}, {"mag_status"});
    INFO(result.error);
    REQUIRE(result.table.has_value());
    const auto& table = *result.table;
    CHECK(table.rows == 2);
    CHECK(table.number("roll_deg") == nullptr);
    REQUIRE(table.number("heading_deg") != nullptr);
    CHECK(std::isnan((*table.number("heading_deg"))[0]));
    CHECK((*table.number("heading_deg"))[1] == 12.5);
    CHECK(*table.word("mag_status") == std::vector<std::string>{"learning_reference", "used"});

    std::ofstream(path) << "t_s,heading_deg\n0,1\n0.1,used\n";
    const auto bad = maghead::tools::loadCsvColumns(path, {"t_s", "heading_deg"});
    CHECK_FALSE(bad.table.has_value());
    CHECK(bad.error == path + ":3: 'heading_deg' is not a number: 'used'");
}

TEST_CASE("CSV lines: each check sees its line and a problem is named with the file and line",
          "[tools][csv]") {
    TestDirectory directory("csv-lines");
    const std::string path = directory.path + "/a.csv";
    std::ofstream(path) << "# comment\n"
                           " t_s , x\n"
                           "0.5, 1\n"
                           "\n"
                           "0.25,nan\n";
    std::vector<std::string> header;
    std::vector<double> t;
    bool finished = false;
    const auto keep_header = [&](const maghead::tools::CsvFields& fields) {
        for (const auto field : fields) header.emplace_back(field);
        return std::string();
    };
    const auto keep_time = [&](const maghead::tools::CsvFields& fields) {
        t.push_back(maghead::tools::parseNumber(fields[0]).value_or(-1.0));
        if (!maghead::tools::parseNumberOrNan(fields[1])) return std::string("x is not a number");
        return t.size() == 2 && t[1] < t[0] ? std::string("t_s goes backwards") : std::string();
    };
    const std::string problem = maghead::tools::readCsvLines(path, "test file", keep_header, keep_time, [&] {
        finished = true;
        return std::string();
    });
    CHECK(header == std::vector<std::string>{"t_s", "x"});
    CHECK(t == std::vector<double>{0.5, 0.25});
    CHECK(problem == path + ":5: t_s goes backwards");
    CHECK_FALSE(finished);  // the first problem ends the reading
    CHECK(maghead::tools::columnIndex({"t_s", "x"}, "x") == 1u);
    CHECK_FALSE(maghead::tools::columnIndex({"t_s", "x"}, "y"));
    CHECK_FALSE(maghead::tools::parseNumber("nan"));
    CHECK_FALSE(maghead::tools::parseNumber("1.5x"));
    CHECK(std::isnan(*maghead::tools::parseNumberOrNan("NaN")));
    CHECK(maghead::tools::readCsvLines(directory.path + "/none.csv", "test file", keep_header, keep_time, [] {
              return std::string();
          }) == directory.path + "/none.csv: cannot open the test file");
}
