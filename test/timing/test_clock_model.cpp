// The clock model on synthetic arrivals whose true host times are known: jitter, USB bursts,
// drift, a host stall, discontinuities. Errors are bounded in device-time terms (us of the
// synthetic clocks), never in wall time.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <vector>

#include "sim/random.hpp"
#include "timing/clock_model.hpp"
#include "timing/utc_mapping.hpp"

using maghead::sim::Rng;
using maghead::timing::ClockModel;

namespace {

constexpr std::int64_t kPeriodUs = 10'000;                    // 100 Hz
constexpr std::int64_t kHostStartUs = 1'765'000'000'000'000;  // host clock, us since 1970

/// A device whose crystal runs `drift_ppm` fast, seen by a host through a link.
struct Link {
    double drift_ppm = 0.0;
    double jitter_mean_us = 30.0;     ///< exponential latency above the link's fastest
    std::int64_t burst_us = 0;        ///< > 0: bytes delivered only at multiples of this (FTDI timer)
    std::int64_t burst_phase_us = 0;  ///< where on the host's clock the adapter's timer ticks
    /// The fastest a sample can reach the host (what no arrival shows), and how far it wanders
    /// above that with the host's load: a standard deviation, slow (5 s). On maghead-sim's burst
    /// link the earliest arrivals of successive bottoms were 55 to 130 us late.
    double floor_us = 0.0;
    double floor_wander_us = 0.0;
    Rng rng{7, 0};
    double wander_us = 0.0;
    std::int64_t last_host_us = 0;

    std::int64_t hostOf(std::int64_t device_us, std::int64_t device_start_us,
                        std::int64_t host_start_us) const {
        return host_start_us +
               std::llround(static_cast<double>(device_us - device_start_us) / (1.0 + drift_ppm * 1e-6));
    }
    std::int64_t arrival(std::int64_t host_us) {
        if (floor_wander_us > 0.0) {
            const double keep = std::exp(-static_cast<double>(std::abs(host_us - last_host_us)) / 5e6);
            wander_us = keep * wander_us + std::sqrt(1.0 - keep * keep) * floor_wander_us * rng.normal();
        }
        last_host_us = host_us;
        std::int64_t at = host_us + std::llround(floor_us + std::abs(wander_us));
        if (burst_us > 0) {
            // Delivered at the timer's first tick after the sample was taken (or when it got there).
            const std::int64_t since_tick = (host_us - burst_phase_us) % burst_us;
            at = std::max(at, host_us - since_tick + burst_us);
        }
        return at + std::llround(-jitter_mean_us * std::log(1.0 - rng.uniform()));
    }
};

struct Run {
    std::int64_t max_error_after_us = 0;  ///< |estimate - truth| after `settle_s`
    double p99_error_after_us = 0.0;      ///< the same, its 99th percentile
    std::int64_t min_error_us = 0;        ///< the most negative estimate - truth, over all samples
    std::int64_t min_latency_us = std::numeric_limits<std::int64_t>::max();  ///< arrival - truth
    bool later_than_arrival = false;  ///< an estimate after its own sample's arrival
};

/// Streams `seconds` of samples; errors are counted after `settle_s`.
Run stream(ClockModel& model, Link& link, double seconds, double settle_s, std::int64_t device_start_us = 0,
           std::int64_t host_start_us = kHostStartUs, bool first_is_discontinuity = false) {
    Run run;
    std::vector<double> errors;
    const auto count = static_cast<std::int64_t>(seconds * 1e6 / kPeriodUs);
    for (std::int64_t k = 0; k < count; ++k) {
        const std::int64_t device_us = device_start_us + k * kPeriodUs;
        const std::int64_t truth = link.hostOf(device_us, device_start_us, host_start_us);
        const std::int64_t arrival = link.arrival(truth);
        const auto estimate = model.update(device_us, arrival, first_is_discontinuity && k == 0);
        const std::int64_t error = estimate.host_us - truth;
        if (estimate.host_us > arrival) run.later_than_arrival = true;
        run.min_error_us = std::min(run.min_error_us, error);
        run.min_latency_us = std::min(run.min_latency_us, arrival - truth);
        if (static_cast<double>(k * kPeriodUs) >= settle_s * 1e6) {
            run.max_error_after_us = std::max(run.max_error_after_us, std::abs(error));
            errors.push_back(std::abs(static_cast<double>(error)));
        }
    }
    if (!errors.empty()) {
        const auto rank = static_cast<std::ptrdiff_t>(0.99 * static_cast<double>(errors.size() - 1));
        std::nth_element(errors.begin(), errors.begin() + rank, errors.end());
        run.p99_error_after_us = errors[static_cast<std::size_t>(rank)];
    }
    return run;
}

}  // namespace

TEST_CASE("Clock model: jitter and 50 ppm drift converge within 20 us", "[clock_model]") {
    ClockModel model;
    Link link;
    link.drift_ppm = 50.0;
    const Run run = stream(model, link, 120.0, 10.0);
    CHECK(run.max_error_after_us <= 20);
    CHECK_FALSE(run.later_than_arrival);
    CHECK(model.converged());
    CHECK(model.driftPpm() == Approx(50.0).margin(1.0));
    CHECK(model.envelopeResidualUs() < 10.0);
    CHECK(model.restarts() == 0);
}

namespace {

/// A USB-serial adapter's burst link on a loaded host, like maghead-sim's `--usb-latency-ms`.
Link burstLink(std::int64_t burst_us, double drift_ppm, std::uint64_t seed) {
    Link link;
    link.drift_ppm = drift_ppm;
    link.burst_us = burst_us;
    link.burst_phase_us = static_cast<std::int64_t>(seed * 7919) % burst_us;
    link.floor_us = 50.0;
    link.floor_wander_us = 30.0;
    link.jitter_mean_us = 10.0;
    link.rng = Rng(seed, 0);
    return link;
}

/// 900 s on a burst link, counted once the window (256 s) is full: the link shows its fastest
/// latency only at the bottoms of the beat between the timer and the samples.
void checkBurstLink(std::int64_t burst_us, double drift_ppm, std::uint64_t seed, double p99_bound_us,
                    std::int64_t max_bound_us) {
    CAPTURE(burst_us, drift_ppm, seed);
    ClockModel model;
    Link link = burstLink(burst_us, drift_ppm, seed);
    const Run run = stream(model, link, 900.0, 260.0);
    CHECK(run.p99_error_after_us <= p99_bound_us);
    CHECK(run.max_error_after_us <= max_bound_us);
    CHECK_FALSE(run.later_than_arrival);
    CHECK(model.driftPpm() == Approx(drift_ppm).margin(0.5));
    CHECK(model.restarts() == 0);
}

}  // namespace

// The goal is a p99 of 100 us; the bounds are what these seeds need (none of them was
// used to choose the window).
TEST_CASE("Clock model: USB bursts of 1 4 and 16 ms at 50 and 200 ppm either way keep p99 within 110 us",
          "[clock_model]") {
    const std::int64_t burst_us = GENERATE(1'000, 4'000, 16'000);
    const double drift_ppm = GENERATE(50.0, -50.0, 200.0, -200.0);
    const std::uint64_t seed = GENERATE(201, 202);
    checkBurstLink(burst_us, drift_ppm, seed, 110.0, 120);
}

// At 20 ppm a bottom comes every 100 s (50 s at 1 ms): two or three in the window, which a 128 s
// window does not hold (its error is milliseconds there).
TEST_CASE("Clock model: USB bursts at 20 ppm either way keep p99 within 150 us", "[clock_model]") {
    const std::int64_t burst_us = GENERATE(1'000, 4'000, 16'000);
    const double drift_ppm = GENERATE(20.0, -20.0);
    const std::uint64_t seed = GENERATE(201, 202);
    checkBurstLink(burst_us, drift_ppm, seed, 150.0, 160);
}

TEST_CASE("Clock model: bursts in lockstep without drift leave the link's constant latency",
          "[clock_model]") {
    // 10 ms samples on a 16 ms timer in lockstep: each sample waits the same as it did 80 ms
    // before, so the earliest latency never changes and no arrival shows how large it is.
    const std::uint64_t seed = GENERATE(203, 204);
    ClockModel model;
    Link link = burstLink(16'000, 0.0, seed);
    const Run run = stream(model, link, 600.0, 130.0);
    CAPTURE(seed, run.min_latency_us);
    CHECK(run.min_error_us >= 0);  // never before the sample was taken
    // The error is the earliest arrival's latency (the timer's phase, up to 2 ms), to within the
    // wander of the link's load.
    CHECK(run.max_error_after_us >= run.min_latency_us);
    CHECK(run.max_error_after_us <= run.min_latency_us + 100);
    CHECK(model.driftPpm() == Approx(0.0).margin(0.5));
}

TEST_CASE("Clock model: a device restart on a burst link restarts it and it converges again",
          "[clock_model]") {
    ClockModel model;
    Link link = burstLink(16'000, 50.0, 205);
    REQUIRE(stream(model, link, 400.0, 260.0).p99_error_after_us <= 110.0);
    // The device restarts 3 s later: its clock from 0 again, the host's goes on.
    const Run after = stream(model, link, 600.0, 260.0, 0, kHostStartUs + 403'000'000, true);
    CHECK(model.restarts() == 1);
    CHECK(after.p99_error_after_us <= 110.0);
    CHECK(after.max_error_after_us <= 120);
    CHECK_FALSE(after.later_than_arrival);
    CHECK(model.driftPpm() == Approx(50.0).margin(0.5));
}

TEST_CASE("Clock model: a host stall of 2 s and its flood do not move the estimate", "[clock_model]") {
    ClockModel model;
    Link link;
    link.drift_ppm = 20.0;
    Run run = stream(model, link, 30.0, 10.0);
    REQUIRE(run.max_error_after_us <= 20);
    // 2 s in which nothing is read, then all of it at once, then normal again.
    std::int64_t worst = 0;
    const std::int64_t stall_from = link.hostOf(30'000'000, 0, kHostStartUs);
    for (std::int64_t k = 3000; k < 6000; ++k) {
        const std::int64_t device_us = k * kPeriodUs;
        const std::int64_t truth = link.hostOf(device_us, 0, kHostStartUs);
        std::int64_t arrival = link.arrival(truth);
        if (truth < stall_from + 2'000'000) arrival = std::max(arrival, stall_from + 2'000'000);
        const auto estimate = model.update(device_us, arrival);
        worst = std::max(worst, std::abs(estimate.host_us - truth));
    }
    CHECK(worst <= 20);
    CHECK(model.restarts() == 0);
}

TEST_CASE("Clock model: a reported discontinuity restarts it and it converges again", "[clock_model]") {
    ClockModel model;
    Link link;
    link.drift_ppm = 50.0;
    REQUIRE(stream(model, link, 60.0, 10.0).max_error_after_us <= 20);
    // The device restarts 3 s later: its clock from 0 again, the host's goes on.
    const std::int64_t host_restart = kHostStartUs + 63'000'000;
    const Run after = stream(model, link, 60.0, 10.0, 0, host_restart, true);
    CHECK(model.restarts() == 1);
    CHECK(after.max_error_after_us <= 20);
    CHECK_FALSE(after.later_than_arrival);
    CHECK(model.driftPpm() == Approx(50.0).margin(1.0));
}

TEST_CASE("Clock model: an unreported device time jump restarts it by itself", "[clock_model]") {
    ClockModel model;
    Link link;
    REQUIRE(stream(model, link, 30.0, 10.0).max_error_after_us <= 20);
    SECTION("forward: arrivals far earlier than the line") {
        // Device time leaps 1 h ahead while the host's goes on.
        const Run after = stream(model, link, 30.0, 10.0, 3'600'000'000, kHostStartUs + 30'000'000);
        CHECK(model.restarts() == 1);
        CHECK(after.max_error_after_us <= 20);
    }
    SECTION("backward: device time goes back") {
        const Run after = stream(model, link, 30.0, 10.0, 1'000'000, kHostStartUs + 30'000'000);
        CHECK(model.restarts() == 1);
        CHECK(after.max_error_after_us <= 20);
    }
}

TEST_CASE("Clock model: before the drift is fitted the estimate is never after the arrival",
          "[clock_model]") {
    ClockModel model;
    CHECK(model.hostTimeUs(1234) == 1234);
    CHECK_FALSE(model.converged());
    Link link;
    link.burst_us = 16'000;
    const Run run = stream(model, link, 0.9, 0.0);
    CHECK_FALSE(run.later_than_arrival);
    CHECK_FALSE(model.converged());
    CHECK(run.min_error_us >= -1);  // never before the true host time (rounding aside)
}

TEST_CASE("UTC mapping: the device's UtcTime at 4 Hz gives UTC between them and follows the rate",
          "[utc_mapping]") {
    maghead::timing::UtcMapping utc;
    CHECK_FALSE(utc.utcUs(0).has_value());
    constexpr std::int64_t kUtcStart = 1'797'500'000'000'000;
    auto utcOf = [](std::int64_t device_us) {  // the device's clock 80 ppm fast
        return kUtcStart + std::llround(static_cast<double>(device_us) / (1.0 + 80e-6));
    };
    CHECK(utc.add(0, utcOf(0)));  // the first pair starts it
    std::int64_t worst = 0;
    for (std::int64_t device_us = 250'000; device_us <= 120'000'000; device_us += 250'000) {
        CHECK_FALSE(utc.add(device_us, utcOf(device_us)));
        if (device_us >= 10'000'000)  // between pairs, at the 100 Hz samples
            for (std::int64_t d = device_us; d < device_us + 250'000; d += 10'000)
                worst = std::max<std::int64_t>(worst, std::abs(*utc.utcUs(d) - utcOf(d)));
    }
    CHECK(worst <= 1);
    // A jump (a leap second, a new fix): it starts again from the new pair.
    CHECK(utc.add(120'250'000, utcOf(120'250'000) + 1'000'000));
    CHECK(*utc.utcUs(120'250'000) == utcOf(120'250'000) + 1'000'000);
}
