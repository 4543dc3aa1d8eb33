#include "xbus/protocol.hpp"

#include <array>
#include <cctype>
#include <string>

namespace maghead::xbus {

std::string_view messageName(std::uint8_t message_id) {
    switch (message_id) {
        case mid::kReqDid:
            return "ReqDID";
        case mid::kDeviceId:
            return "DeviceID";
        case mid::kReqConfiguration:
            return "ReqConfiguration";
        case mid::kConfiguration:
            return "Configuration";
        case mid::kRestoreFactoryDefaults:
            return "RestoreFactoryDefaults";
        case mid::kRestoreFactoryDefaultsAck:
            return "RestoreFactoryDefaultsAck";
        case mid::kGoToMeasurement:
            return "GoToMeasurement";
        case mid::kGoToMeasurementAck:
            return "GoToMeasurementAck";
        case mid::kReqFwRev:
            return "ReqFWRev";
        case mid::kFirmwareRev:
            return "FirmwareRev";
        case mid::kSetBaudrate:
            return "SetBaudrate";
        case mid::kBaudrateAck:
            return "BaudrateAck";
        case mid::kReqProductCode:
            return "ReqProductCode";
        case mid::kProductCode:
            return "ProductCode";
        case mid::kGoToConfig:
            return "GoToConfig";
        case mid::kGoToConfigAck:
            return "GoToConfigAck";
        case mid::kMtData2:
            return "MTData2";
        case mid::kWakeUp:
            return "WakeUp";
        case mid::kWakeUpAck:
            return "WakeUpAck";
        case mid::kReset:
            return "Reset";
        case mid::kResetAck:
            return "ResetAck";
        case mid::kError:
            return "Error";
        case mid::kWarning:
            return "Warning";
        case mid::kSetFilterProfile:
            return "SetFilterProfile";
        case mid::kFilterProfile:
            return "FilterProfile";
        case mid::kSetOutputConfiguration:
            return "SetOutputConfiguration";
        case mid::kOutputConfiguration:
            return "OutputConfiguration";
        default:
            return {};
    }
}

std::string_view precisionName(Precision precision) {
    switch (precision) {
        case Precision::Float32:
            return "Float32";
        case Precision::Fp1220:
            return "FP12.20";
        case Precision::Fp1632:
            return "FP16.32";
        case Precision::Float64:
            return "Float64";
    }
    return "?";
}

std::string_view frameName(CoordinateFrame frame) {
    switch (frame) {
        case CoordinateFrame::Enu:
            return "ENU";
        case CoordinateFrame::Ned:
            return "NED";
        case CoordinateFrame::Nwu:
            return "NWU";
    }
    return "?";
}

namespace {
constexpr std::array<DataIdInfo, 25> kDataIds{{
    {DataId::Temperature, "Temperature", 1, false},
    {DataId::UtcTime, "UtcTime", 0, false},
    {DataId::PacketCounter, "PacketCounter", 0, false},
    {DataId::SampleTimeFine, "SampleTimeFine", 0, false},
    {DataId::SampleTimeCoarse, "SampleTimeCoarse", 0, false},
    {DataId::Quaternion, "Quaternion", 4, true},
    {DataId::RotationMatrix, "RotationMatrix", 9, true},
    {DataId::EulerAngles, "EulerAngles", 3, true},
    {DataId::BaroPressure, "BaroPressure", 0, false},
    {DataId::DeltaV, "DeltaV", 3, false},
    {DataId::Acceleration, "Acceleration", 3, false},
    {DataId::FreeAcceleration, "FreeAcceleration", 3, false},
    {DataId::AccelerationHR, "AccelerationHR", 3, false},
    {DataId::AltitudeEllipsoid, "AltitudeEllipsoid", 1, false},
    {DataId::PositionEcef, "PositionEcef", 3, false},
    {DataId::LatLon, "LatLon", 2, false},
    {DataId::GnssPvtData, "GnssPvtData", 0, false},
    {DataId::GnssSatInfo, "GnssSatInfo", 0, false},
    {DataId::RateOfTurn, "RateOfTurn", 3, false},
    {DataId::DeltaQ, "DeltaQ", 4, false},
    {DataId::RateOfTurnHR, "RateOfTurnHR", 3, false},
    {DataId::MagneticField, "MagneticField", 3, false},
    {DataId::VelocityXYZ, "VelocityXYZ", 3, true},
    {DataId::StatusByte, "StatusByte", 0, false},
    {DataId::StatusWord, "StatusWord", 0, false},
}};
}  // namespace

std::optional<DataIdInfo> dataIdInfo(std::uint16_t data_id) {
    const auto base = static_cast<std::uint16_t>(data_id & ~kFormatMask);
    for (const DataIdInfo& info : kDataIds) {
        if (static_cast<std::uint16_t>(info.id) == base) return info;
    }
    return std::nullopt;
}

namespace {
// Lower case without '_', '-', '.' and spaces: "Rate_Of-Turn" and "rateofturn" compare equal.
std::string normalise(std::string_view name) {
    std::string out;
    for (char c : name) {
        if (c == '_' || c == '-' || c == '.' || c == ' ') continue;
        out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
    }
    return out;
}
}  // namespace

std::optional<DataId> dataIdFromName(std::string_view name) {
    const std::string wanted = normalise(name);
    for (const DataIdInfo& info : kDataIds) {
        if (normalise(info.name) == wanted) return info.id;
    }
    return std::nullopt;
}

std::optional<Precision> precisionFromName(std::string_view name) {
    const std::string wanted = normalise(name);
    for (const Precision p : {Precision::Float32, Precision::Fp1220, Precision::Fp1632, Precision::Float64}) {
        if (normalise(precisionName(p)) == wanted) return p;
    }
    return std::nullopt;
}

std::optional<CoordinateFrame> frameFromName(std::string_view name) {
    const std::string wanted = normalise(name);
    for (const CoordinateFrame f : {CoordinateFrame::Enu, CoordinateFrame::Ned, CoordinateFrame::Nwu}) {
        if (normalise(frameName(f)) == wanted) return f;
    }
    return std::nullopt;
}

}  // namespace maghead::xbus
