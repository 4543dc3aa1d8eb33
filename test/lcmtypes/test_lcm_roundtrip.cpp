// Every LCM type goes through a real LCM instance (memq://, in process) and comes back with every
// field equal to what was sent. Values are distinct per field so that a swapped or dropped field
// cannot pass.
#include <catch2/catch.hpp>
#include <lcm/lcm-cpp.hpp>

#include <optional>
#include <string>

#include "maghead/calibration_t.hpp"
#include "maghead/command_t.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/status_t.hpp"

namespace {

template <typename Message>
class Receiver {
public:
    void onMessage(const lcm::ReceiveBuffer*, const std::string&, const Message* msg) { received = *msg; }
    std::optional<Message> received;
};

// Publishes on memq:// and returns what a subscriber on the same instance received.
template <typename Message>
Message roundTrip(const Message& sent) {
    lcm::LCM lcm("memq://");
    REQUIRE(lcm.good());
    Receiver<Message> receiver;
    lcm.subscribe("ROUNDTRIP", &Receiver<Message>::onMessage, &receiver);
    REQUIRE(lcm.publish("ROUNDTRIP", &sent) == 0);
    REQUIRE(lcm.handleTimeout(1000) > 0);
    REQUIRE(receiver.received.has_value());
    return *receiver.received;
}

template <typename T, std::size_t N>
void fill(T (&array)[N], double start) {
    for (std::size_t i = 0; i < N; ++i) array[i] = static_cast<T>(start + 0.25 * static_cast<double>(i));
}

template <typename T, std::size_t N>
void requireEqual(const T (&a)[N], const T (&b)[N]) {
    for (std::size_t i = 0; i < N; ++i) {
        INFO("index " << i);
        REQUIRE(a[i] == b[i]);
    }
}

}  // namespace

TEST_CASE("imu_sample_t survives an LCM round trip", "[lcmtypes]") {
    maghead::imu_sample_t sent{};
    sent.utime = 1'765'000'000'123'456;
    sent.device_time_us = 86'399'999'900;
    sent.device_id = 0x03'70'12'34;
    sent.packet_counter = 65535;
    sent.lost_samples = 7;
    sent.has_device_time = true;
    sent.has_acc = true;
    sent.has_gyr = false;
    sent.has_mag = true;
    sent.has_status = false;
    sent.has_orientation = true;
    fill(sent.acc, -9.81);
    fill(sent.gyr, 0.125);
    fill(sent.mag, 0.5);
    sent.status_word = 0xFFFF'FFFF;
    fill(sent.device_q, 0.1);
    sent.device_frame = maghead::imu_sample_t::FRAME_NWU;

    const auto got = roundTrip(sent);
    CHECK(got.utime == sent.utime);
    CHECK(got.device_time_us == sent.device_time_us);
    CHECK(got.device_id == sent.device_id);
    CHECK(got.packet_counter == sent.packet_counter);
    CHECK(got.lost_samples == sent.lost_samples);
    CHECK(got.has_device_time == sent.has_device_time);
    CHECK(got.has_acc == sent.has_acc);
    CHECK(got.has_gyr == sent.has_gyr);
    CHECK(got.has_mag == sent.has_mag);
    CHECK(got.has_status == sent.has_status);
    CHECK(got.has_orientation == sent.has_orientation);
    requireEqual(got.acc, sent.acc);
    requireEqual(got.gyr, sent.gyr);
    requireEqual(got.mag, sent.mag);
    CHECK(got.status_word == sent.status_word);
    requireEqual(got.device_q, sent.device_q);
    CHECK(got.device_frame == sent.device_frame);
}

TEST_CASE("heading_t survives an LCM round trip", "[lcmtypes]") {
    maghead::heading_t sent{};
    sent.utime = 1'765'000'000'654'321;
    sent.device_time_us = 42'000'000;
    sent.device_id = 0x0370'5678;
    sent.heading_magnetic_deg = 359.5;
    sent.heading_true_deg = 10.25;
    sent.declination_deg = -10.75;
    sent.heading_std_deg = 0.3;
    sent.roll_deg = 1.5;
    sent.pitch_deg = -2.5;
    sent.roll_std_deg = 0.05;
    sent.pitch_std_deg = 0.06;
    fill(sent.q_nb, 0.7);
    fill(sent.gyro_bias, 1e-3);
    fill(sent.hard_iron, -0.4);
    sent.is_static = true;
    sent.calibrated = true;
    sent.stage = maghead::heading_t::STAGE_HEADING;
    sent.mag_status = maghead::heading_t::MAG_REJECTED_DIP;
    sent.mag_norm_ratio = 1.02;
    sent.mag_dip_error_deg = 3.5;
    sent.mag_nis = 12.5;

    const auto got = roundTrip(sent);
    CHECK(got.utime == sent.utime);
    CHECK(got.device_time_us == sent.device_time_us);
    CHECK(got.device_id == sent.device_id);
    CHECK(got.heading_magnetic_deg == sent.heading_magnetic_deg);
    CHECK(got.heading_true_deg == sent.heading_true_deg);
    CHECK(got.declination_deg == sent.declination_deg);
    CHECK(got.heading_std_deg == sent.heading_std_deg);
    CHECK(got.roll_deg == sent.roll_deg);
    CHECK(got.pitch_deg == sent.pitch_deg);
    CHECK(got.roll_std_deg == sent.roll_std_deg);
    CHECK(got.pitch_std_deg == sent.pitch_std_deg);
    requireEqual(got.q_nb, sent.q_nb);
    requireEqual(got.gyro_bias, sent.gyro_bias);
    requireEqual(got.hard_iron, sent.hard_iron);
    CHECK(got.is_static == sent.is_static);
    CHECK(got.calibrated == sent.calibrated);
    CHECK(got.stage == sent.stage);
    CHECK(got.mag_status == sent.mag_status);
    CHECK(got.mag_norm_ratio == sent.mag_norm_ratio);
    CHECK(got.mag_dip_error_deg == sent.mag_dip_error_deg);
    CHECK(got.mag_nis == sent.mag_nis);
}

TEST_CASE("calibration_t survives an LCM round trip", "[lcmtypes]") {
    maghead::calibration_t sent{};
    sent.utime = 1'765'000'001'000'000;
    sent.device_id = 0x0370'9ABC;
    sent.state = maghead::calibration_t::STATE_HOLDING;
    sent.axis_up = maghead::calibration_t::AXIS_Y;
    fill(sent.axis_progress, 0.1);
    fill(sent.hard_iron, 0.9);
    fill(sent.hard_iron_std, 0.002);
    fill(sent.accel_bias, 0.05);
    fill(sent.gyro_bias, -0.003);
    sent.field_norm_before = 1.8;
    sent.field_norm_after = 1.01;
    sent.field_norm_reference = 1.0;
    sent.message = "hold the y axis up and keep still";

    const auto got = roundTrip(sent);
    CHECK(got.utime == sent.utime);
    CHECK(got.device_id == sent.device_id);
    CHECK(got.state == sent.state);
    CHECK(got.axis_up == sent.axis_up);
    requireEqual(got.axis_progress, sent.axis_progress);
    requireEqual(got.hard_iron, sent.hard_iron);
    requireEqual(got.hard_iron_std, sent.hard_iron_std);
    requireEqual(got.accel_bias, sent.accel_bias);
    requireEqual(got.gyro_bias, sent.gyro_bias);
    CHECK(got.field_norm_before == sent.field_norm_before);
    CHECK(got.field_norm_after == sent.field_norm_after);
    CHECK(got.field_norm_reference == sent.field_norm_reference);
    CHECK(got.message == sent.message);
}

TEST_CASE("status_t survives an LCM round trip", "[lcmtypes]") {
    maghead::status_t sent{};
    sent.utime = 1'765'000'002'000'000;
    sent.device_id = 0x0370'DEF0;
    sent.product_code = "MTi-G-710-2A8G4";
    sent.firmware = "1.8.2";
    sent.device = "/dev/ttyUSB0";
    sent.link_state = maghead::status_t::LINK_MEASURING;
    sent.sample_rate_hz = 399.75;
    sent.frames = 123456789;
    sent.checksum_errors = 3;
    sent.bytes_discarded = 1024;
    sent.decode_errors = 2;
    sent.lost_samples = 5;
    sent.queue_overruns = 1;
    sent.reconnects = 4;
    sent.messages_malformed = 6;
    sent.commands_refused = 8;
    sent.publish_failures = 9;
    sent.calibrated = true;
    sent.calibration_heading_std_deg = 12.5;
    sent.latency_p50_us = 35.5;
    sent.latency_p99_us = 120.25;
    sent.latency_max_us = 480.0;

    const auto got = roundTrip(sent);
    CHECK(got.utime == sent.utime);
    CHECK(got.device_id == sent.device_id);
    CHECK(got.product_code == sent.product_code);
    CHECK(got.firmware == sent.firmware);
    CHECK(got.device == sent.device);
    CHECK(got.link_state == sent.link_state);
    CHECK(got.sample_rate_hz == sent.sample_rate_hz);
    CHECK(got.frames == sent.frames);
    CHECK(got.checksum_errors == sent.checksum_errors);
    CHECK(got.bytes_discarded == sent.bytes_discarded);
    CHECK(got.decode_errors == sent.decode_errors);
    CHECK(got.lost_samples == sent.lost_samples);
    CHECK(got.queue_overruns == sent.queue_overruns);
    CHECK(got.reconnects == sent.reconnects);
    CHECK(got.messages_malformed == sent.messages_malformed);
    CHECK(got.commands_refused == sent.commands_refused);
    CHECK(got.publish_failures == sent.publish_failures);
    CHECK(got.calibrated == sent.calibrated);
    CHECK(got.calibration_heading_std_deg == sent.calibration_heading_std_deg);
    CHECK(got.latency_p50_us == sent.latency_p50_us);
    CHECK(got.latency_p99_us == sent.latency_p99_us);
    CHECK(got.latency_max_us == sent.latency_max_us);
}

TEST_CASE("command_t survives an LCM round trip", "[lcmtypes]") {
    maghead::command_t sent{};
    sent.utime = 1'765'000'003'000'000;
    sent.device_id = 0x0370'1111;
    sent.command = maghead::command_t::CMD_SAVE_CALIBRATION;
    sent.argument = "/var/lib/magheadd/calibration.yaml";

    const auto got = roundTrip(sent);
    CHECK(got.utime == sent.utime);
    CHECK(got.device_id == sent.device_id);
    CHECK(got.command == sent.command);
    CHECK(got.argument == sent.argument);
}

TEST_CASE("a message of one type is not decoded as another", "[lcmtypes]") {
    // LCM's fingerprint guards against subscribers with the wrong type: decoding must fail.
    maghead::command_t command{};
    command.command = maghead::command_t::CMD_RESET_FILTER;
    std::string buffer(static_cast<std::size_t>(command.getEncodedSize()), '\0');
    REQUIRE(command.encode(buffer.data(), 0, static_cast<int>(buffer.size())) > 0);
    maghead::heading_t heading{};
    CHECK(heading.decode(buffer.data(), 0, static_cast<int>(buffer.size())) < 0);
}
