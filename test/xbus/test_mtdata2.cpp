// MTData2: hand-built byte vectors for every id and precision, malformed and unknown packets,
// and the three real captures decoded value for value as einride/xsens-go's golden files say.
#include <catch2/catch.hpp>

#include <bitset>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "einride_golden.hpp"
#include "stream_helpers.hpp"
#include "xbus/framer.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/mtdata2_builder.hpp"

using namespace maghead::xbus;
using Bytes = std::vector<std::uint8_t>;

namespace {

MtData2 decode(const Bytes& payload) {
    return decodeMtData2(payload);
}

}  // namespace

TEST_CASE("hand-built vectors decode to the values they encode", "[xbus][mtdata2]") {
    SECTION("integers, UTC and status") {
        const Bytes payload = {
            0x10, 0x20, 0x02, 0xA9, 0x86,                                // PacketCounter 43398
            0x10, 0x60, 0x04, 0x03, 0x14, 0xED, 0x53,                    // SampleTimeFine 51703123
            0x10, 0x70, 0x04, 0x00, 0x00, 0x01, 0x2C,                    // SampleTimeCoarse 300
            0x10, 0x10, 0x0C, 0x07, 0x44, 0x0B, 0xE0, 0x07, 0xE3, 0x01,  // UtcTime 121900000 ns,
            0x14, 0x0D, 0x2F, 0x18, 0x37,                                //   2019-01-20 13:47:24 flags 0x37
            0xE0, 0x20, 0x04, 0x01, 0x80, 0x00, 0x07,                    // StatusWord
            0xE0, 0x10, 0x01, 0x05,                                      // StatusByte
            0x30, 0x10, 0x04, 0x00, 0x01, 0x8A, 0x92,                    // BaroPressure 101010 Pa
        };
        const MtData2 m = decode(payload);
        CHECK(m.packet_counter == 43398);
        CHECK(m.sample_time_fine == 51703123u);
        CHECK(m.sample_time_coarse == 300u);
        REQUIRE(m.utc_time);
        CHECK(*m.utc_time == UtcTime{121900000, 2019, 1, 20, 13, 47, 24, 0x37});
        CHECK(m.status_word == 0x01800007u);
        CHECK(m.status_byte == 0x05);
        CHECK(m.baro_pressure == 101010u);
        CHECK(m.packets == 7);
        CHECK(m.unknown_packets == 0);
        CHECK(m.malformed_packets == 0);
        CHECK_FALSE(m.acceleration);
        CHECK_FALSE(m.gnss_pvt);
    }
    SECTION("Float32: acceleration from the real capture") {
        const MtData2 m = decode(
            {0x40, 0x20, 0x0C, 0xBC, 0x8E, 0x54, 0x66, 0xC0, 0xE8, 0x2F, 0x10, 0xBF, 0x9A, 0xD2, 0x9E});
        REQUIRE(m.acceleration);
        CHECK(m.acceleration->precision == Precision::Float32);
        CHECK(m.acceleration->values ==
              std::array<double, 3>{-0.017374228686094284, -7.255744934082031, -1.209552526473999});
    }
    SECTION("FP12.20: int32 / 2^20") {
        const MtData2 m = decode({0x80, 0x21, 0x0C, 0x00, 0x10, 0x00, 0x00,  // 1.0
                                  0xFF, 0xF0, 0x00, 0x00,                    // -1.0
                                  0x00, 0x00, 0x00, 0x01});                  // 2^-20
        REQUIRE(m.rate_of_turn);
        CHECK(m.rate_of_turn->precision == Precision::Fp1220);
        CHECK(m.rate_of_turn->values == std::array<double, 3>{1.0, -1.0, 1.0 / 1048576.0});
    }
    SECTION("FP16.32: fraction first, then the signed integer part") {
        const MtData2 m = decode({0xC0, 0x22, 0x12, 0x80, 0x00, 0x00, 0x00, 0x00, 0x01,  // 1.5
                                  0x80, 0x00, 0x00, 0x00, 0xFF, 0xFF,                    // -0.5
                                  0x00, 0x00, 0x00, 0x01, 0x7F, 0xFF});                  // 32767 + 2^-32
        REQUIRE(m.magnetic_field);
        CHECK(m.magnetic_field->precision == Precision::Fp1632);
        CHECK(m.magnetic_field->values == std::array<double, 3>{1.5, -0.5, 32767.0 + 1.0 / 4294967296.0});
    }
    SECTION("Float64") {
        const MtData2 m = decode({0x50, 0x23, 0x08, 0x40, 0x54, 0x59, 0x99, 0x99, 0x99, 0x99, 0x9A});  // 81.4
        REQUIRE(m.altitude_ellipsoid);
        CHECK(m.altitude_ellipsoid->precision == Precision::Float64);
        CHECK(m.altitude_ellipsoid->values[0] == 81.4);
    }
    SECTION("frame bits: ENU 0, NED 4, NWU 8 for orientation and velocity") {
        const MtData2 enu = decode({0x20, 0x30, 0x0C, 0x3F, 0x80, 0, 0, 0x40, 0, 0, 0, 0x40, 0x40, 0, 0});
        const MtData2 ned = decode({0x20, 0x34, 0x0C, 0x3F, 0x80, 0, 0, 0x40, 0, 0, 0, 0x40, 0x40, 0, 0});
        const MtData2 nwu = decode({0xD0, 0x19, 0x0C, 0x00, 0x10, 0, 0, 0x00, 0x20, 0, 0, 0x00, 0x30, 0, 0});
        REQUIRE(enu.euler_angles);
        REQUIRE(ned.euler_angles);
        REQUIRE(nwu.velocity);
        CHECK(enu.euler_angles->frame == CoordinateFrame::Enu);
        CHECK(ned.euler_angles->frame == CoordinateFrame::Ned);
        CHECK(ned.euler_angles->values == std::array<double, 3>{1.0, 2.0, 3.0});
        CHECK(nwu.velocity->frame == CoordinateFrame::Nwu);
        CHECK(nwu.velocity->precision == Precision::Fp1220);
        CHECK(nwu.velocity->values == std::array<double, 3>{1.0, 2.0, 3.0});
    }
    SECTION("GnssPvtData: the 94 bytes of a real capture") {
        // Copied from einride-1/output.bin (message 18).
        const Bytes pvt_packet = {
            0x70, 0x10, 0x5E, 0x02, 0xF5, 0xC9, 0x2A, 0x07, 0xE3, 0x01, 0x14, 0x0D, 0x2F, 0x18,
            0x37, 0x00, 0x00, 0x00, 0x05, 0x0E, 0xE3, 0x2A, 0x24, 0x03, 0x01, 0x0B, 0x00, 0x07,
            0x15, 0x22, 0xE8, 0x22, 0x61, 0x2F, 0x55, 0x00, 0x01, 0x3F, 0x71, 0x00, 0x00, 0xA9,
            0x2A, 0x00, 0x00, 0x08, 0xD3, 0x00, 0x00, 0x08, 0x18, 0xFF, 0xFF, 0xFF, 0xE5, 0x00,
            0x00, 0x00, 0x0A, 0xFF, 0xFF, 0xFF, 0xFE, 0x00, 0x00, 0x00, 0x1D, 0x00, 0x00, 0x00,
            0x00, 0x00, 0x00, 0x01, 0x5E, 0x00, 0xE5, 0x51, 0x9A, 0x00, 0x02, 0x00, 0x00, 0x00,
            0x9A, 0x00, 0x8B, 0x00, 0x44, 0x00, 0x70, 0x00, 0x53, 0x00, 0x37, 0x00, 0x3E};
        const MtData2 m = decode(pvt_packet);
        REQUIRE(m.gnss_pvt);
        const GnssPvt& p = *m.gnss_pvt;
        CHECK(p.itow == 49662250u);
        CHECK(p.year == 2019);
        CHECK(p.month == 1);
        CHECK(p.day == 20);
        CHECK(p.hour == 13);
        CHECK(p.min == 47);
        CHECK(p.sec == 24);
        CHECK(p.valid == 55);
        CHECK(p.t_acc == 5u);
        CHECK(p.nano == 249768484);
        CHECK(p.fix_type == 3);
        CHECK(p.flags == 1);
        CHECK(p.num_sv == 11);
        CHECK(p.lon == 118825704);
        CHECK(p.lat == 576794453);
        CHECK(p.height == 81777);
        CHECK(p.hmsl == 43306);
        CHECK(p.h_acc == 2259u);
        CHECK(p.v_acc == 2072u);
        CHECK(p.vel_n == -27);
        CHECK(p.vel_e == 10);
        CHECK(p.vel_d == -2);
        CHECK(p.g_speed == 29);
        CHECK(p.head_mot == 0);
        CHECK(p.s_acc == 350u);
        CHECK(p.head_acc == 15028634u);
        CHECK(p.head_veh == 131072);
        CHECK(p.gdop == 154);
        CHECK(p.pdop == 139);
        CHECK(p.tdop == 68);
        CHECK(p.vdop == 112);
        CHECK(p.hdop == 83);
        CHECK(p.ndop == 55);
        CHECK(p.edop == 62);
    }
    SECTION("GnssSatInfo: 8 + 4 N bytes") {
        const MtData2 m = decode({0x70, 0x20, 0x10, 0x00, 0x00, 0x00, 0x64, 0x02, 0x00, 0x00, 0x00,  //
                                  0x00, 0x05, 0x2A, 0x0D, 0x06, 0x11, 0x1E, 0x0C});
        REQUIRE(m.gnss_sat_info);
        CHECK(m.gnss_sat_info->itow == 100u);
        CHECK(m.gnss_sat_info->num_svs == 2);
        REQUIRE(m.gnss_sat_info->count == 2);
        CHECK(m.gnss_sat_info->satellites[0] == GnssSatellite{0, 5, 42, 13});
        CHECK(m.gnss_sat_info->satellites[1] == GnssSatellite{6, 17, 30, 12});
    }
}

TEST_CASE("every real item round-trips in every precision and frame", "[xbus][mtdata2]") {
    struct Case {
        DataId id;
        std::size_t count;
        std::optional<Reals<1>> MtData2::*one = nullptr;
    };
    const Precision precisions[] = {Precision::Float32, Precision::Fp1220, Precision::Fp1632,
                                    Precision::Float64};
    // Values exactly representable in all four precisions, so that equality is exact.
    const std::vector<double> values = {1.5, -2.25, 0.125, -0.0625, 3.0, -1.0, 0.5, 7.75, -8.0};
    for (const DataId id :
         {DataId::Temperature, DataId::Quaternion, DataId::RotationMatrix, DataId::EulerAngles,
          DataId::DeltaV, DataId::Acceleration, DataId::FreeAcceleration, DataId::AccelerationHR,
          DataId::AltitudeEllipsoid, DataId::PositionEcef, DataId::LatLon, DataId::RateOfTurn, DataId::DeltaQ,
          DataId::RateOfTurnHR, DataId::MagneticField, DataId::VelocityXYZ}) {
        const auto info = dataIdInfo(static_cast<std::uint16_t>(id));
        REQUIRE(info);
        for (const Precision precision : precisions) {
            for (const CoordinateFrame frame :
                 {CoordinateFrame::Enu, CoordinateFrame::Ned, CoordinateFrame::Nwu}) {
                if (!info->has_frame && frame != CoordinateFrame::Enu) continue;
                INFO(info->name << " " << precisionName(precision) << " " << frameName(frame));
                MtData2Builder builder;
                builder.addPacketCounter(7).addReals(
                    id, std::span<const double>(values.data(), info->real_count), precision, frame);
                const auto payload = builder.payload();
                CHECK(payload.size() == 5 + 3 + info->real_count * realSize(precision));
                // The id on the wire carries precision and frame bits.
                CHECK(((payload[5] << 8) | payload[6]) == makeDataId(id, precision, frame));
                const MtData2 m = decodeMtData2(payload);
                CHECK(m.malformed_packets == 0);
                CHECK(m.unknown_packets == 0);
                CHECK(m.packet_counter == 7);
                // Re-encoding the decoded message gives the same bytes: every item landed in its field.
                MtData2Builder again;
                again.addMessage(m);
                CHECK(Bytes(again.payload().begin(), again.payload().end()) ==
                      Bytes(payload.begin(), payload.end()));
            }
        }
    }
}

TEST_CASE("a whole message with every item survives encode and decode", "[xbus][mtdata2]") {
    MtData2 sent;
    sent.packet_counter = 65535;
    sent.sample_time_fine = 863999999;
    sent.sample_time_coarse = 86399;
    sent.utc_time = UtcTime{999999999, 2026, 12, 13, 23, 59, 59, 0x07};
    sent.temperature = Reals<1>{{31.5}, Precision::Float64, CoordinateFrame::Enu};
    sent.quaternion = Reals<4>{{0.5, -0.5, 0.5, -0.5}, Precision::Fp1632, CoordinateFrame::Ned};
    sent.rotation_matrix = Reals<9>{{1, 0, 0, 0, 1, 0, 0, 0, 1}, Precision::Float32, CoordinateFrame::Nwu};
    sent.euler_angles = Reals<3>{{-179.5, 89.0, 0.25}, Precision::Fp1220, CoordinateFrame::Ned};
    sent.baro_pressure = 99000;
    sent.delta_v = Reals<3>{{0.001953125, 0, -0.09765625}, Precision::Float32, CoordinateFrame::Enu};
    sent.acceleration = Reals<3>{{0.25, -9.8125, 1.5}, Precision::Float64, CoordinateFrame::Enu};
    sent.free_acceleration = Reals<3>{{0.5, 0.5, -0.5}, Precision::Fp1632, CoordinateFrame::Enu};
    sent.acceleration_hr = Reals<3>{{1, 2, 3}, Precision::Fp1220, CoordinateFrame::Enu};
    sent.altitude_ellipsoid = Reals<1>{{81.40305952112067}, Precision::Float64, CoordinateFrame::Enu};
    sent.position_ecef = Reals<3>{{3.25e6, 0.5e6, 5.375e6}, Precision::Float64, CoordinateFrame::Enu};
    sent.lat_lon = Reals<2>{{57.6794443, 11.8825741}, Precision::Float64, CoordinateFrame::Enu};
    sent.gnss_pvt = GnssPvt{};
    sent.gnss_pvt->lat = -123456789;
    sent.gnss_pvt->edop = 65535;
    sent.gnss_sat_info = GnssSatInfo{};
    sent.gnss_sat_info->count = GnssSatInfo::kMaxSatellites;
    sent.gnss_sat_info->num_svs = GnssSatInfo::kMaxSatellites;
    for (std::size_t i = 0; i < GnssSatInfo::kMaxSatellites; ++i)
        sent.gnss_sat_info->satellites[i] = {static_cast<std::uint8_t>(i % 7), static_cast<std::uint8_t>(i),
                                             static_cast<std::uint8_t>(20 + i), 0x0F};
    sent.rate_of_turn = Reals<3>{{0.0078125, -0.015625, 0.03125}, Precision::Float32, CoordinateFrame::Enu};
    sent.delta_q = Reals<4>{{1, 0, 0, 0}, Precision::Float64, CoordinateFrame::Enu};
    sent.rate_of_turn_hr = Reals<3>{{-1, -2, -3}, Precision::Fp1632, CoordinateFrame::Enu};
    sent.magnetic_field = Reals<3>{{0.375, -0.125, 0.875}, Precision::Fp1220, CoordinateFrame::Enu};
    sent.velocity = Reals<3>{{-0.5, 0.25, 12.0}, Precision::Float32, CoordinateFrame::Nwu};
    sent.status_byte = 0x07;
    sent.status_word = 0x01800007;

    MtData2Builder builder;
    builder.addMessage(sent);
    REQUIRE_FALSE(builder.overflowed());
    // Larger than 254 bytes: the frame needs the extended length.
    REQUIRE(builder.payload().size() > kMaxStandardDataLength);
    const FrameBytes frame = builder.frame();
    CHECK(frame.data[3] == kExtendedLengthMarker);

    std::vector<maghead::xbus::test::OwnedFrame> frames =
        maghead::xbus::test::frameAll({frame.bytes().begin(), frame.bytes().end()}, 1);
    REQUIRE(frames.size() == 1);
    MtData2 got = decodeMtData2(frames[0].payload);
    CHECK(got.packets == 25);
    got.packets = 0;
    CHECK(got == sent);

    // Decoding into a message that held every item leaves nothing of it behind.
    MtData2Builder small;
    small.addPacketCounter(3).addRaw(0x9990, {1});
    MtData2 reused = got;
    decodeMtData2(small.payload(), reused);
    CHECK(reused == decodeMtData2(small.payload()));
    CHECK(reused.packet_counter == 3);
    CHECK_FALSE(reused.gnss_sat_info);
}

TEST_CASE("missing items are absent, not zero", "[xbus][mtdata2]") {
    MtData2Builder builder;
    builder.addPacketCounter(0).addReals(DataId::Acceleration, {0.0, 0.0, 0.0});
    const MtData2 m = decodeMtData2(builder.payload());
    CHECK(m.packet_counter == 0);
    REQUIRE(m.acceleration);
    CHECK_FALSE(m.sample_time_fine);
    CHECK_FALSE(m.rate_of_turn);
    CHECK_FALSE(m.magnetic_field);
    CHECK_FALSE(m.euler_angles);
    CHECK_FALSE(m.status_word);
    CHECK(decodeMtData2(std::span<const std::uint8_t>{}) == MtData2{});
}

TEST_CASE("unknown ids are skipped and counted, the rest is decoded", "[xbus][mtdata2]") {
    MtData2Builder builder;
    builder.addPacketCounter(1)
        .addRaw(0x9990, {1, 2, 3})
        .addRaw(0x0000, {})
        .addReals(DataId::RateOfTurn, {1.0, 2.0, 3.0})
        .addRaw(0xF0F0, {0xFA, 0xFF});
    const MtData2 m = decodeMtData2(builder.payload());
    CHECK(m.unknown_packets == 3);
    CHECK(m.last_unknown_id == 0xF0F0);
    CHECK(m.malformed_packets == 0);
    CHECK(m.packet_counter == 1);
    REQUIRE(m.rate_of_turn);
    CHECK(m.rate_of_turn->values == std::array<double, 3>{1.0, 2.0, 3.0});
    CHECK_FALSE(m.truncated);
}

TEST_CASE("a packet whose length does not fit its id is an error for that packet only", "[xbus][mtdata2]") {
    struct Bad {
        std::uint16_t id;
        std::size_t length;
    };
    // Wrong lengths for each kind of item, and the undefined frame value 3 (bits 0x0C).
    const Bad bad_packets[] = {{0x1020, 4},  {0x1060, 2},  {0x1010, 11}, {0x4020, 8},
                               {0x4023, 12}, {0x2031, 16}, {0x2022, 36}, {0x203C, 12},
                               {0xD01C, 12}, {0x7010, 93}, {0x7020, 9},  {0x7020, 7},
                               {0xE010, 4},  {0xE020, 1},  {0x3010, 2},  {0x8030, 12}};
    for (const Bad& bad : bad_packets) {
        INFO("id 0x" << std::hex << bad.id << " length " << std::dec << bad.length);
        MtData2Builder builder;
        builder.addSampleTimeFine(5);
        builder.addRaw(bad.id, Bytes(bad.length, 0x11));
        builder.addStatusWord(3);
        const MtData2 m = decodeMtData2(builder.payload());
        CHECK(m.malformed_packets == 1);
        CHECK(m.last_malformed_id == bad.id);
        CHECK(m.sample_time_fine == 5u);
        CHECK(m.status_word == (bad.id == 0xE020 ? std::optional<std::uint32_t>{3} : 3u));
        CHECK_FALSE(m.truncated);
        // Nothing of the bad packet appears.
        CHECK_FALSE(m.acceleration);
        CHECK_FALSE(m.euler_angles);
        CHECK_FALSE(m.gnss_pvt);
        CHECK_FALSE(m.gnss_sat_info);
        CHECK_FALSE(m.delta_q);
    }
}

TEST_CASE("a payload cut inside a packet keeps the packets before the cut", "[xbus][mtdata2]") {
    MtData2Builder builder;
    builder.addPacketCounter(9).addReals(DataId::Acceleration, {1.0, 2.0, 3.0});
    const auto full = builder.payload();
    for (std::size_t cut = 6; cut < full.size(); ++cut) {
        INFO("cut at " << cut);
        MtData2 m;
        CHECK_FALSE(decodeMtData2(full.first(cut), m));
        CHECK(m.truncated);
        CHECK(m.packet_counter == 9);
        CHECK_FALSE(m.acceleration);
    }
}

// ---------------------------------------------------------------------------------------------
// Real captures against einride/xsens-go's golden output.

namespace {

using maghead::xbus::test::GoldenItem;
using maghead::xbus::test::GoldenMessage;

double number(const std::string& text) {
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != '\0') FAIL("not a number in the golden file: '" << text << "'");
    return value;
}

std::string expectedOptions(const GoldenItem& item) {
    return item.options;
}

std::string goldenPrecision(Precision p) {
    switch (p) {
        case Precision::Float32:
            return "Float32";
        case Precision::Fp1220:
            return "FP1220";
        case Precision::Fp1632:
            return "FP1632";
        case Precision::Float64:
            return "Float64";
    }
    return "?";
}

std::string goldenFrame(CoordinateFrame f) {
    switch (f) {
        case CoordinateFrame::Enu:
            return "EastNorthUp";
        case CoordinateFrame::Ned:
            return "NorthEastDown";
        case CoordinateFrame::Nwu:
            return "NorthWestUp";
    }
    return "?";
}

template <std::size_t N>
void checkReals(const GoldenItem& item, const std::optional<Reals<N>>& reals, bool has_frame,
                std::size_t& values_checked) {
    INFO("item " << item.name << "(" << item.options << ")");
    REQUIRE(reals.has_value());
    const std::string options = has_frame
                                    ? goldenFrame(reals->frame) + "," + goldenPrecision(reals->precision)
                                    : goldenPrecision(reals->precision);
    CHECK(options == expectedOptions(item));
    REQUIRE(item.fields.size() == N);
    for (std::size_t i = 0; i < N; ++i) {
        INFO("field " << item.fields[i].first << ": expected " << item.fields[i].second << ", got "
                      << reals->values[i]);
        CHECK(reals->values[i] == number(item.fields[i].second));
        ++values_checked;
    }
}

std::int64_t integer(const std::string& text) {
    return static_cast<std::int64_t>(std::stoll(text));
}

// Checks one golden item against the decoded message; returns the number of values compared.
void checkItem(const GoldenItem& item, const MtData2& m, std::size_t& values_checked) {
    const auto& f = item.fields;
    const std::string& name = item.name;
    INFO("item " << name);
    if (name == "PacketCounter") {
        REQUIRE(m.packet_counter);
        CHECK(*m.packet_counter == integer(f.at(0).second));
        ++values_checked;
    } else if (name == "SampleTimeFine") {
        REQUIRE(m.sample_time_fine);
        CHECK(*m.sample_time_fine == integer(f.at(0).second));
        ++values_checked;
    } else if (name == "UTCTime") {
        REQUIRE(m.utc_time);
        // 2019-01-20T13:47:24.1219Z: Go's RFC 3339 with trailing zeros of the fraction cut.
        const std::string& t = f.at(0).second;
        const UtcTime& u = *m.utc_time;
        CHECK(integer(t.substr(0, 4)) == u.year);
        CHECK(integer(t.substr(5, 2)) == u.month);
        CHECK(integer(t.substr(8, 2)) == u.day);
        CHECK(integer(t.substr(11, 2)) == u.hour);
        CHECK(integer(t.substr(14, 2)) == u.minute);
        CHECK(integer(t.substr(17, 2)) == u.second);
        std::int64_t ns = 0;
        if (t.size() > 20 && t[19] == '.') {
            std::string fraction = t.substr(20, t.size() - 21);
            fraction.resize(9, '0');
            ns = integer(fraction);
        }
        CHECK(ns == u.nanoseconds);
        values_checked += 7;
    } else if (name == "StatusWord") {
        REQUIRE(m.status_word);
        CHECK(std::bitset<32>(*m.status_word).to_string() == f.at(0).second);
        ++values_checked;
    } else if (name == "StatusByte") {
        REQUIRE(m.status_byte);
        CHECK(std::bitset<8>(*m.status_byte).to_string() == f.at(0).second);
        ++values_checked;
    } else if (name == "EulerAngles") {
        checkReals(item, m.euler_angles, true, values_checked);
    } else if (name == "Acceleration") {
        checkReals(item, m.acceleration, false, values_checked);
    } else if (name == "DeltaV") {
        checkReals(item, m.delta_v, false, values_checked);
    } else if (name == "RateOfTurn") {
        checkReals(item, m.rate_of_turn, false, values_checked);
    } else if (name == "DeltaQ") {
        checkReals(item, m.delta_q, false, values_checked);
    } else if (name == "LatLon") {
        checkReals(item, m.lat_lon, false, values_checked);
    } else if (name == "AltitudeEllipsoid") {
        checkReals(item, m.altitude_ellipsoid, false, values_checked);
    } else if (name == "VelocityXYZ") {
        checkReals(item, m.velocity, true, values_checked);
    } else if (name == "GNSSPVTData") {
        REQUIRE(m.gnss_pvt);
        const GnssPvt& p = *m.gnss_pvt;
        const std::pair<const char*, std::int64_t> expected[] = {
            {"ITOW", p.itow},        {"Year", p.year},
            {"Month", p.month},      {"Day", p.day},
            {"Hour", p.hour},        {"Min", p.min},
            {"Sec", p.sec},          {"Valid", p.valid},
            {"TAcc", p.t_acc},       {"Nano", p.nano},
            {"FixType", p.fix_type}, {"Flags", p.flags},
            {"NumSV", p.num_sv},     {"Reserved1", p.reserved1},
            {"Lon", p.lon},          {"Lat", p.lat},
            {"Height", p.height},    {"HMSL", p.hmsl},
            {"HAcc", p.h_acc},       {"VAcc", p.v_acc},
            {"VelN", p.vel_n},       {"VelE", p.vel_e},
            {"VelD", p.vel_d},       {"GSpeed", p.g_speed},
            {"HeadMot", p.head_mot}, {"SAcc", p.s_acc},
            {"HeadAcc", p.head_acc}, {"HeadVeh", p.head_veh},
            {"GDOP", p.gdop},        {"PDOP", p.pdop},
            {"TDOP", p.tdop},        {"VDOP", p.vdop},
            {"HDOP", p.hdop},        {"NDOP", p.ndop},
            {"EDOP", p.edop}};
        REQUIRE(f.size() == std::size(expected));
        for (std::size_t i = 0; i < f.size(); ++i) {
            INFO("GNSS PVT field " << f[i].first);
            CHECK(f[i].first == expected[i].first);
            CHECK(integer(f[i].second) == expected[i].second);
            ++values_checked;
        }
    } else {
        FAIL("golden item not handled by this test: " << name);
    }
}

std::size_t countItems(const MtData2& m) {
    return m.packets - m.unknown_packets - m.malformed_packets;
}

}  // namespace

TEST_CASE("real captures decode exactly as einride/xsens-go does", "[xbus][mtdata2][real]") {
    for (const char* capture : {"einride-1", "einride-2", "einride-4"}) {
        INFO("capture " << capture);
        const std::string dir = std::string(MAGHEAD_DATA_DIR) + "/xsens/" + capture;
        const auto stream = maghead::xbus::test::readBinary(dir + "/output.bin");
        const auto golden = maghead::xbus::test::readGolden(dir + "/output.golden");
        REQUIRE(golden.size() == 100);
        for (std::size_t chunk : {std::size_t{1}, std::size_t{0}}) {
            FramerStats stats;
            const auto frames = maghead::xbus::test::frameAll(stream, chunk, &stats);
            REQUIRE(frames.size() == golden.size());
            CHECK(stats.checksum_errors == 0);
            CHECK(stats.bytes_discarded == 0);
            std::size_t values_checked = 0;
            for (std::size_t i = 0; i < frames.size(); ++i) {
                INFO("message " << i);
                CHECK(frames[i].mid == mid::kMtData2);
                CHECK(frames[i].bid == kMasterBid);
                const MtData2 m = decodeMtData2(frames[i].payload);
                CHECK(m.unknown_packets == 0);
                CHECK(m.malformed_packets == 0);
                CHECK_FALSE(m.truncated);
                // Every decoded item is in the golden message, and every golden value matches.
                CHECK(countItems(m) == golden[i].size());
                for (const GoldenItem& item : golden[i]) checkItem(item, m, values_checked);
            }
            // einride-1: 100 messages of 11..13 items; all of them were compared.
            CHECK(values_checked > 2500);
        }
    }
}
