// utime against the truth: maghead-sim on a pty as the device, magheadd on it, every
// imu_sample_t's utime (the clock model's) and arrival_utime (arrival stamping, what utime was
// before) minus the host time at which the emulator took the sample, side by side in the same run.
// Two links: the pty as it is, and 16 ms USB bursts; both with the device's clock 50 ppm fast.
// Figures only: it never fails on them.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "clock_chain.hpp"
#include "netns.hpp"

namespace {

// p50, p99 and max of |error|, and the p99 of the error's distance from its own median: the part
// a constant offset (the link's fastest latency, which no arrival can show) does not explain.
struct Figures {
    double p50 = 0.0, p99 = 0.0, max = 0.0, spread_p99 = 0.0;
};

Figures figures(const std::vector<double>& errors) {
    using maghead::test::percentile;
    std::vector<double> size, spread;
    const double median = percentile(errors, 0.5);
    for (const double e : errors) {
        size.push_back(std::abs(e));
        spread.push_back(std::abs(e - median));
    }
    return {percentile(size, 0.5), percentile(size, 0.99), percentile(size, 1.0), percentile(spread, 0.99)};
}

void runLink(const char* name, std::vector<std::string> sim_args, int seconds, double settle_s) {
    sim_args.insert(sim_args.begin(), {"--scenario", "parked", "--hold", "100000"});
    const auto run = maghead::test::runClockChain(sim_args, std::chrono::seconds(seconds));
    const auto errors = maghead::test::stampErrors(run, settle_s, 10'000);
    const Figures model = figures(errors.model_us), arrival = figures(errors.arrival_us);
    const maghead::status_t last = run.statuses.empty() ? maghead::status_t{} : run.statuses.back();
    std::printf(
        "%s, %d s, from %.0f s on: %zu samples; |utime - truth|, us:\n"
        "  arrival stamping  p50 %7.1f  p99 %7.1f  max %8.1f  (p99 about its median %7.1f)\n"
        "  clock model       p50 %7.1f  p99 %7.1f  max %8.1f  (p99 about its median %7.1f)\n"
        "  status: drift %+.2f ppm, residual %.1f us, reconnects %lld\n",
        name, seconds, settle_s, errors.model_us.size(), arrival.p50, arrival.p99, arrival.max,
        arrival.spread_p99, model.p50, model.p99, model.max, model.spread_p99, last.clock_drift_ppm,
        last.clock_residual_us, static_cast<long long>(last.reconnects));
    if (errors.model_us.empty()) std::fprintf(stderr, "%s%s", run.daemon_log.c_str(), run.sim_log.c_str());
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    if (!maghead::test::runInPrivateNetns(argc, argv, MAGHEAD_NETNS_RUN)) return 1;
    // `bench_magheadd_clock [PTY_SECONDS [BURST_SECONDS]]` (default 60 and 240). The clock
    // model's window is 128 s: with bursts the figures count from 130 s on.
    const int pty_seconds = argc > 1 ? std::atoi(argv[1]) : 60;
    const int burst_seconds = argc > 2 ? std::atoi(argv[2]) : 240;
    std::printf("magheadd utime against the emulator's host time (100 Hz, device clock 50 ppm fast)\n");
    if (pty_seconds > 0) runLink("pty", {"--clock-drift-ppm", "50"}, pty_seconds, 10.0);
    if (burst_seconds > 0)
        runLink("pty, 16 ms USB bursts", {"--clock-drift-ppm", "50", "--usb-latency-ms", "16"}, burst_seconds,
                std::min(130.0, burst_seconds / 2.0));
    return 0;
}
