#pragma once
// The host's side of Xbus: request frames to send, and decoders for the device's replies.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "xbus/frame.hpp"
#include "xbus/protocol.hpp"

namespace maghead::xbus {

// ---- Requests (complete frames, BID 0xFF) ----
FrameBytes goToConfig();
FrameBytes goToMeasurement();
FrameBytes reqDeviceId();
FrameBytes reqProductCode();
FrameBytes reqFirmwareRevision();
FrameBytes reqOutputConfiguration();
FrameBytes reqBaudrate();
FrameBytes reset();
FrameBytes wakeUpAck();

/// One line of the output configuration: a data id (with precision and frame bits) and its rate.
struct OutputSetting {
    static constexpr std::uint16_t kEveryPacket = 0xFFFF;  ///< 0 means the same
    std::uint16_t data_id = 0;
    std::uint16_t rate_hz = kEveryPacket;
    bool operator==(const OutputSetting&) const = default;
};

struct OutputConfiguration {
    static constexpr std::size_t kMaxSettings = 32;
    std::array<OutputSetting, kMaxSettings> settings{};
    std::size_t count = 0;

    std::span<const OutputSetting> items() const { return {settings.data(), count}; }
    /// Adds a setting; false if all 32 places are taken.
    bool add(OutputSetting setting);
    bool operator==(const OutputConfiguration& other) const;
};

/// SetOutputConfiguration with these settings. Throws std::invalid_argument above 32 settings.
FrameBytes setOutputConfiguration(std::span<const OutputSetting> settings);
FrameBytes setOutputConfiguration(const OutputConfiguration& configuration);

/// SetBaudrate (stored; the device switches after Reset or a power cycle). nullopt if the rate
/// has no Xbus code.
std::optional<FrameBytes> setBaudrate(std::uint32_t bits_per_second);
std::optional<std::uint8_t> baudrateCode(std::uint32_t bits_per_second);
std::optional<std::uint32_t> baudrateFromCode(std::uint8_t code);

// ---- Replies ----
/// DeviceID (0x01): 4 bytes (8 on newer devices).
std::optional<std::uint64_t> decodeDeviceId(std::span<const std::uint8_t> payload);
/// "037003F8" (or 16 hex digits for an 8-byte id): how Xsens prints it.
std::string formatDeviceId(std::uint64_t device_id, std::size_t payload_size = 4);
/// ProductCode (0x1D): ASCII, trailing spaces and NULs removed; nullopt if empty or not printable.
std::optional<std::string> decodeProductCode(std::span<const std::uint8_t> payload);

struct FirmwareRevision {
    std::uint8_t major = 0;
    std::uint8_t minor = 0;
    std::uint8_t revision = 0;
    std::optional<std::uint32_t> build;  ///< newer firmware sends build and SCM numbers
    std::optional<std::uint32_t> scm;
    std::string text() const;  ///< "1.8.2" or "1.8.2 build 41 rev 12345"
    bool operator==(const FirmwareRevision&) const = default;
};
/// FirmwareRev (0x13): 3 bytes, or 11 with build and SCM revision.
std::optional<FirmwareRevision> decodeFirmwareRevision(std::span<const std::uint8_t> payload);

/// OutputConfiguration (0xC1): what the device now uses; nullopt if the length is not 4 N.
std::optional<OutputConfiguration> decodeOutputConfiguration(std::span<const std::uint8_t> payload);

/// Error (0x42): a code, and 5 more bytes for a device error (0x28).
namespace error_code {
constexpr std::uint8_t kPeriodOutOfRange = 0x03;
constexpr std::uint8_t kInvalidMessage = 0x04;
constexpr std::uint8_t kTimerOverflow = 0x1E;
constexpr std::uint8_t kBaudrateOutOfRange = 0x20;
constexpr std::uint8_t kInvalidParameter = 0x21;
constexpr std::uint8_t kDeviceError = 0x28;
constexpr std::uint8_t kDataOverflow = 0x29;
constexpr std::uint8_t kBufferOverflow = 0x2A;
}  // namespace error_code

struct DeviceError {
    std::uint8_t code = 0;
    std::array<std::uint8_t, 5> detail{};  ///< device error only
    bool has_detail = false;
    /// "period out of range (error 0x03)".
    std::string text() const;
};
std::optional<DeviceError> decodeError(std::span<const std::uint8_t> payload);
/// What an error code means, in words a user can act on; empty for a code we do not know.
std::string_view errorMeaning(std::uint8_t code);

/// Warning (0x43): a 4-byte code and data we do not interpret.
struct DeviceWarning {
    std::uint32_t code = 0;
    std::size_t extra_bytes = 0;
};
std::optional<DeviceWarning> decodeWarning(std::span<const std::uint8_t> payload);

/// One line about a frame that is not MTData2, for logs and maghead-dump:
/// "GoToConfigAck", "DeviceID 037003F8", "Error: period out of range (error 0x03)".
std::string describeFrame(const Frame& frame);

/// "Acceleration Float32 at 100 Hz", "EulerAngles NED FP16.32 every packet".
std::string describeOutputSetting(const OutputSetting& setting);

}  // namespace maghead::xbus
