// Framer + MTData2 decoder throughput (MB/s, messages/s) on long realistic streams, and heap
// allocations per message, counted by replacing the global operator new in this executable.
// Goal (issue 3): at least 400 MB/s, zero allocations per message. Prints figures, never fails.
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iterator>
#include <new>
#include <string>
#include <vector>

#include "support/allocation_counter.hpp"
#include "xbus/framer.hpp"
#include "xbus/mtdata2.hpp"
#include "xbus/mtdata2_builder.hpp"

namespace {

using namespace maghead::xbus;

std::vector<std::uint8_t> readFile(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// The three real captures (float32, FP12.20, float64; 100 Hz with GNSS at 4 Hz), repeated.
std::vector<std::uint8_t> realStream(std::size_t target_bytes) {
    std::vector<std::vector<std::uint8_t>> captures;
    for (const char* name : {"einride-1", "einride-2", "einride-4"})
        captures.push_back(readFile(std::string(MAGHEAD_DATA_DIR) + "/xsens/" + name + "/output.bin"));
    std::vector<std::uint8_t> stream;
    while (stream.size() < target_bytes) {
        for (const auto& c : captures) {
            if (c.empty()) {
                std::fprintf(stderr, "bench_xbus: capture missing under %s/xsens\n", MAGHEAD_DATA_DIR);
                std::exit(1);
            }
            stream.insert(stream.end(), c.begin(), c.end());
        }
    }
    return stream;
}

// What magheadd asks of an MTi-G710: counter, time, status, acc, gyr, mag in float32.
std::vector<std::uint8_t> daemonStream(std::size_t target_bytes) {
    std::vector<std::uint8_t> stream;
    std::uint16_t counter = 0;
    while (stream.size() < target_bytes) {
        MtData2Builder b;
        b.addPacketCounter(counter).addSampleTimeFine(counter * 25u).addStatusWord(0x3);
        b.addReals(DataId::Acceleration, {0.01 * counter, -0.02, 9.81});
        b.addReals(DataId::RateOfTurn, {0.001, -0.002, 0.003});
        b.addReals(DataId::MagneticField, {0.4, 0.1, -0.9});
        ++counter;
        const FrameBytes f = b.frame();
        stream.insert(stream.end(), f.bytes().begin(), f.bytes().end());
    }
    return stream;
}

// CPU time of this thread: on a shared machine the wall clock also counts other processes' turns.
double cpuSeconds() {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

struct Result {
    double seconds = 0;
    double cpu_seconds = 0;
    std::uint64_t messages = 0;
    std::uint64_t allocations = 0;
    double checksum = 0;  // keeps the decoded values alive
};

Result run(const std::vector<std::uint8_t>& stream, std::size_t chunk, bool decode) {
    Framer framer;
    MtData2 message;
    Result r;
    auto on_frame = [&](const Frame& frame) {
        ++r.messages;
        if (!decode) {
            r.checksum += static_cast<double>(frame.payload.size());
            return;
        }
        decodeMtData2(frame.payload, message);
        if (message.acceleration) r.checksum += message.acceleration->values[2];
        if (message.packet_counter) r.checksum += *message.packet_counter;
    };
    const std::uint64_t allocations_before = static_cast<std::uint64_t>(maghead::bench::heapAllocations());
    const double cpu_start = cpuSeconds();
    const auto start = std::chrono::steady_clock::now();
    for (std::size_t pos = 0; pos < stream.size(); pos += chunk) {
        const std::size_t n = std::min(chunk, stream.size() - pos);
        framer.feed(std::span<const std::uint8_t>(stream.data() + pos, n), on_frame);
    }
    framer.finish(on_frame);
    const auto end = std::chrono::steady_clock::now();
    r.cpu_seconds = cpuSeconds() - cpu_start;
    r.allocations = static_cast<std::uint64_t>(maghead::bench::heapAllocations()) - allocations_before;
    r.seconds = std::chrono::duration<double>(end - start).count();
    return r;
}

void report(const char* name, const std::vector<std::uint8_t>& stream, std::size_t chunk, bool decode) {
    Result best;
    best.seconds = 1e30;
    double best_cpu = 1e30;
    std::uint64_t allocations = 0;
    for (int repeat = 0; repeat < 5; ++repeat) {
        const Result r = run(stream, chunk, decode);
        allocations += r.allocations;
        if (r.seconds < best.seconds) best = r;
        if (r.cpu_seconds < best_cpu) best_cpu = r.cpu_seconds;
    }
    const double mb = static_cast<double>(stream.size()) / 1e6;
    const double messages = static_cast<double>(best.messages);
    std::printf(
        "%-32s chunk %4zu B: %7.1f MB/s %9.0f msg/s wall | %7.1f MB/s %9.0f msg/s CPU | "
        "%.3f allocations/message (%llu in %llu) [%.0f]\n",
        name, chunk, mb / best.seconds, messages / best.seconds, mb / best_cpu, messages / best_cpu,
        static_cast<double>(allocations) / (5.0 * messages), static_cast<unsigned long long>(allocations),
        static_cast<unsigned long long>(5 * best.messages), best.checksum);
}

}  // namespace

int main() {
    const auto real = realStream(64u << 20);
    const auto daemon = daemonStream(64u << 20);
    std::printf(
        "bench_xbus: best of 5 runs (wall clock; CPU = this thread's CPU time); streams of %.1f MB (real "
        "captures repeated) and %.1f MB (daemon set)\n",
        static_cast<double>(real.size()) / 1e6, static_cast<double>(daemon.size()) / 1e6);
    report("framer + decoder, real captures", real, 4096, true);
    report("framer + decoder, real captures", real, 64, true);
    report("framer + decoder, daemon set", daemon, 4096, true);
    report("framer only, real captures", real, 4096, false);
    return 0;
}
