#include "xbus/mtdata2_builder.hpp"

#include <bit>
#include <cmath>
#include <limits>

#include "xbus/bytes.hpp"

namespace maghead::xbus {

namespace {
// Rounds value * scale to the nearest integer within [lowest, highest]; NaN becomes 0.
std::int64_t toFixed(double value, double scale, std::int64_t lowest, std::int64_t highest) {
    const double scaled = std::nearbyint(value * scale);
    if (std::isnan(scaled)) return 0;
    if (scaled <= static_cast<double>(lowest)) return lowest;
    if (scaled >= static_cast<double>(highest)) return highest;
    return static_cast<std::int64_t>(scaled);
}
}  // namespace

void writeReal(std::uint8_t* p, double value, Precision precision) {
    switch (precision) {
        case Precision::Float32:
            bytes::writeU32(p, std::bit_cast<std::uint32_t>(static_cast<float>(value)));
            return;
        case Precision::Fp1220: {
            const std::int64_t fixed = toFixed(value, 1048576.0, std::numeric_limits<std::int32_t>::min(),
                                               std::numeric_limits<std::int32_t>::max());
            bytes::writeU32(p, static_cast<std::uint32_t>(fixed));
            return;
        }
        case Precision::Fp1632: {
            constexpr std::int64_t kHighest = (std::int64_t{1} << 47) - 1;
            const std::int64_t fixed = toFixed(value, 4294967296.0, -kHighest - 1, kHighest);
            const auto raw = static_cast<std::uint64_t>(fixed);
            bytes::writeU32(p, static_cast<std::uint32_t>(raw));            // fraction
            bytes::writeU16(p + 4, static_cast<std::uint16_t>(raw >> 32));  // integer part
            return;
        }
        case Precision::Float64:
            bytes::writeU64(p, std::bit_cast<std::uint64_t>(value));
            return;
    }
}

std::uint8_t* MtData2Builder::beginPacket(std::uint16_t data_id, std::size_t length) {
    if (length > 255 || size_ + 3 + length > buffer_.size()) {
        overflowed_ = true;
        return nullptr;
    }
    std::uint8_t* p = buffer_.data() + size_;
    bytes::writeU16(p, data_id);
    p[2] = static_cast<std::uint8_t>(length);
    size_ += 3 + length;
    return p + 3;
}

MtData2Builder& MtData2Builder::addPacketCounter(std::uint16_t counter) {
    if (std::uint8_t* p = beginPacket(makeDataId(DataId::PacketCounter), 2)) bytes::writeU16(p, counter);
    return *this;
}

MtData2Builder& MtData2Builder::addSampleTimeFine(std::uint32_t ticks) {
    if (std::uint8_t* p = beginPacket(makeDataId(DataId::SampleTimeFine), 4)) bytes::writeU32(p, ticks);
    return *this;
}

MtData2Builder& MtData2Builder::addSampleTimeCoarse(std::uint32_t seconds) {
    if (std::uint8_t* p = beginPacket(makeDataId(DataId::SampleTimeCoarse), 4)) bytes::writeU32(p, seconds);
    return *this;
}

MtData2Builder& MtData2Builder::addUtcTime(const UtcTime& utc) {
    if (std::uint8_t* p = beginPacket(makeDataId(DataId::UtcTime), 12)) {
        bytes::writeU32(p, utc.nanoseconds);
        bytes::writeU16(p + 4, utc.year);
        p[6] = utc.month;
        p[7] = utc.day;
        p[8] = utc.hour;
        p[9] = utc.minute;
        p[10] = utc.second;
        p[11] = utc.flags;
    }
    return *this;
}

MtData2Builder& MtData2Builder::addBaroPressure(std::uint32_t pascal) {
    if (std::uint8_t* p = beginPacket(makeDataId(DataId::BaroPressure), 4)) bytes::writeU32(p, pascal);
    return *this;
}

MtData2Builder& MtData2Builder::addStatusByte(std::uint8_t status) {
    if (std::uint8_t* p = beginPacket(makeDataId(DataId::StatusByte), 1)) p[0] = status;
    return *this;
}

MtData2Builder& MtData2Builder::addStatusWord(std::uint32_t status) {
    if (std::uint8_t* p = beginPacket(makeDataId(DataId::StatusWord), 4)) bytes::writeU32(p, status);
    return *this;
}

MtData2Builder& MtData2Builder::addGnssPvt(const GnssPvt& pvt) {
    std::uint8_t* p = beginPacket(makeDataId(DataId::GnssPvtData), kGnssPvtSize);
    if (!p) return *this;
    bytes::writeU32(p + 0, pvt.itow);
    bytes::writeU16(p + 4, pvt.year);
    p[6] = pvt.month;
    p[7] = pvt.day;
    p[8] = pvt.hour;
    p[9] = pvt.min;
    p[10] = pvt.sec;
    p[11] = pvt.valid;
    bytes::writeU32(p + 12, pvt.t_acc);
    bytes::writeU32(p + 16, static_cast<std::uint32_t>(pvt.nano));
    p[20] = pvt.fix_type;
    p[21] = pvt.flags;
    p[22] = pvt.num_sv;
    p[23] = pvt.reserved1;
    const std::int32_t signed_fields[] = {pvt.lon, pvt.lat, pvt.height, pvt.hmsl};
    for (int i = 0; i < 4; ++i) bytes::writeU32(p + 24 + 4 * i, static_cast<std::uint32_t>(signed_fields[i]));
    bytes::writeU32(p + 40, pvt.h_acc);
    bytes::writeU32(p + 44, pvt.v_acc);
    const std::int32_t velocities[] = {pvt.vel_n, pvt.vel_e, pvt.vel_d, pvt.g_speed, pvt.head_mot};
    for (int i = 0; i < 5; ++i) bytes::writeU32(p + 48 + 4 * i, static_cast<std::uint32_t>(velocities[i]));
    bytes::writeU32(p + 68, pvt.s_acc);
    bytes::writeU32(p + 72, pvt.head_acc);
    bytes::writeU32(p + 76, static_cast<std::uint32_t>(pvt.head_veh));
    const std::uint16_t dops[] = {pvt.gdop, pvt.pdop, pvt.tdop, pvt.vdop, pvt.hdop, pvt.ndop, pvt.edop};
    for (int i = 0; i < 7; ++i) bytes::writeU16(p + 80 + 2 * i, dops[i]);
    return *this;
}

MtData2Builder& MtData2Builder::addGnssSatInfo(const GnssSatInfo& info) {
    const std::size_t count =
        info.count <= GnssSatInfo::kMaxSatellites ? info.count : GnssSatInfo::kMaxSatellites;
    std::uint8_t* p = beginPacket(makeDataId(DataId::GnssSatInfo), 8 + 4 * count);
    if (!p) return *this;
    bytes::writeU32(p, info.itow);
    p[4] = info.num_svs;
    p[5] = info.reserved[0];
    p[6] = info.reserved[1];
    p[7] = info.reserved[2];
    for (std::size_t i = 0; i < count; ++i) {
        const GnssSatellite& sat = info.satellites[i];
        std::uint8_t* entry = p + 8 + 4 * i;
        entry[0] = sat.gnss_id;
        entry[1] = sat.sv_id;
        entry[2] = sat.cno;
        entry[3] = sat.flags;
    }
    return *this;
}

MtData2Builder& MtData2Builder::addReals(DataId id, std::span<const double> values, Precision precision,
                                         CoordinateFrame frame) {
    const std::size_t size = realSize(precision);
    std::uint8_t* p = beginPacket(makeDataId(id, precision, frame), values.size() * size);
    if (!p) return *this;
    for (std::size_t i = 0; i < values.size(); ++i) writeReal(p + i * size, values[i], precision);
    return *this;
}

MtData2Builder& MtData2Builder::addRaw(std::uint16_t data_id, std::span<const std::uint8_t> data) {
    std::uint8_t* p = beginPacket(data_id, data.size());
    if (!p) return *this;
    for (std::size_t i = 0; i < data.size(); ++i) p[i] = data[i];
    return *this;
}

MtData2Builder& MtData2Builder::addMessage(const MtData2& m) {
    if (m.packet_counter) addPacketCounter(*m.packet_counter);
    if (m.sample_time_fine) addSampleTimeFine(*m.sample_time_fine);
    if (m.sample_time_coarse) addSampleTimeCoarse(*m.sample_time_coarse);
    if (m.utc_time) addUtcTime(*m.utc_time);
    if (m.status_byte) addStatusByte(*m.status_byte);
    if (m.status_word) addStatusWord(*m.status_word);
    if (m.quaternion) addReals(DataId::Quaternion, *m.quaternion);
    if (m.rotation_matrix) addReals(DataId::RotationMatrix, *m.rotation_matrix);
    if (m.euler_angles) addReals(DataId::EulerAngles, *m.euler_angles);
    if (m.acceleration) addReals(DataId::Acceleration, *m.acceleration);
    if (m.free_acceleration) addReals(DataId::FreeAcceleration, *m.free_acceleration);
    if (m.acceleration_hr) addReals(DataId::AccelerationHR, *m.acceleration_hr);
    if (m.delta_v) addReals(DataId::DeltaV, *m.delta_v);
    if (m.rate_of_turn) addReals(DataId::RateOfTurn, *m.rate_of_turn);
    if (m.rate_of_turn_hr) addReals(DataId::RateOfTurnHR, *m.rate_of_turn_hr);
    if (m.delta_q) addReals(DataId::DeltaQ, *m.delta_q);
    if (m.magnetic_field) addReals(DataId::MagneticField, *m.magnetic_field);
    if (m.temperature) addReals(DataId::Temperature, *m.temperature);
    if (m.baro_pressure) addBaroPressure(*m.baro_pressure);
    if (m.lat_lon) addReals(DataId::LatLon, *m.lat_lon);
    if (m.altitude_ellipsoid) addReals(DataId::AltitudeEllipsoid, *m.altitude_ellipsoid);
    if (m.position_ecef) addReals(DataId::PositionEcef, *m.position_ecef);
    if (m.velocity) addReals(DataId::VelocityXYZ, *m.velocity);
    if (m.gnss_pvt) addGnssPvt(*m.gnss_pvt);
    if (m.gnss_sat_info) addGnssSatInfo(*m.gnss_sat_info);
    return *this;
}

}  // namespace maghead::xbus
