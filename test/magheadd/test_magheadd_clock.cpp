// The clock model end to end: maghead-sim's clock runs 200 ppm fast and the device is unplugged
// once; every imu_sample_t's utime is checked against the host time at which the emulator took
// the sample, in both device sessions.
#include <catch2/catch.hpp>

#include <cmath>

#include "clock_chain.hpp"

using namespace std::chrono_literals;

TEST_CASE("utime follows the emulator's host time through drift and an unplug", "[magheadd][clock]") {
    const auto run =
        maghead::test::runClockChain({"--scenario", "parked", "--hold", "2", "--clock-drift-ppm", "200",
                                      "--unplug-at", "5", "--unplug-for", "1"},
                                     40s, "device:\n  reconnect_min_s: 0.1\n  reconnect_max_s: 0.4\n");
    INFO(run.daemon_log << run.sim_log);
    REQUIRE_FALSE(run.statuses.empty());
    CHECK(run.statuses.back().reconnects >= 1);
    // Never after its own arrival: a sample cannot arrive before it was taken.
    std::size_t after_arrival = 0;
    for (const auto& s : run.samples) after_arrival += s.utime > s.arrival_utime ? 1 : 0;
    CHECK(after_arrival == 0);

    // 3 s into each session the drift is fitted (three blocks of 1 s). A session too short for
    // that (a reopen right after the setup) is left out; the ones before and after the unplug
    // are not.
    const auto errors = maghead::test::stampErrors(run, 3.0, 10'000);
    CHECK(errors.unmatched == 0);
    std::vector<std::vector<double>> sessions;
    for (std::size_t i = 0; i < errors.model_us.size(); ++i) {
        const auto session = static_cast<std::size_t>(errors.session[i]);
        if (sessions.size() <= session) sessions.resize(session + 1);
        sessions[session].push_back(std::abs(errors.model_us[i]));
    }
    int checked = 0;
    for (const auto& model : sessions) {
        if (model.size() < 150) continue;
        ++checked;
        INFO(model.size() << " samples, |utime - truth| p50 " << maghead::test::percentile(model, 0.5)
                          << " us, p99 " << maghead::test::percentile(model, 0.99) << " us");
        // Without the drift, 200 ppm alone would put it 0.6 ms off after 3 s.
        CHECK(maghead::test::percentile(model, 0.99) < 500.0);
    }
    CHECK(checked >= 2);
    CHECK(run.statuses.back().clock_drift_ppm == Approx(200.0).margin(20.0));
    CHECK(run.statuses.back().clock_offset_us > 1'700'000'000'000'000);  // host time at device time 0
}

TEST_CASE("with utime_source gnss_utc utime is the device's UTC and the host's offset from it is reported",
          "[magheadd][clock]") {
    // The emulator's UtcTime is its host clock at the sample (this host's clock is the truth).
    const auto run = maghead::test::runClockChain({"--scenario", "vehicle", "--clock-drift-ppm", "200"}, 12s,
                                                  "device:\n  utime_source: gnss_utc\n");
    INFO(run.daemon_log << run.sim_log);
    REQUIRE_FALSE(run.statuses.empty());
    const double host_minus_utc = run.statuses.back().host_minus_gnss_utc_us;
    CHECK(std::isfinite(host_minus_utc));
    CHECK(std::abs(host_minus_utc) < 500.0);  // the clock model's error on this pty, no more
    const auto errors = maghead::test::stampErrors(run, 3.0, 10'000);
    REQUIRE(errors.model_us.size() > 500);
    std::vector<double> size;
    for (const double e : errors.model_us) size.push_back(std::abs(e));
    INFO("|utime - truth| p50 " << maghead::test::percentile(size, 0.5) << " us, max "
                                << maghead::test::percentile(size, 1.0) << " us");
    CHECK(maghead::test::percentile(size, 1.0) <= 2.0);  // UTC 4 times a second, the rate between
}
