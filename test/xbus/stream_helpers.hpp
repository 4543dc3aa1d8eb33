#pragma once
// Frames as plain values, and feeding a framer a stream in chunks of chosen sizes.

#include <cstddef>
#include <cstdint>
#include <ostream>
#include <random>
#include <vector>

#include "xbus/framer.hpp"

namespace maghead::xbus::test {

struct OwnedFrame {
    std::uint8_t bid = 0;
    std::uint8_t mid = 0;
    std::vector<std::uint8_t> payload;
    bool operator==(const OwnedFrame&) const = default;
};

inline std::ostream& operator<<(std::ostream& os, const OwnedFrame& f) {
    return os << "{bid " << int{f.bid} << " mid " << int{f.mid} << " len " << f.payload.size() << "}";
}

inline OwnedFrame own(const Frame& frame) {
    return {frame.bid, frame.mid, {frame.payload.begin(), frame.payload.end()}};
}

/// Feeds `stream` in chunks; chunk_size 0 means random sizes 1..4096 (seeded), then finishes.
inline std::vector<OwnedFrame> frameAll(const std::vector<std::uint8_t>& stream, std::size_t chunk_size,
                                        FramerStats* stats = nullptr, std::uint32_t seed = 7) {
    Framer framer;
    std::vector<OwnedFrame> frames;
    auto collect = [&](const Frame& frame) { frames.push_back(own(frame)); };
    std::mt19937 rng(seed);
    std::uniform_int_distribution<std::size_t> random_size(1, 4096);
    std::size_t pos = 0;
    while (pos < stream.size()) {
        std::size_t n = chunk_size == 0 ? random_size(rng) : chunk_size;
        if (n > stream.size() - pos) n = stream.size() - pos;
        framer.feed(std::span<const std::uint8_t>(stream.data() + pos, n), collect);
        pos += n;
    }
    framer.finish(collect);
    if (stats) *stats = framer.stats();
    return frames;
}

inline void append(std::vector<std::uint8_t>& stream, std::span<const std::uint8_t> bytes) {
    stream.insert(stream.end(), bytes.begin(), bytes.end());
}

}  // namespace maghead::xbus::test
