// The column files of data/broad against what their CSVs held (broad_digests.hpp), the C++
// reader against bad input, and the CSV the tests give maghead-offline.
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "broad_digests.hpp"
#include "child_process.hpp"
#include "column_file.hpp"

using maghead::test::ColumnFile;
using maghead::test::kBroadDigests;
using maghead::test::readColumnFile;

namespace {

const std::string kBroadDir = std::string(MAGHEAD_DATA_DIR) + "/broad/";
const std::vector<std::string> kColumns = {"t_s",    "gyr_x",  "gyr_y",  "gyr_z",  "acc_x",
                                           "acc_y",  "acc_z",  "mag_x",  "mag_y",  "mag_z",
                                           "ref_qw", "ref_qx", "ref_qy", "ref_qz", "moving"};

ColumnFile readTrial(const std::string& trial) {
    return readColumnFile(kBroadDir + trial + ".cols.xz");
}

// A CSV row as the CSV had it, each cell rounded as the file stores it (t_s: double, the rest:
// float32), to compare with a decoded row exactly.
std::vector<double> csvRow(const std::string& line) {
    std::vector<double> values;
    std::stringstream cells(line);
    std::string cell;
    while (std::getline(cells, cell, ',')) {
        const double value = std::strtod(cell.c_str(), nullptr);
        values.push_back(values.empty() ? value : static_cast<double>(static_cast<float>(value)));
    }
    return values;
}

bool same(double a, double b) {
    return a == b || (std::isnan(a) && std::isnan(b));
}

void checkRow(const ColumnFile& file, std::size_t row, const std::string& line) {
    const std::vector<double> expected = csvRow(line);
    REQUIRE(expected.size() == file.columns.size());
    for (std::size_t c = 0; c < expected.size(); ++c) {
        INFO("row " << row << ", " << file.names[c] << ": " << file.columns[c][row] << " vs the CSV's "
                    << expected[c]);
        CHECK(same(file.columns[c][row], expected[c]));
    }
}

std::vector<std::uint8_t> body(const ColumnFile& like, std::uint32_t version = 1, std::size_t drop = 0) {
    // A small valid body (2 rows, t_s double and x float), then spoilt as asked.
    std::vector<std::uint8_t> out;
    auto put = [&](const void* p, std::size_t n) {
        const auto* b = static_cast<const std::uint8_t*>(p);
        out.insert(out.end(), b, b + n);
    };
    put("MAGHCOLS", 8);
    const std::uint32_t count = 2, comment_length = static_cast<std::uint32_t>(like.comment.size());
    const std::uint64_t rows = 2;
    const double rate = 100.0;
    put(&version, 4);
    put(&count, 4);
    put(&rows, 8);
    put(&rate, 8);
    put(&comment_length, 4);
    put(like.comment.data(), like.comment.size());
    put("d\3t_s", 5);
    put("f\1x", 3);
    const double t[2] = {0.0, 0.01};
    const float x[2] = {1.5f, std::nanf("")};
    put(t, sizeof t);
    put(x, sizeof x);
    out.resize(out.size() - drop);
    return out;
}

}  // namespace

TEST_CASE("data/broad: every column file decodes to its CSV's values (rows, NaN, flags, CRC-32)",
          "[data][broad]") {
    for (const auto& expected : kBroadDigests) {
        INFO(expected.trial);
        const ColumnFile file = readTrial(expected.trial);
        CHECK(file.names == kColumns);
        REQUIRE(file.types.size() == kColumns.size());
        CHECK(file.types.front() == 'd');
        for (std::size_t c = 1; c < file.types.size(); ++c) CHECK(file.types[c] == 'f');
        CHECK(file.sample_rate_hz == 285.714286);
        CHECK(file.comment.rfind(std::string("BROAD trial ") + expected.trial + " (Laidig et al., CC BY 4.0)",
                                 0) == 0);
        REQUIRE(file.rows() == expected.rows);
        std::size_t nan_rows = 0;
        long moving = 0;
        for (std::size_t i = 0; i < file.rows(); ++i) {
            nan_rows += std::isnan(file.column("ref_qw")[i]) ? 1 : 0;
            moving += static_cast<long>(file.column("moving")[i]);
        }
        CHECK(nan_rows == expected.ref_nan_rows);
        CHECK(moving == expected.moving_rows);
        // t_s is row / (2000/7 Hz) to 1 us, exactly as the CSV printed it.
        const auto& t = file.column("t_s");
        CHECK(t.back() ==
              std::stod(std::to_string(std::round(static_cast<double>(file.rows() - 1) * 3.5e3) / 1e6)));
        CHECK(maghead::test::columnDigest(file) == expected.crc32);
    }
}

TEST_CASE("data/broad: rows copied from the CSVs come back exactly (float32, NaN, t_s as double)",
          "[data][broad]") {
    const ColumnFile b05 = readTrial("05_undisturbed_slow_rotation_with_breaks_B");
    checkRow(b05, 1000,
             "3.500000,0.002131047,0.003195698,-0.002131047,0.07720729,0.04524521,9.850261,0.554144,14.9482,"
             "-41.5066,nan,nan,nan,nan,0");
    checkRow(
        b05, 30000,
        "105.000000,0.004260349,0.002131047,-0.004260349,0.1439153,0.04034021,9.860071,0.0350307,14.8723,"
        "-41.8061,-0.9998955,-0.0061947,0.0062312,0.0114810,0");
    const ColumnFile b07 = readTrial("07_undisturbed_fast_rotation_B");
    checkRow(
        b07, 1000,
        "3.500000,0.003195698,0.003195698,-0.004260349,0.04875829,-0.006747788,9.90814,-0.113287,14.9482,"
        "-41.5815,0.9999249,0.0028600,-0.0021807,-0.0117135,0");
    checkRow(
        b07, b07.rows() - 1,
        "183.809500,0.004260349,-5.217422e-19,-0.002131047,0.09584629,-0.01655779,9.87871,-0.484083,15.4039,"
        "-40.4582,nan,nan,nan,nan,0");
    const ColumnFile b10 = readTrial("10_undisturbed_slow_translation_A");
    checkRow(b10, 0,
             "0.000000,0,0.001064651,-0.001064651,-0.1783084,-0.4161389,9.92422,0.672951,15.3691,-39.2316,"
             "0.9997349,-0.0194273,0.0122684,-0.0014615,0");
    checkRow(b10, b10.rows() - 1,
             "193.928000,0.001064651,-0.001064651,0.002131047,-0.2793514,-0.3445259,9.847702,1.27341,14.1617,"
             "-39.6785,0.9997341,-0.0194227,0.0123632,-0.0012657,0");
}

TEST_CASE("column file reader: bad files and bodies are refused, naming the problem", "[data]") {
    ColumnFile none;
    none.comment = "a comment";
    const ColumnFile good = maghead::test::decodeColumnFile(body(none), "good");
    REQUIRE(good.rows() == 2);
    CHECK(good.names == std::vector<std::string>{"t_s", "x"});
    CHECK(good.comment == "a comment");
    CHECK(good.sample_rate_hz == 100.0);
    CHECK(good.column("t_s")[1] == 0.01);
    CHECK(good.column("x")[0] == 1.5);
    CHECK(std::isnan(good.column("x")[1]));
    CHECK_THROWS_WITH(good.column("y"), Catch::Contains("no column y"));

    CHECK_THROWS_WITH(maghead::test::decodeColumnFile(body(none, 2), "v2"), Catch::Contains("v2: version 2"));
    CHECK_THROWS_WITH(maghead::test::decodeColumnFile(body(none, 1, 1), "short"),
                      Catch::Contains("short: 23 bytes of data where 2 columns of 2 rows take 24"));
    CHECK_THROWS_WITH(maghead::test::decodeColumnFile(body(none, 1, 40), "header"),
                      Catch::Contains("header: truncated"));
    auto spoilt = body(none);
    spoilt[0] = 'X';
    CHECK_THROWS_WITH(maghead::test::decodeColumnFile(spoilt, "magic"), Catch::Contains("not a column file"));

    const maghead::test::TestDirectory dir("column_file");
    std::ofstream(dir.path + "/plain.cols.xz") << "not xz at all";
    CHECK_THROWS_WITH(readColumnFile(dir.path + "/plain.cols.xz"), Catch::Contains("not a valid xz stream"));
    CHECK_THROWS_WITH(readColumnFile(dir.path + "/missing.cols.xz"), Catch::Contains("cannot open"));
    {  // a real file cut short: xz's own framing notices
        std::ifstream in(kBroadDir + "32_disturbed_attached_magnet_1cm.cols.xz", std::ios::binary);
        std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
        REQUIRE(bytes.size() > 1000);
        std::ofstream(dir.path + "/cut.cols.xz", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
    }
    CHECK_THROWS_WITH(readColumnFile(dir.path + "/cut.cols.xz"), Catch::Contains("not a valid xz stream"));
}

TEST_CASE("writeCsv: the CSV given to maghead-offline carries exactly the decoded values", "[data][broad]") {
    const ColumnFile file = readTrial("32_disturbed_attached_magnet_1cm");
    const maghead::test::TestDirectory dir("column_file_csv");
    const std::string path = dir.path + "/32.csv";
    maghead::test::writeCsv(file, path);
    std::ifstream in(path);
    std::string line;
    REQUIRE(std::getline(in, line));
    CHECK(line == "# " + file.comment);
    REQUIRE(std::getline(in, line));
    CHECK(line ==
          "t_s,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z,ref_qw,ref_qx,ref_qy,ref_qz,moving");
    std::size_t row = 0, mismatches = 0;
    while (std::getline(in, line)) {
        std::stringstream cells(line);
        std::string cell;
        for (std::size_t c = 0; std::getline(cells, cell, ','); ++c) {
            const double value = c == 0 ? std::strtod(cell.c_str(), nullptr)
                                        : static_cast<double>(std::strtof(cell.c_str(), nullptr));
            if (c >= file.columns.size() || !same(value, file.columns[c][row])) ++mismatches;
        }
        ++row;
    }
    CHECK(row == file.rows());
    CHECK(mismatches == 0);
}
