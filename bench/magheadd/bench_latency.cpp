// End-to-end latency of magheadd: from the last byte of a frame written to a pty to the
// MAGHEAD_HEADING message for that sample received by a subscriber, at 100, 400 and 2000 Hz;
// with the daemon's CPU use and resident memory, and whether any sample was lost.
// Each rate runs twice: magheadd, then latency_floor_relay (one thread that reads, decodes and
// publishes a heading with nothing in between) on the same path: the floor of this machine.
// The benchmark is the device (it writes MTData2 frames on a pty; the daemon listens read-only)
// and the subscriber. It runs itself inside test/netns-run so that multicast stays on loopback.
#include <fcntl.h>
#include <stdlib.h>
#include <time.h>
#include <unistd.h>
#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "lcm_collector.hpp"
#include "maghead/heading_t.hpp"
#include "maghead/status_t.hpp"
#include "netns.hpp"
#include "xbus/mtdata2_builder.hpp"

namespace {

using maghead::test::kLcmUrl;
constexpr double kSecondsPerRate = 8.0;
constexpr double kWarmupSeconds = 2.0;  // the estimator learns the field at the first rest

long long steadyNs() {
    timespec now{};
    ::clock_gettime(CLOCK_MONOTONIC, &now);
    return now.tv_sec * 1'000'000'000LL + now.tv_nsec;
}

struct ProcessUsage {
    double cpu_s = 0.0;
    double rss_mb = 0.0;
};

ProcessUsage usageOf(pid_t pid) {
    ProcessUsage usage;
    // CPU time in ns from each thread's schedstat (the scheduler's own account), not the 10 ms
    // ticks of /proc/PID/stat: at 2 % of a core a tick is a sixth of what is measured.
    const std::string tasks = "/proc/" + std::to_string(pid) + "/task";
    std::error_code error;
    for (const auto& task : std::filesystem::directory_iterator(tasks, error)) {
        std::ifstream schedstat(task.path() / "schedstat");
        long long on_cpu_ns = 0;
        if (schedstat >> on_cpu_ns) usage.cpu_s += static_cast<double>(on_cpu_ns) / 1e9;
    }
    std::ifstream status("/proc/" + std::to_string(pid) + "/status");
    for (std::string line; std::getline(status, line);)
        if (line.rfind("VmRSS:", 0) == 0) usage.rss_mb = std::stod(line.substr(6)) / 1024.0;
    return usage;
}

struct Subscriber {
    std::vector<long long>* written_ns = nullptr;
    int rate_hz = 0;
    std::vector<double> latencies_us;
    std::int64_t headings = 0;
    maghead::status_t last_status{};
    void onHeading(const lcm::ReceiveBuffer*, const std::string&, const maghead::heading_t* msg) {
        const long long now = steadyNs();
        ++headings;
        const auto index =
            static_cast<std::size_t>(std::llround(static_cast<double>(msg->device_time_us) * rate_hz / 1e6));
        if (index < written_ns->size() && (*written_ns)[index] > 0)
            latencies_us.push_back(static_cast<double>(now - (*written_ns)[index]) / 1e3);
    }
    void onStatus(const lcm::ReceiveBuffer*, const std::string&, const maghead::status_t* msg) {
        last_status = *msg;
    }
};

double percentile(std::vector<double> values, double fraction) {
    if (values.empty()) return std::nan("");
    const auto rank = static_cast<std::size_t>(fraction * static_cast<double>(values.size() - 1) + 0.5);
    std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(rank), values.end());
    return values[rank];
}

enum class Target { kMagheadd, kFloorRelay };

void runRate(int rate_hz, bool publish_imu, bool publish_raw, Target target) {
    const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
    ::grantpt(master);
    ::unlockpt(master);
    const std::string slave = ::ptsname(master);
    const maghead::test::TestDirectory directory("bench-latency");
    const std::string& folder = directory.path;
    const std::string config = folder + "/magheadd.yaml";
    std::ofstream(config) << "device:\n  read_only: true\n  silence_timeout_s: 5\n"
                          << "lcm:\n  publish_imu: " << (publish_imu ? "true" : "false") << "\n"
                          << "  publish_raw: " << (publish_raw ? "true" : "false") << "\n"
                          << "calibration:\n  file: " << folder << "/calibration.yaml\n";
    const bool magheadd = target == Target::kMagheadd;
    maghead::test::ChildProcess daemon(
        maghead::test::binPath(magheadd ? "magheadd" : "latency_floor_relay"),
        magheadd ? std::vector<std::string>{"-c", config, "--device", slave, "--lcm-url", kLcmUrl}
                 : std::vector<std::string>{slave, kLcmUrl});

    const auto samples = static_cast<std::size_t>(kSecondsPerRate * rate_hz);
    std::vector<long long> written_ns(samples, 0);
    lcm::LCM lcm(kLcmUrl);
    Subscriber subscriber;
    subscriber.written_ns = &written_ns;
    subscriber.rate_hz = rate_hz;
    lcm.subscribe("MAGHEAD_HEADING", &Subscriber::onHeading, &subscriber);
    lcm.subscribe("MAGHEAD_STATUS", &Subscriber::onStatus, &subscriber);
    std::atomic<bool> done{false};
    std::thread receiver([&] {
        while (!done.load()) lcm.handleTimeout(50);
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the daemon opens the pty

    // A vehicle at rest, with sensor noise: the estimator runs all its stages.
    std::mt19937 random(7);
    std::normal_distribution<double> noise(0.0, 1.0);
    const std::uint32_t ticks_per_sample = 10'000 / static_cast<std::uint32_t>(rate_hz);
    const long long period_ns = 1'000'000'000LL / rate_hz;
    const long long start_ns = steadyNs() + 10'000'000;
    ProcessUsage usage_before{};
    long long usage_before_ns = 0;
    maghead::xbus::MtData2Builder builder;
    for (std::size_t i = 0; i < samples; ++i) {
        builder.clear();
        builder.addPacketCounter(static_cast<std::uint16_t>(i))
            .addSampleTimeFine(static_cast<std::uint32_t>(i) * ticks_per_sample)
            .addReals(maghead::xbus::DataId::Acceleration,
                      {0.01 * noise(random), 0.01 * noise(random), 9.81 + 0.01 * noise(random)})
            .addReals(maghead::xbus::DataId::RateOfTurn,
                      {1e-3 * noise(random), 1e-3 * noise(random), 1e-3 * noise(random)});
        if (i % static_cast<std::size_t>(std::max(1, rate_hz / 100)) == 0)
            builder.addReals(
                maghead::xbus::DataId::MagneticField,
                {0.4 + 1e-3 * noise(random), 0.05 + 1e-3 * noise(random), -0.9 + 1e-3 * noise(random)});
        const auto frame = builder.frame();
        const long long due_ns = start_ns + static_cast<long long>(i) * period_ns;
        const timespec due{static_cast<time_t>(due_ns / 1'000'000'000LL),
                           static_cast<long>(due_ns % 1'000'000'000LL)};
        ::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &due, nullptr);
        if (::write(master, frame.data.data(), frame.size) == static_cast<ssize_t>(frame.size))
            written_ns[i] = steadyNs();
        if (usage_before_ns == 0 && static_cast<double>(i) >= kWarmupSeconds * rate_hz) {
            usage_before = usageOf(daemon.pid());
            usage_before_ns = steadyNs();
        }
    }
    const ProcessUsage usage_after = usageOf(daemon.pid());
    const double measured_s = static_cast<double>(steadyNs() - usage_before_ns) / 1e9;
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the last status
    done.store(true);
    receiver.join();
    daemon.sendSignal(SIGTERM);
    daemon.waitExit(std::chrono::seconds(5));
    ::close(master);
    if (subscriber.headings == 0)
        std::fprintf(stderr, "no heading at %d Hz; magheadd said:\n%s", rate_hz, daemon.err().c_str());

    // Latency after the warm-up only.
    const auto warm = static_cast<std::size_t>(kWarmupSeconds * rate_hz);
    std::vector<double> latencies;
    for (double latency : subscriber.latencies_us) latencies.push_back(latency);
    const std::size_t skip = std::min(latencies.size(), warm / 2);
    latencies.erase(latencies.begin(), latencies.begin() + static_cast<std::ptrdiff_t>(skip));
    std::printf(
        "%-8s %5d Hz  samples %6zu  headings %6lld  p50 %7.1f us  p99 %7.1f us  max %8.1f us  "
        "cpu %5.2f %% of a core  rss %5.1f MB  lost %lld  overruns %lld\n",
        magheadd ? "magheadd" : "floor", rate_hz, samples, static_cast<long long>(subscriber.headings),
        percentile(latencies, 0.5), percentile(latencies, 0.99),
        latencies.empty() ? std::nan("") : *std::max_element(latencies.begin(), latencies.end()),
        100.0 * (usage_after.cpu_s - usage_before.cpu_s) / measured_s, usage_after.rss_mb,
        static_cast<long long>(subscriber.last_status.lost_samples),
        static_cast<long long>(subscriber.last_status.queue_overruns));
    std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
    if (!maghead::test::runInPrivateNetns(argc, argv, MAGHEAD_NETNS_RUN)) return 1;
    // `bench_magheadd_latency [--no-imu] [--raw] [--no-floor] [RATE_HZ ...]`: the rates to run
    // (default 100, 400 and 2000); --no-imu: the daemon publishes HEADING only (lcm.publish_imu:
    // false); --raw: and the bytes on RAW (lcm.publish_raw: true); --no-floor: magheadd only.
    std::vector<int> rates;
    bool publish_imu = true;
    bool publish_raw = false;
    bool floor = true;
    for (int i = 1; i < argc; ++i) {
        if (std::string(argv[i]) == "--no-imu")
            publish_imu = false;
        else if (std::string(argv[i]) == "--raw")
            publish_raw = true;
        else if (std::string(argv[i]) == "--no-floor")
            floor = false;
        else
            rates.push_back(std::atoi(argv[i]));
    }
    std::printf(
        "magheadd latency: last byte written to the pty -> MAGHEAD_HEADING received (%g s per rate%s%s)\n",
        kSecondsPerRate, publish_imu ? "" : ", IMU messages off", publish_raw ? ", RAW on" : "");

    if (rates.empty()) rates = {100, 400, 2000};
    for (const int rate : rates) {
        if (rate < 1 || rate > 2000 || 10000 % rate != 0) {
            std::fprintf(stderr, "bench_magheadd_latency: %d Hz: a rate must divide 10000, up to 2000\n",
                         rate);
            return 2;
        }
        runRate(rate, publish_imu, publish_raw, Target::kMagheadd);
        if (floor) runRate(rate, publish_imu, publish_raw, Target::kFloorRelay);
    }
    return 0;
}
