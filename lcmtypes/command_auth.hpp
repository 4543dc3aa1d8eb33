#pragma once
// Authenticated commands: a command_t carries an HMAC-SHA256, under a key shared by magheadd and
// whoever may command it, over the channel it is sent on and every field but the MAC itself. The
// sender's utime is the replay guard: magheadd takes a signed command only when its utime is
// within a window of its own clock and newer than the last signed command it took, so a recorded
// command cannot be sent again, and one meant for another daemon (another channel) is refused.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "maghead/command_t.hpp"

namespace maghead::wire {

using Mac = std::array<std::uint8_t, 32>;

/// HMAC-SHA256 (RFC 2104, FIPS 180-4) of `data` under `key`, by GLib.
Mac hmacSha256(std::span<const std::uint8_t> key, std::span<const std::uint8_t> data);

/// The bytes the MAC covers: a domain tag, the channel, utime, device_id, command and argument,
/// each with its length or in fixed big-endian width, so that no two commands share them.
std::vector<std::uint8_t> commandMacInput(const command_t& command, std::string_view channel);

/// Sets command.mac for `channel` under `key`.
void signCommand(command_t& command, std::string_view channel, std::span<const std::uint8_t> key);

/// A key as written in a key file: hexadecimal digits (at least 32, i.e. 16 bytes; an even count),
/// surrounding whitespace ignored. Nothing when the text is not such a key.
std::optional<std::vector<std::uint8_t>> parseCommandKey(std::string_view text);
inline constexpr std::size_t kMinCommandKeyBytes = 16;

enum class CommandVerdict : std::uint8_t {
    kAccepted,
    kUnsigned,  ///< the MAC is all zero
    kBadMac,    ///< signed, but not under this key for this channel
    kStale,     ///< utime further than the window from the receiver's clock
    kReplayed,  ///< utime not newer than the last accepted command's
};
const char* describe(CommandVerdict verdict);

/// The receiver's check. Not thread-safe: one instance on the thread that takes commands.
class CommandAuthenticator {
public:
    CommandAuthenticator(std::vector<std::uint8_t> key, std::string channel, std::int64_t max_age_us);

    /// The verdict on `command` received at `now_us` (the receiver's wall clock, us since the
    /// epoch); an accepted command's utime becomes the one later commands must exceed.
    CommandVerdict check(const command_t& command, std::int64_t now_us);

private:
    std::vector<std::uint8_t> key_;
    std::string channel_;
    std::int64_t max_age_us_;
    std::int64_t last_accepted_utime_;
};

}  // namespace maghead::wire
