// Host requests byte for byte, and the device's replies decoded, errors in words.
#include <catch2/catch.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "xbus/frame.hpp"
#include "xbus/messages.hpp"

using namespace maghead::xbus;
using Bytes = std::vector<std::uint8_t>;

namespace {
Bytes bytesOf(const FrameBytes& frame) {
    return {frame.bytes().begin(), frame.bytes().end()};
}
}  // namespace

TEST_CASE("requests are the documented frames", "[xbus][messages]") {
    // Checksums worked out by hand: 0x100 - (0xFF + MID + LEN) mod 256.
    CHECK(bytesOf(goToConfig()) == Bytes{0xFA, 0xFF, 0x30, 0x00, 0xD1});
    CHECK(bytesOf(goToMeasurement()) == Bytes{0xFA, 0xFF, 0x10, 0x00, 0xF1});
    CHECK(bytesOf(reqDeviceId()) == Bytes{0xFA, 0xFF, 0x00, 0x00, 0x01});
    CHECK(bytesOf(reqProductCode()) == Bytes{0xFA, 0xFF, 0x1C, 0x00, 0xE5});
    CHECK(bytesOf(reqFirmwareRevision()) == Bytes{0xFA, 0xFF, 0x12, 0x00, 0xEF});
    CHECK(bytesOf(reqOutputConfiguration()) == Bytes{0xFA, 0xFF, 0xC0, 0x00, 0x41});
    CHECK(bytesOf(reqBaudrate()) == Bytes{0xFA, 0xFF, 0x18, 0x00, 0xE9});
    CHECK(bytesOf(reset()) == Bytes{0xFA, 0xFF, 0x40, 0x00, 0xC1});
    CHECK(bytesOf(wakeUpAck()) == Bytes{0xFA, 0xFF, 0x3F, 0x00, 0xC2});
}

TEST_CASE("SetOutputConfiguration reproduces einride's recorded payload", "[xbus][messages]") {
    // outputconfig.bin of einride-1 is the payload that produced the capture.
    const std::vector<OutputSetting> settings = {
        {0x1020, 0xFFFF}, {0x1060, 0xFFFF}, {0x1010, 0xFFFF}, {0xE020, 0xFFFF}, {0x2030, 100},
        {0x4020, 100},    {0x4010, 100},    {0x8020, 100},    {0x8030, 100},    {0x5040, 100},
        {0x5020, 100},    {0xD010, 100},    {0x7010, 4}};
    const FrameBytes frame = setOutputConfiguration(settings);
    const Bytes expected_payload = {0x10, 0x20, 0xFF, 0xFF, 0x10, 0x60, 0xFF, 0xFF, 0x10, 0x10, 0xFF,
                                    0xFF, 0xE0, 0x20, 0xFF, 0xFF, 0x20, 0x30, 0x00, 0x64, 0x40, 0x20,
                                    0x00, 0x64, 0x40, 0x10, 0x00, 0x64, 0x80, 0x20, 0x00, 0x64, 0x80,
                                    0x30, 0x00, 0x64, 0x50, 0x40, 0x00, 0x64, 0x50, 0x20, 0x00, 0x64,
                                    0xD0, 0x10, 0x00, 0x64, 0x70, 0x10, 0x00, 0x04};
    REQUIRE(frame.size == 4 + expected_payload.size() + 1);
    CHECK(frame.data[2] == mid::kSetOutputConfiguration);
    CHECK(frame.data[3] == expected_payload.size());
    CHECK(Bytes(frame.data.begin() + 4, frame.data.begin() + 4 + 52) == expected_payload);

    const auto decoded = decodeOutputConfiguration(expected_payload);
    REQUIRE(decoded);
    REQUIRE(decoded->count == settings.size());
    for (std::size_t i = 0; i < settings.size(); ++i) CHECK(decoded->settings[i] == settings[i]);
    CHECK(describeOutputSetting(decoded->settings[4]) == "EulerAngles ENU Float32 at 100 Hz");
    CHECK(describeOutputSetting(decoded->settings[0]) == "PacketCounter every packet");
    CHECK(describeOutputSetting({0x2035, 400}) == "EulerAngles NED FP12.20 at 400 Hz");
    CHECK(describeOutputSetting({0x9990, 1}) == "data id 0x9990 at 1 Hz");

    CHECK_FALSE(decodeOutputConfiguration(Bytes{0x10, 0x20, 0xFF}));
    CHECK_THROWS_AS(setOutputConfiguration(std::vector<OutputSetting>(33)), std::invalid_argument);
}

TEST_CASE("baud rates map to their codes both ways", "[xbus][messages]") {
    CHECK(baudrateCode(115200) == 0x02);
    CHECK(baudrateCode(921600) == 0x80);
    CHECK(baudrateCode(460800) == 0x00);
    CHECK(baudrateCode(4000000) == 0x0D);
    CHECK_FALSE(baudrateCode(123456));
    CHECK(baudrateFromCode(0x0A) == 921600u);
    CHECK(baudrateFromCode(0x09) == 9600u);
    CHECK_FALSE(baudrateFromCode(0x55));
    const auto frame = setBaudrate(115200);
    REQUIRE(frame);
    CHECK(bytesOf(*frame) == Bytes{0xFA, 0xFF, 0x18, 0x01, 0x02, 0xE6});
    CHECK_FALSE(setBaudrate(1000));
}

TEST_CASE("identification replies decode", "[xbus][messages]") {
    CHECK(decodeDeviceId(Bytes{0x03, 0x70, 0x03, 0xF8}) == 0x037003F8u);
    CHECK(formatDeviceId(0x037003F8u) == "037003F8");
    CHECK(decodeDeviceId(Bytes{0, 0, 0, 0x01, 0x02, 0x03, 0x04, 0x05}) == 0x0102030405ull);
    CHECK(formatDeviceId(0x0102030405ull, 8) == "0000000102030405");
    CHECK_FALSE(decodeDeviceId(Bytes{1, 2, 3}));

    const std::string code = "MTi-G-710-2A8G4    ";
    CHECK(decodeProductCode(Bytes(code.begin(), code.end())) == std::string("MTi-G-710-2A8G4"));
    CHECK(decodeProductCode(Bytes{'M', 'T', 'i', 0, 0}) == std::string("MTi"));
    CHECK_FALSE(decodeProductCode(Bytes{0x01, 0x02}));
    CHECK_FALSE(decodeProductCode(Bytes{}));

    const auto fw = decodeFirmwareRevision(Bytes{1, 8, 2});
    REQUIRE(fw);
    CHECK(fw->text() == "1.8.2");
    const auto fw_long = decodeFirmwareRevision(Bytes{1, 8, 2, 0, 0, 0, 41, 0, 0, 0x30, 0x39});
    REQUIRE(fw_long);
    CHECK(fw_long->build == 41u);
    CHECK(fw_long->scm == 12345u);
    CHECK(fw_long->text() == "1.8.2 build 41 rev 12345");
    CHECK_FALSE(decodeFirmwareRevision(Bytes{1, 8}));
}

TEST_CASE("error replies say what they mean", "[xbus][messages]") {
    struct Case {
        std::uint8_t code;
        const char* words;
    };
    const Case cases[] = {{0x03, "period out of range"}, {0x04, "invalid message"},
                          {0x1E, "timer overflow"},      {0x20, "baud rate out of range"},
                          {0x21, "invalid parameter"},   {0x28, "device error"},
                          {0x29, "data overflow"},       {0x2A, "buffer overflow"}};
    for (const Case& c : cases) {
        INFO("error code " << int{c.code});
        const auto error = decodeError(Bytes{c.code});
        REQUIRE(error);
        CHECK(error->code == c.code);
        CHECK(error->text().find(c.words) != std::string::npos);
    }
    CHECK(decodeError(Bytes{0x03})->text() == "period out of range (error 0x03)");
    CHECK(decodeError(Bytes{0x77})->text() == "unknown error (error 0x77)");
    CHECK(errorMeaning(0x77).empty());

    const auto device_error = decodeError(Bytes{0x28, 1, 2, 3, 4, 5});
    REQUIRE(device_error);
    CHECK(device_error->has_detail);
    CHECK(device_error->detail == std::array<std::uint8_t, 5>{1, 2, 3, 4, 5});
    CHECK(device_error->text() ==
          "device error: try updating the firmware (error 0x28), detail 0x01 0x02 0x03 0x04 0x05");
    CHECK_FALSE(decodeError(Bytes{}));

    const auto warning = decodeWarning(Bytes{0, 0, 1, 0x2C, 9, 9});
    REQUIRE(warning);
    CHECK(warning->code == 300u);
    CHECK(warning->extra_bytes == 2);
    CHECK_FALSE(decodeWarning(Bytes{0, 1}));
}

TEST_CASE("describeFrame names each reply", "[xbus][messages]") {
    const Bytes did = {0x03, 0x70, 0x03, 0xF8};
    CHECK(describeFrame({kMasterBid, mid::kDeviceId, did}) == "DeviceID 037003F8");
    CHECK(describeFrame({kMasterBid, mid::kGoToConfigAck, {}}) == "GoToConfigAck");
    const Bytes error = {0x03};
    CHECK(describeFrame({kMasterBid, mid::kError, error}) == "Error: period out of range (error 0x03)");
    const Bytes baud = {0x80};
    CHECK(describeFrame({kMasterBid, mid::kBaudrateAck, baud}) == "BaudrateAck 921600 bps");
    const Bytes short_id = {0x01};
    CHECK(describeFrame({kMasterBid, mid::kDeviceId, short_id}) == "DeviceID (malformed, 1 bytes)");
    CHECK(describeFrame({kMasterBid, 0x99, {}}) == "unknown message 0x99");
    const Bytes config = {0x10, 0x20, 0xFF, 0xFF, 0x40, 0x23, 0x01, 0x90};
    CHECK(describeFrame({kMasterBid, mid::kOutputConfiguration, config}) ==
          "OutputConfiguration: PacketCounter every packet, Acceleration Float64 at 400 Hz");
}

TEST_CASE("configuration names map to data ids, precisions and frames", "[xbus][protocol]") {
    CHECK(dataIdFromName("Acceleration") == DataId::Acceleration);
    CHECK(dataIdFromName("rate_of_turn") == DataId::RateOfTurn);
    CHECK(dataIdFromName("RateOfTurnHR") == DataId::RateOfTurnHR);
    CHECK(dataIdFromName("magnetic-field") == DataId::MagneticField);
    CHECK(dataIdFromName("packetcounter") == DataId::PacketCounter);
    CHECK_FALSE(dataIdFromName("acceleration2"));
    CHECK_FALSE(dataIdFromName(""));
    CHECK(precisionFromName("float64") == Precision::Float64);
    CHECK(precisionFromName("FP12.20") == Precision::Fp1220);
    CHECK(precisionFromName("fp1632") == Precision::Fp1632);
    CHECK_FALSE(precisionFromName("double"));
    CHECK(frameFromName("ned") == CoordinateFrame::Ned);
    CHECK(frameFromName("NWU") == CoordinateFrame::Nwu);
    CHECK_FALSE(frameFromName("xyz"));
    // Every known id is found by its own name.
    for (std::uint16_t base = 0; base < 0xFFF0; base += 0x10) {
        if (const auto info = dataIdInfo(base)) CHECK(dataIdFromName(info->name) == info->id);
    }
}
