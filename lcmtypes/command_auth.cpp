#include "command_auth.hpp"

#include <glib.h>

#include <algorithm>
#include <cctype>
#include <limits>

namespace maghead::wire {
namespace {

constexpr std::string_view kDomain = "maghead.command_t.v1";

void appendBigEndian(std::vector<std::uint8_t>& out, std::uint64_t value, int bytes) {
    for (int i = bytes - 1; i >= 0; --i) out.push_back(static_cast<std::uint8_t>(value >> (8 * i)));
}

void appendText(std::vector<std::uint8_t>& out, std::string_view text) {
    appendBigEndian(out, text.size(), 8);
    out.insert(out.end(), text.begin(), text.end());
}

// Equal without an early exit, so the time taken says nothing about how much of a MAC matched.
bool equalInConstantTime(const Mac& a, const Mac& b) {
    std::uint8_t difference = 0;
    for (std::size_t i = 0; i < a.size(); ++i) difference |= static_cast<std::uint8_t>(a[i] ^ b[i]);
    return difference == 0;
}

int hexValue(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

Mac macOf(const command_t& command) {
    Mac mac;
    std::copy(std::begin(command.mac), std::end(command.mac), mac.begin());
    return mac;
}

}  // namespace

Mac hmacSha256(std::span<const std::uint8_t> key, std::span<const std::uint8_t> data) {
    GHmac* hmac = g_hmac_new(G_CHECKSUM_SHA256, key.data(), key.size());
    g_hmac_update(hmac, data.data(), static_cast<gssize>(data.size()));
    Mac mac{};
    gsize length = mac.size();
    g_hmac_get_digest(hmac, mac.data(), &length);
    g_hmac_unref(hmac);
    return mac;
}

std::vector<std::uint8_t> commandMacInput(const command_t& command, std::string_view channel) {
    std::vector<std::uint8_t> input;
    appendText(input, kDomain);
    appendText(input, channel);
    appendBigEndian(input, static_cast<std::uint64_t>(command.utime), 8);
    appendBigEndian(input, static_cast<std::uint64_t>(command.device_id), 8);
    appendBigEndian(input, static_cast<std::uint8_t>(command.command), 1);
    appendText(input, command.argument);
    return input;
}

void signCommand(command_t& command, std::string_view channel, std::span<const std::uint8_t> key) {
    const Mac mac = hmacSha256(key, commandMacInput(command, channel));
    std::copy(mac.begin(), mac.end(), std::begin(command.mac));
}

std::optional<std::vector<std::uint8_t>> parseCommandKey(std::string_view text) {
    while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front()))) text.remove_prefix(1);
    while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back()))) text.remove_suffix(1);
    if (text.size() % 2 != 0 || text.size() < 2 * kMinCommandKeyBytes) return std::nullopt;
    std::vector<std::uint8_t> key;
    for (std::size_t i = 0; i < text.size(); i += 2) {
        const int high = hexValue(text[i]), low = hexValue(text[i + 1]);
        if (high < 0 || low < 0) return std::nullopt;
        key.push_back(static_cast<std::uint8_t>(high * 16 + low));
    }
    return key;
}

const char* describe(CommandVerdict verdict) {
    switch (verdict) {
        case CommandVerdict::kAccepted:
            return "accepted";
        case CommandVerdict::kUnsigned:
            return "unsigned (magheadd takes only commands signed with its lcm.command_key_file)";
        case CommandVerdict::kBadMac:
            return "its MAC does not match (another key, or another channel)";
        case CommandVerdict::kStale:
            return "its time is too far from magheadd's clock (a recorded command, or the clocks disagree)";
        case CommandVerdict::kReplayed:
            return "not newer than the last command taken (a replay)";
    }
    return "refused";
}

CommandAuthenticator::CommandAuthenticator(std::vector<std::uint8_t> key, std::string channel,
                                           std::int64_t max_age_us)
    : key_(std::move(key)),
      channel_(std::move(channel)),
      max_age_us_(max_age_us),
      last_accepted_utime_(std::numeric_limits<std::int64_t>::min()) {}

CommandVerdict CommandAuthenticator::check(const command_t& command, std::int64_t now_us) {
    const Mac received = macOf(command);
    if (std::all_of(received.begin(), received.end(), [](std::uint8_t b) { return b == 0; }))
        return CommandVerdict::kUnsigned;
    if (!equalInConstantTime(received, hmacSha256(key_, commandMacInput(command, channel_))))
        return CommandVerdict::kBadMac;
    // Bounds from our own clock, which cannot overflow: the sender's utime can be anything.
    if (command.utime < now_us - max_age_us_ || command.utime > now_us + max_age_us_)
        return CommandVerdict::kStale;
    if (command.utime <= last_accepted_utime_) return CommandVerdict::kReplayed;
    last_accepted_utime_ = command.utime;
    return CommandVerdict::kAccepted;
}

}  // namespace maghead::wire
