// The streaming framer: frames out equal frames in, whatever the chunking, and a good frame is
// never lost to garbage, corruption or truncation around it.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstdint>
#include <random>
#include <vector>

#include "stream_helpers.hpp"
#include "xbus/frame.hpp"
#include "xbus/framer.hpp"
#include "xbus/mtdata2_builder.hpp"

using namespace maghead::xbus;
using maghead::xbus::test::append;
using maghead::xbus::test::frameAll;
using maghead::xbus::test::OwnedFrame;

namespace {

std::vector<std::uint8_t> payloadOf(std::size_t size, std::uint8_t seed) {
    std::vector<std::uint8_t> p(size);
    for (std::size_t i = 0; i < size; ++i) p[i] = static_cast<std::uint8_t>(seed + 31 * i);
    return p;
}

// A stream of varied frames: short, empty, standard maximum, extended, maximum; payloads full of
// 0xFA so that false preambles are everywhere.
std::vector<OwnedFrame> variedFrames(std::size_t count, std::uint32_t seed) {
    std::mt19937 rng(seed);
    const std::size_t sizes[] = {0, 1, 2, 20, 143, 254, 255, 256, 1000, 2047, 2048};
    std::vector<OwnedFrame> frames;
    for (std::size_t i = 0; i < count; ++i) {
        OwnedFrame f;
        f.bid = (i % 5 == 0) ? 0x01 : kMasterBid;
        f.mid = static_cast<std::uint8_t>(rng());
        const std::size_t size = (i % 3 == 0) ? sizes[rng() % std::size(sizes)] : 50 + rng() % 150;
        f.payload.resize(size);
        for (auto& byte : f.payload) byte = (rng() % 4 == 0) ? kPreamble : static_cast<std::uint8_t>(rng());
        frames.push_back(std::move(f));
    }
    return frames;
}

std::vector<std::uint8_t> encode(const OwnedFrame& f) {
    const FrameBytes bytes = makeFrame(f.mid, f.payload, f.bid);
    return {bytes.bytes().begin(), bytes.bytes().end()};
}

}  // namespace

TEST_CASE("makeFrame writes the documented bytes", "[xbus][framer]") {
    // GoToConfig from the protocol manual: FA FF 30 00 D1.
    const FrameBytes go_to_config = makeFrame(mid::kGoToConfig);
    CHECK(std::vector<std::uint8_t>(go_to_config.bytes().begin(), go_to_config.bytes().end()) ==
          std::vector<std::uint8_t>{0xFA, 0xFF, 0x30, 0x00, 0xD1});
    const std::uint8_t baud[] = {0x02};
    const FrameBytes set_baud = makeFrame(mid::kSetBaudrate, baud);
    CHECK(std::vector<std::uint8_t>(set_baud.bytes().begin(), set_baud.bytes().end()) ==
          std::vector<std::uint8_t>{0xFA, 0xFF, 0x18, 0x01, 0x02, 0xE6});

    // 255 data bytes need the extended length: FF, then 00 FF.
    const auto long_payload = payloadOf(255, 3);
    const FrameBytes extended = makeFrame(mid::kMtData2, long_payload);
    REQUIRE(extended.size == 6 + 255 + 1);
    CHECK(extended.data[3] == 0xFF);
    CHECK(extended.data[4] == 0x00);
    CHECK(extended.data[5] == 0xFF);
    unsigned sum = 0;
    for (std::size_t i = 1; i < extended.size; ++i) sum += extended.data[i];
    CHECK(sum % 256 == 0);

    CHECK_THROWS_AS(makeFrame(mid::kMtData2, payloadOf(kMaxDataLength + 1, 0)), std::length_error);
    CHECK(makeFrame(mid::kMtData2, payloadOf(kMaxDataLength, 0)).size == kMaxFrameSize);
}

TEST_CASE("frames come out as they went in, whatever the chunk size", "[xbus][framer]") {
    const auto frames = variedFrames(300, 11);
    std::vector<std::uint8_t> stream;
    for (const auto& f : frames) append(stream, encode(f));

    for (std::size_t chunk :
         {std::size_t{1}, std::size_t{2}, std::size_t{3}, std::size_t{7}, std::size_t{254}, std::size_t{2055},
          std::size_t{4096}, stream.size(), std::size_t{0}}) {
        INFO("chunk size " << chunk << " (0 = random)");
        FramerStats stats;
        const auto got = frameAll(stream, chunk, &stats);
        CHECK(got == frames);
        CHECK(stats.frames == frames.size());
        CHECK(stats.checksum_errors == 0);
        CHECK(stats.bytes_discarded == 0);
        CHECK(stats.bytes == stream.size());
    }
}

TEST_CASE("junk before, between and after frames is discarded and counted", "[xbus][framer]") {
    const auto frames = variedFrames(40, 5);
    std::mt19937 rng(99);
    std::vector<std::uint8_t> stream;
    std::size_t junk_bytes = 0;
    auto add_junk = [&] {
        const std::size_t n = rng() % 40;
        // Junk without a preamble, so that every junk byte is discarded exactly once.
        for (std::size_t i = 0; i < n; ++i) stream.push_back(static_cast<std::uint8_t>(rng() % 0xF0));
        junk_bytes += n;
    };
    for (const auto& f : frames) {
        add_junk();
        append(stream, encode(f));
    }
    add_junk();
    for (std::size_t chunk : {std::size_t{1}, std::size_t{13}, std::size_t{0}}) {
        INFO("chunk size " << chunk);
        FramerStats stats;
        CHECK(frameAll(stream, chunk, &stats) == frames);
        CHECK(stats.bytes_discarded == junk_bytes);
        CHECK(stats.checksum_errors == 0);
    }
}

TEST_CASE("a bad checksum loses only its own frame", "[xbus][framer]") {
    const auto good1 = encode({kMasterBid, 0x36, payloadOf(30, 1)});
    auto bad = encode({kMasterBid, 0x36, payloadOf(30, 2)});
    bad.back() ^= 0x01;
    const auto good2 = encode({kMasterBid, 0x31, {}});
    std::vector<std::uint8_t> stream;
    append(stream, good1);
    append(stream, bad);
    append(stream, good2);
    for (std::size_t chunk : {std::size_t{1}, std::size_t{0}}) {
        FramerStats stats;
        const auto got = frameAll(stream, chunk, &stats);
        REQUIRE(got.size() == 2);
        CHECK(got[0].payload == payloadOf(30, 1));
        CHECK(got[1].mid == 0x31);
        CHECK(stats.checksum_errors == 1);
        CHECK(stats.bytes_discarded == bad.size());
    }
}

TEST_CASE("an oversize length is rejected and the frame after it found", "[xbus][framer]") {
    // Extended length 0x0801 = 2049 > 2048.
    std::vector<std::uint8_t> stream = {0xFA, 0xFF, 0x36, 0xFF, 0x08, 0x01, 0x00};
    const auto good = encode({kMasterBid, 0x36, payloadOf(10, 4)});
    append(stream, good);
    FramerStats stats;
    const auto got = frameAll(stream, 1, &stats);
    REQUIRE(got.size() == 1);
    CHECK(got[0].payload == payloadOf(10, 4));
    CHECK(stats.oversize == 1);
    CHECK(stats.bytes_discarded == 7);
}

TEST_CASE("a good frame inside a false long header is found", "[xbus][framer]") {
    // A false header announces 2000 bytes; the real frame starts right after it, and the stream
    // ends before 2000 bytes have come: the good frame must still come out (at the latest at finish).
    std::vector<std::uint8_t> stream = {0xFA, 0x00, 0x36, 0xFF, 0x07, 0xD0};
    const auto good = encode({kMasterBid, 0x36, payloadOf(100, 9)});
    append(stream, good);
    for (std::size_t chunk : {std::size_t{1}, std::size_t{0}}) {
        FramerStats stats;
        const auto got = frameAll(stream, chunk, &stats);
        REQUIRE(got.size() == 1);
        CHECK(got[0].payload == payloadOf(100, 9));
        CHECK(stats.bytes_discarded == 6);
    }
}

TEST_CASE("a truncated last frame is discarded at finish, the frames before it kept", "[xbus][framer]") {
    const auto frames = variedFrames(20, 3);
    std::vector<std::uint8_t> stream;
    for (const auto& f : frames) append(stream, encode(f));
    const auto last = encode({kMasterBid, 0x36, payloadOf(200, 1)});
    for (std::size_t cut = 1; cut < last.size(); cut += 37) {
        std::vector<std::uint8_t> truncated = stream;
        truncated.insert(truncated.end(), last.begin(), last.begin() + static_cast<std::ptrdiff_t>(cut));
        FramerStats stats;
        INFO("last frame cut after " << cut << " bytes");
        CHECK(frameAll(truncated, 0, &stats) == frames);
        CHECK(stats.bytes_discarded == cut);
    }
}

namespace {

std::vector<OwnedFrame> counterFrames(int count) {
    std::vector<OwnedFrame> frames;
    for (int i = 0; i < count; ++i) {
        MtData2Builder builder;
        builder.addPacketCounter(static_cast<std::uint16_t>(i))
            .addSampleTimeFine(static_cast<std::uint32_t>(i * 100))
            .addReals(DataId::Acceleration, {0.1 * i, -9.81, 0.02})
            .addReals(DataId::RateOfTurn, {0.001, 0.002, -0.003 * i});
        if (i % 25 == 0) builder.addGnssPvt(GnssPvt{});
        frames.push_back({kMasterBid, mid::kMtData2, {builder.payload().begin(), builder.payload().end()}});
    }
    return frames;
}

}  // namespace

TEST_CASE("one bit flip in a frame loses that frame and no other", "[xbus][framer]") {
    // A single flipped bit changes the byte sum by +-2^k, which the checksum always sees.
    std::mt19937 rng(20261213);
    const auto frames = counterFrames(2000);
    std::vector<std::uint8_t> stream;
    std::vector<OwnedFrame> intact;
    for (const auto& f : frames) {
        auto bytes = encode(f);
        if (rng() % 10 == 0) {
            bytes[rng() % bytes.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        } else {
            intact.push_back(f);
        }
        append(stream, bytes);
    }
    REQUIRE(intact.size() < frames.size() - 100);
    for (std::size_t chunk : {std::size_t{1}, std::size_t{0}}) {
        INFO("chunk size " << chunk << ", " << frames.size() - intact.size() << " frames hit");
        FramerStats stats;
        CHECK(frameAll(stream, chunk, &stats) == intact);
        CHECK(stats.frames == intact.size());
    }
}

TEST_CASE("several bit flips: every intact frame is recovered, in order", "[xbus][framer]") {
    // Two flips can cancel in a byte sum (+2^k in one byte, -2^k in another): such a frame passes
    // the Xbus checksum, corrupted, and nothing can tell. The expected output is therefore the
    // intact frames plus the corrupted ones whose header survived and whose sum is still 0.
    std::mt19937 rng(42);
    const auto frames = counterFrames(2000);
    std::vector<std::uint8_t> stream;
    std::vector<OwnedFrame> expected;
    std::size_t intact = 0;
    for (const auto& f : frames) {
        const auto original = encode(f);
        auto bytes = original;
        if (rng() % 10 == 0) {
            const int n = 1 + static_cast<int>(rng() % 3);
            for (int k = 0; k < n; ++k)
                bytes[rng() % bytes.size()] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
        }
        unsigned sum = 0;
        for (std::size_t i = 1; i < bytes.size(); ++i) sum += bytes[i];
        const bool header_intact = std::equal(bytes.begin(), bytes.begin() + 4, original.begin()) ||
                                   (bytes[0] == kPreamble && bytes[3] == original[3]);
        if (bytes == original) {
            expected.push_back(f);
            ++intact;
        } else if (header_intact && sum % 256 == 0) {
            expected.push_back({bytes[1], bytes[2], {bytes.begin() + 4, bytes.end() - 1}});
        }
        append(stream, bytes);
    }
    INFO(frames.size() - intact << " frames hit, " << expected.size() - intact
                                << " of them pass the checksum");
    REQUIRE(intact < frames.size() - 100);
    for (std::size_t chunk : {std::size_t{1}, std::size_t{0}}) {
        INFO("chunk size " << chunk);
        CHECK(frameAll(stream, chunk) == expected);
    }
}
