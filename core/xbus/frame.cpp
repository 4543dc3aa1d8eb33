#include "xbus/frame.hpp"

#include <stdexcept>
#include <string>

#include "xbus/bytes.hpp"

namespace maghead::xbus {

std::uint8_t checksumFor(std::span<const std::uint8_t> bid_to_last_data_byte) {
    unsigned sum = 0;
    for (std::uint8_t byte : bid_to_last_data_byte) sum += byte;
    return static_cast<std::uint8_t>(0x100 - (sum & 0xFF));
}

std::size_t writeFrame(std::span<std::uint8_t> out, std::uint8_t mid, std::span<const std::uint8_t> payload,
                       std::uint8_t bid) {
    const std::size_t length = payload.size();
    if (length > kMaxDataLength) return 0;
    const bool extended = length > kMaxStandardDataLength;
    const std::size_t header = extended ? 6 : 4;
    const std::size_t total = header + length + 1;
    if (out.size() < total) return 0;
    std::uint8_t* p = out.data();
    p[0] = kPreamble;
    p[1] = bid;
    p[2] = mid;
    if (extended) {
        p[3] = kExtendedLengthMarker;
        bytes::writeU16(p + 4, static_cast<std::uint16_t>(length));
    } else {
        p[3] = static_cast<std::uint8_t>(length);
    }
    for (std::size_t i = 0; i < length; ++i) p[header + i] = payload[i];
    p[header + length] = checksumFor({p + 1, header - 1 + length});
    return total;
}

FrameBytes makeFrame(std::uint8_t mid, std::span<const std::uint8_t> payload, std::uint8_t bid) {
    FrameBytes frame;
    frame.size = writeFrame(frame.data, mid, payload, bid);
    if (frame.size == 0) {
        throw std::length_error("Xbus payload of " + std::to_string(payload.size()) + " bytes exceeds " +
                                std::to_string(kMaxDataLength));
    }
    return frame;
}

}  // namespace maghead::xbus
