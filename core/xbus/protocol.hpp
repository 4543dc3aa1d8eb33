#pragma once
// Xbus constants: framing, message ids and MTData2 data ids (the Xsens MTi family reference and the MTi-G710
// data sheet).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace maghead::xbus {

constexpr std::uint8_t kPreamble = 0xFA;
constexpr std::uint8_t kMasterBid = 0xFF;  ///< the host; MTData2 always comes with this BID
constexpr std::uint8_t kExtendedLengthMarker = 0xFF;
constexpr std::size_t kMaxStandardDataLength = 254;
constexpr std::size_t kMaxDataLength = 2048;
/// Preamble, BID, MID, LEN, 2 extended length bytes, data, checksum.
constexpr std::size_t kMaxFrameSize = 6 + kMaxDataLength + 1;

/// Message ids a host needs. A reply's MID is the request's + 1.
namespace mid {
constexpr std::uint8_t kReqDid = 0x00;
constexpr std::uint8_t kDeviceId = 0x01;
constexpr std::uint8_t kReqConfiguration = 0x0C;
constexpr std::uint8_t kConfiguration = 0x0D;
constexpr std::uint8_t kRestoreFactoryDefaults = 0x0E;
constexpr std::uint8_t kRestoreFactoryDefaultsAck = 0x0F;
constexpr std::uint8_t kGoToMeasurement = 0x10;
constexpr std::uint8_t kGoToMeasurementAck = 0x11;
constexpr std::uint8_t kReqFwRev = 0x12;
constexpr std::uint8_t kFirmwareRev = 0x13;
constexpr std::uint8_t kSetBaudrate = 0x18;  ///< LEN 0: request, LEN 1: set
constexpr std::uint8_t kBaudrateAck = 0x19;
constexpr std::uint8_t kReqProductCode = 0x1C;
constexpr std::uint8_t kProductCode = 0x1D;
constexpr std::uint8_t kGoToConfig = 0x30;
constexpr std::uint8_t kGoToConfigAck = 0x31;
constexpr std::uint8_t kMtData2 = 0x36;
constexpr std::uint8_t kWakeUp = 0x3E;
constexpr std::uint8_t kWakeUpAck = 0x3F;
constexpr std::uint8_t kReset = 0x40;
constexpr std::uint8_t kResetAck = 0x41;
constexpr std::uint8_t kError = 0x42;
constexpr std::uint8_t kWarning = 0x43;
constexpr std::uint8_t kSetFilterProfile = 0x64;
constexpr std::uint8_t kFilterProfile = 0x65;
constexpr std::uint8_t kSetOutputConfiguration = 0xC0;  ///< LEN 0: request, LEN > 0: set
constexpr std::uint8_t kOutputConfiguration = 0xC1;
}  // namespace mid

/// The name of a message id ("GoToConfigAck"), or an empty view for one we do not know.
std::string_view messageName(std::uint8_t message_id);

/// Precision of a real value: bits 0-1 of a data id.
enum class Precision : std::uint8_t { Float32 = 0, Fp1220 = 1, Fp1632 = 2, Float64 = 3 };
/// Coordinate frame of orientation and velocity: bits 2-3 of a data id (0, 4, 8).
enum class CoordinateFrame : std::uint8_t { Enu = 0, Ned = 1, Nwu = 2 };

constexpr std::uint16_t kPrecisionMask = 0x0003;
constexpr std::uint16_t kFrameMask = 0x000C;
constexpr std::uint16_t kFormatMask = 0x000F;

/// Bytes of one real in a precision.
constexpr std::size_t realSize(Precision precision) {
    switch (precision) {
        case Precision::Float32:
            return 4;
        case Precision::Fp1220:
            return 4;
        case Precision::Fp1632:
            return 6;
        case Precision::Float64:
            return 8;
    }
    return 0;
}

std::string_view precisionName(Precision precision);  ///< "Float32", "FP12.20", "FP16.32", "Float64"
std::string_view frameName(CoordinateFrame frame);    ///< "ENU", "NED", "NWU"

/// MTData2 data ids with the format nibble cleared.
enum class DataId : std::uint16_t {
    Temperature = 0x0810,
    UtcTime = 0x1010,
    PacketCounter = 0x1020,
    SampleTimeFine = 0x1060,
    SampleTimeCoarse = 0x1070,
    Quaternion = 0x2010,
    RotationMatrix = 0x2020,
    EulerAngles = 0x2030,
    BaroPressure = 0x3010,
    DeltaV = 0x4010,
    Acceleration = 0x4020,
    FreeAcceleration = 0x4030,
    AccelerationHR = 0x4040,
    AltitudeEllipsoid = 0x5020,
    PositionEcef = 0x5030,
    LatLon = 0x5040,
    GnssPvtData = 0x7010,
    GnssSatInfo = 0x7020,
    RateOfTurn = 0x8020,
    DeltaQ = 0x8030,
    RateOfTurnHR = 0x8040,
    MagneticField = 0xC020,
    VelocityXYZ = 0xD010,
    StatusByte = 0xE010,
    StatusWord = 0xE020,
};

/// What a known data id carries: a number of reals (in any precision), or a fixed layout.
struct DataIdInfo {
    DataId id;
    std::string_view name;    ///< as Xsens names it: "Acceleration"
    std::uint8_t real_count;  ///< reals in the packet; 0 for integer and structured items
    bool has_frame;           ///< the frame bits apply (orientation and velocity)
};

/// Description of a data id (format nibble ignored), or nullopt for an id we do not know.
std::optional<DataIdInfo> dataIdInfo(std::uint16_t data_id);

/// For configuration files: "Acceleration", "rate_of_turn", "RateOfTurnHR", "lat-lon" (case,
/// '_' and '-' ignored) to a data id; precision "float32", "fp1220", "FP12.20", "fp1632",
/// "float64"; frame "enu", "ned", "nwu". nullopt for a name we do not know.
std::optional<DataId> dataIdFromName(std::string_view name);
std::optional<Precision> precisionFromName(std::string_view name);
std::optional<CoordinateFrame> frameFromName(std::string_view name);

/// A data id as sent: base id with precision and frame bits.
constexpr std::uint16_t makeDataId(DataId id, Precision precision = Precision::Float32,
                                   CoordinateFrame frame = CoordinateFrame::Enu) {
    return static_cast<std::uint16_t>(static_cast<std::uint16_t>(id) | static_cast<std::uint16_t>(precision) |
                                      (static_cast<std::uint16_t>(frame) << 2));
}

}  // namespace maghead::xbus
