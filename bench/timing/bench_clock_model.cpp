// The clock model's cost per sample, and its heap allocations: one simulated hour at 100 Hz of
// bursty, drifting arrivals (16 ms delivery grid, 50 ppm, 50 us of exponential jitter). Then its
// error on such hours where the link's fastest latency (30 us) wanders slowly, as a host's load
// makes it wander: what no arrival shows, and what the line resting on the lowest bottoms of its
// window turns into drift error.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "sim/random.hpp"
#include "support/allocation_counter.hpp"
#include "timing/clock_model.hpp"

namespace {

// Of values sorted in place.
double percentile(std::vector<double>& values, double p) {
    std::sort(values.begin(), values.end());
    return values[static_cast<std::size_t>(p * static_cast<double>(values.size() - 1))];
}

// An hour and the window's fill (260 s) at 100 Hz, 16 ms bursts, +50 ppm, 50 us of exponential
// jitter, the fastest latency 30 us plus an Ornstein-Uhlenbeck wander of wander_us (300 s). The
// error |host_us - true| per 10 min after the fill, and the fitted drift's range.
void printWanderingFloorError(double wander_us) {
    constexpr std::int64_t kFillSamples = 26'000, kStretchSamples = 60'000, kStretches = 6;
    constexpr double kFloorUs = 30.0, kTauS = 300.0, kDt = 0.01;
    maghead::sim::Rng rng(11, static_cast<std::uint64_t>(wander_us));
    maghead::timing::ClockModel model;
    double wander = 0.0, drift_min = 1e9, drift_max = -1e9;
    std::vector<double> errors, all;
    std::printf(
        "a link whose fastest latency (%.0f us) wanders by %.0f us (300 s): |utime - true| per 10 min, p50 / "
        "p99 / max:",
        kFloorUs, wander_us);
    for (std::int64_t k = 0; k < kFillSamples + kStretches * kStretchSamples; ++k) {
        const double device_us = static_cast<double>(k) * 10'000.0;
        const double host_us = device_us / (1.0 + 50e-6);
        wander += -wander * kDt / kTauS + wander_us * std::sqrt(2.0 * kDt / kTauS) * rng.normal();
        const double ready = host_us + std::max(5.0, kFloorUs + wander);
        const double arrival = std::ceil(ready / 16'000.0) * 16'000.0 - 50.0 * std::log(1.0 - rng.uniform());
        const auto estimate = model.update(static_cast<std::int64_t>(device_us), std::llround(arrival));
        if (k < kFillSamples) continue;
        errors.push_back(std::abs(static_cast<double>(estimate.host_us) - host_us));
        drift_min = std::min(drift_min, model.driftPpm());
        drift_max = std::max(drift_max, model.driftPpm());
        if (static_cast<std::int64_t>(errors.size()) == kStretchSamples) {
            const double p50 = percentile(errors, 0.5), p99 = percentile(errors, 0.99);
            std::printf(" %.0f/%.0f/%.0f", p50, p99, errors.back());
            all.insert(all.end(), errors.begin(), errors.end());
            errors.clear();
        }
    }
    std::printf(" us; the hour p99 %.0f us; drift %+.2f to %+.2f ppm (true +50)\n", percentile(all, 0.99),
                drift_min, drift_max);
}

}  // namespace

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
    for (const double wander_us : {0.0, 10.0, 20.0}) printWanderingFloorError(wander_us);
    return 0;
}
