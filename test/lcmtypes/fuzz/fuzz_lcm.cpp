// libFuzzer target over maghead::wire::decode, what every program of ours runs on bytes from the
// bus. The first input byte picks the type and whether the type's real fingerprint is put in front
// of the rest (so the fuzzer spends its time past the fingerprint check).
//
// Invariant checked on every input (a violation aborts, so the fuzzer reports it): a message that
// decodes re-encodes to exactly as many bytes as it came in. ASan/UBSan catch every read outside
// the input.
//
// Short seeded run: part of `make test` (the sanitizer build), as ctest fuzz_lcm_short_run.
// Long run (from the project root, after `make test-asan`):
//   mkdir -p /tmp/lcm-corpus && build-asan/bin/fuzz_lcm -max_total_time=3600 /tmp/lcm-corpus \
//       test/lcmtypes/fuzz/corpus
// A crash is written to ./crash-<hash>; `build-asan/bin/fuzz_lcm crash-<hash>` replays it.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "wire.hpp"

namespace {

template <typename Message>
void tryDecode(const std::uint8_t* data, std::size_t size, bool with_fingerprint) {
    std::vector<std::uint8_t> bytes;
    if (with_fingerprint) {
        const auto fingerprint = static_cast<std::uint64_t>(Message::getHash());
        for (int i = 7; i >= 0; --i) bytes.push_back(static_cast<std::uint8_t>(fingerprint >> (8 * i)));
    }
    bytes.insert(bytes.end(), data, data + size);
    Message message;
    if (maghead::wire::decode(bytes.data(), bytes.size(), message) &&
        static_cast<std::size_t>(message.getEncodedSize()) != bytes.size())
        std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0) return 0;
    const std::uint8_t selector = data[0];
    const bool with_fingerprint = (selector & 0x80) == 0;
    ++data;
    --size;
    switch (selector % 7) {
        case 0:
            tryDecode<maghead::command_t>(data, size, with_fingerprint);
            break;
        case 1:
            tryDecode<maghead::status_t>(data, size, with_fingerprint);
            break;
        case 2:
            tryDecode<maghead::calibration_t>(data, size, with_fingerprint);
            break;
        case 3:
            tryDecode<maghead::heading_t>(data, size, with_fingerprint);
            break;
        case 4:
            tryDecode<maghead::imu_sample_t>(data, size, with_fingerprint);
            break;
        case 5:
            tryDecode<maghead::raw_t>(data, size, with_fingerprint);
            break;
        default:
            tryDecode<maghead::applied_t>(data, size, with_fingerprint);
            break;
    }
    return 0;
}
