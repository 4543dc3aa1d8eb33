#pragma once
// One Xbus frame: the view the framer yields, and the bytes of a frame the host builds.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "xbus/protocol.hpp"

namespace maghead::xbus {

/// A complete, checksum-verified frame. `payload` points into the framer's or the caller's buffer
/// and is valid only while the callback that received it runs: copy what you keep.
struct Frame {
    std::uint8_t bid = kMasterBid;
    std::uint8_t mid = 0;
    std::span<const std::uint8_t> payload;
    std::size_t wire_size = 0;  ///< bytes of the whole frame, preamble to checksum (0 if not from a stream)
};

/// The bytes of one complete frame, preamble to checksum, in a fixed buffer (no heap).
struct FrameBytes {
    std::array<std::uint8_t, kMaxFrameSize> data{};
    std::size_t size = 0;

    std::span<const std::uint8_t> bytes() const { return {data.data(), size}; }
};

/// The checksum byte that makes BID + MID + length bytes + payload + checksum sum to 0 mod 256.
std::uint8_t checksumFor(std::span<const std::uint8_t> bid_to_last_data_byte);

/// Writes a complete frame (standard length up to 254 data bytes, extended above) into `out`.
/// Returns the frame's size, or 0 if the payload exceeds kMaxDataLength or `out` is too small.
std::size_t writeFrame(std::span<std::uint8_t> out, std::uint8_t mid, std::span<const std::uint8_t> payload,
                       std::uint8_t bid = kMasterBid);

/// A complete frame around any payload. Throws std::length_error above kMaxDataLength bytes.
FrameBytes makeFrame(std::uint8_t mid, std::span<const std::uint8_t> payload = {},
                     std::uint8_t bid = kMasterBid);

}  // namespace maghead::xbus
