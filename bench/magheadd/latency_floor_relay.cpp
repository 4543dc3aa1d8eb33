// The latency floor for bench_magheadd_latency: the least a daemon can do on this machine with
// the same path. One thread reads the pty through the daemon's own byte source, frames and
// decodes each MTData2 message with the core's code, and publishes one MAGHEAD_HEADING carrying
// its device time over LCM: no queue, no second thread, no estimator, no IMU message. What magheadd measures
// above this is what its own work costs; what this measures is the kernel's and the machine's.
//
//   latency_floor_relay TTY LCM_URL      (runs until SIGTERM or SIGINT)
#include <lcm/lcm-cpp.hpp>

#include <array>
#include <csignal>
#include <cstdio>
#include <span>

#include "byte_source.hpp"
#include "maghead/heading_t.hpp"
#include "xbus/framer.hpp"
#include "xbus/protocol.hpp"
#include "xbus/sample_stream.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;

void onStopSignal(int) {
    g_stop = 1;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: latency_floor_relay TTY LCM_URL\n");
        return 2;
    }
    struct sigaction action {};
    action.sa_handler = onStopSignal;  // no SA_RESTART: the read's wait returns EINTR
    ::sigaction(SIGTERM, &action, nullptr);
    ::sigaction(SIGINT, &action, nullptr);

    // The daemon's own byte source for this device string: the same open and read.
    maghead::daemon::DeviceSpec spec;
    if (const std::string error = maghead::daemon::parseDeviceSpec(argv[1], spec); !error.empty()) {
        std::fprintf(stderr, "latency_floor_relay: %s\n", error.c_str());
        return 2;
    }
    const auto source = maghead::daemon::makeByteSource(spec, 115200);
    if (const std::string error = source->open(); !error.empty()) {
        std::fprintf(stderr, "latency_floor_relay: %s\n", error.c_str());
        return 1;
    }
    lcm::LCM lcm(argv[2]);
    if (!lcm.good()) {
        std::fprintf(stderr, "latency_floor_relay: LCM %s failed\n", argv[2]);
        return 1;
    }

    maghead::xbus::Framer framer;
    maghead::xbus::SampleStream stream;  // the daemon's own policy from message to sample
    maghead::heading_t heading{};
    std::array<std::uint8_t, 4096> chunk{};
    while (!g_stop) {
        const maghead::daemon::ReadOutcome got = source->read(chunk, 1000);
        if (got.kind == maghead::daemon::ReadOutcome::Kind::timeout) continue;
        if (got.kind != maghead::daemon::ReadOutcome::Kind::data) break;
        framer.feed(
            std::span<const std::uint8_t>(chunk.data(), got.bytes), [&](const maghead::xbus::Frame& frame) {
                if (frame.mid != maghead::xbus::mid::kMtData2) return;
                const maghead::xbus::StreamSample* sample = stream.onMtData2(frame.payload, std::nullopt);
                if (sample == nullptr) return;
                heading.device_time_us = sample->imu.device_time_us;
                lcm.publish("MAGHEAD_HEADING", &heading);
            });
    }
    source->close();
    return 0;
}
