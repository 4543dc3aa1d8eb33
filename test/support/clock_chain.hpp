#pragma once

// maghead-sim on a pty as the device, magheadd on it, and a subscriber of MAGHEAD_IMU: each
// sample's utime (the clock model's) and arrival_utime against the host time at which the
// emulator took it (its truth's host_time_us). Shared by the clock test and the clock benchmark.
// Run inside test/netns-run (LCM multicast stays on loopback).

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "lcm_collector.hpp"
#include "maghead/imu_sample_t.hpp"
#include "maghead/status_t.hpp"

namespace maghead::test {

struct ClockChainRun {
    std::vector<maghead::imu_sample_t> samples;
    std::vector<maghead::status_t> statuses;
    std::map<std::int64_t, std::int64_t> truth_host_us;  ///< host_time_us by device_time_us
    std::string daemon_log, sim_log;
};

/// Runs the chain for `duration` (or until the emulator's scenario ends).
inline ClockChainRun runClockChain(const std::vector<std::string>& sim_args, std::chrono::seconds duration,
                                   const std::string& daemon_yaml = "") {
    ClockChainRun run;
    const TestDirectory directory("clock-chain");
    const std::string link = directory.path + "/mti";
    const std::string truth = directory.path + "/truth.csv";
    std::vector<std::string> args = sim_args;
    args.insert(args.end(), {"--pty", "--pty-link", link, "--truth", truth});
    ChildProcess sim(binPath("maghead-sim"), args);
    if (!waitForPath(link)) {
        run.sim_log = sim.err();
        return run;
    }
    const std::string config = directory.path + "/magheadd.yaml";
    std::ofstream(config) << "calibration:\n  file: " << directory.path << "/calibration.yaml\n"
                          << daemon_yaml;
    lcm::LCM lcm(kLcmUrl);
    Collector<maghead::imu_sample_t> samples;
    Collector<maghead::status_t> statuses;
    lcm.subscribe("MAGHEAD_IMU", &Collector<maghead::imu_sample_t>::onMessage, &samples);
    lcm.subscribe("MAGHEAD_STATUS", &Collector<maghead::status_t>::onMessage, &statuses);
    ChildProcess daemon(binPath("magheadd"), {"-c", config, "--device", link, "--lcm-url", kLcmUrl});
    const auto until = std::chrono::steady_clock::now() + duration;
    while (sim.running() && std::chrono::steady_clock::now() < until) lcm.handleTimeout(50);
    daemon.sendSignal(SIGTERM);
    for (int i = 0; i < 100 && daemon.running(); ++i) lcm.handleTimeout(50);  // its last status
    sim.sendSignal(SIGINT);
    sim.waitExit(std::chrono::seconds(5));
    run.samples = std::move(samples.messages);
    run.statuses = std::move(statuses.messages);
    run.daemon_log = daemon.err();
    run.sim_log = sim.err();

    std::ifstream in(truth);
    std::string line;
    std::getline(in, line);  // t_s,device_time_us,host_time_us,...
    while (std::getline(in, line)) {
        std::istringstream fields(line);
        std::string t_s, device_time_us, host_time_us;
        std::getline(fields, t_s, ',');
        std::getline(fields, device_time_us, ',');
        if (!std::getline(fields, host_time_us, ',')) break;  // a last line cut short
        run.truth_host_us[std::stoll(device_time_us)] = std::stoll(host_time_us);
    }
    return run;
}

/// utime and arrival_utime minus the true host time, us, per sample, leaving out the first
/// `settle_s` of each device session (the model starts again at each discontinuity). A sample is
/// matched with the truth sample nearest in device time: within a session the daemon's device
/// time is the emulator's, after a reopen within a few us of it (the gap is measured on arrival).
struct StampErrors {
    std::vector<double> model_us, arrival_us;
    std::vector<int> session;       ///< per error: 0 until the first discontinuity, then 1, ...
    std::vector<double> session_s;  ///< per error: its sample's device time since its session began
    std::size_t unmatched = 0;
};

inline StampErrors stampErrors(const ClockChainRun& run, double settle_s, std::int64_t period_us) {
    StampErrors errors;
    std::int64_t session_start_us = 0;
    int session = -1;
    for (const auto& s : run.samples) {
        if (session < 0 || s.time_gap_us != 0) {
            session_start_us = s.device_time_us;
            ++session;
        }
        if (static_cast<double>(s.device_time_us - session_start_us) < settle_s * 1e6) continue;
        auto at = run.truth_host_us.lower_bound(s.device_time_us - period_us / 2);
        if (at == run.truth_host_us.end() || std::abs(at->first - s.device_time_us) > period_us / 2) {
            ++errors.unmatched;
            continue;
        }
        errors.model_us.push_back(static_cast<double>(s.utime - at->second));
        errors.arrival_us.push_back(static_cast<double>(s.arrival_utime - at->second));
        errors.session.push_back(session);
        errors.session_s.push_back(static_cast<double>(s.device_time_us - session_start_us) * 1e-6);
    }
    return errors;
}

/// The value at `fraction` (0..1) of the sorted values; NaN when there are none.
inline double percentile(std::vector<double> values, double fraction) {
    if (values.empty()) return std::nan("");
    const auto rank = static_cast<std::size_t>(fraction * static_cast<double>(values.size() - 1) + 0.5);
    std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(rank), values.end());
    return values[rank];
}

}  // namespace maghead::test
