// maghead-dump, the program, on the real captures: every golden value of einride/xsens-go comes
// out of its JSON lines, every frame is found, and the summary counts what was wrong.
#include <unistd.h>
#include <catch2/catch.hpp>

#include <bitset>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "child_process.hpp"
#include "einride_golden.hpp"
#include "mini_json.hpp"
#include "xbus/frame.hpp"
#include "xbus/messages.hpp"

using maghead::test::JsonValue;
using maghead::xbus::test::GoldenItem;

namespace {

struct DumpResult {
    int exit_code = -1;
    std::vector<std::string> lines;
    std::string summary;
};

// Runs build/bin/maghead-dump with `argument` (and optionally a file on stdin).
DumpResult runDump(const std::string& argument, const std::string& stdin_path = "") {
    maghead::test::ChildProcess::Options options;
    options.stdin_path = stdin_path;
    const auto run = maghead::test::runToEnd({maghead::test::binPath("maghead-dump"), argument}, options);
    DumpResult result;
    result.exit_code = run.exit_code.value_or(-1);
    std::istringstream out(run.out);
    for (std::string line; std::getline(out, line);) result.lines.push_back(line);
    result.summary = run.err;
    return result;
}

double number(const std::string& text) {
    return std::strtod(text.c_str(), nullptr);
}

// The dump's key for each golden item, and the golden's options for frame and precision.
void checkVector(const GoldenItem& item, const JsonValue& line, const char* key, std::size_t& checked) {
    INFO("golden item " << item.name << " -> key " << key);
    const JsonValue* value = line.find(key);
    REQUIRE(value);
    if (item.fields.size() == 1) {
        REQUIRE(value->kind == JsonValue::Kind::Number);
        CHECK(value->number() == number(item.fields[0].second));
        ++checked;
        return;
    }
    REQUIRE(value->array.size() == item.fields.size());
    for (std::size_t i = 0; i < item.fields.size(); ++i) {
        INFO(item.fields[i].first << ": golden " << item.fields[i].second << ", dump "
                                  << value->array[i].text);
        CHECK(value->array[i].number() == number(item.fields[i].second));
        ++checked;
    }
}

void checkFrame(const GoldenItem& item, const JsonValue& line) {
    const auto comma = item.options.find(',');
    REQUIRE(comma != std::string::npos);
    const std::string golden_frame = item.options.substr(0, comma);
    const std::string expected = golden_frame == "EastNorthUp"     ? "ENU"
                                 : golden_frame == "NorthEastDown" ? "NED"
                                                                   : "NWU";
    CHECK(line.at("frame").text == expected);
}

// Checks one golden message against one JSON line; returns the keys the golden accounts for.
std::size_t checkMessage(const std::vector<GoldenItem>& golden, const JsonValue& line, std::size_t& checked) {
    std::size_t keys = 0;
    bool has_frame = false;
    for (const GoldenItem& item : golden) {
        const std::string& name = item.name;
        INFO("item " << name);
        ++keys;
        if (name == "PacketCounter") {
            CHECK(line.at("packet_counter").text == item.fields.at(0).second);
            ++checked;
        } else if (name == "SampleTimeFine") {
            CHECK(line.at("sample_time_fine").text == item.fields.at(0).second);
            ++checked;
        } else if (name == "UTCTime") {
            CHECK(line.at("utc").text == item.fields.at(0).second);
            ++checked;
        } else if (name == "StatusWord") {
            CHECK(std::bitset<32>(std::stoull(line.at("status_word").text)).to_string() ==
                  item.fields.at(0).second);
            ++checked;
        } else if (name == "StatusByte") {
            CHECK(std::bitset<8>(std::stoull(line.at("status_byte").text)).to_string() ==
                  item.fields.at(0).second);
            ++checked;
        } else if (name == "EulerAngles") {
            checkVector(item, line, "euler", checked);
            checkFrame(item, line);
            has_frame = true;
        } else if (name == "VelocityXYZ") {
            checkVector(item, line, "velocity", checked);
            checkFrame(item, line);
            has_frame = true;
        } else if (name == "Acceleration") {
            checkVector(item, line, "acc", checked);
        } else if (name == "DeltaV") {
            checkVector(item, line, "delta_v", checked);
        } else if (name == "RateOfTurn") {
            checkVector(item, line, "gyr", checked);
        } else if (name == "DeltaQ") {
            checkVector(item, line, "delta_q", checked);
        } else if (name == "LatLon") {
            checkVector(item, line, "lat_lon", checked);
        } else if (name == "AltitudeEllipsoid") {
            checkVector(item, line, "alt_ellipsoid", checked);
        } else if (name == "GNSSPVTData") {
            const JsonValue& pvt = line.at("gnss_pvt");
            const char* keys_in_order[] = {
                "itow",  "year",  "month",   "day",      "hour",  "min",      "sec",
                "valid", "t_acc", "nano",    "fix_type", "flags", "num_sv",   "reserved1",
                "lon",   "lat",   "height",  "hmsl",     "h_acc", "v_acc",    "vel_n",
                "vel_e", "vel_d", "g_speed", "head_mot", "s_acc", "head_acc", "head_veh",
                "gdop",  "pdop",  "tdop",    "vdop",     "hdop",  "ndop",     "edop"};
            REQUIRE(item.fields.size() == std::size(keys_in_order));
            REQUIRE(pvt.object.size() == item.fields.size());
            for (std::size_t i = 0; i < item.fields.size(); ++i) {
                INFO("GNSS field " << item.fields[i].first);
                CHECK(pvt.object[i].first == keys_in_order[i]);
                CHECK(pvt.object[i].second.text == item.fields[i].second);
                ++checked;
            }
        } else {
            FAIL("golden item not handled: " << name);
        }
    }
    return keys + (has_frame ? 1 : 0);
}

}  // namespace

TEST_CASE("maghead-dump reproduces every golden value of the real captures", "[xbus][dump][real]") {
    for (const char* capture : {"einride-1", "einride-2", "einride-4"}) {
        INFO("capture " << capture);
        const std::string dir = std::string(MAGHEAD_DATA_DIR) + "/xsens/" + capture;
        const auto golden = maghead::xbus::test::readGolden(dir + "/output.golden");
        for (const std::string& argument : {dir + "/output.bin", std::string("-")}) {
            INFO("argument " << argument);
            const DumpResult r = argument == "-" ? runDump("-", dir + "/output.bin") : runDump(argument);
            REQUIRE(r.exit_code == 0);
            REQUIRE(r.lines.size() == golden.size());
            std::size_t checked = 0;
            for (std::size_t i = 0; i < golden.size(); ++i) {
                INFO("message " << i << ": " << r.lines[i]);
                const JsonValue line = maghead::test::parseJson(r.lines[i]);
                // Every key of the line is accounted for by the golden message: nothing invented.
                CHECK(checkMessage(golden[i], line, checked) == line.object.size());
            }
            CHECK(checked > 2500);
            const std::string bytes =
                std::to_string(maghead::xbus::test::readBinary(dir + "/output.bin").size());
            CHECK(r.summary ==
                  "maghead-dump: " + bytes +
                      " bytes, 100 frames, 100 MTData2 messages, 0 other messages, 0 checksum "
                      "errors, 0 oversize, 0 bytes discarded, 0 unknown packets, 0 malformed packets\n");
        }
    }
}

TEST_CASE("maghead-dump on a damaged stream: replies, junk and a bad frame", "[xbus][dump]") {
    using namespace maghead::xbus;
    const std::string dir = std::string(MAGHEAD_DATA_DIR) + "/xsens/einride-1";
    auto capture = maghead::xbus::test::readBinary(dir + "/output.bin");
    std::vector<unsigned char> stream = {'j', 'u', 'n', 'k'};
    const std::uint8_t period[] = {error_code::kPeriodOutOfRange};
    const FrameBytes error = makeFrame(mid::kError, period);
    stream.insert(stream.end(), error.bytes().begin(), error.bytes().end());
    const FrameBytes ack = makeFrame(mid::kGoToConfigAck);
    stream.insert(stream.end(), ack.bytes().begin(), ack.bytes().end());
    // The first frame of the capture (4 + 0x62 + 1 = 103 bytes) with a data byte broken, then the rest.
    capture[0x62 + 4] ^= 0xFF;
    stream.insert(stream.end(), capture.begin(), capture.end());
    const std::string path =
        std::string(MAGHEAD_BIN_DIR) + "/test_dump_damaged_" + std::to_string(::getpid()) + ".bin";
    {
        std::ofstream out(path, std::ios::binary);
        out.write(reinterpret_cast<const char*>(stream.data()), static_cast<std::streamsize>(stream.size()));
    }
    const DumpResult r = runDump(path);
    std::remove(path.c_str());
    REQUIRE(r.exit_code == 0);
    REQUIRE(r.lines.size() == 2 + 99);
    CHECK(r.lines[0] == R"J({"mid":"0x42","message":"Error: period out of range (error 0x03)"})J");
    CHECK(r.lines[1] == R"J({"mid":"0x31","message":"GoToConfigAck"})J");
    CHECK(maghead::test::parseJson(r.lines[2]).at("packet_counter").text == "43399");
    CHECK(r.summary.find("101 frames, 99 MTData2 messages, 2 other messages, ") != std::string::npos);
    // 4 junk bytes and the 103 of the broken frame.
    CHECK(r.summary.find(" 1 checksum errors, 0 oversize, 107 bytes discarded,") != std::string::npos);
}

TEST_CASE("maghead-dump says what is wrong with its arguments", "[xbus][dump]") {
    const DumpResult missing = runDump("/nonexistent/capture.bin");
    CHECK(missing.exit_code == 1);
    CHECK(missing.summary ==
          "maghead-dump: cannot open /nonexistent/capture.bin: No such file or directory\n");
    CHECK(missing.lines.empty());
    CHECK(maghead::test::runToEnd(maghead::test::binPath("maghead-dump"), {}).exit_code == 2);
}
