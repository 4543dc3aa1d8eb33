// utime against the truth: maghead-sim on a pty as the device, magheadd on it, every
// imu_sample_t's utime (the clock model's) and arrival_utime (arrival stamping, what utime was
// before) minus the host time at which the emulator took the sample, side by side in the same run.
// Two links: the pty as it is, and USB bursts (16 ms); both with the device's clock 50 ppm fast
// (`--clock-drift-ppm P` and `--usb-latency-ms MS` for others). Beside the errors it prints the
// earliest arrival's latency, the link at its fastest: a constant no arrival can show, which the
// clock model's error cannot get under. Figures only: it never fails on them.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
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

void runLink(const std::string& name, std::vector<std::string> sim_args, int seconds, double settle_s) {
    sim_args.insert(sim_args.begin(), {"--scenario", "parked", "--hold", "100000"});
    const auto run = maghead::test::runClockChain(sim_args, std::chrono::seconds(seconds));
    const auto errors = maghead::test::stampErrors(run, settle_s, 10'000);
    const Figures model = figures(errors.model_us), arrival = figures(errors.arrival_us);
    const double fastest_us = errors.arrival_us.empty()
                                  ? std::nan("")
                                  : *std::min_element(errors.arrival_us.begin(), errors.arrival_us.end());
    std::vector<double> model_above_fastest;
    for (const double e : errors.model_us) model_above_fastest.push_back(e - fastest_us);
    const Figures above = figures(model_above_fastest);
    const maghead::status_t last = run.statuses.empty() ? maghead::status_t{} : run.statuses.back();
    std::printf(
        "%s, %d s, from %.0f s on: %zu samples; |utime - truth|, us:\n"
        "  arrival stamping  p50 %7.1f  p99 %7.1f  max %8.1f  (p99 about its median %7.1f)\n"
        "  clock model       p50 %7.1f  p99 %7.1f  max %8.1f  (p99 about its median %7.1f)\n"
        "  the link at its fastest (earliest arrival - truth) %.0f us; the model above it:\n"
        "                    p50 %7.1f  p99 %7.1f  max %8.1f\n"
        "  status: drift %+.2f ppm, residual %.1f us, reconnects %lld\n",
        name.c_str(), seconds, settle_s, errors.model_us.size(), arrival.p50, arrival.p99, arrival.max,
        arrival.spread_p99, model.p50, model.p99, model.max, model.spread_p99, fastest_us, above.p50,
        above.p99, above.max, last.clock_drift_ppm, last.clock_residual_us,
        static_cast<long long>(last.reconnects));
    // A long run also prints each stretch on its own, so that a tail shows when it happened.
    constexpr double kStretchS = 600.0;
    if (seconds >= 2 * kStretchS) {
        for (double from = settle_s; from < seconds; from += kStretchS) {
            std::vector<double> model_part, arrival_part;
            for (std::size_t i = 0; i < errors.model_us.size(); ++i) {
                if (errors.session[i] != 0 || errors.session_s[i] < from ||
                    errors.session_s[i] >= from + kStretchS)
                    continue;
                model_part.push_back(errors.model_us[i]);
                arrival_part.push_back(errors.arrival_us[i]);
            }
            if (model_part.empty()) continue;
            const Figures m = figures(model_part), a = figures(arrival_part);
            // The stretch's fastest arrival: the link's floor there, which the model's error
            // follows (a floor that rises is the link's doing, not the fit's).
            std::printf(
                "  %5.0f to %5.0f s: %6zu samples; clock model p50 %6.1f p99 %6.1f max %7.1f us; "
                "arrival p99 %8.1f us, fastest %5.0f us\n",
                from, std::min(from + kStretchS, static_cast<double>(seconds)), model_part.size(), m.p50,
                m.p99, m.max, a.p99, *std::min_element(arrival_part.begin(), arrival_part.end()));
        }
    }
    // The emulator's own lateness (a delivery after the adapter's timer is a delay the link did
    // not add): the model rests on the earliest arrivals, so a late bottom raises its line.
    std::istringstream sim_log(run.sim_log);
    for (std::string line; std::getline(sim_log, line);)
        if (line.find(" late by ") != std::string::npos) std::printf("  %s\n", line.c_str());
    if (errors.model_us.empty()) std::fprintf(stderr, "%s%s", run.daemon_log.c_str(), run.sim_log.c_str());
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    if (!maghead::test::runInPrivateNetns(argc, argv, MAGHEAD_NETNS_RUN)) return 1;
    // `bench_magheadd_clock [--clock-drift-ppm P] [--usb-latency-ms MS] [PTY_SECONDS [BURST_SECONDS]]`
    // (default 50 ppm, 16 ms, 60 s and 600 s).
    std::string drift_ppm = "50", burst_ms = "16";
    std::vector<int> seconds;
    for (int i = 1; i < argc; ++i) {
        const std::string arg = argv[i];
        if (arg == "--clock-drift-ppm" && i + 1 < argc)
            drift_ppm = argv[++i];
        else if (arg == "--usb-latency-ms" && i + 1 < argc)
            burst_ms = argv[++i];
        else
            seconds.push_back(std::atoi(argv[i]));
    }
    const int pty_seconds = seconds.size() > 0 ? seconds[0] : 60;
    const int burst_seconds = seconds.size() > 1 ? seconds[1] : 600;
    // The clock model's window is 256 s: a burst link shows its fastest latency only now and then,
    // so the model is at its accuracy once the window is full; the figures count from there.
    const double burst_settle_s = std::min(260.0, burst_seconds / 2.0);
    std::printf(
        "magheadd utime against the emulator's host time (100 Hz, the device's clock %s ppm off, > 0 fast)\n",
        drift_ppm.c_str());
    if (pty_seconds > 0) runLink("pty", {"--clock-drift-ppm", drift_ppm}, pty_seconds, 10.0);
    if (burst_seconds > 0)
        runLink("pty, " + burst_ms + " ms USB bursts",
                {"--clock-drift-ppm", drift_ppm, "--usb-latency-ms", burst_ms}, burst_seconds,
                burst_settle_s);
    return 0;
}
