#include "xbus/messages.hpp"

#include <cstdio>
#include <stdexcept>

#include "xbus/bytes.hpp"

namespace maghead::xbus {

namespace {
FrameBytes request(std::uint8_t message_id) {
    return makeFrame(message_id);
}

std::string hexByte(std::uint8_t value) {
    char text[8];
    std::snprintf(text, sizeof text, "0x%02X", value);
    return text;
}

struct BaudCode {
    std::uint32_t bps;
    std::uint8_t code;
};
// 921.6k has two codes (0x80 and the older 0x0A); we send 0x80.
constexpr BaudCode kBaudCodes[] = {{921600, 0x80}, {921600, 0x0A},  {460800, 0x00}, {230400, 0x01},
                                   {115200, 0x02}, {57600, 0x04},   {38400, 0x05},  {19200, 0x07},
                                   {9600, 0x09},   {2000000, 0x0C}, {4000000, 0x0D}};
}  // namespace

FrameBytes goToConfig() {
    return request(mid::kGoToConfig);
}
FrameBytes goToMeasurement() {
    return request(mid::kGoToMeasurement);
}
FrameBytes reqDeviceId() {
    return request(mid::kReqDid);
}
FrameBytes reqProductCode() {
    return request(mid::kReqProductCode);
}
FrameBytes reqFirmwareRevision() {
    return request(mid::kReqFwRev);
}
FrameBytes reqOutputConfiguration() {
    return request(mid::kSetOutputConfiguration);
}
FrameBytes reqBaudrate() {
    return request(mid::kSetBaudrate);
}
FrameBytes reset() {
    return request(mid::kReset);
}
FrameBytes wakeUpAck() {
    return request(mid::kWakeUpAck);
}

bool OutputConfiguration::add(OutputSetting setting) {
    if (count >= kMaxSettings) return false;
    settings[count++] = setting;
    return true;
}

bool OutputConfiguration::operator==(const OutputConfiguration& other) const {
    if (count != other.count) return false;
    for (std::size_t i = 0; i < count; ++i) {
        if (!(settings[i] == other.settings[i])) return false;
    }
    return true;
}

FrameBytes setOutputConfiguration(std::span<const OutputSetting> settings) {
    if (settings.size() > OutputConfiguration::kMaxSettings) {
        throw std::invalid_argument("an output configuration holds at most 32 items, not " +
                                    std::to_string(settings.size()));
    }
    std::array<std::uint8_t, 4 * OutputConfiguration::kMaxSettings> payload{};
    for (std::size_t i = 0; i < settings.size(); ++i) {
        bytes::writeU16(payload.data() + 4 * i, settings[i].data_id);
        bytes::writeU16(payload.data() + 4 * i + 2, settings[i].rate_hz);
    }
    return makeFrame(mid::kSetOutputConfiguration,
                     std::span<const std::uint8_t>(payload.data(), 4 * settings.size()));
}

FrameBytes setOutputConfiguration(const OutputConfiguration& configuration) {
    return setOutputConfiguration(configuration.items());
}

std::optional<std::uint8_t> baudrateCode(std::uint32_t bits_per_second) {
    for (const BaudCode& entry : kBaudCodes) {
        if (entry.bps == bits_per_second) return entry.code;
    }
    return std::nullopt;
}

std::optional<std::uint32_t> baudrateFromCode(std::uint8_t code) {
    for (const BaudCode& entry : kBaudCodes) {
        if (entry.code == code) return entry.bps;
    }
    return std::nullopt;
}

std::optional<FrameBytes> setBaudrate(std::uint32_t bits_per_second) {
    const auto code = baudrateCode(bits_per_second);
    if (!code) return std::nullopt;
    const std::uint8_t payload[] = {*code};
    return makeFrame(mid::kSetBaudrate, payload);
}

std::optional<std::uint64_t> decodeDeviceId(std::span<const std::uint8_t> payload) {
    if (payload.size() == 4) return bytes::readU32(payload.data());
    if (payload.size() == 8) return bytes::readU64(payload.data());
    return std::nullopt;
}

std::string formatDeviceId(std::uint64_t device_id, std::size_t payload_size) {
    char text[24];
    if (payload_size == 8) {
        std::snprintf(text, sizeof text, "%016llX", static_cast<unsigned long long>(device_id));
    } else {
        std::snprintf(text, sizeof text, "%08llX", static_cast<unsigned long long>(device_id));
    }
    return text;
}

std::optional<std::string> decodeProductCode(std::span<const std::uint8_t> payload) {
    std::size_t end = payload.size();
    while (end > 0 && (payload[end - 1] == ' ' || payload[end - 1] == '\0')) --end;
    if (end == 0) return std::nullopt;
    std::string code;
    for (std::size_t i = 0; i < end; ++i) {
        if (payload[i] < 0x20 || payload[i] > 0x7E) return std::nullopt;
        code.push_back(static_cast<char>(payload[i]));
    }
    return code;
}

std::string FirmwareRevision::text() const {
    std::string result = std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(revision);
    if (build) result += " build " + std::to_string(*build);
    if (scm) result += " rev " + std::to_string(*scm);
    return result;
}

std::optional<FirmwareRevision> decodeFirmwareRevision(std::span<const std::uint8_t> payload) {
    if (payload.size() != 3 && payload.size() != 11) return std::nullopt;
    FirmwareRevision fw{payload[0], payload[1], payload[2], std::nullopt, std::nullopt};
    if (payload.size() == 11) {
        fw.build = bytes::readU32(payload.data() + 3);
        fw.scm = bytes::readU32(payload.data() + 7);
    }
    return fw;
}

std::optional<OutputConfiguration> decodeOutputConfiguration(std::span<const std::uint8_t> payload) {
    if (payload.size() % 4 != 0 || payload.size() / 4 > OutputConfiguration::kMaxSettings)
        return std::nullopt;
    OutputConfiguration configuration;
    for (std::size_t i = 0; i < payload.size(); i += 4) {
        configuration.add({bytes::readU16(payload.data() + i), bytes::readU16(payload.data() + i + 2)});
    }
    return configuration;
}

std::string_view errorMeaning(std::uint8_t code) {
    switch (code) {
        case error_code::kPeriodOutOfRange:
            return "period out of range";
        case error_code::kInvalidMessage:
            return "invalid message";
        case error_code::kTimerOverflow:
            return "timer overflow: the output takes longer than its period to send; lower the rates or "
                   "raise "
                   "the baud rate";
        case error_code::kBaudrateOutOfRange:
            return "baud rate out of range";
        case error_code::kInvalidParameter:
            return "invalid parameter";
        case error_code::kDeviceError:
            return "device error: try updating the firmware";
        case error_code::kDataOverflow:
            return "data overflow: the device produces more data than the link can carry; raise the baud "
                   "rate";
        case error_code::kBufferOverflow:
            return "sample buffer overflow during a communication outage: samples were lost";
        default:
            return {};
    }
}

std::string DeviceError::text() const {
    const std::string_view meaning = errorMeaning(code);
    std::string result = meaning.empty() ? std::string("unknown error") : std::string(meaning);
    result += " (error " + hexByte(code) + ")";
    if (has_detail) {
        result += ", detail";
        for (std::uint8_t byte : detail) result += " " + hexByte(byte);
    }
    return result;
}

std::optional<DeviceError> decodeError(std::span<const std::uint8_t> payload) {
    if (payload.empty()) return std::nullopt;
    DeviceError error;
    error.code = payload[0];
    if (error.code == error_code::kDeviceError && payload.size() >= 6) {
        for (std::size_t i = 0; i < 5; ++i) error.detail[i] = payload[1 + i];
        error.has_detail = true;
    }
    return error;
}

std::optional<DeviceWarning> decodeWarning(std::span<const std::uint8_t> payload) {
    if (payload.size() < 4) return std::nullopt;
    return DeviceWarning{bytes::readU32(payload.data()), payload.size() - 4};
}

std::string describeFrame(const Frame& frame) {
    const std::string_view name = messageName(frame.mid);
    std::string text = name.empty() ? "unknown message " + hexByte(frame.mid) : std::string(name);
    const auto payload = frame.payload;
    switch (frame.mid) {
        case mid::kDeviceId:
            if (const auto id = decodeDeviceId(payload))
                return text + " " + formatDeviceId(*id, payload.size());
            break;
        case mid::kProductCode:
            if (const auto code = decodeProductCode(payload)) return text + " " + *code;
            break;
        case mid::kFirmwareRev:
            if (const auto fw = decodeFirmwareRevision(payload)) return text + " " + fw->text();
            break;
        case mid::kBaudrateAck:
            if (payload.empty()) return text;
            if (const auto bps = baudrateFromCode(payload[0]))
                return text + " " + std::to_string(*bps) + " bps";
            return text + " code " + hexByte(payload[0]);
        case mid::kOutputConfiguration:
            if (const auto config = decodeOutputConfiguration(payload)) {
                for (std::size_t i = 0; i < config->count; ++i)
                    text += (i == 0 ? ": " : ", ") + describeOutputSetting(config->settings[i]);
                return text;
            }
            break;
        case mid::kError:
            if (const auto error = decodeError(payload)) return text + ": " + error->text();
            break;
        case mid::kWarning:
            if (const auto warning = decodeWarning(payload))
                return text + " code " + std::to_string(warning->code);
            break;
        default:
            if (payload.empty()) return text;
            return text + " (" + std::to_string(payload.size()) + " bytes)";
    }
    return text + " (malformed, " + std::to_string(payload.size()) + " bytes)";
}

std::string describeOutputSetting(const OutputSetting& setting) {
    std::string text;
    if (const auto info = dataIdInfo(setting.data_id)) {
        text = std::string(info->name);
        if (info->has_frame) {
            const unsigned frame_bits = (setting.data_id & kFrameMask) >> 2;
            text += frame_bits <= 2 ? " " + std::string(frameName(static_cast<CoordinateFrame>(frame_bits)))
                                    : std::string(" frame?");
        }
        if (info->real_count > 0)
            text +=
                " " + std::string(precisionName(static_cast<Precision>(setting.data_id & kPrecisionMask)));
    } else {
        char id[12];
        std::snprintf(id, sizeof id, "0x%04X", setting.data_id);
        text = std::string("data id ") + id;
    }
    if (setting.rate_hz == 0 || setting.rate_hz == OutputSetting::kEveryPacket) return text + " every packet";
    return text + " at " + std::to_string(setting.rate_hz) + " Hz";
}

}  // namespace maghead::xbus
