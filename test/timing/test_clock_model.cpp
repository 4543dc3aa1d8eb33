// The clock model on synthetic arrivals whose true host times are known: jitter, USB bursts,
// drift, a host stall, discontinuities. Errors are bounded in device-time terms (us of the
// synthetic clocks), never in wall time.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdlib>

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
    double jitter_mean_us = 30.0;  ///< exponential latency above the link's fastest
    std::int64_t burst_us = 0;     ///< > 0: bytes delivered only at multiples of this (FTDI timer)
    Rng rng{7, 0};

    std::int64_t hostOf(std::int64_t device_us, std::int64_t device_start_us,
                        std::int64_t host_start_us) const {
        return host_start_us +
               std::llround(static_cast<double>(device_us - device_start_us) / (1.0 + drift_ppm * 1e-6));
    }
    std::int64_t arrival(std::int64_t host_us) {
        std::int64_t at = host_us;
        if (burst_us > 0) at = (at + burst_us - 1) / burst_us * burst_us;
        return at + std::llround(-jitter_mean_us * std::log(1.0 - rng.uniform()));
    }
};

struct Run {
    std::int64_t max_error_after_us = 0;  ///< |estimate - truth| after `settle_s`
    std::int64_t min_error_us = 0;        ///< the most negative estimate - truth, over all samples
    bool later_than_arrival = false;      ///< an estimate after its own sample's arrival
};

/// Streams `seconds` of samples; errors are counted after `settle_s`.
Run stream(ClockModel& model, Link& link, double seconds, double settle_s, std::int64_t device_start_us = 0,
           std::int64_t host_start_us = kHostStartUs, bool first_is_discontinuity = false) {
    Run run;
    const auto count = static_cast<std::int64_t>(seconds * 1e6 / kPeriodUs);
    for (std::int64_t k = 0; k < count; ++k) {
        const std::int64_t device_us = device_start_us + k * kPeriodUs;
        const std::int64_t truth = link.hostOf(device_us, device_start_us, host_start_us);
        const std::int64_t arrival = link.arrival(truth);
        const auto estimate = model.update(device_us, arrival, first_is_discontinuity && k == 0);
        const std::int64_t error = estimate.host_us - truth;
        if (estimate.host_us > arrival) run.later_than_arrival = true;
        run.min_error_us = std::min(run.min_error_us, error);
        if (static_cast<double>(k * kPeriodUs) >= settle_s * 1e6)
            run.max_error_after_us = std::max(run.max_error_after_us, std::abs(error));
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

TEST_CASE("Clock model: 16 ms USB bursts with 50 ppm drift stay within 100 us", "[clock_model]") {
    ClockModel model;
    Link link;
    link.drift_ppm = -50.0;
    link.burst_us = 16'000;
    link.jitter_mean_us = 50.0;
    // The earliest latency is a sawtooth of 2 ms with a 40 s period (the beat of 10 ms samples,
    // a 16 ms timer and 50 ppm): settled once the window holds two of its bottoms.
    const Run run = stream(model, link, 400.0, 100.0);
    CHECK(run.max_error_after_us <= 100);  // the goal for p99, here for every sample
    CHECK_FALSE(run.later_than_arrival);
    CHECK(model.driftPpm() == Approx(-50.0).margin(1.0));
    // Arrival stamping on the same link is milliseconds off: what the model is for.
    Link again;
    again.burst_us = 16'000;
    std::int64_t worst_arrival_error = 0;
    for (std::int64_t k = 0; k < 100; ++k)
        worst_arrival_error = std::max(worst_arrival_error, again.arrival(k * kPeriodUs) - k * kPeriodUs);
    CHECK(worst_arrival_error > 5'000);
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
