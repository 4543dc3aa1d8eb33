#pragma once
// MTData2 (MID 0x36): the measurement message. Every item is optional: absent is absent, never 0.
// Reals are held as double whatever precision they came in; all four precisions convert exactly.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "xbus/protocol.hpp"

namespace maghead::xbus {

/// N reals with the precision and frame they were sent in (frame only for orientation and
/// velocity; Enu elsewhere). Values are in the device's units and order.
template <std::size_t N>
struct Reals {
    std::array<double, N> values{};
    Precision precision = Precision::Float32;
    CoordinateFrame frame = CoordinateFrame::Enu;

    double operator[](std::size_t i) const { return values[i]; }
    bool operator==(const Reals&) const = default;
};

/// UtcTime (0x1010): the device's UTC clock; `flags` bit 2 (0x04) says UTC is valid.
struct UtcTime {
    std::uint32_t nanoseconds = 0;
    std::uint16_t year = 0;
    std::uint8_t month = 0;
    std::uint8_t day = 0;
    std::uint8_t hour = 0;
    std::uint8_t minute = 0;
    std::uint8_t second = 0;
    std::uint8_t flags = 0;
    bool operator==(const UtcTime&) const = default;
};

/// GnssPvtData (0x7010, 94 bytes): the GNSS receiver's navigation solution, fields as sent
/// (u-blox NAV-PVT like): angles in 1e-7 deg, lengths in mm, speeds in mm/s, DOPs in 0.01.
struct GnssPvt {
    std::uint32_t itow = 0;  ///< GPS time of week, ms
    std::uint16_t year = 0;
    std::uint8_t month = 0;
    std::uint8_t day = 0;
    std::uint8_t hour = 0;
    std::uint8_t min = 0;
    std::uint8_t sec = 0;
    std::uint8_t valid = 0;
    std::uint32_t t_acc = 0;  ///< ns
    std::int32_t nano = 0;    ///< ns
    std::uint8_t fix_type = 0;
    std::uint8_t flags = 0;
    std::uint8_t num_sv = 0;
    std::uint8_t reserved1 = 0;
    std::int32_t lon = 0;
    std::int32_t lat = 0;
    std::int32_t height = 0;
    std::int32_t hmsl = 0;
    std::uint32_t h_acc = 0;
    std::uint32_t v_acc = 0;
    std::int32_t vel_n = 0;
    std::int32_t vel_e = 0;
    std::int32_t vel_d = 0;
    std::int32_t g_speed = 0;
    std::int32_t head_mot = 0;
    std::uint32_t s_acc = 0;
    std::uint32_t head_acc = 0;
    std::int32_t head_veh = 0;
    std::uint16_t gdop = 0;
    std::uint16_t pdop = 0;
    std::uint16_t tdop = 0;
    std::uint16_t vdop = 0;
    std::uint16_t hdop = 0;
    std::uint16_t ndop = 0;
    std::uint16_t edop = 0;
    bool operator==(const GnssPvt&) const = default;
};
constexpr std::size_t kGnssPvtSize = 94;

/// GnssSatInfo (0x7020, 8 + 4 N bytes).
struct GnssSatellite {
    std::uint8_t gnss_id = 0;
    std::uint8_t sv_id = 0;
    std::uint8_t cno = 0;  ///< dBHz
    std::uint8_t flags = 0;
    bool operator==(const GnssSatellite&) const = default;
};
struct GnssSatInfo {
    static constexpr std::size_t kMaxSatellites = (255 - 8) / 4;  ///< what one packet can hold
    std::uint32_t itow = 0;
    std::uint8_t num_svs = 0;  ///< as sent; `count` is how many entries the packet holds
    std::uint8_t reserved[3] = {0, 0, 0};
    std::uint8_t count = 0;
    std::array<GnssSatellite, kMaxSatellites> satellites{};
    bool operator==(const GnssSatInfo&) const = default;
};

/// StatusWord (0xE020) bits; the StatusByte is its low byte.
namespace status {
constexpr std::uint32_t kSelfTest = 1u << 0;
constexpr std::uint32_t kFilterValid = 1u << 1;
constexpr std::uint32_t kGnssFix = 1u << 2;
constexpr std::uint32_t kClipAccX = 1u << 8;  ///< 8..16: acc x,y,z, gyr x,y,z, mag x,y,z
constexpr std::uint32_t kClipMask = 0x1FFu << 8;
constexpr std::uint32_t kClippingIndication = 1u << 19;
constexpr std::uint32_t kFilterModeMask = 0x7u << 23;
}  // namespace status

/// One decoded MTData2 message.
struct MtData2 {
    std::optional<std::uint16_t> packet_counter;
    std::optional<std::uint32_t> sample_time_fine;    ///< 10 kHz ticks
    std::optional<std::uint32_t> sample_time_coarse;  ///< s
    std::optional<UtcTime> utc_time;
    std::optional<Reals<1>> temperature;         ///< deg C
    std::optional<Reals<4>> quaternion;          ///< q0 (w), q1, q2, q3
    std::optional<Reals<9>> rotation_matrix;     ///< 9 values in the order sent
    std::optional<Reals<3>> euler_angles;        ///< roll, pitch, yaw, deg
    std::optional<std::uint32_t> baro_pressure;  ///< Pa
    std::optional<Reals<3>> delta_v;             ///< m/s
    std::optional<Reals<3>> acceleration;        ///< m/s^2, sensor frame
    std::optional<Reals<3>> free_acceleration;   ///< m/s^2, gravity removed
    std::optional<Reals<3>> acceleration_hr;     ///< m/s^2, sensor frame
    std::optional<Reals<1>> altitude_ellipsoid;  ///< m
    std::optional<Reals<3>> position_ecef;       ///< m
    std::optional<Reals<2>> lat_lon;             ///< deg
    std::optional<GnssPvt> gnss_pvt;
    std::optional<GnssSatInfo> gnss_sat_info;
    std::optional<Reals<3>> rate_of_turn;     ///< rad/s, sensor frame
    std::optional<Reals<4>> delta_q;          ///< quaternion
    std::optional<Reals<3>> rate_of_turn_hr;  ///< rad/s, sensor frame
    std::optional<Reals<3>> magnetic_field;   ///< arbitrary units (normalised), sensor frame
    std::optional<Reals<3>> velocity;         ///< m/s
    std::optional<std::uint8_t> status_byte;
    std::optional<std::uint32_t> status_word;

    // What was wrong with this message; the rest of it is decoded all the same.
    std::uint16_t packets = 0;            ///< packets seen
    std::uint16_t unknown_packets = 0;    ///< data ids we do not know, skipped
    std::uint16_t malformed_packets = 0;  ///< known ids whose length or format bits do not fit, skipped
    std::uint16_t last_unknown_id = 0;
    std::uint16_t last_malformed_id = 0;
    bool truncated = false;  ///< the last packet ran past the end of the payload

    /// Forgets every item (cheap: flags only, no 1 kB copy per message).
    void clear();
    bool operator==(const MtData2&) const = default;
};

/// Decodes an MTData2 payload into `out` (cleared first). Returns false only if the payload
/// itself is cut short (`truncated`); packets before the cut are decoded either way.
bool decodeMtData2(std::span<const std::uint8_t> payload, MtData2& out);

/// Convenience form of the above.
MtData2 decodeMtData2(std::span<const std::uint8_t> payload);

/// Reads one real at p in a precision (p must hold realSize(precision) bytes).
double readReal(const std::uint8_t* p, Precision precision);

}  // namespace maghead::xbus
