#include "xbus/mtdata2.hpp"

#include <bit>

#include "xbus/bytes.hpp"

namespace maghead::xbus {

namespace {

template <Precision P>
inline double readRealAs(const std::uint8_t* p) {
    if constexpr (P == Precision::Float32) {
        return static_cast<double>(std::bit_cast<float>(bytes::readU32(p)));
    } else if constexpr (P == Precision::Fp1220) {
        return static_cast<double>(bytes::readI32(p)) / 1048576.0;
    } else if constexpr (P == Precision::Fp1632) {
        // 4-byte fraction, then the 2-byte signed integer part: a signed 48-bit value / 2^32.
        const std::int64_t fixed =
            std::int64_t{bytes::readI16(p + 4)} * 4294967296LL + std::int64_t{bytes::readU32(p)};
        return static_cast<double>(fixed) / 4294967296.0;
    } else {
        return std::bit_cast<double>(bytes::readU64(p));
    }
}

template <Precision P, std::size_t N>
inline void readAll(const std::uint8_t* p, std::array<double, N>& values) {
    for (std::size_t i = 0; i < N; ++i) values[i] = readRealAs<P>(p + i * realSize(P));
}

}  // namespace

double readReal(const std::uint8_t* p, Precision precision) {
    switch (precision) {
        case Precision::Float32:
            return readRealAs<Precision::Float32>(p);
        case Precision::Fp1220:
            return readRealAs<Precision::Fp1220>(p);
        case Precision::Fp1632:
            return readRealAs<Precision::Fp1632>(p);
        case Precision::Float64:
            return readRealAs<Precision::Float64>(p);
    }
    return 0.0;
}

void MtData2::clear() {
    packet_counter.reset();
    sample_time_fine.reset();
    sample_time_coarse.reset();
    utc_time.reset();
    temperature.reset();
    quaternion.reset();
    rotation_matrix.reset();
    euler_angles.reset();
    baro_pressure.reset();
    delta_v.reset();
    acceleration.reset();
    free_acceleration.reset();
    acceleration_hr.reset();
    altitude_ellipsoid.reset();
    position_ecef.reset();
    lat_lon.reset();
    gnss_pvt.reset();
    gnss_sat_info.reset();
    rate_of_turn.reset();
    delta_q.reset();
    rate_of_turn_hr.reset();
    magnetic_field.reset();
    velocity.reset();
    status_byte.reset();
    status_word.reset();
    packets = 0;
    unknown_packets = 0;
    malformed_packets = 0;
    last_unknown_id = 0;
    last_malformed_id = 0;
    truncated = false;
}

namespace {

// Decodes one packet into `out`; false if its length or format bits do not fit its id.
template <std::size_t N>
bool readReals(std::uint16_t data_id, std::span<const std::uint8_t> data, bool has_frame,
               std::optional<Reals<N>>& item) {
    const auto precision = static_cast<Precision>(data_id & kPrecisionMask);
    if (data.size() != N * realSize(precision)) return false;
    CoordinateFrame frame = CoordinateFrame::Enu;
    if (has_frame) {
        const unsigned frame_bits = (data_id & kFrameMask) >> 2;
        if (frame_bits > 2) return false;
        frame = static_cast<CoordinateFrame>(frame_bits);
    }
    Reals<N>& reals = item.emplace();
    reals.precision = precision;
    reals.frame = frame;
    const std::uint8_t* p = data.data();
    switch (precision) {
        case Precision::Float32:
            readAll<Precision::Float32>(p, reals.values);
            break;
        case Precision::Fp1220:
            readAll<Precision::Fp1220>(p, reals.values);
            break;
        case Precision::Fp1632:
            readAll<Precision::Fp1632>(p, reals.values);
            break;
        case Precision::Float64:
            readAll<Precision::Float64>(p, reals.values);
            break;
    }
    return true;
}

template <typename Integer>
bool readInteger(std::span<const std::uint8_t> data, std::optional<Integer>& item) {
    if (data.size() != sizeof(Integer)) return false;
    if constexpr (sizeof(Integer) == 1) {
        item = data[0];
    } else if constexpr (sizeof(Integer) == 2) {
        item = bytes::readU16(data.data());
    } else {
        item = bytes::readU32(data.data());
    }
    return true;
}

bool readUtcTime(std::span<const std::uint8_t> data, std::optional<UtcTime>& item) {
    if (data.size() != 12) return false;
    const std::uint8_t* p = data.data();
    UtcTime utc;
    utc.nanoseconds = bytes::readU32(p);
    utc.year = bytes::readU16(p + 4);
    utc.month = p[6];
    utc.day = p[7];
    utc.hour = p[8];
    utc.minute = p[9];
    utc.second = p[10];
    utc.flags = p[11];
    item = utc;
    return true;
}

bool readGnssPvt(std::span<const std::uint8_t> data, std::optional<GnssPvt>& item) {
    if (data.size() != kGnssPvtSize) return false;
    const std::uint8_t* p = data.data();
    GnssPvt pvt;
    pvt.itow = bytes::readU32(p + 0);
    pvt.year = bytes::readU16(p + 4);
    pvt.month = p[6];
    pvt.day = p[7];
    pvt.hour = p[8];
    pvt.min = p[9];
    pvt.sec = p[10];
    pvt.valid = p[11];
    pvt.t_acc = bytes::readU32(p + 12);
    pvt.nano = bytes::readI32(p + 16);
    pvt.fix_type = p[20];
    pvt.flags = p[21];
    pvt.num_sv = p[22];
    pvt.reserved1 = p[23];
    pvt.lon = bytes::readI32(p + 24);
    pvt.lat = bytes::readI32(p + 28);
    pvt.height = bytes::readI32(p + 32);
    pvt.hmsl = bytes::readI32(p + 36);
    pvt.h_acc = bytes::readU32(p + 40);
    pvt.v_acc = bytes::readU32(p + 44);
    pvt.vel_n = bytes::readI32(p + 48);
    pvt.vel_e = bytes::readI32(p + 52);
    pvt.vel_d = bytes::readI32(p + 56);
    pvt.g_speed = bytes::readI32(p + 60);
    pvt.head_mot = bytes::readI32(p + 64);
    pvt.s_acc = bytes::readU32(p + 68);
    pvt.head_acc = bytes::readU32(p + 72);
    pvt.head_veh = bytes::readI32(p + 76);
    pvt.gdop = bytes::readU16(p + 80);
    pvt.pdop = bytes::readU16(p + 82);
    pvt.tdop = bytes::readU16(p + 84);
    pvt.vdop = bytes::readU16(p + 86);
    pvt.hdop = bytes::readU16(p + 88);
    pvt.ndop = bytes::readU16(p + 90);
    pvt.edop = bytes::readU16(p + 92);
    item = pvt;
    return true;
}

bool readGnssSatInfo(std::span<const std::uint8_t> data, std::optional<GnssSatInfo>& item) {
    if (data.size() < 8 || (data.size() - 8) % 4 != 0) return false;
    const std::size_t count = (data.size() - 8) / 4;
    if (count > GnssSatInfo::kMaxSatellites) return false;
    const std::uint8_t* p = data.data();
    item.emplace();
    GnssSatInfo& info = *item;
    info.itow = bytes::readU32(p);
    info.num_svs = p[4];
    info.reserved[0] = p[5];
    info.reserved[1] = p[6];
    info.reserved[2] = p[7];
    info.count = static_cast<std::uint8_t>(count);
    for (std::size_t i = 0; i < count; ++i) {
        const std::uint8_t* sat = p + 8 + 4 * i;
        info.satellites[i] = {sat[0], sat[1], sat[2], sat[3]};
    }
    return true;
}

// Returns false when the packet is malformed; unknown ids are counted by the caller.
bool decodePacket(std::uint16_t data_id, std::span<const std::uint8_t> data, MtData2& out, bool& known) {
    known = true;
    switch (static_cast<DataId>(data_id & ~kFormatMask)) {
        case DataId::Temperature:
            return readReals(data_id, data, false, out.temperature);
        case DataId::UtcTime:
            return readUtcTime(data, out.utc_time);
        case DataId::PacketCounter:
            return readInteger(data, out.packet_counter);
        case DataId::SampleTimeFine:
            return readInteger(data, out.sample_time_fine);
        case DataId::SampleTimeCoarse:
            return readInteger(data, out.sample_time_coarse);
        case DataId::Quaternion:
            return readReals(data_id, data, true, out.quaternion);
        case DataId::RotationMatrix:
            return readReals(data_id, data, true, out.rotation_matrix);
        case DataId::EulerAngles:
            return readReals(data_id, data, true, out.euler_angles);
        case DataId::BaroPressure:
            return readInteger(data, out.baro_pressure);
        case DataId::DeltaV:
            return readReals(data_id, data, false, out.delta_v);
        case DataId::Acceleration:
            return readReals(data_id, data, false, out.acceleration);
        case DataId::FreeAcceleration:
            return readReals(data_id, data, false, out.free_acceleration);
        case DataId::AccelerationHR:
            return readReals(data_id, data, false, out.acceleration_hr);
        case DataId::AltitudeEllipsoid:
            return readReals(data_id, data, false, out.altitude_ellipsoid);
        case DataId::PositionEcef:
            return readReals(data_id, data, false, out.position_ecef);
        case DataId::LatLon:
            return readReals(data_id, data, false, out.lat_lon);
        case DataId::GnssPvtData:
            return readGnssPvt(data, out.gnss_pvt);
        case DataId::GnssSatInfo:
            return readGnssSatInfo(data, out.gnss_sat_info);
        case DataId::RateOfTurn:
            return readReals(data_id, data, false, out.rate_of_turn);
        case DataId::DeltaQ:
            return readReals(data_id, data, false, out.delta_q);
        case DataId::RateOfTurnHR:
            return readReals(data_id, data, false, out.rate_of_turn_hr);
        case DataId::MagneticField:
            return readReals(data_id, data, false, out.magnetic_field);
        case DataId::VelocityXYZ:
            return readReals(data_id, data, true, out.velocity);
        case DataId::StatusByte:
            return readInteger(data, out.status_byte);
        case DataId::StatusWord:
            return readInteger(data, out.status_word);
    }
    known = false;
    return true;
}

}  // namespace

bool decodeMtData2(std::span<const std::uint8_t> payload, MtData2& out) {
    out.clear();
    std::size_t pos = 0;
    while (pos < payload.size()) {
        if (payload.size() - pos < 3) {
            out.truncated = true;
            return false;
        }
        const std::uint16_t data_id = bytes::readU16(payload.data() + pos);
        const std::size_t length = payload[pos + 2];
        pos += 3;
        if (payload.size() - pos < length) {
            out.truncated = true;
            return false;
        }
        ++out.packets;
        bool known = true;
        if (!decodePacket(data_id, payload.subspan(pos, length), out, known)) {
            ++out.malformed_packets;
            out.last_malformed_id = data_id;
        } else if (!known) {
            ++out.unknown_packets;
            out.last_unknown_id = data_id;
        }
        pos += length;
    }
    return true;
}

MtData2 decodeMtData2(std::span<const std::uint8_t> payload) {
    MtData2 message;
    decodeMtData2(payload, message);
    return message;
}

}  // namespace maghead::xbus
