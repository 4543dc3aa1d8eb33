// The clock model's cost per sample, and its heap allocations: one simulated hour at 100 Hz of
// bursty, drifting arrivals (16 ms delivery grid, 50 ppm, 50 us of exponential jitter).
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "sim/random.hpp"
#include "support/allocation_counter.hpp"
#include "timing/clock_model.hpp"

int main() {
    constexpr std::int64_t kSamples = 360'000;
    constexpr std::int64_t kPeriodUs = 10'000;
    constexpr std::int64_t kBurstUs = 16'000;
    maghead::sim::Rng rng(3, 0);
    std::vector<std::int64_t> arrivals(kSamples);
    for (std::int64_t k = 0; k < kSamples; ++k) {
        const auto host = std::llround(static_cast<double>(k * kPeriodUs) / (1.0 + 50e-6));
        arrivals[static_cast<std::size_t>(k)] =
            (host + kBurstUs - 1) / kBurstUs * kBurstUs + std::llround(-50.0 * std::log(1.0 - rng.uniform()));
    }
    maghead::timing::ClockModel model;
    std::int64_t checksum = 0;
    const std::uint64_t allocations_before = maghead::bench::heapAllocations();
    const auto start = std::chrono::steady_clock::now();
    for (std::int64_t k = 0; k < kSamples; ++k)
        checksum += model.update(k * kPeriodUs, arrivals[static_cast<std::size_t>(k)]).host_us;
    const auto elapsed = std::chrono::steady_clock::now() - start;
    const std::uint64_t allocations = maghead::bench::heapAllocations() - allocations_before;
    std::printf(
        "clock model: %lld samples (1 h at 100 Hz), %.1f ns per sample, %llu heap allocations; "
        "drift %+.2f ppm (true +50), residual %.1f us (checksum %lld)\n",
        static_cast<long long>(kSamples),
        static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(elapsed).count()) / kSamples,
        static_cast<unsigned long long>(allocations), model.driftPpm(), model.envelopeResidualUs(),
        static_cast<long long>(checksum % 1000));
    return 0;
}
