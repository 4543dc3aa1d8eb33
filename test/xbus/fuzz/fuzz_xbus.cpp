// libFuzzer target over the whole receive path: framer (in fuzz-chosen chunks), MTData2 decoder,
// reply decoders, the device session, the sample tracker and the ImuSample conversion.
//
// Invariants checked on every input (a violation aborts, so the fuzzer reports it):
// - every byte fed is either inside a good frame or counted as discarded;
// - the frames found do not depend on how the stream was chunked;
// - every frame found has a length within the limit and a standard or extended header.
//
// Short seeded run: part of `make test` (the sanitizer build), as ctest fuzz_xbus_short_run.
// Long run (from the project root, after `make test-asan`):
//   mkdir -p /tmp/xbus-corpus && build-asan/bin/fuzz_xbus -max_total_time=3600 -jobs=1 \
//       /tmp/xbus-corpus test/xbus/fuzz/corpus
// New inputs go into the first folder; a crash is written to ./crash-<hash>, and
// `build-asan/bin/fuzz_xbus crash-<hash>` replays it. Seeds: python3 test/xbus/fuzz/make_corpus.py.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <vector>

#include "xbus/framer.hpp"
#include "xbus/imu_sample.hpp"
#include "xbus/messages.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/sample_tracker.hpp"
#include "xbus/session.hpp"

namespace {

using namespace maghead::xbus;

struct Seen {
    std::uint8_t bid;
    std::uint8_t mid;
    std::vector<std::uint8_t> payload;
    bool operator==(const Seen&) const = default;
};

void require(bool condition) {
    if (!condition) std::abort();
}

std::vector<Seen> frameInOneChunk(std::span<const std::uint8_t> data, std::uint64_t& frame_bytes) {
    Framer framer;
    std::vector<Seen> seen;
    auto on_frame = [&](const Frame& f) {
        seen.push_back({f.bid, f.mid, {f.payload.begin(), f.payload.end()}});
        frame_bytes += f.wire_size;
        const std::size_t overhead = f.wire_size - f.payload.size();
        require(overhead == 5 || overhead == 7);  // standard or extended length
    };
    framer.feed(data, on_frame);
    framer.finish(on_frame);
    require(framer.stats().frames == seen.size());
    require(framer.stats().bytes == data.size());
    require(framer.stats().bytes_discarded + frame_bytes == data.size());
    return seen;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size < 1) return 0;
    // The first byte chooses the chunk size pattern; the rest is the stream.
    const std::uint8_t pattern = data[0];
    const std::span<const std::uint8_t> stream(data + 1, size - 1);

    std::uint64_t frame_bytes = 0;
    const std::vector<Seen> expected = frameInOneChunk(stream, frame_bytes);

    Framer framer;
    std::vector<Seen> got;
    MtData2 message;
    SampleTracker tracker;
    SessionOptions options;
    OutputConfiguration config;
    config.add({0x4020, 100});
    options.output_configuration = config;
    DeviceSession session(options);
    session.start(0);
    std::int64_t now_us = 0;

    auto on_frame = [&](const Frame& frame) {
        require(frame.payload.size() <= kMaxDataLength);
        got.push_back({frame.bid, frame.mid, {frame.payload.begin(), frame.payload.end()}});
        now_us += 1'000;
        session.onFrame(frame, now_us);
        session.onTime(now_us);
        session.clearOutput();
        (void)describeFrame(frame);
        if (frame.mid == mid::kMtData2) {
            decodeMtData2(frame.payload, message);
            require(message.packets >= message.unknown_packets + message.malformed_packets);
            const TrackedSample t = tracker.update(message);
            if (t.device_time_us) (void)toImuSample(message, *t.device_time_us);
        }
    };
    std::size_t pos = 0;
    std::size_t step = 0;
    while (pos < stream.size()) {
        // Chunk sizes 1..(pattern+1), varying along the stream.
        std::size_t n = 1 + (pattern == 0 ? 0 : (step * 7919 + pattern) % (std::size_t{pattern} * 16 + 1));
        if (n > stream.size() - pos) n = stream.size() - pos;
        framer.feed(stream.subspan(pos, n), on_frame);
        pos += n;
        ++step;
    }
    framer.finish(on_frame);
    require(got == expected);
    require(framer.stats().bytes_discarded + frame_bytes == stream.size());
    return 0;
}
