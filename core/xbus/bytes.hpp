#pragma once
// Big-endian reads and writes on raw bytes (Xbus is big-endian throughout).

#include <bit>
#include <cstdint>

namespace maghead::xbus::bytes {

inline std::uint16_t readU16(const std::uint8_t* p) {
    return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}
inline std::uint32_t readU32(const std::uint8_t* p) {
    return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
}
inline std::uint64_t readU64(const std::uint8_t* p) {
    return (std::uint64_t{readU32(p)} << 32) | readU32(p + 4);
}
inline std::int16_t readI16(const std::uint8_t* p) {
    return static_cast<std::int16_t>(readU16(p));
}
inline std::int32_t readI32(const std::uint8_t* p) {
    return static_cast<std::int32_t>(readU32(p));
}

inline void writeU16(std::uint8_t* p, std::uint16_t v) {
    p[0] = static_cast<std::uint8_t>(v >> 8);
    p[1] = static_cast<std::uint8_t>(v);
}
inline void writeU32(std::uint8_t* p, std::uint32_t v) {
    writeU16(p, static_cast<std::uint16_t>(v >> 16));
    writeU16(p + 2, static_cast<std::uint16_t>(v));
}
inline void writeU64(std::uint8_t* p, std::uint64_t v) {
    writeU32(p, static_cast<std::uint32_t>(v >> 32));
    writeU32(p + 4, static_cast<std::uint32_t>(v));
}

}  // namespace maghead::xbus::bytes
