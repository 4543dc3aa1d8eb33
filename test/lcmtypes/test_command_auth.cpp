// Signed commands (command_auth.hpp): the HMAC against RFC 4231's vectors, and every way a
// command can fail the receiver's check.
#include <catch2/catch.hpp>

#include <limits>
#include <string>
#include <vector>

#include "command_auth.hpp"

namespace {

using maghead::command_t;
using maghead::wire::CommandAuthenticator;
using maghead::wire::CommandVerdict;

std::vector<std::uint8_t> bytesOf(const std::string& text) {
    return {text.begin(), text.end()};
}

std::string hexOf(const maghead::wire::Mac& mac) {
    static const char* digits = "0123456789abcdef";
    std::string hex;
    for (const std::uint8_t b : mac) {
        hex += digits[b >> 4];
        hex += digits[b & 15];
    }
    return hex;
}

const std::vector<std::uint8_t> kKey =
    *maghead::wire::parseCommandKey("000102030405060708090a0b0c0d0e0f1011121314151617");
constexpr std::int64_t kNow = 1'765'000'000'000'000;
constexpr std::int64_t kWindow = 30'000'000;

command_t signedCommand(std::int64_t utime, std::string argument = {},
                        const std::string& channel = "MAGHEAD_COMMAND") {
    command_t command{};
    command.utime = utime;
    command.device_id = 0x037003F8;
    command.command = command_t::CMD_SAVE_CALIBRATION;
    command.argument = std::move(argument);
    maghead::wire::signCommand(command, channel, kKey);
    return command;
}

}  // namespace

TEST_CASE("hmacSha256 gives RFC 4231's test vectors", "[wire][auth]") {
    CHECK(hexOf(maghead::wire::hmacSha256(std::vector<std::uint8_t>(20, 0x0b), bytesOf("Hi There"))) ==
          "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
    CHECK(hexOf(maghead::wire::hmacSha256(bytesOf("Jefe"), bytesOf("what do ya want for nothing?"))) ==
          "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
}

TEST_CASE("a signed command is taken once, fresh, on its own channel, with every field as signed",
          "[wire][auth]") {
    CommandAuthenticator check(kKey, "MAGHEAD_COMMAND", kWindow);
    const command_t first = signedCommand(kNow);
    CHECK(check.check(first, kNow + 5) == CommandVerdict::kAccepted);
    CHECK(check.check(first, kNow + 10) == CommandVerdict::kReplayed);
    CHECK(check.check(signedCommand(kNow - 1), kNow + 10) == CommandVerdict::kReplayed);
    CHECK(check.check(signedCommand(kNow + 1), kNow + 10) == CommandVerdict::kAccepted);

    // Each field is covered: change one after signing and the MAC no longer matches.
    command_t changed = signedCommand(kNow + 100, "/var/lib/magheadd/calibration.yaml");
    changed.argument = "/etc/magheadd/magheadd.yaml";
    CHECK(check.check(changed, kNow) == CommandVerdict::kBadMac);
    changed = signedCommand(kNow + 101);
    changed.command = command_t::CMD_RESET_FILTER;
    CHECK(check.check(changed, kNow) == CommandVerdict::kBadMac);
    changed = signedCommand(kNow + 102);
    changed.device_id = 1;
    CHECK(check.check(changed, kNow) == CommandVerdict::kBadMac);
    changed = signedCommand(kNow + 103);
    changed.utime += 1;
    CHECK(check.check(changed, kNow) == CommandVerdict::kBadMac);
    changed = signedCommand(kNow + 104);
    changed.mac[31] ^= 1;
    CHECK(check.check(changed, kNow) == CommandVerdict::kBadMac);
    // Signed for another daemon's channel, or with another key.
    CHECK(check.check(signedCommand(kNow + 105, {}, "CAR2_COMMAND"), kNow) == CommandVerdict::kBadMac);
    command_t other_key = signedCommand(kNow + 106);
    maghead::wire::signCommand(other_key, "MAGHEAD_COMMAND", std::vector<std::uint8_t>(16, 7));
    CHECK(check.check(other_key, kNow) == CommandVerdict::kBadMac);
    // None of the refused ones moved the replay guard.
    CHECK(check.check(signedCommand(kNow + 2), kNow) == CommandVerdict::kAccepted);
}

TEST_CASE("a command without a MAC, or outside the time window, is refused", "[wire][auth]") {
    CommandAuthenticator check(kKey, "MAGHEAD_COMMAND", kWindow);
    command_t plain{};
    plain.utime = kNow;
    plain.command = command_t::CMD_START_CALIBRATION;
    CHECK(check.check(plain, kNow) == CommandVerdict::kUnsigned);
    CHECK(check.check(signedCommand(kNow - kWindow - 1), kNow) == CommandVerdict::kStale);
    CHECK(check.check(signedCommand(kNow + kWindow + 1), kNow) == CommandVerdict::kStale);
    CHECK(check.check(signedCommand(std::numeric_limits<std::int64_t>::min()), kNow) ==
          CommandVerdict::kStale);
    CHECK(check.check(signedCommand(std::numeric_limits<std::int64_t>::max()), kNow) ==
          CommandVerdict::kStale);
    CHECK(check.check(signedCommand(kNow - kWindow), kNow) == CommandVerdict::kAccepted);
    for (const auto verdict : {CommandVerdict::kUnsigned, CommandVerdict::kBadMac, CommandVerdict::kStale,
                               CommandVerdict::kReplayed})
        CHECK(std::string(maghead::wire::describe(verdict)).size() > 10);
}

TEST_CASE("a key file's text is at least 16 bytes of hexadecimal", "[wire][auth]") {
    const auto key = maghead::wire::parseCommandKey("  00112233445566778899AABBccddeeff\n");
    REQUIRE(key);
    CHECK(key->size() == 16);
    CHECK(key->front() == 0x00);
    CHECK((*key)[10] == 0xAA);
    CHECK(key->back() == 0xFF);
    CHECK_FALSE(maghead::wire::parseCommandKey(""));
    CHECK_FALSE(maghead::wire::parseCommandKey("00112233445566778899aabbccddee"));      // 15 bytes
    CHECK_FALSE(maghead::wire::parseCommandKey("00112233445566778899aabbccddeef"));     // odd
    CHECK_FALSE(maghead::wire::parseCommandKey("00112233445566778899aabbccddeexx"));    // not hex
    CHECK_FALSE(maghead::wire::parseCommandKey("0011223344556677  8899aabbccddeeff"));  // inner spaces
}
