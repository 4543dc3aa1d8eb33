#include "wire.hpp"

#include <array>
#include <cstdint>
#include <span>

namespace maghead::wire {
namespace {

// A type's encoding after its 8-byte fingerprint, as lcm-gen writes it: runs of fixed-size
// fields (their byte count) and strings (int32 length including the NUL, bytes, NUL).
constexpr int kString = -1;
// An int32 length and that many bytes (a byte array sized by the field before it), at most the
// type's maximum (raw_t::MAX_CHUNK).
constexpr int kBytes = -2;
// decode() takes an int; no message of ours comes near this.
constexpr std::size_t kMaxMessageSize = 1 << 24;

constexpr std::array kCommandLayout{8 + 8 + 1, kString, 32};  // utime, device_id, command | argument | mac
// utime, device_id | product_code | firmware | device | link_state, sample_rate_hz, 10 counters,
// 3 latencies, calibrated, calibration_heading_std_deg, gyro_only, its since and reason,
// learning, learning_applied, learning_heading_std_deg, course_observations, misalignment_deg,
// misalignment_std_deg, misalignment_applied,
// clock_offset_us, clock_drift_ppm, clock_residual_us, host_minus_gnss_utc_us
constexpr std::array kStatusLayout{
    8 + 8, kString, kString, kString,
    1 + 8 + 10 * 8 + 3 * 8 + 1 + 8 + 1 + 8 + 1 + 1 + 1 + 8 + 8 + 8 + 8 + 1 + 8 + 3 * 8};
// utime, arrival_steady_us, sequence, link_opens, phase | device | length, data
constexpr std::array kRawLayout{8 + 8 + 8 + 4 + 1, kString, kBytes};
// utime, device_id, state, axis_up, 5 x double[3], 3 norms, poses done and required, hold elapsed
// and required, interrupted holds, refused command's utime | message | procedure, sectors covered,
// 8 sector counts, coverage, remaining s, residual, predicted heading std
constexpr std::array kCalibrationLayout{8 + 8 + 1 + 1 + 5 * 3 * 8 + 3 * 8 + 1 + 1 + 8 + 8 + 4 + 8, kString,
                                        1 + 1 + 8 * 2 + 4 * 8};
// utime, device_time_us, device_id, action | argument
constexpr std::array kAppliedLayout{8 + 8 + 8 + 1, kString};

std::uint64_t bigEndian(const std::uint8_t* p, int bytes) {
    std::uint64_t value = 0;
    for (int i = 0; i < bytes; ++i) value = (value << 8) | p[i];
    return value;
}

bool matchesLayout(const void* data, std::size_t size, std::int64_t fingerprint, std::span<const int> layout,
                   std::int32_t max_bytes = 0) {
    if (data == nullptr || size < 8 || size > kMaxMessageSize) return false;
    const auto* bytes = static_cast<const std::uint8_t*>(data);
    if (static_cast<std::int64_t>(bigEndian(bytes, 8)) != fingerprint) return false;
    std::size_t pos = 8;
    for (const int part : layout) {
        if (part >= 0) {
            if (size - pos < static_cast<std::size_t>(part)) return false;
            pos += static_cast<std::size_t>(part);
            continue;
        }
        if (size - pos < 4) return false;
        const auto length = static_cast<std::int32_t>(static_cast<std::uint32_t>(bigEndian(bytes + pos, 4)));
        pos += 4;
        if (part == kBytes) {
            if (length < 0 || length > max_bytes || static_cast<std::size_t>(length) > size - pos)
                return false;
            pos += static_cast<std::size_t>(length);
            continue;
        }
        if (length < 1 || static_cast<std::size_t>(length) > size - pos) return false;
        if (bytes[pos + static_cast<std::size_t>(length) - 1] != 0) return false;
        pos += static_cast<std::size_t>(length);
    }
    return pos == size;
}

// Types without strings: lcm-gen's size checks are sound, only the total size is ours to check.
template <typename T>
bool matchesFixedSize(const void* data, std::size_t size) {
    if (data == nullptr || size < 8) return false;
    static const std::size_t encoded_size = static_cast<std::size_t>(T{}.getEncodedSize());
    return size == encoded_size &&
           static_cast<std::int64_t>(bigEndian(static_cast<const std::uint8_t*>(data), 8)) == T::getHash();
}

template <typename T>
bool decodeChecked(const void* data, std::size_t size, T& msg) {
    if (!wellFormed<T>(data, size)) return false;
    return msg.decode(data, 0, static_cast<int>(size)) == static_cast<int>(size);
}

}  // namespace

template <>
bool wellFormed<command_t>(const void* data, std::size_t size) {
    return matchesLayout(data, size, command_t::getHash(), kCommandLayout);
}
template <>
bool wellFormed<status_t>(const void* data, std::size_t size) {
    return matchesLayout(data, size, status_t::getHash(), kStatusLayout);
}
template <>
bool wellFormed<calibration_t>(const void* data, std::size_t size) {
    return matchesLayout(data, size, calibration_t::getHash(), kCalibrationLayout);
}
template <>
bool wellFormed<raw_t>(const void* data, std::size_t size) {
    return matchesLayout(data, size, raw_t::getHash(), kRawLayout, raw_t::MAX_CHUNK);
}
template <>
bool wellFormed<applied_t>(const void* data, std::size_t size) {
    return matchesLayout(data, size, applied_t::getHash(), kAppliedLayout);
}
template <>
bool wellFormed<heading_t>(const void* data, std::size_t size) {
    return matchesFixedSize<heading_t>(data, size);
}
template <>
bool wellFormed<imu_sample_t>(const void* data, std::size_t size) {
    return matchesFixedSize<imu_sample_t>(data, size);
}

bool decode(const void* data, std::size_t size, command_t& msg) {
    return decodeChecked(data, size, msg);
}
bool decode(const void* data, std::size_t size, status_t& msg) {
    return decodeChecked(data, size, msg);
}
bool decode(const void* data, std::size_t size, calibration_t& msg) {
    return decodeChecked(data, size, msg);
}
bool decode(const void* data, std::size_t size, heading_t& msg) {
    return decodeChecked(data, size, msg);
}
bool decode(const void* data, std::size_t size, imu_sample_t& msg) {
    return decodeChecked(data, size, msg);
}
bool decode(const void* data, std::size_t size, applied_t& msg) {
    return decodeChecked(data, size, msg);
}
bool decode(const void* data, std::size_t size, raw_t& msg) {
    return decodeChecked(data, size, msg);
}

}  // namespace maghead::wire
