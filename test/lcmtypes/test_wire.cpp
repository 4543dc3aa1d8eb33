// maghead::wire::decode, the one way our programs read bytes from the bus: well-formed messages of
// every type come back equal, whatever their strings; everything else is refused, never crashes
// (the 29-byte command_t with a string length of 0, -2 or INT_MIN killed magheadd before).
#include <catch2/catch.hpp>

#include <climits>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "wire.hpp"

namespace {

using Bytes = std::vector<std::uint8_t>;

template <typename Message>
Bytes encode(const Message& message) {
    Bytes bytes(static_cast<std::size_t>(message.getEncodedSize()));
    REQUIRE(message.encode(bytes.data(), 0, static_cast<int>(bytes.size())) ==
            static_cast<int>(bytes.size()));
    return bytes;
}

void putBigEndian32(Bytes& bytes, std::size_t at, std::int32_t value) {
    const auto u = static_cast<std::uint32_t>(value);
    for (int i = 0; i < 4; ++i)
        bytes[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(u >> (24 - 8 * i));
}

std::string text(std::mt19937& random, std::size_t length) {
    std::string s(length, ' ');
    for (char& c : s) c = static_cast<char>('a' + random() % 26);
    return s;
}

maghead::command_t commandWith(std::string argument) {
    maghead::command_t command{};
    command.utime = 1;
    command.device_id = 0x03700000;
    command.command = maghead::command_t::CMD_SAVE_CALIBRATION;
    command.argument = std::move(argument);
    return command;
}

constexpr std::size_t kCommandLengthAt = 8 + 8 + 8 + 1;  // fingerprint, utime, device_id, command

}  // namespace

TEST_CASE("wire::decode takes well-formed messages of every type, strings of any length",
          "[lcmtypes][wire]") {
    std::mt19937 random(7);
    for (const std::size_t length : {0u, 1u, 3u, 4u, 5u, 100u, 1000u, 5000u}) {
        INFO("string length " << length);
        const auto command = commandWith(text(random, length));
        maghead::command_t got_command;
        REQUIRE(maghead::wire::decode(encode(command).data(), encode(command).size(), got_command));
        CHECK(got_command.argument == command.argument);
        CHECK(got_command.device_id == command.device_id);

        maghead::status_t status{};
        status.product_code = text(random, length);
        status.firmware = text(random, length / 2);
        status.device = text(random, length / 3);
        status.reconnects = 3;
        status.commands_refused = 11;
        status.latency_max_us = 480.0;
        maghead::status_t got_status;
        const Bytes status_bytes = encode(status);
        REQUIRE(maghead::wire::decode(status_bytes.data(), status_bytes.size(), got_status));
        CHECK(got_status.product_code == status.product_code);
        CHECK(got_status.firmware == status.firmware);
        CHECK(got_status.device == status.device);
        CHECK(got_status.commands_refused == 11);
        CHECK(got_status.latency_max_us == 480.0);

        maghead::calibration_t calibration{};
        calibration.state = maghead::calibration_t::STATE_HOLDING;
        calibration.field_norm_reference = 1.25;
        calibration.message = text(random, length);
        maghead::calibration_t got_calibration;
        const Bytes calibration_bytes = encode(calibration);
        REQUIRE(maghead::wire::decode(calibration_bytes.data(), calibration_bytes.size(), got_calibration));
        CHECK(got_calibration.message == calibration.message);
        CHECK(got_calibration.field_norm_reference == 1.25);

        maghead::applied_t applied{};
        applied.device_time_us = 123456789;
        applied.action = maghead::applied_t::ACTION_APPLY_CALIBRATION;
        applied.argument = text(random, length);
        maghead::applied_t got_applied;
        const Bytes applied_bytes = encode(applied);
        REQUIRE(maghead::wire::decode(applied_bytes.data(), applied_bytes.size(), got_applied));
        CHECK(got_applied.argument == applied.argument);
        CHECK(got_applied.device_time_us == 123456789);
        CHECK_FALSE(maghead::wire::decode(applied_bytes.data(), applied_bytes.size() - 1, got_applied));
    }
    maghead::heading_t heading{};
    heading.heading_true_deg = 123.5;
    maghead::heading_t got_heading;
    const Bytes heading_bytes = encode(heading);
    REQUIRE(maghead::wire::decode(heading_bytes.data(), heading_bytes.size(), got_heading));
    CHECK(got_heading.heading_true_deg == 123.5);
    maghead::imu_sample_t sample{};
    sample.gyr[2] = 0.5;
    maghead::imu_sample_t got_sample;
    const Bytes sample_bytes = encode(sample);
    REQUIRE(maghead::wire::decode(sample_bytes.data(), sample_bytes.size(), got_sample));
    CHECK(got_sample.gyr[2] == 0.5);
}

TEST_CASE("wire::decode refuses a string length of 0, below 0 or past the end", "[lcmtypes][wire]") {
    // The 29 bytes: a valid fingerprint and fields, then the length and no string.
    for (const std::int32_t length : {0, -1, -2, INT_MIN, 1, 2, 1000, INT_MAX}) {
        INFO("length field " << length);
        Bytes bytes = encode(commandWith(""));
        bytes.resize(kCommandLengthAt + 4);
        REQUIRE(bytes.size() == 29);
        putBigEndian32(bytes, kCommandLengthAt, length);
        maghead::command_t command;
        CHECK_FALSE(maghead::wire::decode(bytes.data(), bytes.size(), command));
    }
    // A length that covers the bytes but without the terminating NUL (the MAC's 32 bytes follow).
    Bytes no_nul = encode(commandWith("abc"));
    no_nul[kCommandLengthAt + 4 + 3] = 'd';
    maghead::command_t command;
    CHECK_FALSE(maghead::wire::decode(no_nul.data(), no_nul.size(), command));
    // A length one short of the string leaves a byte over: not one message either.
    Bytes short_length = encode(commandWith("abc"));
    putBigEndian32(short_length, kCommandLengthAt, 3);
    CHECK_FALSE(maghead::wire::decode(short_length.data(), short_length.size(), command));
}

TEST_CASE("wire::decode refuses every truncation, a trailing byte and another type's fingerprint",
          "[lcmtypes][wire]") {
    maghead::status_t status{};
    status.product_code = "MTi-G-710";
    status.firmware = "1.8.2";
    status.device = "/dev/ttyUSB0";
    const Bytes whole = encode(status);
    maghead::status_t got;
    for (std::size_t size = 0; size < whole.size(); ++size) {
        INFO("first " << size << " of " << whole.size() << " bytes");
        CHECK_FALSE(maghead::wire::decode(whole.data(), size, got));
    }
    Bytes longer = whole;
    longer.push_back(0);
    CHECK_FALSE(maghead::wire::decode(longer.data(), longer.size(), got));
    CHECK(maghead::wire::decode(whole.data(), whole.size(), got));
    maghead::heading_t heading;
    CHECK_FALSE(maghead::wire::decode(whole.data(), whole.size(), heading));
    const Bytes heading_bytes = encode(maghead::heading_t{});
    CHECK_FALSE(maghead::wire::decode(heading_bytes.data(), heading_bytes.size() - 1, heading));
    CHECK_FALSE(maghead::wire::decode(nullptr, 0, heading));
}

TEST_CASE("wire::decode survives random bytes after a valid fingerprint, and what it takes re-encodes whole",
          "[lcmtypes][wire]") {
    // What killed magheadd within 2000 messages; here 20000 per type with a fixed seed.
    std::mt19937 random(2026);
    const Bytes fingerprints[] = {encode(commandWith("")), encode(maghead::status_t{}),
                                  encode(maghead::calibration_t{})};
    int accepted = 0;
    for (int i = 0; i < 20000; ++i) {
        for (const Bytes& template_bytes : fingerprints) {
            Bytes bytes(template_bytes.begin(), template_bytes.begin() + 8);
            const std::size_t extra = random() % 200;
            for (std::size_t k = 0; k < extra; ++k) bytes.push_back(static_cast<std::uint8_t>(random()));
            // Now and then a plausible small string length where the first string starts, and
            // half of those that fit with the size a command with it has (its NUL, then the MAC).
            if (bytes.size() >= kCommandLengthAt + 4 && random() % 2 == 0) {
                const auto length = static_cast<std::int32_t>(random() % 8) - 2;
                putBigEndian32(bytes, kCommandLengthAt, length);
                if (length >= 1 && random() % 2 == 0) {
                    const std::size_t string_end = kCommandLengthAt + 4 + static_cast<std::size_t>(length);
                    bytes.resize(string_end + 32);
                    bytes[string_end - 1] = 0;
                }
            }
            if (!bytes.empty() && random() % 2 == 0) bytes.back() = 0;
            maghead::command_t command;
            maghead::status_t status;
            maghead::calibration_t calibration;
            if (maghead::wire::decode(bytes.data(), bytes.size(), command)) {
                ++accepted;
                CHECK(static_cast<std::size_t>(command.getEncodedSize()) == bytes.size());
            }
            if (maghead::wire::decode(bytes.data(), bytes.size(), status))
                CHECK(static_cast<std::size_t>(status.getEncodedSize()) == bytes.size());
            if (maghead::wire::decode(bytes.data(), bytes.size(), calibration))
                CHECK(static_cast<std::size_t>(calibration.getEncodedSize()) == bytes.size());
        }
    }
    // Some random commands are well-formed (a length with its NUL and the MAC after): the check above ran.
    CHECK(accepted > 0);
}

TEST_CASE("wire::decode takes a raw_t of up to MAX_CHUNK bytes and refuses a length that lies",
          "[lcmtypes][wire]") {
    maghead::raw_t raw{};
    raw.sequence = 41;
    raw.device = "/dev/pts/3";
    for (const std::int32_t length : {0, 1, 100, std::int32_t{maghead::raw_t::MAX_CHUNK}}) {
        INFO("data length " << length);
        raw.length = length;
        raw.data.assign(static_cast<std::size_t>(length), 0xFA);
        const Bytes bytes = encode(raw);
        maghead::raw_t got;
        REQUIRE(maghead::wire::decode(bytes.data(), bytes.size(), got));
        CHECK(got.data == raw.data);
        CHECK(got.sequence == 41);
        CHECK(got.device == "/dev/pts/3");
        // The length field is the last 4 bytes before the data.
        const std::size_t length_at = bytes.size() - static_cast<std::size_t>(length) - 4;
        for (const std::int32_t lie : {length + 1, length - 1, -1, INT_MIN, INT_MAX}) {
            INFO("length field " << lie);
            Bytes lying = bytes;
            putBigEndian32(lying, length_at, lie);
            CHECK_FALSE(maghead::wire::decode(lying.data(), lying.size(), got));
        }
    }
    // One byte past MAX_CHUNK is refused even when the bytes are all there.
    raw.length = maghead::raw_t::MAX_CHUNK + 1;
    raw.data.assign(static_cast<std::size_t>(raw.length), 0);
    const Bytes too_long = encode(raw);
    maghead::raw_t got;
    CHECK_FALSE(maghead::wire::decode(too_long.data(), too_long.size(), got));
}

namespace {

/// A seed of fuzz_lcm as the target reads it: the selector byte, then the encoding without its
/// fingerprint, which is put back here.
template <typename Message>
bool seedDecodes(const std::string& name) {
    std::ifstream file(std::string(MAGHEAD_SOURCE_DIR) + "/test/lcmtypes/fuzz/corpus/" + name,
                       std::ios::binary);
    const Bytes seed((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
    if (seed.empty()) return false;
    Bytes bytes;
    const auto fingerprint = static_cast<std::uint64_t>(Message::getHash());
    for (int i = 7; i >= 0; --i) bytes.push_back(static_cast<std::uint8_t>(fingerprint >> (8 * i)));
    bytes.insert(bytes.end(), seed.begin() + 1, seed.end());
    Message message;
    return maghead::wire::decode(bytes.data(), bytes.size(), message);
}

}  // namespace

// A type that grows leaves its seed short: the fuzzer would then start every run of that type
// from a refusal. make_corpus.py writes them again.
TEST_CASE("the fuzzer's well-formed seeds decode as their types", "[wire][fuzz]") {
    CHECK(seedDecodes<maghead::command_t>("command"));
    CHECK(seedDecodes<maghead::status_t>("status"));
    CHECK(seedDecodes<maghead::calibration_t>("calibration"));
    CHECK(seedDecodes<maghead::heading_t>("heading"));
    CHECK(seedDecodes<maghead::imu_sample_t>("imu_sample"));
    CHECK(seedDecodes<maghead::raw_t>("raw"));
    CHECK(seedDecodes<maghead::applied_t>("applied"));
    CHECK_FALSE(seedDecodes<maghead::command_t>("command_length_zero"));
    CHECK_FALSE(seedDecodes<maghead::raw_t>("raw_length_past_end"));
}
