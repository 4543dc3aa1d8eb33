#pragma once
// Streaming Xbus framer: bytes in (chunks of any size), checksum-verified frames out. No I/O, no
// heap: a frame split across chunks waits in a fixed internal buffer.
//
// Resynchronisation is gpsd's: when a candidate frame fails (bad checksum, oversize length), only
// its preamble byte is discarded and the search for the next 0xFA starts at the byte after it,
// so a good frame that begins inside garbage, or inside a bad frame, is never lost.

#include <array>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <span>

#include "xbus/frame.hpp"
#include "xbus/protocol.hpp"

namespace maghead::xbus {

/// The sum of `size` bytes modulo 256, eight bytes at a time: each byte lane adds modulo 256
/// without carrying into its neighbour, and only the total modulo 256 matters.
inline std::uint8_t byteSum(const std::uint8_t* data, std::size_t size) {
    constexpr std::uint64_t kLow7 = 0x7F7F7F7F7F7F7F7FULL;
    constexpr std::uint64_t kHigh = 0x8080808080808080ULL;
    std::uint64_t lanes = 0;
    std::size_t i = 0;
    for (; i + 8 <= size; i += 8) {
        std::uint64_t word;
        std::memcpy(&word, data + i, 8);
        lanes = ((lanes & kLow7) + (word & kLow7)) ^ ((lanes ^ word) & kHigh);
    }
    unsigned sum = 0;
    for (int lane = 0; lane < 8; ++lane) sum += static_cast<unsigned>(lanes >> (8 * lane)) & 0xFFu;
    for (; i < size; ++i) sum += data[i];
    return static_cast<std::uint8_t>(sum);
}

struct FramerStats {
    std::uint64_t bytes = 0;            ///< bytes fed
    std::uint64_t frames = 0;           ///< frames with a good checksum
    std::uint64_t checksum_errors = 0;  ///< candidate frames whose checksum failed
    std::uint64_t oversize = 0;         ///< candidate frames announcing more than kMaxDataLength bytes
    std::uint64_t bytes_discarded = 0;  ///< bytes that belong to no good frame
};

class Framer {
public:
    /// Feeds a chunk; calls `on_frame(const Frame&)` for each complete frame, in stream order.
    /// The callback must not feed this framer again.
    template <typename OnFrame>
    void feed(std::span<const std::uint8_t> chunk, OnFrame&& on_frame);

    /// The stream has ended: resolves what waits in the buffer (a truncated frame is discarded,
    /// any good frame inside it is still found) and leaves the framer empty.
    template <typename OnFrame>
    void finish(OnFrame&& on_frame);

    /// Bytes waiting for the rest of a frame.
    std::size_t pendingBytes() const { return pending_; }
    const FramerStats& stats() const { return stats_; }
    /// Forgets pending bytes (counted as discarded) and keeps the statistics.
    void reset() {
        stats_.bytes_discarded += pending_;
        pending_ = 0;
    }

private:
    // At most one incomplete candidate frame waits here; the slow path tops it up to its size.
    static constexpr std::size_t kBufferCapacity = kMaxFrameSize;

    template <typename OnFrame>
    std::size_t scan(const std::uint8_t* data, std::size_t size, bool at_end, OnFrame& on_frame);

    void discard(std::size_t count) { stats_.bytes_discarded += count; }

    // Bytes still missing from the candidate frame waiting in the buffer (it starts with a
    // preamble): first its header, then its data and checksum. 0 once scan() can decide on it.
    std::size_t bytesToComplete() const {
        if (pending_ < 4) return 4 - pending_;
        std::size_t total = 4 + std::size_t{buffer_[3]} + 1;
        if (buffer_[3] == kExtendedLengthMarker) {
            if (pending_ < 6) return 6 - pending_;
            const std::size_t length = (std::size_t{buffer_[4]} << 8) | buffer_[5];
            if (length > kMaxDataLength) return 0;  // scan() rejects it
            total = 6 + length + 1;
        }
        return total > pending_ ? total - pending_ : 0;
    }

    std::array<std::uint8_t, kBufferCapacity> buffer_;
    std::size_t pending_ = 0;
    FramerStats stats_;
};

// Returns how many bytes of data[0, size) are resolved; what is left starts with a preamble and
// is an incomplete frame (only when !at_end).
template <typename OnFrame>
std::size_t Framer::scan(const std::uint8_t* data, std::size_t size, bool at_end, OnFrame& on_frame) {
    std::size_t pos = 0;
    while (pos < size) {
        if (data[pos] != kPreamble) {
            const void* found = std::memchr(data + pos, kPreamble, size - pos);
            const std::size_t next =
                found ? static_cast<std::size_t>(static_cast<const std::uint8_t*>(found) - data) : size;
            discard(next - pos);
            pos = next;
            continue;
        }
        const std::size_t available = size - pos;
        const std::uint8_t* frame = data + pos;
        std::size_t header = 4;
        if (available < header) {
            if (!at_end) break;
            discard(1);
            ++pos;
            continue;
        }
        std::size_t length = frame[3];
        if (length == kExtendedLengthMarker) {
            header = 6;
            if (available < header) {
                if (!at_end) break;
                discard(1);
                ++pos;
                continue;
            }
            length = (std::size_t{frame[4]} << 8) | frame[5];
            if (length > kMaxDataLength) {
                ++stats_.oversize;
                discard(1);
                ++pos;
                continue;
            }
        }
        const std::size_t total = header + length + 1;
        if (available < total) {
            if (!at_end) break;
            discard(1);
            ++pos;
            continue;
        }
        if (byteSum(frame + 1, total - 1) != 0) {
            ++stats_.checksum_errors;
            discard(1);
            ++pos;
            continue;
        }
        ++stats_.frames;
        on_frame(Frame{frame[1], frame[2], {frame + header, length}, total});
        pos += total;
    }
    return pos;
}

template <typename OnFrame>
void Framer::feed(std::span<const std::uint8_t> chunk, OnFrame&& on_frame) {
    stats_.bytes += chunk.size();
    const std::uint8_t* input = chunk.data();
    std::size_t remaining = chunk.size();
    while (remaining > 0) {
        if (pending_ == 0) {
            // Fast path: frames come straight from the caller's chunk; only the tail is copied.
            const std::size_t used = scan(input, remaining, false, on_frame);
            std::memcpy(buffer_.data(), input + used, remaining - used);
            pending_ = remaining - used;
            return;
        }
        // Slow path: complete the waiting candidate frame, copying no more than it needs.
        const std::size_t need = bytesToComplete();
        if (need > 0) {
            const std::size_t take = remaining < need ? remaining : need;
            std::memcpy(buffer_.data() + pending_, input, take);
            pending_ += take;
            input += take;
            remaining -= take;
            if (bytesToComplete() > 0) continue;  // the header grew (extended length) or input ran out
        }
        const std::size_t used = scan(buffer_.data(), pending_, false, on_frame);
        std::memmove(buffer_.data(), buffer_.data() + used, pending_ - used);
        pending_ -= used;
    }
}

template <typename OnFrame>
void Framer::finish(OnFrame&& on_frame) {
    scan(buffer_.data(), pending_, true, on_frame);
    pending_ = 0;
}

}  // namespace maghead::xbus
